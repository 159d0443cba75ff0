"""The setpoint check of the ADS backend: the one guard on packed PLC records before they are queued.

:func:`check_setpoints` runs :func:`magbot6d.motion.guard.check_plan` on records in PLC units (mm, deg), as
:class:`~magbot6d.backends.ads.AdsBackend` does on every chunk, and names the refused row.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.ads_config import FLAG_DETACHED, PLC_TO_SI, AdsConfig
from magbot6d.backends.base import FloatArray
from magbot6d.errors import BackendError, ConfigError, GuardViolation, OutOfWorkspace
from magbot6d.geometry import Plant
from magbot6d.kinematics import Kinematics


def check_setpoints(
    records: np.ndarray,
    plant: Plant,
    config: AdsConfig,
    kin: Kinematics | None = None,
    *,
    previous: np.void | None = None,
    actual: FloatArray | None = None,
    magbots: NDArray[np.intp] | None = None,
    coupled: NDArray[np.bool_] | None = None,
    magbot_ids: NDArray[np.intp] | None = None,
) -> None:
    """The one guard (:func:`magbot6d.motion.guard.check_plan`) on packed records (PLC units: mm, deg), as
    :class:`AdsBackend` runs it on every chunk before it is queued: every row, joined to the ``previous`` record
    queued, and the first row against the movers' ``actual`` pose when the ring is empty. Rows flagged
    :data:`FLAG_DETACHED` are movers without the MagBot (docking): checked as movers alone, not as a MagBot pose.
    ``magbots``: (M, 2) the cell's MagBots (default the one MagBot on movers 0 and 1); ``coupled``: (N, M) which of
    them ride in each row (default: all but in rows flagged :data:`FLAG_DETACHED`); ``magbot_ids``: which MagBot
    each row of ``magbots`` is, where other movers pick one up (a plan's ``magbot_ids``; None: each its own).

    Raises BackendError naming the row (``setpoint i``), its time and the guard's message; nothing is sent.
    """
    from magbot6d.cell.model import Cell
    from magbot6d.cell.plan import Plan
    from magbot6d.motion.guard import check_plan

    del kin  # the guard builds its own kinematics of the plant
    if len(records) == 0:
        return
    pos = np.asarray(records["pos"], float) * PLC_TO_SI
    vel = np.asarray(records["vel"], float) * PLC_TO_SI
    acc = np.asarray(records["acc"], float) * PLC_TO_SI
    # the PLC executes one record per cycle whatever time it carries: the guard checks that timing
    t = np.asarray(float(records["time"][0]) + config.cycle_period * np.arange(len(records)), dtype=np.float64)
    pairs = np.array([[0, 1]], dtype=np.intp) if magbots is None else np.asarray(magbots, np.intp).reshape(-1, 2)
    if coupled is None:
        attached = (records["flags"] & FLAG_DETACHED) == 0
        coupled = np.repeat(attached.reshape(-1, 1), len(pairs), axis=1)

    def fail(message: str, when: float | None) -> BackendError:
        index = 0 if when is None else round((when - float(t[0])) / config.cycle_period)
        index = min(max(index, 0), len(t) - 1)
        return BackendError(
            f"setpoint {index} (t = {float(records['time'][index]):.4f} s) refused, nothing was sent: {message}"
        )

    try:
        plan = Plan(t, pos, vel, acc, pairs, coupled, name="ADS chunk", magbot_ids=magbot_ids)
        prev = None
        if previous is not None:
            prev = tuple(np.asarray(previous[key], float) * PLC_TO_SI for key in ("pos", "vel", "acc"))
        check_plan(
            plan,
            Cell.for_plan(plan, plant),  # the chunk's movers and MagBots on the plant
            previous=prev,  # type: ignore[arg-type]
            period=config.cycle_period,
            start_actual=None if actual is None else np.asarray(actual, float) * PLC_TO_SI,
            start_tolerance=config.start_tolerance_mm * 1e-3 + plant.mover.velocity_max * config.cycle_period,
            start_yaw_tolerance=math.radians(config.start_tolerance_deg)
            + plant.mover.yaw_velocity_max * config.cycle_period,
        )
    except GuardViolation as exc:
        raise fail(str(exc.cause), exc.time) from None
    except (OutOfWorkspace, ConfigError) as exc:
        raise fail(str(exc), None) from None
