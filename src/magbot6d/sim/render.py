"""Pictures of a simulation: one frame as an image array, a motion as MP4 (GIF fallback) plus a PNG snapshot.

Headless rendering needs an OpenGL backend chosen *before* MuJoCo is imported: ``MUJOCO_GL=egl`` (GPU or
Mesa EGL) or ``MUJOCO_GL=osmesa``. ``make demo`` and ``make test`` set ``egl``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError, SimulationError
from magbot6d.files import atomic_path, claim_out_file
from magbot6d.sim.simulation import Simulation

Pose6 = tuple[float, float, float, float, float, float]
Motion = Callable[[float], tuple[Pose6, Pose6, Pose6]]
"""A platform motion: time (s) -> (pose, velocity, acceleration), SI."""

CIRCLE_CENTRE = (0.480, 0.360)
"""Centre of the demo circle on the lab layout, m (issue 3)."""


def circle_motion(t: float, centre: tuple[float, float] = CIRCLE_CENTRE) -> tuple[Pose6, Pose6, Pose6]:
    """x = x0 + 80 cos t, y = y0 + 80 sin t, z = 240 + 30 sin 3.5t (mm): pose, velocity, acceleration in SI."""
    r, z0, dz, w = 0.080, 0.240, 0.030, 3.5
    c, s = math.cos(t), math.sin(t)
    sz, cz = math.sin(w * t), math.cos(w * t)
    pose = (centre[0] + r * c, centre[1] + r * s, z0 + dz * sz, 0.0, 0.0, 0.0)
    vel = (-r * s, r * c, dz * w * cz, 0.0, 0.0, 0.0)
    acc = (-r * c, -r * s, -dz * w * w * sz, 0.0, 0.0, 0.0)
    return pose, vel, acc


def default_camera(sim: Simulation) -> mujoco.MjvCamera:
    """A three-quarter view of the whole tile layout."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    tiles = sim.plant.tiles
    camera.lookat[:] = (0.5 * tiles.width, 0.5 * tiles.depth, 0.10)
    camera.distance = 1.25 * max(tiles.width, tiles.depth)
    camera.azimuth = -60.0
    camera.elevation = -28.0
    return camera


class FrameRenderer:
    """Offscreen renderer bound to one simulation; ``render()`` returns an (height, width, 3) uint8 image."""

    def __init__(
        self, sim: Simulation, width: int = 640, height: int = 480, camera: mujoco.MjvCamera | None = None
    ) -> None:
        if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
            raise ConfigError(f"image size must be positive integers, got {width!r} x {height!r}")
        model = sim.model
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ConfigError(
                f"image {width} x {height} is larger than the offscreen buffer "
                f"{model.vis.global_.offwidth} x {model.vis.global_.offheight}"
            )
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # GL backends raise a variety of errors
            raise SimulationError(
                f"no OpenGL context for rendering ({exc}); set MUJOCO_GL=egl (or osmesa) before Python imports mujoco"
            ) from exc
        self.sim = sim
        self.camera = camera or default_camera(sim)

    def render(self) -> NDArray[np.uint8]:
        """The current state of the simulation as an image."""
        mujoco.mj_forward(self.sim.model, self.sim.data)
        self._renderer.update_scene(self.sim.data, self.camera)
        image: NDArray[np.uint8] = self._renderer.render().copy()
        return image

    def close(self) -> None:
        """Free the GL resources."""
        self._renderer.close()


def render_frame(
    sim: Simulation, width: int = 640, height: int = 480, camera: mujoco.MjvCamera | None = None
) -> NDArray[np.uint8]:
    """One image (height, width, 3) of the current state."""
    renderer = FrameRenderer(sim, width, height, camera)
    try:
        return renderer.render()
    finally:
        renderer.close()


def render_motion(
    sim: Simulation,
    motion: Motion = circle_motion,
    seconds: float = 4.0,
    fps: int = 30,
    out_png: Path | None = None,
    out_mp4: Path | None = None,
    width: int = 640,
    height: int = 480,
    magbot: int = 0,
) -> dict[str, Path]:
    """Drive MagBot ``magbot`` along ``motion`` for ``seconds``, writing frames at ``fps``.

    Writes ``out_mp4`` (an MP4 through imageio-ffmpeg; a GIF next to it if ffmpeg is missing) and ``out_png``
    (the middle frame). Returns the written paths by kind: ``"mp4"`` or ``"gif"``, and ``"png"``.
    """
    import imageio.v2 as imageio

    if not (math.isfinite(seconds) and seconds > 0.0):
        raise ConfigError(f"seconds must be > 0, got {seconds!r}")
    if not (isinstance(fps, int) and fps > 0):
        raise ConfigError(f"fps must be a positive integer, got {fps!r}")
    pose, _, _ = motion(0.0)
    sim.reset(pose if sim.magbots == 1 else None)
    if sim.magbots > 1:
        sim.set_platform_target(pose, magbot=magbot)
    renderer = FrameRenderer(sim, width, height)
    frames: list[NDArray[np.uint8]] = []
    dt = sim.timestep
    steps_per_frame = max(1, round(1.0 / (fps * dt)))
    total = round(seconds / dt)
    try:
        for k in range(total):
            pose, vel, acc = motion(sim.time)  # setpoint of the instant the step starts from
            sim.set_platform_target(pose, vel, acc, magbot)
            sim.step()
            if k % steps_per_frame == 0:
                frames.append(renderer.render())
    finally:
        renderer.close()
    written: dict[str, Path] = {}
    if out_png is not None:
        with atomic_path(out_png) as tmp:
            imageio.imwrite(tmp, frames[len(frames) // 2])
        written["png"] = out_png
    if out_mp4 is not None:
        out_mp4.parent.mkdir(parents=True, exist_ok=True)
        clip: Any = frames  # imageio's stubs do not accept a list of uint8 images
        try:
            with atomic_path(out_mp4) as tmp:
                imageio.mimwrite(tmp, clip, fps=fps, codec="libx264", quality=7, macro_block_size=8)
            written["mp4"] = out_mp4
        except Exception:  # no ffmpeg backend: fall back to a GIF
            gif = out_mp4.with_suffix(".gif")
            with atomic_path(gif) as tmp:
                imageio.mimwrite(tmp, clip[::2], duration=2.0 / fps, loop=0)
            written["gif"] = gif
    return written


def render_demo(out_dir: Path, seconds: float = 4.0, fps: int = 30) -> dict[str, Path]:
    """Simulate the circle-plus-sine-z motion on the lab plant and write ``magbot_demo.mp4`` (or ``.gif``) and
    ``magbot_demo.png`` into ``out_dir``; returns the paths by kind."""
    out_dir = Path(out_dir)
    sim = Simulation()
    return render_motion(
        sim,
        circle_motion,
        seconds,
        fps,
        out_png=claim_out_file(out_dir / "magbot_demo.png"),  # never over an earlier render
        out_mp4=claim_out_file(out_dir / "magbot_demo.mp4"),
    )
