"""Optional, typed capabilities of a backend, beyond the setpoint queue of :class:`~magbot6d.cell.backend.Backend`.

A study states what it needs (:func:`require`); the runner refuses a backend that lacks it, naming what is
missing, before anything moves. What only a simulation can do or see and what only a machine has are both
capabilities, so one study implementation runs on every backend that has what it needs:

================================  ==========================  ============================================
capability                        simulation backend          machine (ADS)
================================  ==========================  ============================================
:class:`PlatformTruth`            the platform's true pose    -- (motion capture is merged in afterwards)
:class:`TiltSensor`               a simulated IMU             the PLC's IMU symbol, or an operator typing
:class:`PayloadPlacement`         places a body in the scene  an operator places it at a prompt
:class:`ControlParameterSets`     switches the drives' set    -- (configured in the driver)
:class:`Operator`                 --                          a person at a terminal
:class:`DockingTruth`             pins and station forces     -- (the machine: its z forces)
:class:`ProductTruth`             the application's product   -- (the operator's word, ``--confirm``)
:class:`WorkpieceTruth`           a workpiece on a mover      -- (not sensed)
================================  ==========================  ============================================

Capabilities are checked structurally (``isinstance`` on :func:`typing.runtime_checkable` protocols), so a
backend offers one by having its methods, and a wrapper can add one to any backend (an operator's prompt
for payload placement on a machine, for example).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TiltReading:
    """One reading of a tilt sensor on the platform (an IMU), SI."""

    time: float
    """Time of the sample, s."""
    tilt: FloatArray
    """(2,) platform alpha, beta, rad, as the sensor reads them (its mounting offset included)."""
    samples: int
    """Running sample count (a reading whose count did not advance is stale)."""


@runtime_checkable
class PlatformTruth(Protocol):
    """The platform's true pose, not only the movers' forward kinematics (a simulation knows it)."""

    def platform_truth(self, magbot: int = 0) -> FloatArray:
        """(6,) the platform pose now, m and rad."""
        ...


@runtime_checkable
class TiltSensor(Protocol):
    """An IMU on the platform: its alpha and beta."""

    def read_tilt(self) -> TiltReading:
        """The newest tilt sample."""
        ...


@runtime_checkable
class PayloadPlacement(Protocol):
    """A payload can be put on the platform at a position and taken off again."""

    def place_payload(self, mass: float, position: tuple[float, float]) -> None:
        """Put ``mass`` kg at ``position`` (x, y in the platform frame, m)."""
        ...

    def remove_payload(self) -> None:
        """Take the payload off."""
        ...


@runtime_checkable
class ControlParameterSets(Protocol):
    """The drives' alpha/beta control parameter set can be switched (paper Sec. VII-C)."""

    def set_param_set(self, param_set: int) -> None: ...


@runtime_checkable
class Operator(Protocol):
    """A person who answers questions at the machine."""

    def ask(self, question: str) -> str:
        """The operator's answer to ``question`` (ConfigError when no one is there to answer)."""
        ...


@dataclass(frozen=True)
class DockingTrace:
    """What a simulation saw of its docking stations while a plan ran, sampled every few cycles (SI)."""

    cycle: NDArray[np.intp]
    """(N,) the executed cycle of each sample, counted from the previous :meth:`DockingTruth.docking_trace` (so
    the row of the plan that ran since)."""
    time: FloatArray
    """(N,) sample times, s (the simulation's clock)."""
    latched: NDArray[np.bool_]
    """(N, 2) whether each spring pin of the MagBot is in its hole."""
    station_force: FloatArray
    """(N,) total normal force of all contacts that involve a station, N."""
    released: tuple[bool, bool]
    """Whether a station's counter pin pushed each spring pin out during the run."""


@runtime_checkable
class DockingTruth(Protocol):
    """The docking station's truth: the spring pins' state and the station's contact forces (a simulation)."""

    def latched(self) -> tuple[bool, bool]:
        """Whether each of the MagBot's two spring pins is in its hole now."""
        ...

    def docking_trace(self) -> DockingTrace:
        """What the pins and the station did since the previous call (which it clears)."""
        ...


@runtime_checkable
class ProductTruth(Protocol):
    """The application's product: placed on the rack, and where it is (a simulation)."""

    def place_product(self, offset: tuple[float, float, float]) -> None:
        """Reset the scene to the cycle's home with the product on the rack, moved by dx, dy (m) and dyaw (rad)."""
        ...

    def product_state(self) -> tuple[FloatArray, float]:
        """The product's position (3,) in m and its speed in m/s, now."""
        ...

    def fixture_contacts(self) -> frozenset[str]:
        """Names of the geoms that touch the rack or the container now."""
        ...


@runtime_checkable
class WorkpieceTruth(Protocol):
    """A workpiece lying on a mover's top (a simulation)."""

    def place_workpiece(self) -> None:
        """Lay the workpiece on its mover."""
        ...

    def workpiece_slip(self) -> FloatArray:
        """(3,) the workpiece's displacement on its mover from where it was laid, m (mover frame)."""
        ...

    def workpiece_trace(self) -> FloatArray:
        """(N, 3) :meth:`workpiece_slip` sampled every few cycles since the previous call (which it clears)."""
        ...


def missing(backend: object, *capabilities: type) -> list[str]:
    """Names of the ``capabilities`` that ``backend`` does not offer."""
    return [cap.__name__ for cap in capabilities if not isinstance(backend, cap)]


def require(backend: object, study: str, *capabilities: type) -> None:
    """ConfigError naming what ``backend`` lacks for ``study`` (before anything moves); nothing if it has all."""
    lacking = missing(backend, *capabilities)
    if lacking:
        raise ConfigError(
            f"{study} needs {', '.join(lacking)}, which the {type(backend).__name__} does not offer; "
            "run it on a backend that does (see docs/architecture.md, the capability table)"
        )
