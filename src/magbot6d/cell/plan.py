"""The one plan type: timed setpoints for all K movers of a cell, which MagBots ride in each row, named phases.

Every kind of motion lowers to a :class:`Plan`: a platform trajectory (:meth:`Plan.from_block` of its mover
setpoints), a docking manoeuvre (movers that slide out of a MagBot's rails: rows where it is not coupled), a move
of single movers. The guard (:func:`magbot6d.motion.guard.check_plan`) checks a plan, the execution loop
(:func:`magbot6d.motion.run.run_plan`) runs it on any backend, and it saves to and loads from an NPZ file that any
other planner can write (docs/files.md):

==================  ===============  =======================================================================
key                 shape            meaning (SI: s, m, rad)
==================  ===============  =======================================================================
``time``            (N,)             setpoint times, evenly spaced by the backend's cycle
``position``        (N, K, 6)        mover setpoints x, y, z, alpha, beta, gamma
``velocity``        (N, K, 6)        optional; derived from ``position`` (and said so) when absent
``acceleration``    (N, K, 6)        optional; derived from the velocity when absent
``magbots``         (M, 2) int       mover indices each MagBot rides on (optional: none)
``coupled``         (N, M) bool      whether MagBot m rides on its movers in row n (optional: always)
``platform``        (N, M, 6)        optional platform set poses (NaN where not given or not coupled)
``magbot_ids``      (M,) int         optional: which MagBot each row of ``magbots`` is (absent: each its own)
``info``            () str           optional JSON: ``name``, ``phases`` [[name, start, stop], ...]
==================  ===============  =======================================================================
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import IO, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import SetpointBlock
from magbot6d.errors import ConfigError
from magbot6d.files import atomic_write, json_text

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

PERIOD_TOLERANCE = 1e-6
"""Largest relative deviation of a plan's sample spacing from its period."""


class Segment(NamedTuple):
    """A named range of rows ``start:stop`` of a trajectory or plan (a phase)."""

    name: str
    start: int
    stop: int


def _array(values: ArrayLike, name: str, shape: tuple[int | None, ...], dtype: type = float) -> NDArray:
    try:
        array: NDArray = np.array(values, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"plan {name} must be numbers: {exc}") from None
    if array.ndim != len(shape) or any(s is not None and a != s for a, s in zip(array.shape, shape, strict=True)):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise ConfigError(f"plan {name} must have shape {want}, got {array.shape}")
    array.setflags(write=False)
    return array


def derive(values: FloatArray, time: FloatArray) -> FloatArray:
    """d values / dt along axis 0 by second-order central differences (one-sided at the ends)."""
    if values.shape[0] < 2:
        return np.zeros_like(values)
    return np.asarray(np.gradient(values, time, axis=0, edge_order=2 if values.shape[0] > 2 else 1), dtype=float)


@dataclass(frozen=True, eq=False)
class Plan:
    """Timed mover setpoints for a whole cell (see the module docstring for the fields and the file).

    Attributes:
        time: (N,) setpoint times, s, evenly spaced.
        position: (N, K, 6) mover setpoints, m and rad.
        velocity: (N, K, 6) their velocities (feed-forward), m/s and rad/s.
        acceleration: (N, K, 6) their accelerations (feed-forward), m/s^2 and rad/s^2.
        magbots: (M, 2) mover indices each MagBot rides on.
        coupled: (N, M) whether each MagBot rides on its movers in each row.
        platform: (N, M, 6) platform set poses, or None.
        phases: named row ranges, in plan order.
        name: a label.
        derived: which of ``velocity`` and ``acceleration`` were derived from the position by differences
            (a plan file that omitted them); empty for plans made here, whose rates are exact.
        magbot_ids: (M,) which physical MagBot each row of ``magbots`` is, or None (each its own). A MagBot that
            other movers pick up (docs/cell.md) is a second row of ``magbots`` with its id, coupled only from
            the pick-up on; then a mover may appear in several rows, but never in two coupled in one plan row,
            and no MagBot rides on two pairs at once.
    """

    time: FloatArray
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    magbots: IntArray
    coupled: BoolArray
    platform: FloatArray | None = None
    phases: tuple[Segment, ...] = ()
    name: str = "plan"
    derived: tuple[str, ...] = ()
    magbot_ids: IntArray | None = None

    def __post_init__(self) -> None:
        time = _array(self.time, "time", (None,))
        n = time.shape[0]
        if n == 0:
            raise ConfigError("a plan needs at least one row (time is empty)")
        position = _array(self.position, "position", (n, None, 6))
        k = position.shape[1]
        if k < 1:
            raise ConfigError("a plan needs at least one mover (position has K = 0 columns)")
        velocity = _array(self.velocity, "velocity", (n, k, 6))
        acceleration = _array(self.acceleration, "acceleration", (n, k, 6))
        raw_magbots = np.asarray(self.magbots)
        if raw_magbots.size % 2:
            raise ConfigError(f"plan magbots must have shape (M, 2), got {raw_magbots.shape}")
        magbots = _array(raw_magbots.reshape(-1, 2), "magbots", (None, 2), dtype=np.intp)
        m = magbots.shape[0]
        coupled = _array(self.coupled, "coupled", (n, m), dtype=bool)
        platform = None if self.platform is None else _array(self.platform, "platform", (n, m, 6))
        for name, values in (("time", time), ("position", position), ("velocity", velocity)):
            if not np.isfinite(values).all():
                raise ConfigError(f"plan {name} holds NaN or inf; every setpoint must be finite")
        if not np.isfinite(acceleration).all():
            raise ConfigError("plan acceleration holds NaN or inf; every setpoint must be finite")
        if n > 1:
            steps = np.diff(time)
            period = float(steps[0])
            if not period > 0.0:
                raise ConfigError(f"plan time must increase; rows 0 and 1 are {time[0]!r} and {time[1]!r} s")
            off = np.abs(steps - period) > PERIOD_TOLERANCE * period
            if off.any():
                i = int(np.argmax(off))
                raise ConfigError(
                    f"plan time must be evenly spaced by one cycle ({period * 1e3:.6g} ms from rows 0-1), but rows "
                    f"{i}-{i + 1} are {steps[i] * 1e3:.6g} ms apart; resample the plan at the backend's cycle"
                )
        if m and (magbots.min() < 0 or magbots.max() >= k):
            raise ConfigError(f"plan magbots name mover indices {magbots.tolist()}, but the plan has movers 0..{k - 1}")
        if m and (magbots[:, 0] == magbots[:, 1]).any():
            raise ConfigError(f"plan magbots {magbots.tolist()} use a mover twice; a MagBot rides on two movers")
        if self.magbot_ids is None:
            if m and len(set(magbots.ravel().tolist())) != 2 * m:
                raise ConfigError(
                    f"plan magbots {magbots.tolist()} use a mover twice; a mover carries at most one MagBot "
                    "(a MagBot that other movers pick up later needs magbot_ids, docs/files.md)"
                )
        else:
            ids = _array(self.magbot_ids, "magbot_ids", (m,), dtype=np.intp)
            if m and ids.min() < 0:
                raise ConfigError(f"plan magbot_ids must be >= 0, got {ids.tolist()}")
            _check_one_ride_at_a_time(magbots, ids, coupled)
            object.__setattr__(self, "magbot_ids", ids)
        for seg in self.phases:
            if not (0 <= seg.start <= seg.stop <= n):
                raise ConfigError(f"plan phase {seg.name!r} covers rows {seg.start}:{seg.stop}, outside 0:{n}")
        for attr, value in (
            ("time", time),
            ("position", position),
            ("velocity", velocity),
            ("acceleration", acceleration),
            ("magbots", magbots),
            ("coupled", coupled),
            ("platform", platform),
        ):
            object.__setattr__(self, attr, value)
        object.__setattr__(self, "phases", tuple(Segment(str(a), int(b), int(c)) for a, b, c in self.phases))

    # ------------------------------------------------------------------ shape
    @property
    def ids(self) -> IntArray:
        """(M,) the physical MagBot of each row of ``magbots`` (each its own where the plan names none)."""
        return np.arange(self.magbot_count, dtype=np.intp) if self.magbot_ids is None else self.magbot_ids

    @property
    def repaired(self) -> bool:
        """Whether a MagBot changes movers in this plan (two rows of ``magbots`` for one MagBot)."""
        return len(set(self.ids.tolist())) < self.magbot_count

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def mover_count(self) -> int:
        """K, the number of movers."""
        return int(self.position.shape[1])

    @property
    def magbot_count(self) -> int:
        """M, the number of MagBots."""
        return int(self.magbots.shape[0])

    @property
    def period(self) -> float:
        """Seconds per row (0 for a one-row plan)."""
        return float(self.time[1] - self.time[0]) if len(self) > 1 else 0.0

    @property
    def duration(self) -> float:
        """Time from the first to the last row, s."""
        return float(self.time[-1] - self.time[0])

    def phase(self, name: str) -> slice:
        """Rows of the first phase called ``name``; ConfigError if there is none."""
        for seg in self.phases:
            if seg.name == name:
                return slice(seg.start, seg.stop)
        raise ConfigError(f"plan {self.name!r} has no phase {name!r}; phases: {[s.name for s in self.phases]}")

    # ------------------------------------------------------------------ building
    @classmethod
    def from_block(
        cls,
        block: SetpointBlock,
        *,
        magbots: ArrayLike = ((0, 1),),
        phases: tuple[Segment, ...] = (),
        name: str = "plan",
    ) -> Plan:
        """A plan from a backend block (the single-MagBot layout: ``coupled`` (N,) and ``platform`` (N, 6))."""
        pairs = np.asarray(magbots, dtype=np.intp).reshape(-1, 2)
        n, m = len(block), pairs.shape[0]
        coupled = np.ones((n, m), dtype=bool)
        if block.coupled is not None:
            coupled[:] = np.asarray(block.coupled, dtype=bool).reshape(n, -1)
        platform = None
        if block.platform is not None and m == 1:
            platform = np.asarray(block.platform, dtype=float).reshape(n, 1, 6)
        return cls(
            block.time, block.position, block.velocity, block.acceleration, pairs, coupled, platform, phases, name
        )

    def to_block(self) -> SetpointBlock:
        """The plan as a backend block (K movers; ``coupled`` (N,) and ``platform`` as one MagBot's where M == 1,
        ``coupled`` (N, M) where M > 1)."""
        coupled = None
        platform = None
        if self.magbot_count == 1:
            coupled = np.array(self.coupled[:, 0])
            if self.platform is not None and np.isfinite(self.platform).all():
                platform = np.array(self.platform[:, 0])
        elif self.magbot_count > 1:
            coupled = np.array(self.coupled)  # (N, M): each MagBot's own rows
        return SetpointBlock(
            np.array(self.time),
            np.array(self.position),
            np.array(self.velocity),
            np.array(self.acceleration),
            platform,
            None,
            coupled,
        )

    def shifted(self, t0: float) -> Plan:
        """The same plan starting at time ``t0``."""
        return Plan(
            self.time - self.time[0] + t0,
            self.position,
            self.velocity,
            self.acceleration,
            self.magbots,
            self.coupled,
            self.platform,
            self.phases,
            self.name,
            self.derived,
            self.magbot_ids,
        )

    def rows(self, start: int, stop: int) -> Plan:
        """Rows ``start:stop`` of this plan: the same movers, MagBots and name, its phases cut to the window and
        counted from its first row (a phase wholly outside it left out)."""
        n = len(self)
        if not 0 <= start < stop <= n:
            raise ConfigError(f"plan rows {start}:{stop} must lie within its {n} rows, first before last")
        window = slice(start, stop)
        phases = tuple(
            seg._replace(start=max(seg.start, start) - start, stop=min(seg.stop, stop) - start)
            for seg in self.phases
            if seg.start < stop and seg.stop > start
        )
        return Plan(
            self.time[window],
            self.position[window],
            self.velocity[window],
            self.acceleration[window],
            self.magbots,
            self.coupled[window],
            None if self.platform is None else self.platform[window],
            phases,
            self.name,
            self.derived,
            self.magbot_ids,
        )

    # ------------------------------------------------------------------ files
    def arrays(self) -> dict[str, NDArray]:
        """The NPZ arrays of this plan (see the module docstring)."""
        out: dict[str, NDArray] = {
            "time": self.time,
            "position": self.position,
            "velocity": self.velocity,
            "acceleration": self.acceleration,
            "magbots": self.magbots,
            "coupled": self.coupled,
        }
        if self.platform is not None:
            out["platform"] = self.platform
        if self.magbot_ids is not None:
            out["magbot_ids"] = self.magbot_ids
        out["info"] = np.array(json_text(self.info()))
        return out

    def info(self) -> dict[str, object]:
        return {"name": self.name, "phases": [list(s) for s in self.phases], "derived": list(self.derived)}

    def save(self, path: str | Path) -> Path:
        """Write the plan to an ``.npz`` file (atomically; SI units)."""
        return save_npz(path, self.arrays())

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan file; velocity and acceleration are derived (and :attr:`derived` says so) when absent."""
        data = load_npz(path)
        return cls.from_arrays(data, str(path))

    @classmethod
    def from_arrays(cls, data: dict[str, NDArray], source: str = "plan") -> Plan:
        """A plan from NPZ arrays (see :meth:`load`); an array of the wrong type or shape raises ConfigError."""
        try:
            return cls._from_arrays(data, source)
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:  # text where numbers belong, a shape numpy cannot reshape
            raise ConfigError(
                f"{source}: an array has the wrong type or shape ({exc}); see docs/files.md for the keys"
            ) from None

    @classmethod
    def _from_arrays(cls, data: dict[str, NDArray], source: str) -> Plan:
        for key in ("time", "position"):
            if key not in data:
                raise ConfigError(f"{source}: a plan file needs the array {key!r}; it has {sorted(data)}")
        time = np.asarray(data["time"], dtype=float)
        position = np.asarray(data["position"], dtype=float)
        if position.ndim != 3 or position.shape[0] != time.shape[0] or position.shape[2] != 6:
            raise ConfigError(
                f"{source}: position must have shape (N, K, 6) with N = {time.shape[0]} rows of time, "
                f"got {position.shape}"
            )
        if not (np.isfinite(time).all() and np.isfinite(position).all()):
            raise ConfigError(f"{source}: time and position must be finite (the file holds NaN or inf)")
        derived: list[str] = []
        if "velocity" in data:
            velocity = np.asarray(data["velocity"], dtype=float)
        else:
            velocity = derive(position, time)
            derived.append("velocity")
        if "acceleration" in data:
            acceleration = np.asarray(data["acceleration"], dtype=float)
        else:
            acceleration = derive(velocity, time)
            derived.append("acceleration")
        magbots = np.asarray(data["magbots"], dtype=np.intp) if "magbots" in data else np.zeros((0, 2), np.intp)
        m = magbots.reshape(-1, 2).shape[0]
        coupled = np.asarray(data["coupled"], dtype=bool) if "coupled" in data else np.ones((len(time), m), bool)
        platform = np.asarray(data["platform"], dtype=float) if "platform" in data else None
        ids = np.asarray(data["magbot_ids"], dtype=np.intp) if "magbot_ids" in data else None
        info = _info(data, source)
        said = info.get("derived", [])  # a file this class wrote says which rates it derived when it was made
        derived = [*(str(d) for d in (said if isinstance(said, list) else []) if str(d) not in derived), *derived]
        phases = tuple(Segment(str(p[0]), int(p[1]), int(p[2])) for p in info.get("phases", []))  # type: ignore[attr-defined]
        try:
            return cls(
                time,
                position,
                velocity,
                acceleration,
                magbots,
                coupled,
                platform,
                phases,
                str(info.get("name", Path(source).stem)),
                tuple(derived),
                ids,
            )
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None


def _check_one_ride_at_a_time(magbots: IntArray, ids: IntArray, coupled: BoolArray) -> None:
    """No mover carries two MagBots, and no MagBot rides on two pairs, in one row."""
    for label, members in (
        ("mover", {int(k): [j for j in range(len(magbots)) if k in magbots[j]] for k in set(magbots.ravel().tolist())}),
        ("MagBot", {int(i): [j for j in range(len(ids)) if ids[j] == i] for i in set(ids.tolist())}),
    ):
        for who, rows_of in members.items():
            if len(rows_of) > 1:
                both = coupled[:, rows_of].sum(axis=1) > 1
                if both.any():
                    n = int(np.argmax(both))
                    what = f"mover index {who} carries" if label == "mover" else f"MagBot id {who} rides on"
                    raise ConfigError(
                        f"plan {what} two of magbots {[magbots[j].tolist() for j in rows_of]} coupled at once "
                        f"(row {n}); a mover carries one MagBot at a time and a MagBot rides on one pair"
                    )


def _info(data: dict[str, NDArray], source: str) -> dict[str, object]:
    if "info" not in data:
        return {}
    try:
        info = json.loads(str(data["info"]))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{source}: the 'info' entry is not JSON: {exc}") from None
    if not isinstance(info, dict):
        raise ConfigError(f"{source}: the 'info' entry must be a JSON object")
    phases = info.get("phases", [])
    if not (isinstance(phases, list) and all(isinstance(p, list) and len(p) == 3 for p in phases)):
        raise ConfigError(f"{source}: info.phases must be a list of [name, start, stop]")
    return info


def save_npz(path: str | Path, arrays: dict[str, NDArray]) -> Path:
    """Write ``arrays`` to a compressed ``.npz`` file atomically; ConfigError for another suffix."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ConfigError(f"plan and record files are .npz, not {path.suffix or 'no suffix'!r}: {path}")

    def write(handle: IO[bytes]) -> None:
        np.savez_compressed(handle, **arrays)  # type: ignore[arg-type]

    return atomic_write(path, write)


def load_npz(path: str | Path) -> dict[str, NDArray]:
    """The arrays of an ``.npz`` file (no pickles); ConfigError naming the file when it cannot be read."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path} is a directory; give a .npz plan or record file")
    if not path.exists():
        raise ConfigError(f"{path} does not exist; give a .npz plan or record file")
    try:
        raw = path.read_bytes()
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            return {k: np.array(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"{path} is not a readable .npz file: {exc}") from None


def nan_to_none(value: float) -> float | None:
    """``value``, or None where it is not finite (strict JSON)."""
    return value if math.isfinite(value) else None
