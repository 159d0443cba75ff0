"""Explore mode: six sliders (mm, deg) pose a MagBot's platform; the IK moves its movers live.

Every pose goes through :func:`magbot6d.workspace.check_pose`, the check ``magbot6d ik`` runs: inside the
workspace the movers go to its mover poses; outside, the MagBot stays at its last reachable pose, turns red and
the panel shows ``error: ...`` with the same message the command line prints. The panel also gives the pose as
an ``ik`` command to paste into a shell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser

from magbot6d.errors import OutOfWorkspace
from magbot6d.view.viewer import Viewer

_MM = 1e3
_DEG = 180.0 / math.pi
AXES = ("x", "y", "z", "alpha", "beta", "gamma")
"""Slider order; x, y, z in mm, the angles in degrees."""
SLIDER_LABELS = ("x [mm]", "y [mm]", "z [mm]", "alpha [deg]", "beta [deg]", "gamma [deg]")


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
        for slider in self.sliders:
            slider.on_update(lambda _event: self._changed())
        self.selector.on_update(lambda _event: self._select())
        self.copy_button.on_click(self._copy)
        self.state = ExploreState(tuple(self._poses[0]), None, "")
        self._changed()

    def _ik(self, pose_mm_deg: tuple[float, ...]) -> np.ndarray | None:
        from magbot6d.workspace import check_pose

        x, y, z, a, b, c = pose_mm_deg
        try:
            m1, m2 = check_pose((x / _MM, y / _MM, z / _MM, a / _DEG, b / _DEG, c / _DEG), self.viewer.cell.plant)
        except OutOfWorkspace:
            return None
        return np.array([tuple(m1), tuple(m2)], dtype=float)

    def _select(self) -> None:
        self.magbot = int(self.selector.value.removeprefix("magbot"))
        with self.viewer.server.atomic():
            for slider, value in zip(self.sliders, self._poses[self.magbot], strict=True):
                slider.value = value  # type: ignore[misc]  # viser types the setter apart
        self._changed()

    def command(self, pose_mm_deg: tuple[float, ...]) -> str:
        """The pose as a ``magbot6d ik`` command line."""
        numbers = " ".join(f"{v:g}" for v in pose_mm_deg)
        plant = f" --plant {self._plant_arg}" if self._plant_arg else ""
        return f"magbot6d ik {numbers}{plant}"

    def _changed(self) -> None:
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
