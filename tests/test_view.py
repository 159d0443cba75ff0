"""The viewer without a browser: its scene is the simulation's, replays show the files' poses, the command's
contract (URL first, missing extra), and the machine mirror never writes a PLC variable."""

from __future__ import annotations

import math
import sys
import time
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("mujoco")

from magbot6d.cell import Cell, Plan, Record
from magbot6d.geometry import LAB_PLANT
from magbot6d.kinematics import Kinematics
from magbot6d.rotations import euler_to_matrix, quat_to_matrix


def _movers_for(cell: Cell, platforms: np.ndarray) -> np.ndarray:
    from magbot6d.view.scene import parked_movers

    kin = Kinematics(cell.plant.platform)
    movers = parked_movers(cell)
    for m, (a, b) in enumerate(cell.magbots):
        m1, m2 = kin.inverse(platforms[m])
        movers[a, [0, 1, 5]], movers[b, [0, 1, 5]] = tuple(m1), tuple(m2)
    return movers


def test_the_scene_puts_the_simulations_bodies_where_the_poses_say() -> None:
    from magbot6d.view.scene import CellScene

    cell = Cell(movers=16, magbots=((0, 1), (5, 9)))
    scene = CellScene(cell)
    platforms = np.array([[0.30, 0.30, 0.23, 0.10, -0.05, 0.4], [0.70, 0.45, 0.26, -0.08, 0.12, -1.0]])
    movers = _movers_for(cell, platforms)
    xpos, xquat = scene.pose(movers, platforms)
    for m, body in enumerate(scene.platform_bodies):
        # the platform body of the simulation's MagBot lands on the pose (its joints from the reset's formula)
        np.testing.assert_allclose(xpos[body], platforms[m, :3], atol=1e-9)
        np.testing.assert_allclose(quat_to_matrix(xquat[body]), euler_to_matrix(*platforms[m, 3:]), atol=1e-9)
    owners = {b.owner for b in scene.bodies}
    assert {f"mover{k}" for k in range(16)} <= owners and {"magbot0", "magbot1", "world"} <= owners
    for body in scene.bodies:
        if body.owner.startswith("mover") and len(body.geoms) == 1:
            k = int(body.owner.removeprefix("mover"))
            np.testing.assert_allclose(xpos[body.body_id][:2], movers[k, :2], atol=1e-12)
            assert xpos[body.body_id][2] == pytest.approx(movers[k, 2] + 0.5 * LAB_PLANT.mover.height)
    # every drawn geom is a geom of the compiled model with its size: nothing of the viewer's own
    for body in scene.bodies:
        for geom in body.geoms:
            np.testing.assert_array_equal(scene.model.geom_size[geom.geom_id], geom.size)


def test_stations_are_drawn_from_the_docking_scenes_builder() -> None:
    from magbot6d.cell.station import Station
    from magbot6d.commands.view import parse_station
    from magbot6d.view.scene import CellScene

    station = parse_station("480,600,90")
    assert station == Station(0.48, 0.60, math.pi / 2)
    scene = CellScene(Cell(stations=(station,)))
    (body,) = [b for b in scene.bodies if b.name == "station0"]
    assert not body.moving and len(body.geoms) > 4
    np.testing.assert_allclose(scene.model.body_pos[body.body_id][:2], (0.48, 0.60))  # placed where asked


def test_the_scene_matches_a_settled_simulation() -> None:
    from magbot6d.sim import Simulation
    from magbot6d.view.scene import CellScene

    pose = (0.45, 0.35, 0.24, 0.06, -0.04, 0.2)
    sim = Simulation(LAB_PLANT)
    sim.reset(pose)
    scene = CellScene(Cell.single(LAB_PLANT))
    xpos, _ = scene.pose(sim.mover_poses(0), np.array([tuple(sim.platform_pose(0))]))
    for body in sim.index.magbots[0].bodies:  # the physics (closed loops, PID-held movers) agrees with the view
        np.testing.assert_allclose(xpos[body], sim.data.xpos[body], atol=5e-4)


def _record(tmp_path: Path, coupled_off: slice | None = None) -> tuple[Path, Record]:
    from magbot6d.motion.motions import multi_axis_motion
    from magbot6d.motion.run import trajectory_to_plan

    plan = trajectory_to_plan(multi_axis_motion("helix", LAB_PLANT).slice(0, 400), LAB_PLANT)
    if coupled_off is not None:
        coupled = plan.coupled.copy()
        coupled[coupled_off] = False
        plan = Plan(plan.time, plan.position, plan.velocity, plan.acceleration, plan.magbots, coupled, plan.platform)
    actual = plan.position + np.random.default_rng(1).normal(0.0, 1e-4, plan.position.shape)
    actual[..., 2:5] = plan.position[..., 2:5]
    record = Record(plan, actual)
    return record.save(tmp_path / "record.npz"), record


def test_a_replayed_record_shows_its_movers_and_their_forward_kinematics(tmp_path: Path) -> None:
    from magbot6d.view.replay import load_replay

    path, record = _record(tmp_path)
    data = load_replay(path, LAB_PLANT)
    assert data.kind == "record" and data.cell.movers == 2 and data.cell.magbot_count == 1
    t = 0.2371
    row = data.row(t)
    assert record.time[row] <= t < record.time[row + 1]
    np.testing.assert_array_equal(data.movers[row], record.actual_position[row])
    pose = Kinematics(LAB_PLANT.platform).forward(
        tuple(record.actual_position[row, 0, [0, 1, 5]]), tuple(record.actual_position[row, 1, [0, 1, 5]])
    )
    np.testing.assert_allclose(data.platforms[row, 0], tuple(pose), atol=1e-9)
    error = data.error(0)
    np.testing.assert_allclose(error[:, :3], (data.platforms[:, 0, :3] - data.set_platforms[:, 0, :3]) * 1e3)
    assert np.abs(error[:, :2]).max() > 0.0  # the noise shows up in the plot


def test_a_magbot_off_its_movers_stays_where_it_was_carried(tmp_path: Path) -> None:
    from magbot6d.view.replay import load_replay

    path, _ = _record(tmp_path, coupled_off=slice(200, None))
    data = load_replay(path, LAB_PLANT)
    assert np.all(data.platforms[200:, 0] == data.platforms[199, 0])


def test_view_without_the_extra_names_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app

    monkeypatch.setitem(sys.modules, "viser", None)  # import viser -> ImportError
    result = CliRunner().invoke(app, ["view", "--port", "0"])
    assert result.exit_code == 2
    assert "error:" in result.output and "pip install 'magbot6d[view]'" in result.output


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["x.npz", "--backend", "sim"], "not both"),
        (["--motion", "helix"], "--backend sim"),
        (["--port", "70000"], "--port"),
        (["--backend", "tcp"], "unknown backend"),
        (["missing.npz", "--port", "0"], "no such file"),
        (["--station", "480,600,0,1", "--port", "0"], "X,Y or X,Y,YAW"),
        (["--resolution", "0", "--port", "0"], "--resolution must be 0.1-4"),
        (["--resolution", "nan", "--port", "0"], "--resolution is nan"),
    ],
)
def test_view_refuses_bad_input(args: list[str], words: str) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app

    result = CliRunner().invoke(app, ["view", *args])
    assert result.exit_code == 2, result.output
    assert "error:" in result.output and words in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize(("options", "query"), [([], ""), (["--resolution", "0.5"], "/?fixedDpr=0.5")])
def test_view_prints_its_url_first_and_serves_the_page_on_localhost(
    monkeypatch: pytest.MonkeyPatch, options: list[str], query: str
) -> None:
    """The command in-process: its first stdout line is the URL (with the page's drawing resolution when one is
    asked for: viser's page reads it from the link), the page is served there, Ctrl-C ends it."""
    from typer.testing import CliRunner

    import magbot6d.commands.view as view_module
    from magbot6d.cli import app
    from magbot6d.view import app as sessions

    opened: list[object] = []
    served: list[bytes] = []
    make = sessions.explore_session

    def explore(*args: object, **kwargs: object) -> object:
        opened.append(make(*args, **kwargs))  # type: ignore[arg-type]
        return opened[-1]

    def sleep(_seconds: float) -> None:  # the command's wait: fetch the page, then stop it as Ctrl-C would
        url = opened[0].viewer.url  # type: ignore[attr-defined]
        with urllib.request.urlopen(url, timeout=20) as page:
            served.append(page.read(2000))
        raise KeyboardInterrupt

    monkeypatch.setattr(sessions, "explore_session", explore)
    monkeypatch.setattr(view_module, "_idle", sleep)
    monkeypatch.setattr(view_module.signal, "signal", lambda *_args: None)  # not in the main thread's way
    result = CliRunner().invoke(app, ["view", "--port", "0", *options])
    assert result.exit_code == 0, result.output
    first = result.stdout.splitlines()[0]
    assert first == opened[0].viewer.url + query  # type: ignore[attr-defined]
    assert first.startswith("http://127.0.0.1:")
    assert served and b"<html" in served[0].lower()


_URL_BEFORE_MUJOCO = """
import os, sys
class _Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'mujoco':
            raise ImportError('MuJoCo imported before the URL was printed: ' + name)
        return None
sys.meta_path.insert(0, _Blocked())
from magbot6d.geometry import LAB_PLANT
from magbot6d.view.app import explore_session
def announce(url):
    print(url, flush=True)
    os._exit(0)  # the URL is out; what comes after it (MuJoCo, the scene) is not this test's
explore_session(LAB_PLANT, port=0, announce=announce)
"""


def test_the_url_is_printed_before_mujoco_is_imported() -> None:
    """The browser starts loading viser's client when the URL is out; MuJoCo (a quarter of a second to import)
    and the scene are built after it, while the page loads."""
    import subprocess

    result = subprocess.run(
        [sys.executable, "-c", _URL_BEFORE_MUJOCO], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("http://127.0.0.1:"), result.stdout + result.stderr


def test_the_machine_mirror_shows_the_movers_and_writes_nothing(make_emulator) -> None:  # type: ignore[no-untyped-def]
    from magbot6d.backends.plc_emulator import mover_poses
    from magbot6d.view.live import LiveMirror
    from magbot6d.view.mirror import AdsMirror

    class Shown:  # what the viewer was asked to show (the scene itself is tested above), and a GUI stand-in
        platforms = np.zeros((1, 6))
        server = SimpleNamespace(gui=SimpleNamespace(add_markdown=lambda _text: SimpleNamespace(content="")))

        def show(self, movers: np.ndarray, platforms: np.ndarray) -> None:
            self.movers, self.platforms = np.array(movers), np.array(platforms)

    pose = np.array([0.50, 0.38, 0.23, 0.05, 0.0, 0.3])
    emulator = make_emulator(clock="reads", initial_pose=mover_poses(pose))
    since = time.monotonic()
    mirror = AdsMirror(emulator.net_id, emulator.address, emulator.config)
    viewer = Shown()
    live = LiveMirror(viewer, mirror, LAB_PLANT).start()  # type: ignore[arg-type]
    try:
        deadline = time.monotonic() + 10.0
        while live.frames < 5 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert live.error is None and live.frames >= 5
        np.testing.assert_allclose(viewer.movers, mover_poses(pose), atol=1e-6)
        np.testing.assert_allclose(viewer.platforms[0, [0, 1, 2, 5]], pose[[0, 1, 2, 5]], atol=1e-5)
    finally:
        live.stop()
    assert emulator.writes_since(since) == [], "the mirror wrote to the PLC"


@pytest.mark.slow
def test_the_live_simulation_streams_the_motion_through_the_one_loop() -> None:
    from magbot6d.motion.motions import multi_axis_motion
    from magbot6d.view.app import live_sim_session

    trajectory = multi_axis_motion("helix", LAB_PLANT)
    session = live_sim_session(trajectory, LAB_PLANT)
    try:
        live = session.live_sim
        assert live is not None
        deadline = time.monotonic() + 30.0
        while session.viewer.updates < 20 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert live.error is None and session.viewer.updates >= 20
        first = session.viewer.platforms.copy()
        time.sleep(1.0)
        assert np.abs(session.viewer.platforms - first)[0, :3].max() > 1e-3  # it moves
        assert session.viewer.ghost is not None and session.viewer.ghost.visible  # the setpoint beside the actual pose
    finally:
        session.close()
