"""Replay mode: a record or plan file on a timeline, the set pose as a ghost beside the actual one.

A record (:class:`magbot6d.cell.Record`) shows the actual mover poses and, as a translucent ghost, the executed
setpoints; a plan file (:class:`magbot6d.cell.Plan`) shows its setpoints. The platforms are the file's own
(``platform`` / ``platform_actual``) where it has them, else the forward kinematics of each MagBot's two movers
(:func:`magbot6d.motion.run.platform_from_movers`). While a MagBot is off its movers (``coupled`` false, e.g.
parked in a station) it stays where it was last carried. The error plot shows actual minus set platform pose
per axis (mm, deg) over the selected span.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser
import viser.uplot
from numpy.typing import NDArray

from magbot6d.cell import Cell, Plan, Record
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.view.viewer import Viewer

FloatArray = NDArray[np.float64]

_MM = 1e3
_DEG = 180.0 / math.pi
SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4")
"""Playback speeds offered, times real time."""
PLOT_POINTS = 1500
"""Most samples per series sent to the error plot (the span is decimated to this)."""
FRAME_PERIOD = 1.0 / 60.0
"""Seconds between two frames while playing."""


@dataclass(frozen=True)
class ReplayData:
    """Everything a replay shows, SI: (N,) time, (N, K, 6) movers, (N, M, 6) platforms, actual and set."""

    name: str
    kind: str
    """``"record"`` or ``"plan"``."""
    cell: Cell
    time: FloatArray
    movers: FloatArray
    platforms: FloatArray
    set_movers: FloatArray
    set_platforms: FloatArray

    def row(self, t: float) -> int:
        """The last row at or before time ``t`` (clamped to the file)."""
        return int(np.clip(np.searchsorted(self.time, t + 1e-9, side="right") - 1, 0, len(self.time) - 1))

    def error(self, magbot: int) -> FloatArray:
        """(N, 6) actual minus set platform pose: x, y, z in mm, alpha, beta, gamma in deg (wrapped)."""
        diff = self.platforms[:, magbot] - self.set_platforms[:, magbot]
        diff[:, 3:] = (diff[:, 3:] + math.pi) % (2.0 * math.pi) - math.pi
        return np.concatenate([diff[:, :3] * _MM, diff[:, 3:] * _DEG], axis=1)


def _held(values: FloatArray, coupled: NDArray[np.bool_]) -> FloatArray:
    """Platform rows where the MagBot is off its movers (or FK failed) take the last carried pose."""
    out = np.array(values, dtype=float)
    n, m = coupled.shape
    for b in range(m):
        good = coupled[:, b] & np.isfinite(out[:, b]).all(axis=1)
        if not good.any():
            continue
        index = np.where(good, np.arange(n), 0)
        np.maximum.accumulate(index, out=index)
        first = int(np.argmax(good))
        index[:first] = first  # before the first carried row: the first carried pose
        out[:, b] = out[index, b]
    return out


def _platforms(movers: FloatArray, plan: Plan, given: FloatArray | None, plant: Plant) -> FloatArray:
    from magbot6d.motion.run import platform_from_movers

    n, m = len(plan), plan.magbot_count
    if given is not None:
        poses = np.array(given, dtype=float)
    else:
        poses = np.full((n, m, 6), math.nan)
        for b, (i, j) in enumerate(plan.magbots):
            poses[:, b] = platform_from_movers(movers[:, [int(i), int(j)]], plant)
    return _held(poses, plan.coupled)


def load_replay(path: str | Path, plant: Plant) -> ReplayData:
    """Read a record or a plan file (docs/files.md) for replay on ``plant``."""
    from magbot6d.cell.plan import load_npz

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file; give a plan or record file (.npz, see docs/files.md)")
    data = load_npz(path)
    if "actual_position" in data:
        record = Record.load(path)
        plan = record.plan
        actual = record.actual_position
        platforms = _platforms(actual, plan, record.platform_actual, plant)
        kind = "record"
    else:
        plan = Plan.load(path)
        actual = plan.position
        platforms = _platforms(actual, plan, plan.platform, plant)
        kind = "plan"
    set_platforms = platforms if kind == "plan" else _platforms(plan.position, plan, plan.platform, plant)
    cell = Cell.for_plan(plan, plant)
    return ReplayData(path.name, kind, cell, plan.time, actual, platforms, plan.position, set_platforms)


class ReplayPanel:
    """Timeline, play/pause, speed, ghost and the per-axis error plot of one file."""

    def __init__(self, viewer: Viewer, data: ReplayData) -> None:
        self.viewer = viewer
        self.data = data
        gui = viewer.server.gui
        t0, t1 = float(data.time[0]), float(data.time[-1])
        period = float(data.time[1] - data.time[0]) if len(data.time) > 1 else 0.001
        step = max(period, (t1 - t0) / 5000.0) if t1 > t0 else 0.001
        self._playing = False
        self._stop = threading.Event()
        m = data.cell.magbot_count
        with gui.add_folder(f"Replay: {data.name} ({data.kind})"):
            self.timeline = gui.add_slider("time [s]", min=t0, max=max(t1, t0 + step), step=step, initial_value=t0)
            self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.speed = gui.add_dropdown("speed [x]", SPEEDS, initial_value="1")
            self.show_ghost = gui.add_checkbox("set pose as ghost", initial_value=data.kind == "record")
            self.readout = gui.add_markdown("")
            if m:
                self.plot_magbot = gui.add_dropdown(
                    "error of", tuple(f"magbot{b}" for b in range(m)), initial_value="magbot0"
                )
                self.span = gui.add_multi_slider(
                    "span [s]", min=t0, max=max(t1, t0 + step), step=step, initial_value=(t0, max(t1, t0 + step))
                )
                self.plot = gui.add_uplot(self._plot_data(), self._series(), title="actual - set (mm, deg)", aspect=1.4)
                self.span.on_update(lambda _e: self._replot())
                self.plot_magbot.on_update(lambda _e: self._replot())
        self.timeline.on_update(lambda _e: self.seek(float(self.timeline.value)))
        self.show_ghost.on_update(lambda _e: self.seek(float(self.timeline.value)))
        self.play.on_click(lambda _e: self.toggle())
        self._thread = threading.Thread(target=self._player, name="magbot6d-replay", daemon=True)
        self._thread.start()
        self.seek(t0)

    @staticmethod
    def _series() -> tuple[viser.uplot.Series, ...]:
        colours = ("#d62728", "#2ca02c", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b")
        names = ("x [mm]", "y [mm]", "z [mm]", "alpha [deg]", "beta [deg]", "gamma [deg]")
        return (
            viser.uplot.Series(label="t [s]"),
            *(viser.uplot.Series(label=n, stroke=c, width=1.5) for n, c in zip(names, colours, strict=True)),
        )

    def _plot_data(self) -> tuple[np.ndarray, ...]:
        data = self.data
        low, high = self.span.value if hasattr(self, "span") else (data.time[0], data.time[-1])
        a, b = data.row(float(low)), data.row(float(high)) + 1
        b = max(b, a + 2) if len(data.time) > 1 else a + 1
        stride = max(1, (b - a) // PLOT_POINTS)
        magbot = int(self.plot_magbot.value.removeprefix("magbot")) if hasattr(self, "plot_magbot") else 0
        error = data.error(magbot)[a:b:stride]
        return (data.time[a:b:stride].astype(float), *(np.ascontiguousarray(error[:, i]) for i in range(6)))

    def _replot(self) -> None:
        self.plot.data = self._plot_data()

    def seek(self, t: float) -> None:
        """Show the file at time ``t`` (s)."""
        data = self.data
        i = data.row(t)
        ghost = bool(self.show_ghost.value) and data.kind == "record"
        self.viewer.show(
            data.movers[i],
            data.platforms[i],
            set_movers=data.set_movers[i] if ghost else None,
            set_platforms=data.set_platforms[i] if ghost else None,
        )
        lines = [f"t = {data.time[i]:.3f} s (row {i} of {len(data.time)})"]
        for b in range(data.cell.magbot_count):
            p = data.platforms[i, b]
            lines.append(
                f"magbot{b}: x = {p[0] * _MM:.2f} mm, y = {p[1] * _MM:.2f} mm, z = {p[2] * _MM:.2f} mm, "
                f"alpha = {p[3] * _DEG:.2f} deg, beta = {p[4] * _DEG:.2f} deg, gamma = {p[5] * _DEG:.2f} deg"
            )
        self.readout.content = "  \n".join(lines)

    def toggle(self) -> None:
        """Play or pause."""
        self._playing = not self._playing
        self.play.label = "Pause" if self._playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if self._playing else viser.Icon.PLAYER_PLAY

    def _player(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(FRAME_PERIOD):
            now = time.monotonic()
            elapsed, last = now - last, now
            if not self._playing:
                continue
            t = float(self.timeline.value) + elapsed * float(self.speed.value)
            if t >= float(self.data.time[-1]):
                t = float(self.data.time[0])  # loop
            self.timeline.value = t  # type: ignore[misc]  # viser types the setter apart

    def close(self) -> None:
        self._stop.set()
