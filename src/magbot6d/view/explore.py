"""Explore mode: a handle on the platform (drag it) or six sliders (mm, deg) pose a MagBot's platform; the IK
moves its movers live.

Every pose goes through :func:`magbot6d.workspace.check_pose`, the check ``magbot6d ik`` runs: inside the
workspace the movers go to its mover poses; outside, the MagBot stays at its last reachable pose, turns red and
the panel shows ``error: ...`` with the same message the command line prints. The panel also gives the pose as
an ``ik`` command to paste into a shell.

The handle is viser's transform control (arrows move, rings turn, squares move in a plane) at the pose asked
for. Dragging it sets the sliders (rounded to their steps, so the ``ik`` command is what they show) and runs the
same check; moving a slider puts the handle there. Outside the workspace the handle stays where it was dragged
while the MagBot stays at its last reachable pose.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
import viser

from magbot6d.errors import OutOfWorkspace
from magbot6d.rotations import euler_to_quat, quat_to_euler
from magbot6d.view.viewer import Viewer

_MM = 1e3
_DEG = 180.0 / math.pi
AXES = ("x", "y", "z", "alpha", "beta", "gamma")
"""Slider order; x, y, z in mm, the angles in degrees."""
SLIDER_LABELS = ("x [mm]", "y [mm]", "z [mm]", "alpha [deg]", "beta [deg]", "gamma [deg]")
HANDLE = "/explore/handle"
"""Scene name of the drag handle on the platform."""
HANDLE_SCALE = 0.12
"""Length of the handle's arrows, m."""


@dataclass
class ExploreState:
    """What the explore panel shows now (tests and the page read the same)."""

    pose_mm_deg: tuple[float, ...]
    error: str | None
    """``error: ...`` as the CLI prints it, or None inside the workspace."""
    command: str


def default_pose(viewer: Viewer, magbot: int) -> tuple[float, ...]:
    """A reachable start pose (mm, deg): MagBot ``magbot`` spread along the tiles, at mid height, level."""
    plant = viewer.cell.plant
    tiles, g = plant.tiles, plant.platform
    m = max(1, viewer.cell.magbot_count)
    x = tiles.width * (magbot + 0.5) / m
    return (x * _MM, 0.5 * tiles.depth * _MM, 0.5 * (g.z_min + g.z_max) * _MM, 0.0, 0.0, 0.0)


class ExplorePanel:
    """The explore GUI of ``viewer``; ``plant_arg`` is what ``--plant`` said (it goes into the ``ik`` command)."""

    def __init__(self, viewer: Viewer, plant_arg: str | None = None) -> None:
        from magbot6d.kinematics import Kinematics

        self.viewer = viewer
        self._plant_arg = plant_arg
        cell = viewer.cell
        plant = cell.plant
        self._kin = Kinematics(plant.platform)
        gui = viewer.server.gui
        g, tiles = plant.platform, plant.tiles
        # Ranges reach past the workspace on purpose: leaving it is what the panel teaches.
        ranges = (
            (-50.0, tiles.width * _MM + 50.0, 1.0),
            (-50.0, tiles.depth * _MM + 50.0, 1.0),
            (g.z_min * _MM - 20.0, g.z_max * _MM + 20.0, 0.5),
            (-(g.alpha_max * _DEG + 6.0), g.alpha_max * _DEG + 6.0, 0.5),
            (-(g.beta_max * _DEG + 6.0), g.beta_max * _DEG + 6.0, 0.5),
            (-180.0, 180.0, 1.0),
        )
        self.magbot = 0
        self._lock = threading.RLock()  # slider and handle callbacks come from viser's threads
        self._quiet = False  # set while the panel itself moves the sliders (one check, not six)
        self._steps = tuple(step for _low, _high, step in ranges)
        self._poses = [list(default_pose(viewer, m)) for m in range(cell.magbot_count)]
        self._last_good = [self._ik(tuple(p)) for p in self._poses]
        with gui.add_folder("Explore"):
            self.selector = gui.add_dropdown(
                "MagBot", tuple(f"magbot{m}" for m in range(cell.magbot_count)), initial_value="magbot0"
            )
            self.sliders: list[viser.GuiSliderHandle[float]] = []
            for label, (low, high, step), value in zip(SLIDER_LABELS, ranges, self._poses[0], strict=True):
                self.sliders.append(gui.add_slider(label, min=low, max=high, step=step, initial_value=value))
            self.status = gui.add_markdown("")
            self.command_text = gui.add_text("ik command", initial_value="", disabled=True)
            self.copy_button = gui.add_button("Copy as ik command", icon=viser.Icon.CLIPBOARD_COPY)
            self.movers_text = gui.add_markdown("")
        # drawn on top of the platform (no depth test): the platform would hide the handle's centre
        position, wxyz = self._handle_pose(tuple(self._poses[0]))
        self.handle = viewer.server.scene.add_transform_controls(
            HANDLE, scale=HANDLE_SCALE, depth_test=False, position=position, wxyz=wxyz
        )
        for slider in self.sliders:
            slider.on_update(lambda _event: self._slid())
        self.selector.on_update(lambda _event: self._select())
        self.handle.on_update(lambda _event: self._dragged())
        self.copy_button.on_click(self._copy)
        self.state = ExploreState(tuple(self._poses[0]), None, "")
        self._changed()

    @staticmethod
    def _handle_pose(pose_mm_deg: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(position m, quaternion w x y z) of a pose in mm and deg."""
        x, y, z, a, b, c = pose_mm_deg
        return np.array([x, y, z]) / _MM, euler_to_quat(a / _DEG, b / _DEG, c / _DEG)

    def pose_of_handle(self) -> tuple[float, ...]:
        """The handle's pose (mm, deg), each axis rounded to its slider's step (what the sliders then show)."""
        gamma_now = self._poses[self.magbot][5] / _DEG
        alpha, beta, gamma = quat_to_euler(np.asarray(self.handle.wxyz, dtype=float), gamma_reference=gamma_now)
        x, y, z = (float(v) * _MM for v in self.handle.position)
        values = (x, y, z, alpha * _DEG, beta * _DEG, gamma * _DEG)
        return tuple(round(v / step) * step + 0.0 for v, step in zip(values, self._steps, strict=True))

    def _slid(self) -> None:
        with self._lock:  # a person's slider waits for a drag's update; the panel's own slider moves are skipped
            if not self._quiet:
                self._check(from_handle=False)

    def _dragged(self) -> None:
        """The user moved the handle: the sliders follow (one check for all six), then the IK."""
        with self._lock:
            pose = self.pose_of_handle()
            self._quiet = True
            try:
                with self.viewer.server.atomic():
                    for slider, value in zip(self.sliders, pose, strict=True):
                        slider.value = value  # type: ignore[misc]  # viser types the setter apart
            finally:
                self._quiet = False
            self._changed(from_handle=True)

    def _ik(self, pose_mm_deg: tuple[float, ...]) -> np.ndarray | None:
        from magbot6d.workspace import check_pose

        x, y, z, a, b, c = pose_mm_deg
        try:
            m1, m2 = check_pose((x / _MM, y / _MM, z / _MM, a / _DEG, b / _DEG, c / _DEG), self.viewer.cell.plant)
        except OutOfWorkspace:
            return None
        return np.array([tuple(m1), tuple(m2)], dtype=float)

    def _select(self) -> None:
        with self._lock:
            self.magbot = int(self.selector.value.removeprefix("magbot"))
            self._quiet = True
            try:
                with self.viewer.server.atomic():
                    for slider, value in zip(self.sliders, self._poses[self.magbot], strict=True):
                        slider.value = value  # type: ignore[misc]  # viser types the setter apart
            finally:
                self._quiet = False
            self._changed()

    def command(self, pose_mm_deg: tuple[float, ...]) -> str:
        """The pose as a ``magbot6d ik`` command line."""
        numbers = " ".join(f"{v:g}" for v in pose_mm_deg)
        plant = f" --plant {self._plant_arg}" if self._plant_arg else ""
        return f"magbot6d ik {numbers}{plant}"

    def _changed(self, from_handle: bool = False) -> None:
        with self._lock:
            self._check(from_handle)

    def _check(self, from_handle: bool) -> None:
        from magbot6d.workspace import check_pose

        pose = tuple(float(s.value) for s in self.sliders)
        self._poses[self.magbot] = list(pose)
        x, y, z, a, b, c = pose
        si = (x / _MM, y / _MM, z / _MM, a / _DEG, b / _DEG, c / _DEG)
        error: str | None = None
        try:
            m1, m2 = check_pose(si, self.viewer.cell.plant)
            self._last_good[self.magbot] = np.array([tuple(m1), tuple(m2)], dtype=float)
        except OutOfWorkspace as exc:
            error = f"error: {exc}"
        self.state = ExploreState(pose, error, self.command(pose))
        self.command_text.value = self.state.command  # type: ignore[misc]  # viser types the setter apart
        self.status.content = (
            f"**outside the workspace**\n\n`{error}`" if error else "inside the workspace (checked as `magbot6d ik`)"
        )
        if not from_handle:  # the handle goes where the sliders say (dragged, it is there already)
            self.handle.position, self.handle.wxyz = self._handle_pose(pose)
        self._push(error is not None)

    def _push(self, outside: bool) -> None:
        viewer, cell = self.viewer, self.viewer.cell
        movers = np.array(viewer.movers, dtype=float)
        platforms = np.zeros((cell.magbot_count, 6))
        for m, (a, b) in enumerate(cell.magbots):
            good = self._last_good[m]
            if good is None:
                good = self._fallback(m)
            movers[a, [0, 1, 5]] = good[0]
            movers[b, [0, 1, 5]] = good[1]
            movers[[a, b], 2] = cell.plant.platform.flight_height
            movers[[a, b], 3:5] = 0.0
            platforms[m] = self._kin.forward(tuple(good[0]), tuple(good[1]))
        lines = []
        for m, (a, b) in enumerate(cell.magbots):
            for k in (a, b):
                lines.append(
                    f"mover{k + 1}: x = {movers[k, 0] * _MM:.3f} mm, y = {movers[k, 1] * _MM:.3f} mm, "
                    f"gamma = {movers[k, 5] * _DEG:.3f} deg (magbot{m})"
                )
        self.movers_text.content = "  \n".join(lines)
        viewer.show(movers, platforms, warn=(self.magbot,) if outside else ())

    def _fallback(self, m: int) -> np.ndarray:
        """The movers of the MagBot's default pose (always reachable on a plant that fits a MagBot)."""
        good = self._ik(default_pose(self.viewer, m))
        if good is None:
            raise OutOfWorkspace("explore", "the plant has no room for a MagBot at the centre of its tiles")
        self._last_good[m] = good
        return good

    def _copy(self, event: viser.GuiEvent) -> None:
        client = event.client
        if client is not None:
            client.add_notification("ik command", self.state.command, auto_close_seconds=8.0)
