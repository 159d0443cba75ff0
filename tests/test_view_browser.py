"""The viewer in a real headless browser (the system's Chromium): what a person sees and does on the page.

One browser for the module; each test starts its own viewer in-process on a free port, opens a tab and works
the page with the mouse and keyboard. Skipped (naming what is missing) only without Chromium or playwright.
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from magbot6d.view.browser import missing

_MISSING = missing()
pytestmark = pytest.mark.skipif(_MISSING is not None, reason=f"browser test needs {_MISSING}")

MM, DEG = 1e3, 180.0 / math.pi


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from magbot6d.view.browser import Browser

    b = Browser()
    yield b
    b.close()


def wait_for(condition: Callable[[], bool], timeout: float = 20.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def screenshot(page: Any) -> np.ndarray:
    import imageio.v2 as imageio

    return np.asarray(imageio.imread(io.BytesIO(page.locator("canvas").first.screenshot())))[..., :3].astype(int)


def settle(page: Any, ms: int = 400) -> None:
    page.wait_for_timeout(ms)  # the renderer draws on its next animation frames


PAGE_TIMEOUT_MS = 30000
"""How long the page may take to show what the server sent (generous: a loaded 2-core machine is slow)."""


def wait_for_error_text(page: Any, error: str) -> None:
    """Wait until the page shows ``error`` word for word (the server's newest message, not an earlier one)."""
    from playwright.sync_api import expect

    expect(page.get_by_text("error: ").first).to_have_text(" ".join(error.split()), timeout=PAGE_TIMEOUT_MS)


@pytest.fixture(scope="module")
def explore_page(browser: Any) -> Iterator[tuple[Any, Any]]:
    """One explore session of the lab plant and its page, for the explore tests (each says where it starts)."""
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.view.app import explore_session

    session = explore_session(LAB_PLANT)
    try:
        page = browser.page(session.viewer.url)
        wait_for(lambda: bool(session.viewer.server.get_clients()), what="the page to connect")
        page.locator("canvas").first.wait_for()
        settle(page, 1500)
        yield session, page
        page.close()
    finally:
        session.close()


def start_explore_at(panel: Any, pose_mm_deg: tuple[float, ...]) -> None:
    """Put the sliders at ``pose_mm_deg`` from the server (the test's starting point, not what it checks)."""
    for slider, value in zip(panel.sliders, pose_mm_deg, strict=True):
        slider.value = value
    wait_for(lambda: panel.state.pose_mm_deg == tuple(pose_mm_deg) and panel.state.error is None, what="the start")


def test_explore_a_dragged_slider_moves_the_movers_to_the_ik_and_leaving_the_workspace_shows_the_guard(
    explore_page: tuple[Any, Any],
) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.view.browser import drag_slider, type_number
    from magbot6d.view.explore import default_pose
    from magbot6d.workspace import check_pose

    session, page = explore_page
    viewer, panel = session.viewer, session.explore
    assert panel is not None
    start_explore_at(panel, default_pose(viewer, 0))
    picture = screenshot(page)
    assert picture.std() > 10.0, "the scene is blank"
    # Drag the x slider as a person would; the movers go where the IK (the CLI's check) puts them.
    before = viewer.movers.copy()
    value = drag_slider(page, "x [mm]", 0.62)
    wait_for(lambda: abs(panel.sliders[0].value - value) < 1e-6, what="the server to get the slider")
    pose = tuple(float(s.value) for s in panel.sliders)
    assert pose[0] == pytest.approx(value)
    m1, m2 = check_pose(
        (pose[0] / MM, pose[1] / MM, pose[2] / MM, pose[3] / DEG, pose[4] / DEG, pose[5] / DEG), LAB_PLANT
    )
    wait_for(lambda: abs(viewer.movers[0, 0] - m1.x) < 1e-9, what="the movers to move")
    np.testing.assert_allclose(viewer.movers[:, [0, 1, 5]], [tuple(m1), tuple(m2)], atol=1e-9)
    assert abs(viewer.movers[0, 0] - before[0, 0]) > 0.01
    # what was sent to the browser: mover bodies at the IK's x, y; the page lists the same numbers
    for k, mover in enumerate((m1, m2)):
        (box,) = viewer.scene.geoms_of(viewer.scene.index.magbots[0].movers[k].body)
        position, _ = viewer.drawing.geom_pose(box)
        assert position[:2] == pytest.approx((mover.x, mover.y), abs=1e-6)  # float32 on the wire
    from playwright.sync_api import expect

    # the page shows what the server sent when it has drawn it: wait for it, as a person would look
    expect(page.get_by_text("mover1: x =")).to_contain_text(f"x = {m1.x * MM:.3f} mm", timeout=PAGE_TIMEOUT_MS)
    expect(page.locator('input[value^="magbot6d ik"]').first).to_have_value(
        "magbot6d ik " + " ".join(f"{v:g}" for v in pose), timeout=PAGE_TIMEOUT_MS
    )

    # Leave the workspace by typing a z above the mechanism's range: the page shows the CLI's message.
    movers = viewer.movers.copy()
    z_high = LAB_PLANT.platform.z_max * MM + 10.0
    type_number(page, "z [mm]", z_high)
    # the box sends what is typed so far ("2", "29", "290"): wait for the whole number's verdict
    wait_for(
        lambda: panel.state.error is not None and abs(panel.state.pose_mm_deg[2] - z_high) < 1e-6,
        what="the guard's verdict on the typed z",
    )
    error, pose = panel.state.error, panel.state.pose_mm_deg
    cli = CliRunner().invoke(app, ["ik", *(f"{v:g}" for v in pose)])
    assert cli.exit_code == 2
    assert " ".join(error.split()) == " ".join(cli.output.split())  # the words the CLI prints
    assert "platform z" in error and "above the maximum" in error
    page.get_by_text("outside the workspace").wait_for(timeout=PAGE_TIMEOUT_MS)
    wait_for_error_text(page, error)
    np.testing.assert_allclose(viewer.movers, movers)  # nothing moved to an unreachable pose


def test_explore_dragging_the_handle_on_the_platform_moves_the_movers_to_the_ik_and_too_high_shows_the_guard(
    explore_page: tuple[Any, Any],
) -> None:
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.view.browser import drag_handle
    from magbot6d.view.explore import HANDLE_SCALE, default_pose
    from magbot6d.workspace import check_pose

    session, page = explore_page
    viewer, panel = session.viewer, session.explore
    assert panel is not None
    start_explore_at(panel, default_pose(viewer, 0))
    # drag_handle rests the mouse on the arrow until the page shows it hovered: the handle is drawn where the
    # sliders put it and a press there grabs it (a fixed pause here was too short on a loaded machine)
    camera = next(iter(viewer.server.get_clients().values())).camera
    start = panel.state.pose_mm_deg
    np.testing.assert_allclose(panel.handle.position, np.array(start[:3]) / MM)  # the handle is on the platform
    # Drag the handle's x arrow 40 mm with the mouse: the sliders follow and the movers go to the IK's poses.
    drag_handle(page, camera, panel.handle, axis=0, distance=0.04, scale=HANDLE_SCALE)
    wait_for(lambda: panel.state.pose_mm_deg[0] > start[0] + 20.0, what="the server to get the drag")
    wait_for(lambda: panel.pose_of_handle() == panel.state.pose_mm_deg, what="the drag's last pose")
    pose = panel.state.pose_mm_deg
    assert pose[1:] == pytest.approx(start[1:])  # along x only
    assert float(panel.sliders[0].value) == pytest.approx(pose[0])
    m1, m2 = check_pose(
        (pose[0] / MM, pose[1] / MM, pose[2] / MM, pose[3] / DEG, pose[4] / DEG, pose[5] / DEG), LAB_PLANT
    )
    wait_for(lambda: abs(viewer.movers[0, 0] - m1.x) < 1e-9, what="the movers to move")
    np.testing.assert_allclose(viewer.movers[:, [0, 1, 5]], [tuple(m1), tuple(m2)], atol=1e-9)
    page.get_by_text(f"x = {m1.x * MM:.3f} mm").wait_for(timeout=PAGE_TIMEOUT_MS)  # the page lists the IK's poses

    # Drag the z arrow up past the mechanism's top: the guard's message; the MagBot stops at a reachable pose.
    rise = (LAB_PLANT.platform.z_max * MM + 20.0 - pose[2]) / MM
    drag_handle(page, camera, panel.handle, axis=2, distance=rise, scale=HANDLE_SCALE)
    wait_for(lambda: panel.state.error is not None, what="the guard's verdict on the dragged z")
    wait_for(lambda: panel.pose_of_handle() == panel.state.pose_mm_deg, what="the drag's last pose")
    assert panel.state.error is not None and "above the maximum" in panel.state.error
    page.get_by_text("outside the workspace").wait_for(timeout=PAGE_TIMEOUT_MS)
    # the drag went through several poses above the top: the page shows the last one's message, when it is in
    wait_for_error_text(page, panel.state.error)
    platform = viewer.platforms[0]  # what is drawn: the last pose the guard let through, on its IK's movers
    assert pose[2] / MM < platform[2] <= LAB_PLANT.platform.z_max
    m1, m2 = check_pose(tuple(platform), LAB_PLANT)
    np.testing.assert_allclose(viewer.movers[:, [0, 1, 5]], [tuple(m1), tuple(m2)], atol=1e-9)


@pytest.mark.slow
def test_the_platform_is_on_the_screen(browser: Any) -> None:
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.view.app import explore_session

    session = explore_session(LAB_PLANT)
    try:
        viewer = session.viewer
        page = browser.page(viewer.url)
        wait_for(lambda: bool(viewer.server.get_clients()), what="the page to connect")
        page.locator("canvas").first.wait_for()
        settle(page, 1500)
        shown = screenshot(page)
        # painting only the platform's geoms green changes the picture where the platform is, to green
        plate = set(viewer.scene.geoms_of(viewer.scene.platform_bodies[0]))
        viewer.drawing.paint(lambda _owner, gid: (0, 255, 0) if gid in plate else None)
        viewer.server.flush()
        settle(page)
        painted = screenshot(page)
        changed = np.abs(shown - painted).sum(axis=2) > 60
        green = (painted[..., 1] > painted[..., 0] + 30) & (painted[..., 1] > painted[..., 2] + 60)  # lit green
        assert changed.sum() > 500 and (changed & green).sum() > 0.8 * changed.sum(), changed.sum()
        page.close()
    finally:
        session.close()


@pytest.mark.slow
def test_replaying_a_record_at_time_t_shows_the_records_poses(browser: Any, tmp_path: Path) -> None:
    from magbot6d.cell import Record
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.motion.motions import multi_axis_motion
    from magbot6d.motion.run import platform_from_movers, trajectory_to_plan
    from magbot6d.view.app import replay_session
    from magbot6d.view.browser import type_number

    trajectory = multi_axis_motion("helix", LAB_PLANT).slice(0, 3000)  # 3 s of the paper's helix
    plan = trajectory_to_plan(trajectory, LAB_PLANT)
    rng = np.random.default_rng(0)
    actual = plan.position + rng.normal(0.0, 2e-4, plan.position.shape) * np.array([1, 1, 0, 0, 0, 1])
    path = Record(plan, actual).save(tmp_path / "record.npz")
    session = replay_session(path, LAB_PLANT)
    try:
        viewer, panel = session.viewer, session.replay
        assert panel is not None
        page = browser.page(viewer.url)
        wait_for(lambda: bool(viewer.server.get_clients()), what="the page to connect")
        t = round(0.4 * float(plan.time[-1]), 2)
        type_number(page, "time [s]", t)
        wait_for(lambda: abs(float(panel.timeline.value) - t) < 1e-6, what="the timeline to move")
        row = panel.data.row(t)
        expected = platform_from_movers(actual[row : row + 1], LAB_PLANT)[0]
        wait_for(lambda: np.allclose(viewer.movers, actual[row]), what="the record's movers")
        np.testing.assert_allclose(viewer.platforms[0], expected, atol=1e-9)
        body = viewer.scene.platform_bodies[0]
        np.testing.assert_allclose(viewer.scene.data.xpos[body], expected[:3], atol=1e-9)  # the simulation's body
        for gid in viewer.scene.geoms_of(body):  # and what the browser got: its geoms where the model has them
            np.testing.assert_allclose(viewer.drawing.geom_pose(gid)[0], viewer.scene.data.geom_xpos[gid], atol=1e-6)
        readout = page.get_by_text(f"row {row} of").inner_text()
        assert f"x = {expected[0] * MM:.2f} mm" in readout and f"z = {expected[2] * MM:.2f} mm" in readout
        assert viewer.ghost is not None and viewer.ghost.visible
        page.close()
    finally:
        session.close()
