"""MagBot-aware feed-forward without a physics engine: what a drive's own feed-forward covers, and a wrench
encoded in the acceleration setpoints for drives that take no wrench (the XPlanar's external setpoints).

The MagBot's load itself comes from a *load model* (:class:`LoadModel`): the MagBot's rigid-body inverse dynamics
in NumPy, :class:`magbot6d.mechanism.load.MagBotLoad` (no MuJoCo; it agrees with the simulation's MuJoCo model,
:class:`magbot6d.sim.dynamics.MagBotDynamics`, to round-off: docs/motion.md, "Wrench feed-forward"). Nothing here
imports MuJoCo; the functions take the model as an argument.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from magbot6d.control.gains import drive_own_inertia as drive_own_inertia
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.mechanism.knots import KNOT_SPACING as KNOT_SPACING

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.backend import SetpointBlock

FloatArray = NDArray[np.float64]


class LoadModel(Protocol):
    """What the feed-forward needs of a MagBot model (:class:`magbot6d.mechanism.load.MagBotLoad` is one)."""

    plant: Plant

    def feedforward(
        self, block: SetpointBlock, knot_spacing: float = KNOT_SPACING, covered: FloatArray | None = None
    ) -> FloatArray:
        """(N, 2, 6) the MagBot's load on each mover minus the share the drives' ``Kffa a_set`` covers."""
        ...

    def static_loads(self, block: SetpointBlock, knot_spacing: float = KNOT_SPACING) -> FloatArray:
        """(N, 2, 6) its load standing still at each row's configuration."""
        ...


def wrench_feedforward(block: SetpointBlock, dynamics: LoadModel, knot_spacing: float = KNOT_SPACING) -> SetpointBlock:
    """``block`` with its :attr:`~SetpointBlock.wrench_feedforward` filled from ``dynamics``."""
    from dataclasses import replace

    return replace(block, wrench_feedforward=dynamics.feedforward(block, knot_spacing))


def drive_kffa_array(drive_kffa: Sequence[float] | FloatArray) -> FloatArray:
    """(2, 6) a drive's Kffa per mover and axis from (6,) or (2, 6); ConfigError unless every entry is > 0."""
    kffa = np.broadcast_to(np.asarray(drive_kffa, dtype=float), (2, 6)).copy()
    if not (np.isfinite(kffa).all() and (kffa > 0.0).all()):
        raise ConfigError(
            f"drive Kffa must be six positive numbers per mover (x, y, z kg; alpha, beta, gamma kg m^2), got "
            f"{np.asarray(drive_kffa).tolist()}; an axis whose driver Kffa is 0 cannot carry an encoded wrench"
        )
    return kffa


def dynamic_load(
    block: SetpointBlock,
    dynamics: LoadModel,
    drive_kffa: Sequence[float] | FloatArray,
    *,
    knot_spacing: float = KNOT_SPACING,
) -> FloatArray:
    """(N, 2, 6) the wrench to feed forward through a drive that takes accelerations only (see
    :func:`encode_in_acceleration`): the *dynamic* part of the MagBot's load (its load minus the static load at the
    same configuration) minus what the drive's ``Kffa a`` already covers beyond the mover's own inertia; zero on the
    rows without the MagBot (``SetpointBlock.coupled`` False). Evaluate it on a whole motion at once: its knots are
    interpolated across the block."""
    kffa = drive_kffa_array(drive_kffa)
    covered = kffa[:, [0, 1, 5]] - drive_own_inertia(dynamics.plant)[None, [0, 1, 5]]
    wrench = np.zeros((len(block), 2, 6))
    coupled = block.is_coupled()
    # Each run of rows with the MagBot on on its own: the detached rows between them are no MagBot configuration.
    edges = np.flatnonzero(np.diff(np.concatenate([[False], coupled, [False]]).astype(np.int8)))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        part = block.slice(int(start), int(stop))
        wrench[start:stop] = dynamics.feedforward(part, knot_spacing, covered=covered) - dynamics.static_loads(
            part, knot_spacing
        )
    return wrench


def wrench_as_acceleration(
    block: SetpointBlock, wrench: FloatArray, drive_kffa: Sequence[float] | FloatArray
) -> FloatArray:
    """(N, 2, 6) acceleration setpoints that make a drive feeding ``Kffa a_set`` forward apply ``wrench`` on top:
    ``block.acceleration + wrench / Kffa`` (the wrench in each mover's setpoint frame, x and y rotated back to the
    world frame). Cheap: no dynamics."""
    kffa = drive_kffa_array(drive_kffa)
    w = np.asarray(wrench, dtype=float)
    if w.shape != block.acceleration.shape:
        raise ConfigError(f"the wrench must have the block's shape {block.acceleration.shape}, got {w.shape}")
    extra = w / kffa[None]
    gamma = block.position[:, :, 5]
    c, s = np.cos(gamma), np.sin(gamma)
    encoded = np.array(block.acceleration)
    encoded[:, :, 0] += c * extra[:, :, 0] - s * extra[:, :, 1]
    encoded[:, :, 1] += s * extra[:, :, 0] + c * extra[:, :, 1]
    encoded[:, :, 2:] += extra[:, :, 2:]
    return encoded


def encode_in_acceleration(
    block: SetpointBlock,
    dynamics: LoadModel,
    drive_kffa: Sequence[float] | FloatArray,
    *,
    knot_spacing: float = KNOT_SPACING,
) -> SetpointBlock:
    """``block`` with the MagBot's dynamic load fed forward through the acceleration setpoints, not a wrench.

    For drives that take position, velocity and acceleration only (the XPlanar's ``SetExternalSetpoint``): a
    drive feeds ``Kffa a_set`` forward on every axis, so adding ``delta_a = w / Kffa`` to the acceleration
    setpoint feeds the wrench ``w`` (:func:`dynamic_load`, then :func:`wrench_as_acceleration`). The static load
    (weight, the roll moment of the MagBot standing still) changes slowly with the pose and stays with the
    integrators, as without feed-forward; at rest nothing changes, so switching the encoding on or off is bumpless
    and stateless. Positions and velocities are unchanged.

    Args:
        block: the planned setpoints (x, y, gamma accelerations world-frame; z, alpha, beta zero).
        dynamics: the MagBot model.
        drive_kffa: (6,) or (2, 6) the drive's Kffa per mover axis as configured in the driver (x, y, z kg;
            alpha, beta, gamma kg m^2); every entry must be > 0.

    Returns:
        the encoded block (its ``wrench_feedforward`` None).
    """
    from dataclasses import replace

    wrench = dynamic_load(block, dynamics, drive_kffa, knot_spacing=knot_spacing)
    return replace(block, acceleration=wrench_as_acceleration(block, wrench, drive_kffa), wrench_feedforward=None)
