"""Part of the one guard (:func:`magbot6d.motion.guard.check_plan`): rows in which a MagBot rides on its movers.

In such a row the mover pair must be a pose the mechanism can take: both movers flat at the platform's flight
height, their distance within the mechanism's range, and the platform pose their forward kinematics gives within
the mechanism's limits (z, tilts, gamma). Where the plan carries the platform set poses, those must be within the
limits too and the movers where their inverse kinematics puts them (rows whose platform pose is NaN are checked
by the movers alone) (a plan whose mover columns were paired
wrongly, or whose setpoints were edited by hand, is caught here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.plan import Plan
from magbot6d.errors import OutOfWorkspace
from magbot6d.geometry import Plant, PlatformGeometry
from magbot6d.kinematics import Kinematics, check_platform_limits
from magbot6d.workspace import _mechanism_mask

FloatArray = NDArray[np.float64]

COUPLING_TOLERANCE = 1e-6
"""Largest deviation of a coupled mover from flat at the flight height, and of the movers from the platform's
inverse kinematics, m or rad (round-off of the kinematics)."""

_MM = 1e3
_XYG = [0, 1, 5]


@dataclass(frozen=True)
class Finding:
    """One check's first offending row (its error and the movers involved), for the guard to pick the earliest."""

    row: int
    error: OutOfWorkspace
    movers: tuple[int, ...]


def _movers_text(movers: tuple[int, ...]) -> str:
    return ", ".join(f"mover{k + 1}" for k in movers)


def fail(
    row: int, limit: str, message: str, value: float | None, bound: float | None, hint: str, movers: tuple[int, ...]
) -> Finding:
    """A :class:`Finding` with its :class:`OutOfWorkspace` error built from the parts."""
    return Finding(row, OutOfWorkspace(limit, message, value=value, bound=bound, hint=hint), movers)


def _not_a_pose(m: int, movers: tuple[int, ...], pose: FloatArray, geometry: PlatformGeometry) -> OutOfWorkspace:
    """The mechanism's own error (for this plant's geometry) for a platform pose outside its limits, said of the
    MagBot and its movers."""
    try:
        check_platform_limits(tuple(float(v) for v in pose), geometry)
    except OutOfWorkspace as exc:
        error = OutOfWorkspace(
            exc.limit,
            f"MagBot {m} on {_movers_text(movers)} is not a valid MagBot pose: {exc}",
            value=exc.value,
            bound=exc.bound,
        )
        error.hint = exc.hint
        return error
    return OutOfWorkspace("workspace", f"MagBot {m}: the pose lies on a workspace bound to within round-off")


def check_coupled(plan: Plan, plant: Plant, kin: Kinematics) -> Finding | None:
    """The earliest coupled row of any MagBot that is not a valid MagBot pose (see the module docstring)."""
    geometry = plant.platform
    best: Finding | None = None
    for m in range(plan.magbot_count):
        rows = np.nonzero(plan.coupled[:, m])[0]
        if rows.size == 0:
            continue
        a, b = (int(v) for v in plan.magbots[m])
        movers = (a, b)
        pa, pb = plan.position[rows, a], plan.position[rows, b]
        flat = np.maximum(
            np.maximum(np.abs(pa[:, 2] - geometry.flight_height), np.abs(pb[:, 2] - geometry.flight_height)),
            np.maximum(np.abs(pa[:, 3:5]).max(axis=1), np.abs(pb[:, 3:5]).max(axis=1)),
        )
        found: list[Finding] = []
        bad = flat > COUPLING_TOLERANCE
        if bad.any():
            i = int(np.argmax(bad))
            found.append(
                fail(
                    int(rows[i]),
                    f"MagBot {m} movers flat",
                    f"MagBot {m} on {_movers_text(movers)} is not a valid MagBot pose: its movers must fly flat "
                    "at the platform's "
                    f"flight height {geometry.flight_height * _MM:.3f} mm (off by "
                    f"{float(flat[i]) * _MM:.4f} mm or rad x 1000)",
                    float(flat[i]),
                    COUPLING_TOLERANCE,
                    "send z = flight height and alpha = beta = 0 to movers carrying a MagBot",
                    movers,
                )
            )
        distance = np.hypot(pb[:, 0] - pa[:, 0], pb[:, 1] - pa[:, 1])
        tol = 1e-12
        bad = (distance < geometry.mover_distance_min - tol) | (distance > geometry.mover_distance_max + tol)
        if bad.any():
            i = int(np.argmax(bad))
            bound = (
                geometry.mover_distance_min
                if distance[i] < geometry.mover_distance_min
                else geometry.mover_distance_max
            )
            found.append(
                fail(
                    int(rows[i]),
                    "mover distance",
                    f"MagBot {m} on {_movers_text(movers)} is not a valid MagBot pose: the mover distance "
                    f"{distance[i] * _MM:.1f} mm is outside the "
                    f"mechanism's {geometry.mover_distance_min * _MM:.1f}-"
                    f"{geometry.mover_distance_max * _MM:.1f} mm",
                    float(distance[i]),
                    bound,
                    "keep the movers of a MagBot within the mechanism's distance range",
                    movers,
                )
            )
        pairs = np.stack([pa[:, _XYG], pb[:, _XYG]], axis=1)
        platform = kin.forward_batch(pairs, check=False)
        in_range = ~bad
        limits_ok = _mechanism_ok(platform, geometry) | ~in_range
        if not limits_ok.all():
            i = int(np.argmin(limits_ok))
            found.append(Finding(int(rows[i]), _not_a_pose(m, movers, platform[i], geometry), movers))
        if plan.platform is not None:
            target = plan.platform[rows, m]
            ok_target = np.isfinite(target).all(axis=1)
            # a row without a platform pose (NaN: not given, e.g. a manoeuvre phase planned on the movers) is
            # checked by the movers alone
            limits_ok = _mechanism_ok(np.where(ok_target[:, None], target, 0.0), geometry) | ~ok_target
            if not limits_ok.all():
                i = int(np.argmin(limits_ok))
                found.append(Finding(int(rows[i]), _not_a_pose(m, movers, target[i], geometry), movers))
            # compared on every row where both poses mean something (each finding stands on its own: the earliest
            # row of any of them is the one reported)
            deviation = np.abs(platform - np.where(ok_target[:, None], target, platform))
            turn = platform[:, 5] - np.where(ok_target, target[:, 5], platform[:, 5])
            deviation[:, 5] = np.abs((turn + np.pi) % (2.0 * np.pi) - np.pi)  # wrapped to [-pi, pi)
            worst = np.where(in_range & ok_target & limits_ok, deviation.max(axis=1), 0.0)
            bad = worst > COUPLING_TOLERANCE * 10  # FK of IK round-trips to 1e-9; 1e-5 flags a wrong pairing
            if bad.any():
                i = int(np.argmax(bad))
                found.append(
                    fail(
                        int(rows[i]),
                        f"MagBot {m} platform",
                        f"MagBot {m}: the movers' forward kinematics is {worst[i] * _MM:.3f} mm or "
                        "mrad from the plan's platform set pose",
                        float(worst[i]),
                        COUPLING_TOLERANCE,
                        "make the movers' setpoints by the inverse kinematics of the platform pose",
                        movers,
                    )
                )
        if found:
            first = min(found, key=lambda f: f.row)
            if best is None or first.row < best.row:
                best = first
    return best


def _mechanism_ok(p: FloatArray, geometry: PlatformGeometry) -> NDArray[np.bool_]:
    return _mechanism_mask(p, geometry)
