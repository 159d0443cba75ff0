"""Rendering: one small frame is not blank (skipped where no OpenGL context can be made)."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.errors import SimulationError
from magbot6d.sim import Simulation


def test_render_one_small_frame_is_not_blank() -> None:
    from magbot6d.sim.render import render_frame

    sim = Simulation()
    try:
        image = render_frame(sim, width=96, height=72)
    except SimulationError as exc:
        pytest.skip(f"no OpenGL for offscreen rendering here (set MUJOCO_GL=egl): {exc}")
    assert image.shape == (72, 96, 3) and image.dtype == np.uint8
    assert image.std() > 5.0  # not one flat colour
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20
