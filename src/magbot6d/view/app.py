"""One viewer session: the viewer plus the mode it runs (explore, replay, live sim, live ADS mirror).

``magbot6d view`` builds a :class:`Session` and blocks; tests and the benchmark build one in-process.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from magbot6d.cell import Cell
from magbot6d.cell.station import Station
from magbot6d.geometry import Plant
from magbot6d.view.viewer import Viewer

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.motion.trajectory import PlatformTrajectory
    from magbot6d.view.explore import ExplorePanel
    from magbot6d.view.live import LiveMirror, LiveSim
    from magbot6d.view.replay import ReplayPanel


Announce = Callable[[str], None]
"""Called with the viewer's URL as soon as its server listens (the scene is drawn after)."""


@dataclass
class Session:
    """A running viewer and its mode's panel or loop (the others None)."""

    viewer: Viewer
    mode: str
    explore: ExplorePanel | None = None
    replay: ReplayPanel | None = None
    live_sim: LiveSim | None = None
    live_ads: LiveMirror | None = None
    notes: list[str] = field(default_factory=list)

    def close(self) -> None:
        if self.replay is not None:
            self.replay.close()
        if self.live_sim is not None:
            self.live_sim.stop()
        if self.live_ads is not None:
            self.live_ads.stop()
        self.viewer.stop()


def explore_session(
    plant: Plant,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    plant_arg: str | None = None,
    cell: Cell | None = None,
    announce: Announce | None = None,
) -> Session:
    """Explore the workspace of ``plant`` (or of ``cell``, e.g. with several MagBots) with six sliders."""
    from magbot6d.view.explore import ExplorePanel

    viewer = Viewer(cell or Cell.single(plant), host, port, title="magbot6d: explore", announce=announce)
    return Session(viewer, "explore", explore=ExplorePanel(viewer, plant_arg))


def replay_session(
    path: str | Path,
    plant: Plant,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    stations: tuple[Station, ...] = (),
    announce: Announce | None = None,
) -> Session:
    """Replay a record or plan file on ``plant`` (with ``stations`` drawn: a plan file does not carry them)."""
    from dataclasses import replace

    from magbot6d.view.replay import ReplayPanel, load_replay

    data = load_replay(path, plant)
    if stations:
        data = replace(data, cell=replace(data.cell, stations=stations))
    viewer = Viewer(data.cell, host, port, title=f"magbot6d: {data.name}", announce=announce)
    return Session(viewer, "replay", replay=ReplayPanel(viewer, data))


def live_sim_session(
    trajectory: PlatformTrajectory,
    plant: Plant,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    seed: int = 0,
    announce: Announce | None = None,
) -> Session:
    """Simulate ``trajectory`` through the one loop, again and again, and stream it."""
    from magbot6d.view.live import LiveSim

    viewer = Viewer(Cell.single(plant), host, port, title="magbot6d: live simulation", announce=announce)
    return Session(viewer, "live-sim", live_sim=LiveSim(viewer, trajectory, plant, seed).start())


def live_ads_session(
    plc: str | None,
    ip: str | None,
    plant: Plant,
    *,
    plant_path: str | None = None,
    host: str = "127.0.0.1",
    port: int = 0,
    announce: Announce | None = None,
) -> Session:
    """Mirror the machine at ``plc``/``ip`` read-only."""
    from magbot6d.view.live import LiveMirror
    from magbot6d.view.mirror import open_mirror

    mirror = open_mirror(plc, ip, plant_path)  # connect first: a wrong address fails before a server starts
    try:
        viewer = Viewer(Cell.single(plant), host, port, title="magbot6d: machine (read-only)", announce=announce)
    except BaseException:
        mirror.close()
        raise
    return Session(viewer, "live-ads", live_ads=LiveMirror(viewer, mirror, plant).start())
