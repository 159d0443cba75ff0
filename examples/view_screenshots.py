"""Screenshots of each mode of ``magbot6d view`` in the system's headless Chromium (the pictures in docs/view.md).

    python examples/view_screenshots.py [--out docs/img]

Explore inside and outside the workspace, the replay of a simulated record (the helix's first 3 s, set pose as a
ghost, the error plot), the live simulation, and a cell of 16 movers with 2 MagBots.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from magbot6d.cell import Cell
from magbot6d.geometry import LAB_PLANT, Plant, TileLayout
from magbot6d.view import app as sessions
from magbot6d.view.browser import Browser, missing


def _shoot(browser: Browser, session: Any, path: Path, before: Any = None, wait_ms: int = 2500) -> None:
    viewer = session.viewer
    page = browser.page(viewer.url)
    deadline = time.monotonic() + 60.0
    while not viewer.server.get_clients() and time.monotonic() < deadline:
        time.sleep(0.05)
    page.locator("canvas").first.wait_for(timeout=60000)
    if before is not None:
        before(page)
    page.wait_for_timeout(wait_ms)
    close = page.locator(".mantine-Notification-closeButton")  # the "software WebGL" notice of a GPU-less machine
    for i in range(close.count()):
        close.nth(i).click()
    page.wait_for_timeout(300)
    page.screenshot(path=str(path))
    page.close()
    session.close()
    print(f"wrote {path}", file=sys.stderr)


def _record(folder: Path) -> Path:
    from contextlib import closing

    from magbot6d.backends.factory import open_backend
    from magbot6d.motion.motions import multi_axis_motion
    from magbot6d.motion.run import run_record

    trajectory = multi_axis_motion("helix", LAB_PLANT).slice(0, 3000)
    with closing(open_backend("sim", start_pose=tuple(trajectory.start_pose))) as backend:
        record = run_record(trajectory, backend, plant=LAB_PLANT)
    return record.save(folder / "helix_record.npz")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    args = parser.parse_args()
    absent = missing()
    if absent is not None:
        print(f"error: the screenshots need {absent}", file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    browser = Browser(width=1280, height=800)
    try:
        _shoot(browser, sessions.explore_session(LAB_PLANT), out / "view_explore.png")

        session = sessions.explore_session(LAB_PLANT)
        assert session.explore is not None
        z_slider = session.explore.sliders[2]
        z_slider.value = LAB_PLANT.platform.z_max * 1e3 + 12.0  # type: ignore[misc]
        _shoot(browser, session, out / "view_explore_outside.png")

        with tempfile.TemporaryDirectory() as folder:
            session = sessions.replay_session(_record(Path(folder)), LAB_PLANT)
            assert session.replay is not None
            session.replay.timeline.value = 2.0  # type: ignore[misc]
            _shoot(browser, session, out / "view_replay.png")

        from magbot6d.motion.motions import multi_axis_motion

        session = sessions.live_sim_session(multi_axis_motion("helix", LAB_PLANT), LAB_PLANT)
        _shoot(browser, session, out / "view_live_sim.png", wait_ms=5000)

        plant = Plant(tiles=TileLayout(6, 4), name="6 x 4")
        cell = Cell(plant, movers=16, magbots=((0, 1), (2, 3)), name=plant.name)
        _shoot(browser, sessions.explore_session(plant, cell=cell), out / "view_cell16.png")
    finally:
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
