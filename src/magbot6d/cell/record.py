"""The one record type: a plan as a backend executed it, with what the plant reported for every row.

A :class:`Record` is the :class:`~magbot6d.cell.plan.Plan` of the executed rows plus, per row,

==================  ===============  =======================================================================
key                 shape            meaning (SI: m, rad, N, Nm)
==================  ===============  =======================================================================
``actual_position`` (N, K, 6)        the movers' actual poses as the plant reports them
``wrench``          (N, K, 6)        the controllers' forces and torques (optional: where measured)
``platform_actual`` (N, M, 6)        each MagBot's platform pose where the backend knows it (the simulation's
                                     own truth, or motion capture merged in); optional
==================  ===============  =======================================================================

saved in one NPZ file beside the plan's own keys (so a record file is also a plan file of what ran), ``info``
adding ``metadata`` (backend, plant, cycle). docs/files.md describes both files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import BackendState, StateBlock
from magbot6d.cell.plan import Plan, load_npz, save_npz
from magbot6d.errors import ConfigError
from magbot6d.files import json_text

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Record:
    """What ran (``plan``: the executed setpoints) and what the plant reported, row by row (SI)."""

    plan: Plan
    actual_position: FloatArray
    wrench: FloatArray | None = None
    platform_actual: FloatArray | None = None
    metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, k, m = len(self.plan), self.plan.mover_count, self.plan.magbot_count
        if np.shape(self.actual_position) != (n, k, 6):
            raise ConfigError(
                f"record actual_position must have shape ({n}, {k}, 6), got {np.shape(self.actual_position)}"
            )
        if self.wrench is not None and np.shape(self.wrench) != (n, k, 6):
            raise ConfigError(f"record wrench must have shape ({n}, {k}, 6), got {np.shape(self.wrench)}")
        if self.platform_actual is not None and np.shape(self.platform_actual) != (n, m, 6):
            raise ConfigError(
                f"record platform_actual must have shape ({n}, {m}, 6), got {np.shape(self.platform_actual)}"
            )

    def __len__(self) -> int:
        return len(self.plan)

    @property
    def time(self) -> FloatArray:
        return self.plan.time

    def following_error(self) -> FloatArray:
        """(N, K) x-y distance of each mover from its executed setpoint, m."""
        diff = self.actual_position[:, :, :2] - self.plan.position[:, :, :2]
        return np.asarray(np.hypot(diff[..., 0], diff[..., 1]), dtype=float)

    @classmethod
    def from_states(cls, plan: Plan, states: Sequence[BackendState], metadata: dict[str, str] | None = None) -> Record:
        """The record of ``plan`` from the backend's per-cycle states (one per executed row, in order).

        The executed setpoints are the ones the backend reports (on a machine: what the PLC took from its ring),
        so the record's plan is what ran; fewer states than rows (a stopped run) give a shorter record. A
        :class:`~magbot6d.cell.backend.StateBlock` gives the same record from its arrays (nothing built per row).
        """
        n = len(states)
        if n == 0:
            raise ConfigError(f"plan {plan.name!r}: no cycle was executed, so there is nothing to record")
        rows = slice(0, n)
        m = plan.magbot_count
        platform_actual = None
        if isinstance(states, StateBlock):
            times = np.array(states.time, dtype=float)
            executed = np.array(states.mover_setpoint, dtype=float)
            actual = np.array(states.mover_pose, dtype=float)
            wrench = None if states.mover_wrench is None else np.array(states.mover_wrench, dtype=float)
            platform = states.platform_pose
            if m and platform is not None and platform[0].size == 6 * m:
                platform_actual = np.array(platform, dtype=float).reshape(n, m, 6)
        else:
            times = np.array([s.time for s in states], dtype=float)
            executed = np.array([s.mover_setpoint for s in states], dtype=float)
            actual = np.array([s.mover_pose for s in states], dtype=float)
            wrenches = [s.mover_wrench for s in states]
            wrench = None if any(w is None for w in wrenches) else np.array(wrenches, dtype=float)
            platforms = [s.platform_pose for s in states]
            if m and all(p is not None and np.size(p) == 6 * m for p in platforms):
                platform_actual = np.array(platforms, dtype=float).reshape(n, m, 6)
        ran = Plan(
            times,
            executed,
            plan.velocity[rows],
            plan.acceleration[rows],
            plan.magbots,
            plan.coupled[rows],
            None if plan.platform is None else plan.platform[rows],
            tuple(seg._replace(stop=min(seg.stop, n)) for seg in plan.phases if seg.start < n),
            plan.name,
            plan.derived,
            plan.magbot_ids,
        )
        return cls(ran, actual, wrench, platform_actual, dict(metadata or {}))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the record (plan keys + ``actual_position`` [+ ``wrench``, ``platform_actual``]) to an ``.npz``."""
        arrays = self.plan.arrays()
        arrays["actual_position"] = self.actual_position
        if self.wrench is not None:
            arrays["wrench"] = self.wrench
        if self.platform_actual is not None:
            arrays["platform_actual"] = self.platform_actual
        arrays["info"] = np.array(json_text({**self.plan.info(), "metadata": self.metadata}))
        return save_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> Record:
        """Read a record file written by :meth:`save` (or by another tool in the same layout)."""
        data = load_npz(path)
        if "actual_position" not in data:
            raise ConfigError(f"{path}: a record file needs 'actual_position' (this looks like a plan file)")
        plan = Plan.from_arrays(data, str(path))
        info = json.loads(str(data["info"])) if "info" in data else {}
        meta = info.get("metadata", {}) if isinstance(info, dict) else {}
        try:
            return cls(
                plan,
                np.asarray(data["actual_position"], dtype=float),
                np.asarray(data["wrench"], dtype=float) if "wrench" in data else None,
                np.asarray(data["platform_actual"], dtype=float) if "platform_actual" in data else None,
                {str(k): str(v) for k, v in meta.items()} if isinstance(meta, dict) else {},
            )
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
