"""The accuracy study's JSON results (``metrics.json`` and ``experiment accuracy --json``), as typed dicts.

The rows are keyed by the arms the study ran (``ideal`` and ``hardware_like`` on the simulation, ``machine`` on a
machine), so a row is a mapping, not a fixed record: its arms' and the paper's figures, and each compared arm's
ratio to the paper (``ARM_over_paper``). :func:`figure` and :func:`ratio` read one of them, typed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NotRequired, TypedDict

from magbot6d.experiments.tracking import ErrorFigure, ErrorStats

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.experiments.hardware_like import HardwareLikeJson


class RowMetrics(ErrorFigure):
    """One row on one arm: its headline figure and every axis' errors (mm, deg)."""

    axes: dict[str, ErrorStats]


AccuracyRow = dict[str, ErrorFigure | float]
"""``{ARM: ErrorFigure, "paper": ErrorFigure, "ARM_over_paper": float}`` for each arm (compared arms only)."""


def figure(row: AccuracyRow, key: str) -> ErrorFigure:
    """The figure of an arm (or ``paper``) in ``row``; TypeError for a ratio's key."""
    value = row[key]
    if isinstance(value, float):
        raise TypeError(f"{key!r} is a ratio in an accuracy row, not a figure")
    return value


def ratio(row: AccuracyRow, key: str) -> float:
    """A ratio (``ARM_over_paper``) in ``row``; TypeError for a figure's key."""
    value = row[key]
    if not isinstance(value, float):
        raise TypeError(f"{key!r} is a figure in an accuracy row, not a ratio")
    return value


class Ordering(TypedDict):
    """One of the paper's orderings in a result: worse / better MAE, and whether it clears the margin."""

    ratio: float
    holds: bool


class ArmInfo(TypedDict):
    """How an arm ran (its column's title, ``model``/``prediction``/``measurement``, and its setup)."""

    title: str
    kind: str
    setup: str


class Prediction(TypedDict):
    """A multi-axis row the hardware-like arm predicts (not fitted to it) against the paper's measurement."""

    predicted: float
    measured: float
    ratio: float
    unit: str


class IdentificationJson(TypedDict):
    """:meth:`~magbot6d.experiments.accuracy.Identification.to_dict`."""

    parameters: dict[str, float]
    """The fitted parameters in readable units (``parameter_units``)."""
    parameter_units: dict[str, str]
    single_axis: dict[str, dict[str, float]]
    cost: float
    evaluations: int
    seconds: float


class AccuracyHead(TypedDict):
    """The figures: rows, the paper's orderings per arm (and for the paper), the arms."""

    rows: dict[str, AccuracyRow]
    orderings: dict[str, dict[str, Ordering]]
    arms: dict[str, ArmInfo]


class AccuracySimulation(TypedDict, total=False):
    """What only the simulation's result holds."""

    multi_axis_prediction: dict[str, Prediction]
    profile: HardwareLikeJson
    """The hardware-like profile (:meth:`~magbot6d.experiments.hardware_like.HardwareLikeProfile.to_dict`)."""
    identification: IdentificationJson | None


class AccuracyRun(TypedDict):
    """How the study ran and where its records are."""

    backend: str
    platform_source: str
    platform_source_note: str
    records: dict[str, str]
    plant: str
    seed: int
    param_set: int | None
    quick: bool


class AccuracyMetrics(AccuracyHead, AccuracySimulation, AccuracyRun):
    """:func:`~magbot6d.experiments.accuracy.run_accuracy`'s result, in this key order."""

    runtime_s: NotRequired[float]
