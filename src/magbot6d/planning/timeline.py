"""Per-mover timelines (timed pieces of setpoints) and their lowering to the one plan type.

Between pieces a mover holds its last pose; after its last piece it holds until the plan ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell import Plan, Segment
from magbot6d.geometry import Plant

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Piece:
    """Samples ``t0 .. t0 + len - 1`` (ticks) of one mover: (T, 3) x, y, gamma and their rates."""

    t0: int
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    @property
    def stop(self) -> int:
        return self.t0 + int(self.position.shape[0])


@dataclass
class Timelines:
    """The pieces of every mover, each mover's start pose, and when each MagBot is not carried."""

    start: FloatArray
    """(K, 3) start poses."""
    pieces: list[list[Piece]] = field(default_factory=list)
    uncoupled: list[list[tuple[int, int]]] = field(default_factory=list)
    """Per MagBot, tick ranges [lo, hi) in which it is not riding on its movers."""
    phases: list[Segment] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.pieces:
            self.pieces = [[] for _ in range(self.start.shape[0])]

    def add(self, mover: int, piece: Piece) -> None:
        self.pieces[mover].append(piece)

    def end(self) -> int:
        return max((p.stop for ps in self.pieces for p in ps), default=1)

    def lower(
        self,
        plant: Plant,
        magbots: tuple[tuple[int, int], ...],
        period: float,
        name: str,
        end: int,
        ids: tuple[int, ...] | None = None,
    ) -> Plan:
        """The plan of ``end`` ticks (at least the last piece) at ``period``: six-axis setpoints, movers flat at
        the platform's flight height, yaw as planned; ``ids``: the plan's ``magbot_ids`` (None: each pair its own
        MagBot)."""
        n = max(end, self.end())
        k = self.start.shape[0]
        pos = np.empty((n, k, 3))
        vel = np.zeros((n, k, 3))
        acc = np.zeros((n, k, 3))
        for j in range(k):
            cursor, last = self.start[j], 0
            for piece in sorted(self.pieces[j], key=lambda p: p.t0):
                pos[last : piece.t0, j] = cursor
                pos[piece.t0 : piece.stop, j] = piece.position
                vel[piece.t0 : piece.stop, j] = piece.velocity
                acc[piece.t0 : piece.stop, j] = piece.acceleration
                cursor, last = piece.position[-1], piece.stop
            pos[last:, j] = cursor
        six = [np.zeros((n, k, 6)) for _ in range(3)]
        for arr, src in zip(six, (pos, vel, acc), strict=True):
            arr[:, :, [0, 1, 5]] = src
        six[0][:, :, 2] = plant.platform.flight_height
        coupled = np.ones((n, len(magbots)), dtype=bool)
        for m, ranges in enumerate(self.uncoupled):
            for lo, hi in ranges:
                coupled[lo:hi, m] = False
        phases = tuple(Segment(s.name, min(s.start, n), min(s.stop, n)) for s in self.phases)
        pairs = np.array(magbots, dtype=np.intp).reshape(-1, 2)
        return Plan(
            np.arange(n, dtype=float) * period, six[0], six[1], six[2], pairs, coupled, None, phases, name,
            magbot_ids=None if ids is None else np.array(ids, dtype=np.intp),
        )  # fmt: skip
