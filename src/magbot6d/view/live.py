"""Live mode: watch a simulation run a motion, or mirror a machine read-only.

* ``--backend sim --motion NAME``: the motion runs through the one execution loop
  (:func:`magbot6d.motion.run.run_record`, guard included) on the simulation backend, paced to real time; a
  wrapper around the backend hands each executed cycle's state to the viewer (at most :data:`FRAME_RATE` a
  second) and the motion starts again when it ends.
* ``--backend ads --plc ...``: :class:`AdsMirror` connects to the PLC, resolves the contract's symbols and then
  only reads the status (the actual mover poses) in a loop. It never arms streaming, never writes a command or a
  heartbeat, and on an error it does not request the safe stop either: the client that streams the motion owns
  the machine; the mirror only looks.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import Backend, BackendState, BackendWrapper
from magbot6d.errors import BackendError, Magbot6dError
from magbot6d.geometry import Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.motion.trajectory import PlatformTrajectory
    from magbot6d.view.mirror import AdsMirror
    from magbot6d.view.viewer import Viewer

FloatArray = NDArray[np.float64]

FRAME_RATE = 60.0
"""Most scene updates a second the live modes send."""
LIVE_LOOKAHEAD = 10
"""Setpoints queued ahead in the live simulation: the simulation backend executes the queue when the loop reads
its states, so a short queue hands the viewer a state every 10 ms of simulated time."""


class _Stopped(Exception):
    """Raised inside the run loop when the viewer closes."""


class _Publisher(BackendWrapper):
    """Hands executed cycles to the viewer and holds the loop back to real time."""

    def __init__(self, backend: Backend, live: LiveSim) -> None:
        super().__init__(backend)
        self._live = live
        self._t0_wall: float | None = None
        self._t0_sim = 0.0

    def read_states(self) -> list[BackendState]:
        if self._live.stopping.is_set():
            raise _Stopped()
        states = self.backend.read_states()
        if states:
            last = states[-1]
            now = time.monotonic()
            if self._t0_wall is None:
                self._t0_wall, self._t0_sim = now, last.time
            ahead = (last.time - self._t0_sim) - (now - self._t0_wall)
            if ahead > 0.0:
                time.sleep(min(ahead, 0.1))
            self._live.publish(last)
        return states


class LiveSim:
    """Run ``motion`` on the simulated plant again and again, streaming its state to ``viewer``."""

    def __init__(self, viewer: Viewer, trajectory: PlatformTrajectory, plant: Plant, seed: int = 0) -> None:
        self.viewer = viewer
        self.trajectory = trajectory
        self.plant = plant
        self.seed = seed
        self.stopping = threading.Event()
        self.error: str | None = None
        self.runs = 0
        self._last_sent = 0.0
        self._status = viewer.server.gui.add_markdown(
            f"**live simulation**: {trajectory.name} through the one loop (guard included), real time; "
            "the ghost is the setpoint"
        )
        self._clock = viewer.server.gui.add_markdown("")
        self._thread = threading.Thread(target=self._loop, name="magbot6d-live-sim", daemon=True)

    def start(self) -> LiveSim:
        self._thread.start()
        return self

    def publish(self, state: BackendState) -> None:
        now = time.monotonic()
        if now - self._last_sent < 1.0 / FRAME_RATE:
            return
        self._last_sent = now
        movers = np.asarray(state.mover_pose, dtype=float).reshape(-1, 6)
        if state.platform_pose is not None:
            platform = np.asarray(state.platform_pose, dtype=float).reshape(1, 6)
        else:
            from magbot6d.motion.run import platform_from_movers

            platform = platform_from_movers(movers[None, :2], self.plant)
        self._clock.content = f"run {self.runs + 1}, t = {state.time:.2f} s"
        if np.isfinite(platform).all():
            setpoint = np.asarray(state.mover_setpoint, dtype=float).reshape(-1, 6)
            self.viewer.show(movers, platform, set_movers=setpoint, set_platforms=self._set_platform(setpoint))

    def _set_platform(self, setpoint: FloatArray) -> FloatArray:
        from magbot6d.motion.run import platform_from_movers

        pose = platform_from_movers(setpoint[None, :2], self.plant)
        return pose if np.isfinite(pose).all() else np.asarray(self.viewer.platforms)

    def _loop(self) -> None:
        from contextlib import closing

        from magbot6d.backends.factory import open_backend
        from magbot6d.motion.run import run_record, with_approach

        trajectory = self.trajectory
        try:
            with closing(
                open_backend(
                    "sim",
                    plant=self.plant,
                    start_pose=tuple(trajectory.start_pose),
                    cycle_period=trajectory.period,
                    seed=self.seed,
                )
            ) as backend:
                publisher = _Publisher(backend, self)
                while not self.stopping.is_set():
                    planned = with_approach(trajectory, backend, self.plant)
                    run_record(planned, publisher, plant=self.plant, lookahead=LIVE_LOOKAHEAD)
                    self.runs += 1
        except _Stopped:
            pass
        except Magbot6dError as exc:
            self.error = str(exc)

    def stop(self) -> None:
        self.stopping.set()
        self._thread.join(timeout=5.0)


class LiveMirror:
    """Poll a read-only ADS mirror and show the machine's movers (and the MagBot by forward kinematics)."""

    def __init__(self, viewer: Viewer, mirror: AdsMirror, plant: Plant, rate: float = FRAME_RATE) -> None:
        self.viewer = viewer
        self.mirror = mirror
        self.plant = plant
        self.period = 1.0 / rate
        self.stopping = threading.Event()
        self.error: str | None = None
        self.frames = 0
        viewer.server.gui.add_markdown(
            f"**machine, read-only**: {getattr(mirror, 'net_id', '?')}; the movers as the PLC reports them, the "
            "MagBot by forward kinematics; this view never writes to the PLC"
        )
        self._clock = viewer.server.gui.add_markdown("")
        self._thread = threading.Thread(target=self._loop, name="magbot6d-live-ads", daemon=True)

    def start(self) -> LiveMirror:
        self._thread.start()
        return self

    def _loop(self) -> None:
        from magbot6d.motion.run import platform_from_movers

        next_t = time.monotonic()
        try:
            while not self.stopping.is_set():
                plc_time, movers = self.mirror.read()
                platform = platform_from_movers(movers[None, :2], self.plant)
                if not np.isfinite(platform).all():
                    platform = np.asarray(self.viewer.platforms)
                self.viewer.show(movers, platform)
                self.frames += 1
                if self.frames % 15 == 1:
                    self._clock.content = f"PLC time {plc_time:.2f} s"
                next_t += self.period
                delay = next_t - time.monotonic()
                if delay > 0:
                    self.stopping.wait(delay)
                else:
                    next_t = time.monotonic()
        except BackendError as exc:
            self.error = str(exc)

    def stop(self) -> None:
        self.stopping.set()
        self._thread.join(timeout=5.0)
        self.mirror.close()
