"""Straight runs over whole tiles, timed by ruckig to the mover limits, and the ticks in which they hold tiles.

A run moves an agent rest to rest by ``hops`` tiles along one grid direction; all its movers translate alike, so
one jerk-limited, time-optimal profile (ruckig, :func:`magbot6d.motion.timing.unit_profile`) at the movers'
x-y speed, acceleration and jerk limits times it exactly. Samples fall on the plan's ticks (one period each), so
every time in the planner is an integer tick.

A body whose centre is ``s`` hops along the run holds tile ``i`` of the run while ``i - 1 < s < i + 1``; the
window of ticks is widened by one tick each side, for the motion between two samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from magbot6d.motion.timing import MotionLimits, sample_unit_profile, unit_profile

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RunProfile:
    """A run of ``hops`` tiles: distance, speed and acceleration along it at each tick (m, m/s, m/s^2), and for
    each tile ``i = 0 .. hops`` along it the ticks ``[lo, hi)`` (from the departure) in which the body holds it."""

    hops: int
    s: FloatArray
    v: FloatArray
    a: FloatArray
    windows: tuple[tuple[int, int], ...]

    @property
    def ticks(self) -> int:
        """Ticks from the departure to the arrival (the last sample, at rest)."""
        return int(self.s.shape[0] - 1)


def _windows(s_hops: FloatArray) -> tuple[tuple[int, int], ...]:
    n = round(float(s_hops[-1]))
    last = s_hops.shape[0]
    out = []
    for i in range(n + 1):
        inside = np.nonzero((s_hops > i - 1 + 1e-12) & (s_hops < i + 1 - 1e-12))[0]
        lo = 0 if i == 0 else max(0, int(inside[0]) - 1)
        hi = last if i == n else min(last, int(inside[-1]) + 2)
        out.append((lo, hi))
    return tuple(out)


@lru_cache(maxsize=256)
def run_profile(hops: int, tile: float, limits: MotionLimits, period: float) -> RunProfile:
    """The time-optimal rest-to-rest run of ``hops`` tiles of ``tile`` m at ``limits``, sampled every ``period``."""
    length = hops * tile
    _, profile = unit_profile(
        limits.velocity / length,
        limits.acceleration / length,
        limits.jerk / length,
        period,
        f"ruckig could not time a run of {hops} tiles",
    )
    _, s, ds, dds = sample_unit_profile(profile, period)
    s_m, v, a = s * length, ds * length, dds * length
    for arr in (s_m, v, a):
        arr.setflags(write=False)
    return RunProfile(hops, s_m, v, a, _windows(s_m / tile))
