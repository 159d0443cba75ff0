"""The viewer: a viser server showing one cell, its state pushed from explore, replay or live mode.

The server binds ``127.0.0.1`` unless told otherwise; ``port=0`` lets the system pick a free port. viser's own
banner goes to stderr, so a command can print the viewer's URL as the first line on stdout.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import viser
from numpy.typing import NDArray

from magbot6d.cell import Cell

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.view.draw import SceneDrawing
    from magbot6d.view.scene import CellScene

FloatArray = NDArray[np.float64]


def free_port(host: str) -> int:
    """A TCP port nobody listens on now at ``host`` (viser wants a number; 0 is resolved here)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


class Viewer:
    """A cell in the browser: ``show`` poses every mover and MagBot (and optionally the set-pose ghost).

    Thread-safe: modes call :meth:`show` from their own threads (a replay's player, a live run's loop).
    """

    def __init__(
        self,
        cell: Cell,
        host: str = "127.0.0.1",
        port: int = 8080,
        title: str = "magbot6d",
        announce: Callable[[str], None] | None = None,
    ) -> None:
        """``announce(url)`` is called as soon as the server listens, before the scene is drawn: a browser told
        then loads viser's client while the scene is still being built, and draws it as it arrives."""
        if port == 0:
            port = free_port(host)
        with contextlib.redirect_stdout(sys.stderr):  # viser prints a banner; stdout carries the URL only
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.host = host
        self.port = int(self.server.get_port())
        if announce is not None:
            announce(self.url)
        # MuJoCo (a quarter of a second to import) and the scene are needed only after the URL is out: the
        # browser loads viser's client meanwhile
        from magbot6d.view.draw import SceneDrawing
        from magbot6d.view.scene import CellScene, parked_movers

        self.cell = cell
        self.scene = CellScene(cell)
        self._lock = threading.Lock()
        self.server.scene.set_up_direction("+z")
        # No image-based lighting: its HDRI would be fetched from the internet, which lab networks often block.
        self.server.scene.configure_environment_map(None)
        self.server.scene.configure_default_lights(False)
        self.server.scene.add_light_ambient("/light/ambient", intensity=1.2)
        self.server.scene.add_light_directional("/light/key", intensity=2.2, position=(0.3, -1.0, 2.0))
        self.server.gui.configure_theme(show_share_button=False, control_width="medium")
        # No grid under the tiles: the tiles are the floor (their own checkerboard shows each tile), and a grid's
        # shader over the whole floor cost a quarter of the browser's time per frame in software WebGL.
        tiles = cell.plant.tiles
        self.drawing = SceneDrawing(self.server, self.scene, "/cell")
        # The set-pose ghost is made when a mode first shows one (replay, live): explore has none, and every
        # drawing made before the URL is printed delays the first frame.
        self._ghost_scene: CellScene | None = None
        self.ghost: SceneDrawing | None = None
        self.movers = parked_movers(cell)
        self.platforms = np.zeros((cell.magbot_count, 6))
        self.updates = 0
        """How many states were pushed to the browser (the benchmark counts them)."""
        self.server.initial_camera.position = (0.5 * tiles.width, -0.45 * tiles.depth, 0.70)
        self.server.initial_camera.look_at = (0.5 * tiles.width, 0.45 * tiles.depth, 0.12)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def show(
        self,
        movers: FloatArray,
        platforms: FloatArray,
        *,
        set_movers: FloatArray | None = None,
        set_platforms: FloatArray | None = None,
        warn: tuple[int, ...] = (),
    ) -> None:
        """Pose the scene: (K, 6) mover poses and (M, 6) platform poses (m, rad); the ghost at the set poses when
        given (else hidden); MagBots listed in ``warn`` are painted in the warning colour."""
        from magbot6d.view.draw import WARNING_RGB, SceneDrawing
        from magbot6d.view.scene import CellScene

        with self._lock:
            self.movers = np.array(movers, dtype=float).reshape(self.cell.movers, 6)
            self.platforms = np.array(platforms, dtype=float).reshape(self.cell.magbot_count, 6)
            self.scene.pose(self.movers, self.platforms)
            with self.server.atomic():
                self.drawing.update()
                owners = [f"magbot{m}" for m in range(self.cell.magbot_count)]
                self.drawing.tint([o for m, o in enumerate(owners) if m not in warn], None)
                self.drawing.tint([owners[m] for m in warn], WARNING_RGB)
                if set_movers is not None and set_platforms is not None:
                    if self._ghost_scene is None or self.ghost is None:
                        self._ghost_scene = CellScene(self.cell)
                        self.ghost = SceneDrawing(self.server, self._ghost_scene, "/ghost", ghost=True)
                    self._ghost_scene.pose(set_movers, set_platforms)
                    self.ghost.update()
                    self.ghost.set_visible(True)
                elif self.ghost is not None:
                    self.ghost.set_visible(False)
            self.server.flush()
            self.updates += 1

    def wait_for_client(self, timeout: float = 30.0) -> bool:
        """Block until a browser is connected (True) or ``timeout`` seconds passed (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.server.get_clients():
                return True
            time.sleep(0.02)
        return False

    def stop(self) -> None:
        with contextlib.redirect_stdout(sys.stderr):
            self.server.stop()
