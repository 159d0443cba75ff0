"""Drive the system's Chromium against a viewer: the browser tests, benchmarks/bench_view.py, docs screenshots.

The browser is the Debian package's ``/usr/bin/chromium``, driven by playwright's Python client; nothing is
downloaded. The flags keep it quiet on a closed network and headless without a GPU (WebGL in software).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
)


def chromium_path() -> str | None:
    """The system's Chromium, or None."""
    for candidate in CHROMIUM_CANDIDATES:
        if Path(candidate).exists():
            return candidate
    found = shutil.which("chromium")
    return found


def missing() -> str | None:
    """What is missing to run a browser test (None: nothing)."""
    if chromium_path() is None:
        return "the system's Chromium (/usr/bin/chromium; Debian: apt-get install chromium chromium-driver)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright Python package (pip install 'magbot6d[dev]')"
    try:
        import viser  # noqa: F401
    except ImportError:
        return "viser (pip install 'magbot6d[view]')"
    return None


class Browser:
    """One headless Chromium with a fresh profile; ``page()`` opens a tab."""

    def __init__(self, width: int = 900, height: int = 600) -> None:
        from playwright.sync_api import sync_playwright

        self._profile = tempfile.mkdtemp(prefix="magbot6d-chromium-")
        self._pw = sync_playwright().start()
        path = chromium_path()
        assert path is not None
        # a persistent context is how playwright passes --user-data-dir (a fresh folder per run)
        self.context = self._pw.chromium.launch_persistent_context(
            self._profile,
            executable_path=path,
            args=list(CHROMIUM_FLAGS),
            headless=True,
            viewport={"width": width, "height": height},
        )

    def cpu_seconds(self) -> dict[str, float]:
        """CPU seconds (user + system) the browser's live processes used so far, by process type (``browser``,
        ``renderer``, ``gpu-process``, ``utility``, ``zygote``); ``renderer_max``: the busiest renderer."""
        import os

        tick = os.sysconf("SC_CLK_TCK")
        totals: dict[str, float] = {"renderer_max": 0.0}
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as handle:
                    args = handle.read().replace(b"\0", b" ").split()  # renderers rewrite argv as one string
                with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if not any(self._profile.encode() in a for a in args):
                continue
            kinds = [a.decode().removeprefix("--type=") for a in args if a.startswith(b"--type=")]
            kind = kinds[0] if kinds else "browser"
            cpu = (int(fields[11]) + int(fields[12])) / tick
            totals[kind] = totals.get(kind, 0.0) + cpu
            if kind == "renderer":
                totals["renderer_max"] = max(totals["renderer_max"], cpu)
        return totals

    def page(self, url: str) -> Any:
        page = self.context.new_page()
        page.goto(url)
        return page

    def close(self) -> None:
        self.context.close()
        self._pw.stop()
        shutil.rmtree(self._profile, ignore_errors=True)


def slider_row(page: Any, label: str) -> Any:
    """The GUI row of the slider labelled ``label`` (its track and its number box)."""
    target = page.locator("label", has_text=label).first.get_attribute("for")
    return page.locator(f'[id="{target}"]').locator("xpath=..")


def drag_slider(page: Any, label: str, fraction: float) -> float:
    """Drag the slider's thumb with the mouse to ``fraction`` of its track; returns the value the page shows."""
    row = slider_row(page, label)
    track = row.locator(".mantine-Slider-track").first
    thumb = row.locator("[role=slider]").first
    box = track.bounding_box()
    tbox = thumb.bounding_box()
    assert box is not None and tbox is not None
    page.mouse.move(tbox["x"] + 0.5 * tbox["width"], tbox["y"] + 0.5 * tbox["height"])
    page.mouse.down()
    y = box["y"] + 0.5 * box["height"]
    for f in (0.25, 0.5, 0.75, 1.0):  # a person drags through the track, not in one jump
        start = tbox["x"] + 0.5 * tbox["width"]
        page.mouse.move(start + f * (box["x"] + fraction * box["width"] - start), y)
    page.mouse.up()
    return float(thumb.get_attribute("aria-valuenow"))


def type_number(page: Any, label: str, value: float) -> None:
    """Type ``value`` into the number box beside the slider ``label`` and press Enter."""
    box = slider_row(page, label).locator("input:not([type=hidden])").first
    box.click()
    box.press("Control+A")
    box.type(f"{value:g}")
    box.press("Enter")


def screen_point(page: Any, camera: Any, point: Any) -> tuple[float, float]:
    """Where the world ``point`` (m) is on the page: a pinhole projection with the camera the page reports to the
    server (viser's ``ClientHandle.camera``: position, orientation w x y z with x right, y down, z forward, and
    the vertical field of view) onto the scene's canvas."""
    import math

    import numpy as np

    from magbot6d.rotations import quat_to_matrix

    box = page.locator("canvas").last.bounding_box()
    assert box is not None
    local = quat_to_matrix(np.asarray(camera.wxyz, dtype=float)).T @ (np.asarray(point) - np.asarray(camera.position))
    focal = 0.5 * box["height"] / math.tan(0.5 * float(camera.fov))
    return (
        box["x"] + 0.5 * box["width"] + focal * float(local[0] / local[2]),
        box["y"] + 0.5 * box["height"] + focal * float(local[1] / local[2]),
    )


def _lit_up(page: Any, x: float, y: float) -> bool:
    """Whether the transform control's hover colour (drei's ``#ffff40``, drawn as about (229, 226, 127)) shows in
    the 24 x 24 pixels around ``(x, y)``: the arrow under the mouse lights up when a press there would grab it."""
    import io

    import imageio.v2 as imageio
    import numpy as np

    data = page.screenshot(clip={"x": x - 12.0, "y": y - 12.0, "width": 24.0, "height": 24.0}, timeout=30000)
    rgb = np.asarray(imageio.imread(io.BytesIO(data)))[..., :3].astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return bool(((r > 190) & (g > 190) & (b < 170) & (r - b > 50)).sum() >= 3)


def hover_until_lit(page: Any, x: float, y: float, timeout: float = 30.0) -> None:
    """Rest the mouse on a transform control's arrow at ``(x, y)`` until the page shows it hovered.

    The press must land on the arrow as the page draws it now: after the server moved the handle, a loaded
    machine may take a while to draw it there, and the page tests what is under the mouse only when the mouse
    moves, so the mouse moves by a pixel and back while it waits."""
    import time

    deadline = time.monotonic() + timeout
    step = 0
    while True:
        page.mouse.move(x + (step % 2), y)
        if _lit_up(page, x, y):
            page.mouse.move(x, y)
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"the handle's arrow did not light up under the mouse at ({x:.0f}, {y:.0f}) px")
        step += 1
        page.wait_for_timeout(100)


def drag_handle(page: Any, camera: Any, handle: Any, axis: int, distance: float, scale: float) -> None:
    """Drag a transform control's arrow along world ``axis`` (0 x, 1 y, 2 z) by ``distance`` m with the mouse:
    rest on the arrow (at 3/4 of its length ``scale``) until the page shows it hovered, press, move in steps as a
    person would, release."""
    import numpy as np

    from magbot6d.rotations import quat_to_matrix

    direction = quat_to_matrix(np.asarray(handle.wxyz, dtype=float))[:, axis]
    origin = np.asarray(handle.position, dtype=float)
    grab = origin + 0.75 * scale * direction
    start = screen_point(page, camera, grab)
    end = screen_point(page, camera, grab + distance * direction)
    hover_until_lit(page, *start)
    page.mouse.down()
    for f in (0.25, 0.5, 0.75, 1.0):
        page.mouse.move(start[0] + f * (end[0] - start[0]), start[1] + f * (end[1] - start[1]))
    page.mouse.up()
