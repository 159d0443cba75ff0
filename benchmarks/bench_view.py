"""The browser viewer's speed, measured in the system's headless Chromium (``magbot6d view``).

The browser is ``magbot6d.view.browser.Browser``: the system's Chromium, headless, software WebGL (SwiftShader,
no GPU), the flags in :data:`magbot6d.view.browser.CHROMIUM_FLAGS` (printed in the JSON), a ``--viewport`` of
900 x 600 CSS pixels (the scene's canvas fills it; viser's adaptive resolution may draw it at 0.75-1 times that:
the JSON gives the drawing buffer's size). Every page gets a counter of its WebGL calls (an init script
wrapping ``draw*`` of the WebGL contexts): a *drawn frame* is an animation frame in which the page drew
(viser renders on demand: only when something changed), with its draw calls and triangles.

* **scene updates/s** with 16 movers and 2 MagBots: a cell of 16 movers, two of the pairs carrying a MagBot, all
  moving every update (movers on circles, the MagBots' platforms on their IK). The server offers 60 states a
  second (what the live modes send at most) for ``--seconds``. The browser counts the websocket frames the page
  receives (playwright's ``framereceived``; viser's socket lives in a web worker) and the frames it draws. Each
  drawn frame shows the newest state received, so the page shows new states at the lesser of the two rates:
  ``updates_shown_per_s``, the figure. Target >= 30/s. Beside it, load-independent: the browser's CPU seconds
  per drawn frame (all its processes; by process), the draw calls and triangles per frame, the server's CPU
  time per update and the websocket frames per update.
* **low resolution** (``low_resolution``): the same scene updates with the page drawing at 0.5 pixels per CSS pixel,
  as ``magbot6d view --resolution 0.5`` asks (the docs' advice for a browser without a GPU: SwiftShader's time is
  almost all filling pixels, and this is a quarter of them), interleaved run by run with the default resolution.
* **first frame**: from starting the command ``magbot6d view --port 0`` (a fresh process) until the page, open
  in the browser beforehand and sent to the URL as soon as the command prints it, has drawn the whole scene:
  ``first_frame_s`` is the end of the first drawn frame with as many triangles as any frame in the next
  seconds (the page's clock, the same wall clock as the benchmark's), and it counts only once a screenshot of
  the canvas shows the scene (not blank, the MagBot's blue; taken every 50 ms once the page has drawn, not back
  to back: each costs the browser a composite and a read-back). Target <= 3 s. Its parts are given beside it: the
  URL printed, the page loaded, the websocket open, the first scene message.
* **machine mirror**: ``view --backend ads`` against the PLC emulator over ADS: scene updates/s the read-only
  mirror pushes (server side) and the number of PLC writes it made (must be 0). Target >= 30/s.
* **server idle CPU**: the command's process CPU time over ``--idle`` seconds with a browser connected and
  nobody touching it, in % of one core. Target < 5 %.

The machine may be shared: the CPU seconds per frame do not depend on the load, the rates do.

    python benchmarks/bench_view.py            # readable lines with units
    python benchmarks/bench_view.py --json     # one JSON object on stdout, progress on stderr
    python benchmarks/bench_view.py --parts updates --browser-flag=--webgl-antialiasing-mode=none
    python benchmarks/bench_view.py --parts updates --fixed-dpr 0.875   # one resolution, to compare CPU a frame
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from magbot6d.cell import Cell
from magbot6d.geometry import Plant, TileLayout
from magbot6d.kinematics import Kinematics
from magbot6d.view import browser as browser_module
from magbot6d.view.browser import Browser, missing
from magbot6d.view.viewer import Viewer

PLANT = Plant(tiles=TileLayout(6, 4), name="bench 6 x 4")
"""Room for 16 movers and 2 MagBots: 6 x 4 tiles of 240 mm (1.44 m x 0.96 m)."""
TARGET_UPDATES, TARGET_FIRST_FRAME_S, TARGET_IDLE_CPU = 30.0, 3.0, 5.0

GL_COUNTER_JS = """
(() => {
  // Count the page's WebGL work: per animation frame, the draw calls and triangles since the last one.
  const s = {ticks: 0, drawn: 0, draws: 0, triangles: 0, pending: 0, pendingTriangles: 0, log: []};
  window.__gl = s;
  for (const proto of [WebGL2RenderingContext.prototype, WebGLRenderingContext.prototype]) {
    for (const name of ['drawArrays', 'drawElements', 'drawArraysInstanced', 'drawElementsInstanced',
                        'drawRangeElements']) {
      const original = proto[name];
      if (!original) continue;
      const arrays = name.startsWith('drawArrays'), instanced = name.endsWith('Instanced');
      proto[name] = function (...a) {
        const count = arrays ? a[2] : a[1];
        const instances = instanced ? a[arrays ? 3 : 4] : 1;
        const triangles = a[0] === 4 ? (count / 3) * instances : 0;  // gl.TRIANGLES
        s.draws++; s.pending++; s.triangles += triangles; s.pendingTriangles += triangles;
        return original.apply(this, a);
      };
    }
  }
  const tick = () => {
    s.ticks++;
    if (s.pending > 0) {
      s.drawn++;
      if (s.log.length < 400) s.log.push([performance.timeOrigin + performance.now(), s.pending, s.pendingTriangles]);
    }
    s.pending = 0; s.pendingTriangles = 0;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
})();
"""
CANVAS_JS = """
() => {
  const gl = [...document.querySelectorAll('canvas')].filter(c => c.width > 0 && c.height > 0);
  const c = gl[gl.length - 1];
  return {css: [c.clientWidth, c.clientHeight], drawing_buffer: [c.width, c.height], dpr: window.devicePixelRatio};
}
"""
RATE = 60.0
"""Updates a second the server offers (what the live modes send at most)."""


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
        fields = handle.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _states(cell: Cell, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` states of the bench cell: every free mover on its own circle, the MagBots moving along x."""
    from magbot6d.view.scene import parked_movers

    kin = Kinematics(cell.plant.platform)
    base = parked_movers(cell)
    out = []
    for i in range(count):
        phase = 2.0 * math.pi * i / count
        movers = base.copy()
        movers[:, 0] += 0.02 * np.cos(phase + np.arange(cell.movers))
        movers[:, 1] += 0.02 * np.sin(phase + np.arange(cell.movers))
        movers[:, 5] = 0.3 * np.sin(phase)
        platforms = np.array(
            [
                [0.40 + 0.08 * math.sin(phase), 0.62, 0.24, 0.1 * math.sin(phase), 0.0, 0.0],
                [1.04 - 0.08 * math.sin(phase), 0.62, 0.22, 0.0, 0.1 * math.cos(phase), 0.2],
            ]
        )
        for m, (a, b) in enumerate(cell.magbots):
            m1, m2 = kin.inverse(platforms[m])
            movers[a, [0, 1, 5]], movers[b, [0, 1, 5]] = tuple(m1), tuple(m2)
        out.append((movers, platforms))
    return out


def _is_scene(image: np.ndarray) -> bool:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return bool(image.std() > 10.0 and ((b > r + 60) & (b > g + 20)).sum() > 300)


def _screenshot(page: Any) -> np.ndarray:
    import imageio.v2 as imageio

    data = page.locator("canvas").first.screenshot(timeout=5000)
    return np.asarray(imageio.imread(io.BytesIO(data)))[..., :3].astype(int)


def _gl(page: Any) -> dict[str, Any]:
    return dict(page.evaluate("({...window.__gl, log: window.__gl.log.slice()})"))


def _cpu_total(cpu: dict[str, float]) -> float:
    return sum(v for k, v in cpu.items() if k != "renderer_max")


def bench_updates(browser: Browser, seconds: float, fixed_dpr: float | None = None) -> dict[str, Any]:
    """Scene updates/s received by the page and frames it drew, with 16 movers and 2 MagBots moving."""
    cell = Cell(PLANT, movers=16, magbots=((0, 1), (2, 3)), name=PLANT.name)
    viewer = Viewer(cell, port=0)
    received = [0]
    try:
        page = browser.context.new_page()
        page.add_init_script(GL_COUNTER_JS)
        page.on(
            "websocket", lambda ws: ws.on("framereceived", lambda _payload: received.__setitem__(0, received[0] + 1))
        )
        # viser's own URL parameter: draw the canvas at this many pixels per CSS pixel instead of adapting
        page.goto(viewer.url + (f"/?fixedDpr={fixed_dpr:g}" if fixed_dpr else ""))
        viewer.wait_for_client(60.0)
        page.locator("canvas").first.wait_for(timeout=60000)
        page.wait_for_timeout(2000)  # the initial scene is in
        states = _states(cell, 240)
        stop = threading.Event()
        sent = [0]
        show_cpu = [0.0]

        def push() -> None:
            i = 0
            next_t = time.monotonic()
            while not stop.is_set():
                movers, platforms = states[i % len(states)]
                c0 = time.thread_time()
                viewer.show(movers, platforms)
                show_cpu[0] += time.thread_time() - c0
                sent[0] += 1
                i += 1
                next_t += 1.0 / RATE
                stop.wait(max(0.0, next_t - time.monotonic()))

        idle0, ti0 = _gl(page), time.monotonic()
        page.wait_for_timeout(2000)  # frames the page draws with nothing changing
        idle1, ti1 = _gl(page), time.monotonic()
        gl0, received0, t0 = _gl(page), received[0], time.monotonic()
        cpu0, server0 = browser.cpu_seconds(), time.process_time()
        sender = threading.Thread(target=push, daemon=True)
        sender.start()
        page.wait_for_timeout(int(seconds * 1000))
        gl1, received1, t1 = _gl(page), received[0], time.monotonic()
        cpu1, server1 = browser.cpu_seconds(), time.process_time()
        stop.set()
        sender.join()
        canvas = page.evaluate(CANVAS_JS)
        page.close()
    finally:
        viewer.stop()
    wall = t1 - t0
    drawn = gl1["drawn"] - gl0["drawn"]
    per = max(1, drawn)
    got = received1 - received0
    by_process = {k: (cpu1.get(k, 0.0) - cpu0.get(k, 0.0)) / per for k in cpu1 if k != "renderer_max"}
    return {
        "movers": cell.movers,
        "magbots": cell.magbot_count,
        "bodies_moving": sum(b.moving for b in viewer.scene.bodies),
        "seconds": wall,
        "updates_sent_per_s": sent[0] / wall,
        "updates_received_per_s": got / wall,
        "frames_drawn_per_s": drawn / wall,
        "animation_frames_per_s": (gl1["ticks"] - gl0["ticks"]) / wall,
        "frames_drawn_idle_per_s": (idle1["drawn"] - idle0["drawn"]) / (ti1 - ti0),
        # every drawn frame shows the newest state received, so the page shows new states at the lesser rate
        "updates_shown_per_s": min(got, drawn) / wall,
        "browser_cpu_s_per_frame": (_cpu_total(cpu1) - _cpu_total(cpu0)) / per,
        "browser_cpu_s_per_frame_by_process": by_process,
        "browser_cpu_cores_busy": (_cpu_total(cpu1) - _cpu_total(cpu0)) / wall,
        "draw_calls_per_frame": (gl1["draws"] - gl0["draws"]) / per,
        "triangles_per_frame": (gl1["triangles"] - gl0["triangles"]) / per,
        "websocket_frames_per_update": got / max(1, sent[0]),
        "server_cpu_ms_per_update": 1e3 * show_cpu[0] / max(1, sent[0]),
        "server_cpu_percent_updating": 100.0 * (server1 - server0) / wall,
        "canvas_css_px": canvas["css"],
        "canvas_drawing_buffer_px": canvas["drawing_buffer"],
    }


def bench_first_frame(browser: Browser, idle_s: float) -> dict[str, Any]:
    """Seconds from the command's start to the URL and to the first frame; the server's idle CPU."""
    command = [sys.executable, "-c", "from magbot6d.cli import main; main()", "view", "--port", "0"]
    page = browser.context.new_page()
    page.add_init_script(GL_COUNTER_JS)
    socket: dict[str, float] = {}

    def on_socket(ws: Any) -> None:
        socket.setdefault("open", time.time())
        ws.on("framereceived", lambda _payload: socket.setdefault("message", time.time()))

    page.on("websocket", on_socket)
    t0 = time.time()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        url = proc.stdout.readline().strip()
        t_url = time.time() - t0
        cpu_url = _cpu_seconds(proc.pid)
        browser0 = browser.cpu_seconds()
        page.goto(url, wait_until="load")
        t_load = time.time() - t0
        while True:  # the scene is on the canvas: checked on a screenshot once the page has drawn a frame
            # A screenshot makes the browser composite and read back the page (tens of ms of CPU in software), so
            # the loop waits for the page's own frame log (cheap to read) and does not shoot back to back: it
            # would slow down the start it measures.
            page.wait_for_timeout(50)
            try:
                if _gl(page)["log"] and _is_scene(_screenshot(page)):
                    break
            except Exception:  # the canvas is not there yet
                pass
            if time.time() - t0 > 120.0:
                raise RuntimeError("no first frame within 120 s")
        t_seen = time.time() - t0
        page.wait_for_timeout(1000)  # frames after it: the scene is complete when no frame draws more
        log = _gl(page)["log"]
        cpu_frame = _cpu_seconds(proc.pid)
        browser1 = browser.cpu_seconds()
        most = max(triangles for _t, _draws, triangles in log)
        t_frame = next(t for t, _draws, triangles in log if triangles >= most) / 1e3 - t0
        cpu0, w0 = _cpu_seconds(proc.pid), time.monotonic()
        page.wait_for_timeout(int(idle_s * 1000))
        cpu1, w1 = _cpu_seconds(proc.pid), time.monotonic()
    finally:
        page.close()
        proc.terminate()
        proc.wait(timeout=30)
    return {
        "url_s": t_url,
        "page_loaded_s": t_load,
        "websocket_open_s": socket.get("open", math.nan) - t0,
        "first_message_s": socket.get("message", math.nan) - t0,
        "first_frame_s": t_frame,
        "first_frame_triangles": most,
        "screenshot_confirmed_s": t_seen,
        "idle_cpu_percent": 100.0 * (cpu1 - cpu0) / (w1 - w0),
        "command_cpu_s_to_url": cpu_url,
        "command_cpu_s_to_first_frame": cpu_frame,
        "browser_cpu_s_to_first_frame": _cpu_total(browser1) - _cpu_total(browser0),
    }


def bench_mirror(seconds: float) -> dict[str, Any]:
    """Scene updates/s of the read-only machine mirror against the PLC emulator (over ADS on 127.0.0.1), and
    whether it wrote anything to the PLC."""
    from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.view.live import LiveMirror
    from magbot6d.view.mirror import AdsMirror

    emulator = PlcEmulator(initial_pose=mover_poses(np.array([0.48, 0.36, 0.24, 0.0, 0.0, 0.0])), lifetime_s=60.0)
    emulator.start()
    try:
        since = time.monotonic()
        viewer = Viewer(Cell.single(LAB_PLANT), port=0)
        live = LiveMirror(viewer, AdsMirror(emulator.net_id, emulator.address, emulator.config), LAB_PLANT)
        try:
            live.start()
            time.sleep(0.5)
            f0, t0 = live.frames, time.monotonic()
            time.sleep(seconds)
            f1, t1 = live.frames, time.monotonic()
        finally:
            live.stop()
            viewer.stop()
        writes = len(emulator.writes_since(since))
    finally:
        emulator.close()
    return {"mirror_updates_per_s": (f1 - f0) / (t1 - t0), "mirror_plc_writes": writes, "mirror_error": live.error}


PARTS = ("updates", "start", "mirror", "low_resolution")
LOW_RESOLUTION = 0.5
"""``magbot6d view --resolution 0.5``: what the docs advise for a browser without a GPU (a quarter of the pixels)."""


def _median(rows: list[dict[str, Any]], key: str) -> float:
    return float(statistics.median(row[key] for row in rows))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--seconds", type=float, default=5.0, help="length of one update measurement, s")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each measurement (medians)")
    parser.add_argument("--idle", type=float, default=5.0, help="idle CPU measurement, s")
    parser.add_argument("--viewport", default="900x600", help="browser window in CSS pixels, WIDTHxHEIGHT")
    parser.add_argument("--parts", default=",".join(PARTS), help=f"what to measure, comma-separated: {PARTS}")
    parser.add_argument(
        "--fixed-dpr",
        type=float,
        default=None,
        help="updates: the page draws at this resolution (viser's fixedDpr, e.g. 0.875) instead of adapting it",
    )
    parser.add_argument(
        "--browser-flag", action="append", default=[], help="an extra Chromium flag (repeat); printed in the JSON"
    )
    args = parser.parse_args(argv)
    parts = tuple(p for p in args.parts.split(",") if p)
    try:
        width, height = (int(v) for v in args.viewport.lower().split("x"))
    except ValueError:
        width = height = 0
    if not (args.seconds > 0 and args.idle > 0 and args.repeats >= 1):
        print("error: --seconds and --idle must be > 0 and --repeats >= 1", file=sys.stderr)
        return 2
    if args.fixed_dpr is not None and not 0.1 <= args.fixed_dpr <= 4.0:
        print("error: --fixed-dpr must be 0.1-4 (pixels per CSS pixel)", file=sys.stderr)
        return 2
    if width < 200 or height < 200 or not parts or not set(parts) <= set(PARTS):
        print(f"error: --viewport is WIDTHxHEIGHT (>= 200 each) and --parts a list of {PARTS}", file=sys.stderr)
        return 2
    absent = missing()
    if absent is not None:
        print(f"error: bench_view needs {absent}", file=sys.stderr)
        return 2
    browser_module.CHROMIUM_FLAGS = (*browser_module.CHROMIUM_FLAGS, *args.browser_flag)
    browser = Browser(width, height)
    updates: list[dict[str, Any]] = []
    low: list[dict[str, Any]] = []
    starts: list[dict[str, Any]] = []
    mirror: dict[str, Any] = {}
    try:
        for run in range(args.repeats):
            if "updates" in parts:
                _log(f"updates, run {run + 1}/{args.repeats} ...")
                updates.append(bench_updates(browser, args.seconds, args.fixed_dpr))
                u = updates[-1]
                _log(
                    f"  {u['updates_shown_per_s']:.1f} updates/s shown, {u['updates_received_per_s']:.1f}/s "
                    f"received, {u['frames_drawn_per_s']:.1f} frames/s drawn ({u['frames_drawn_idle_per_s']:.1f} "
                    f"idle), {u['browser_cpu_s_per_frame']:.4f} browser CPU-s a frame"
                )
            if "low_resolution" in parts:  # interleaved with the default resolution's runs: the same load
                _log(f"updates at --resolution {LOW_RESOLUTION:g}, run {run + 1}/{args.repeats} ...")
                low.append(bench_updates(browser, args.seconds, LOW_RESOLUTION))
                _log(f"  {low[-1]['updates_shown_per_s']:.1f} updates/s shown")
            if "start" in parts:
                _log(f"first frame and idle CPU, run {run + 1}/{args.repeats} ...")
                starts.append(bench_first_frame(browser, args.idle))
                f = starts[-1]
                _log(
                    f"  URL {f['url_s']:.2f} s, page {f['page_loaded_s']:.2f} s, socket {f['websocket_open_s']:.2f} s,"
                    f" first frame {f['first_frame_s']:.2f} s, idle {f['idle_cpu_percent']:.2f} %"
                )
        if "mirror" in parts:
            _log("machine mirror (PLC emulator) ...")
            mirror = bench_mirror(args.seconds)
            _log(f"  {mirror['mirror_updates_per_s']:.1f} updates/s, {mirror['mirror_plc_writes']} PLC writes")
    finally:
        browser.close()

    result: dict[str, Any] = {
        "benchmark": "view",
        "browser": "system chromium, headless, software WebGL (SwiftShader)",
        "browser_flags": list(browser_module.CHROMIUM_FLAGS),
        "viewport_css_px": [width, height],
        "fixed_dpr": args.fixed_dpr,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "repeats": args.repeats,
        "parts": list(parts),
    }
    if updates:
        result.update(
            {
                "movers": updates[0]["movers"],
                "magbots": updates[0]["magbots"],
                "bodies_moving": updates[0]["bodies_moving"],
                "updates_offered_per_s": RATE,
                "canvas_css_px": updates[-1]["canvas_css_px"],
                "canvas_drawing_buffer_px": updates[-1]["canvas_drawing_buffer_px"],
                "browser_cpu_s_per_frame_by_process": {
                    k: float(statistics.median(u["browser_cpu_s_per_frame_by_process"].get(k, 0.0) for u in updates))
                    for k in updates[0]["browser_cpu_s_per_frame_by_process"]
                },
            }
        )
        for key in (
            "updates_shown_per_s",
            "updates_sent_per_s",
            "updates_received_per_s",
            "frames_drawn_per_s",
            "animation_frames_per_s",
            "frames_drawn_idle_per_s",
            "browser_cpu_s_per_frame",
            "browser_cpu_cores_busy",
            "draw_calls_per_frame",
            "triangles_per_frame",
            "websocket_frames_per_update",
            "server_cpu_ms_per_update",
            "server_cpu_percent_updating",
        ):
            result[key] = _median(updates, key)
    if low:
        result["low_resolution"] = {
            "resolution": LOW_RESOLUTION,
            "canvas_drawing_buffer_px": low[-1]["canvas_drawing_buffer_px"],
            **{
                key: _median(low, key)
                for key in (
                    "updates_shown_per_s",
                    "updates_received_per_s",
                    "frames_drawn_per_s",
                    "browser_cpu_s_per_frame",
                )
            },
        }
    if starts:
        for key in (
            "first_frame_s",
            "url_s",
            "page_loaded_s",
            "websocket_open_s",
            "first_message_s",
            "screenshot_confirmed_s",
            "first_frame_triangles",
            "command_cpu_s_to_url",
            "command_cpu_s_to_first_frame",
            "browser_cpu_s_to_first_frame",
            "idle_cpu_percent",
        ):
            result[key] = _median(starts, key)
    result.update(mirror)
    result["targets"] = {
        "updates_per_s_min": TARGET_UPDATES,
        "low_resolution_updates_per_s_min": TARGET_UPDATES,
        "mirror_plc_writes": 0,
        "first_frame_s_max": TARGET_FIRST_FRAME_S,
        "idle_cpu_percent_max": TARGET_IDLE_CPU,
    }
    checks = []
    if updates:
        checks.append(result["updates_shown_per_s"] >= TARGET_UPDATES)
    if low:
        checks.append(result["low_resolution"]["updates_shown_per_s"] >= TARGET_UPDATES)
    if starts:
        checks += [result["first_frame_s"] <= TARGET_FIRST_FRAME_S, result["idle_cpu_percent"] < TARGET_IDLE_CPU]
    if mirror:
        checks += [result["mirror_updates_per_s"] >= TARGET_UPDATES, result["mirror_plc_writes"] == 0]
    result["meets_targets"] = bool(all(checks))
    result = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in result.items()}
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        r = result
        if updates:
            print(
                f"{r['movers']} movers, {r['magbots']} MagBots: {r['updates_shown_per_s']:.1f} scene updates/s shown "
                f"by the browser (offered {RATE:.0f}/s, received {r['updates_received_per_s']:.1f}/s, "
                f"{r['frames_drawn_per_s']:.1f} frames/s drawn, {r['browser_cpu_s_per_frame']:.4f} browser CPU-s a "
                f"frame, {r['draw_calls_per_frame']:.1f} draw calls, {r['triangles_per_frame']:.0f} triangles; canvas "
                f"{r['canvas_drawing_buffer_px']} px)"
            )
        if low:
            lr = r["low_resolution"]
            print(
                f"at --resolution {LOW_RESOLUTION:g} (canvas {lr['canvas_drawing_buffer_px']} px): "
                f"{lr['updates_shown_per_s']:.1f} updates/s shown, "
                f"{lr['browser_cpu_s_per_frame']:.4f} browser CPU-s a frame"
            )
        if starts:
            print(
                f"first frame {r['first_frame_s']:.2f} s after the command (URL at {r['url_s']:.2f} s); idle server "
                f"{r['idle_cpu_percent']:.2f} % of a core"
            )
        if mirror:
            print(f"machine mirror {r['mirror_updates_per_s']:.1f} updates/s with {r['mirror_plc_writes']} PLC writes")
        print(f"load average {r['load_average_1min']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
