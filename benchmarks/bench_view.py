"""The browser viewer's speed, measured in the system's headless Chromium (``magbot6d view``).

Three figures (issue 15's targets):

* **scene updates/s** with 16 movers and 2 MagBots: a cell of 16 movers, two of the pairs carrying a MagBot, all
  moving every update (movers on circles, the MagBots' platforms on their IK). The server offers 60 states a
  second (what the live modes send at most) for ``--seconds``. The browser counts the websocket frames the page
  receives (playwright's ``framereceived``, viser's socket lives in a web worker) and the frames it draws
  (``requestAnimationFrame`` in the page). Each drawn frame shows the newest state received, so the page shows
  new states at the lesser of the two rates: ``updates_shown_per_s``, the figure (software WebGL here, no GPU).
  The frames drawn with nothing changing are given beside it. Target >= 30/s.
* **first frame latency**: from starting the command ``magbot6d view --port 0`` (a fresh process) until the
  already open browser shows the scene (a screenshot of the canvas that is not blank and shows the MagBot's
  blue). Target <= 3 s. The time until the URL is printed is given beside it.
* **machine mirror**: ``view --backend ads`` against the PLC emulator over ADS: scene updates/s the read-only
  mirror pushes (server side) and the number of PLC writes it made (must be 0). Target >= 30/s.
* **estimates for an idle 2-core machine**: this machine is shared, so beside each wall-clock figure the
  benchmark gives the CPU seconds behind it and an estimate from them (``*_on_2_free_cores_estimate``): frames
  a second from the browser's CPU per drawn frame (its busiest process alone, and all of them over two cores),
  and the first frame from the command's CPU time to its URL (one thread) plus the page's load over two cores.
  ``meets_targets`` judges the measured figures only.
* **server idle CPU**: the command's process CPU time over ``--idle`` seconds with a browser connected and
  nobody touching it, in % of one core. Target < 5 %.

    python benchmarks/bench_view.py            # readable lines with units
    python benchmarks/bench_view.py --json     # one JSON object on stdout, progress on stderr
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
from magbot6d.view.browser import Browser, missing
from magbot6d.view.viewer import Viewer

PLANT = Plant(tiles=TileLayout(6, 4), name="bench 6 x 4")
"""Room for 16 movers and 2 MagBots: 6 x 4 tiles of 240 mm (1.44 m x 0.96 m)."""
TARGET_UPDATES, TARGET_FIRST_FRAME_S, TARGET_IDLE_CPU = 30.0, 3.0, 5.0

_COUNTER_JS = """
() => {
  window.__frames = 0;
  const tick = () => { window.__frames++; requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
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


def bench_updates(browser: Browser, seconds: float) -> dict[str, Any]:
    """Scene updates/s received by the page, and frames it drew, with 16 movers and 2 MagBots moving."""
    cell = Cell(PLANT, movers=16, magbots=((0, 1), (2, 3)), name=PLANT.name)
    viewer = Viewer(cell, port=0)
    received = [0]
    try:
        page = browser.context.new_page()
        page.on(
            "websocket", lambda ws: ws.on("framereceived", lambda _payload: received.__setitem__(0, received[0] + 1))
        )
        page.goto(viewer.url)
        viewer.wait_for_client(60.0)
        page.locator("canvas").first.wait_for(timeout=60000)
        page.wait_for_timeout(1500)  # the initial scene is in
        page.evaluate(_COUNTER_JS)
        states = _states(cell, 240)
        stop = threading.Event()
        sent = [0]

        def push() -> None:
            i = 0
            next_t = time.monotonic()
            while not stop.is_set():
                movers, platforms = states[i % len(states)]
                viewer.show(movers, platforms)
                sent[0] += 1
                i += 1
                next_t += 1.0 / RATE
                stop.wait(max(0.0, next_t - time.monotonic()))

        page.wait_for_timeout(200)
        idle0, ti0 = page.evaluate("window.__frames"), time.monotonic()
        page.wait_for_timeout(2000)  # frames the page draws with nothing changing
        idle1, ti1 = page.evaluate("window.__frames"), time.monotonic()
        frames0, received0, t0 = page.evaluate("window.__frames"), received[0], time.monotonic()
        cpu0, server0 = browser.cpu_seconds(), time.process_time()
        sender = threading.Thread(target=push, daemon=True)
        sender.start()
        page.wait_for_timeout(int(seconds * 1000))
        frames1, received1, t1 = page.evaluate("window.__frames"), received[0], time.monotonic()
        cpu1, server1 = browser.cpu_seconds(), time.process_time()
        stop.set()
        sender.join()
        page.close()
    finally:
        viewer.stop()
    wall = t1 - t0
    drawn = max(1, frames1 - frames0)
    total = sum(v for k, v in cpu1.items() if k != "renderer_max") - sum(
        v for k, v in cpu0.items() if k != "renderer_max"
    )
    # The page's busiest process (its renderer: JS and three.js) and all of the browser's processes together,
    # in CPU seconds per drawn frame. On two cores nobody else uses, the browser could draw at most
    # min(1 / busiest, 2 / total) frames a second: an estimate from CPU time, beside the figure measured here.
    busiest = (
        max(
            cpu1.get("renderer_max", 0.0) - cpu0.get("renderer_max", 0.0),
            cpu1.get("gpu-process", 0.0) - cpu0.get("gpu-process", 0.0),
        )
        / drawn
    )
    per_frame = total / drawn
    free_cores = min(1.0 / busiest if busiest > 0 else math.inf, 2.0 / per_frame if per_frame > 0 else math.inf)
    return {
        "movers": cell.movers,
        "magbots": cell.magbot_count,
        "bodies_moving": sum(b.moving for b in viewer.scene.bodies),
        "seconds": wall,
        "updates_sent_per_s": sent[0] / wall,
        "updates_received_per_s": (received1 - received0) / wall,
        "frames_drawn_per_s": (frames1 - frames0) / wall,
        "frames_drawn_idle_per_s": (idle1 - idle0) / (ti1 - ti0),
        # every drawn frame shows the newest state received, so the page shows new states at the lesser rate
        "updates_shown_per_s": min(received1 - received0, frames1 - frames0) / wall,
        "browser_cpu_s_per_frame": per_frame,
        "browser_busiest_process_cpu_s_per_frame": busiest,
        "updates_shown_per_s_on_2_free_cores_estimate": min(free_cores, (received1 - received0) / wall),
        "server_cpu_percent_updating": 100.0 * (server1 - server0) / wall,
        "browser_cpu_s_by_process": {k: cpu1.get(k, 0.0) - cpu0.get(k, 0.0) for k in cpu1},
    }


def bench_first_frame(browser: Browser, idle_s: float) -> dict[str, Any]:
    """Seconds from the command's start to the URL and to the first frame; the server's idle CPU."""
    command = [sys.executable, "-c", "from magbot6d.cli import main; main()", "view", "--port", "0"]
    page = browser.context.new_page()
    t0 = time.monotonic()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        url = proc.stdout.readline().strip()
        t_url = time.monotonic() - t0
        cpu_url = _cpu_seconds(proc.pid)
        browser0 = browser.cpu_seconds()
        page.goto(url)
        while True:
            try:
                if _is_scene(_screenshot(page)):
                    break
            except Exception:  # the canvas is not there yet
                pass
            if time.monotonic() - t0 > 120.0:
                raise RuntimeError("no first frame within 120 s")
        t_frame = time.monotonic() - t0
        cpu_frame = _cpu_seconds(proc.pid)
        browser1 = browser.cpu_seconds()
        page.wait_for_timeout(1000)
        cpu0, w0 = _cpu_seconds(proc.pid), time.monotonic()
        page.wait_for_timeout(int(idle_s * 1000))
        cpu1, w1 = _cpu_seconds(proc.pid), time.monotonic()
    finally:
        page.close()
        proc.terminate()
        proc.wait(timeout=30)
    page_cpu = sum(v for k, v in browser1.items() if k != "renderer_max") - sum(
        v for k, v in browser0.items() if k != "renderer_max"
    )
    return {
        "url_s": t_url,
        "first_frame_s": t_frame,
        "idle_cpu_percent": 100.0 * (cpu1 - cpu0) / (w1 - w0),
        "command_cpu_s_to_url": cpu_url,
        "command_cpu_s_to_first_frame": cpu_frame,
        "browser_cpu_s_to_first_frame": page_cpu,
        # the command's start is one thread (imports, the scene); the page then loads on up to two cores
        "first_frame_s_on_2_free_cores_estimate": cpu_url + max(cpu_frame - cpu_url, 0.5 * page_cpu),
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--seconds", type=float, default=5.0, help="length of one update measurement, s")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each measurement (medians)")
    parser.add_argument("--idle", type=float, default=5.0, help="idle CPU measurement, s")
    args = parser.parse_args(argv)
    if not (args.seconds > 0 and args.idle > 0 and args.repeats >= 1):
        print("error: --seconds and --idle must be > 0 and --repeats >= 1", file=sys.stderr)
        return 2
    absent = missing()
    if absent is not None:
        print(f"error: bench_view needs {absent}", file=sys.stderr)
        return 2
    browser = Browser()
    try:
        updates, starts = [], []
        for r in range(args.repeats):
            _log(f"updates, run {r + 1}/{args.repeats} ...")
            updates.append(bench_updates(browser, args.seconds))
            u = updates[-1]
            _log(
                f"  {u['updates_shown_per_s']:.1f} updates/s shown, {u['updates_received_per_s']:.1f}/s received, "
                f"{u['frames_drawn_per_s']:.1f} frames/s drawn ({u['frames_drawn_idle_per_s']:.1f} idle)"
            )
            _log(f"first frame and idle CPU, run {r + 1}/{args.repeats} ...")
            starts.append(bench_first_frame(browser, args.idle))
            _log(f"  first frame {starts[-1]['first_frame_s']:.2f} s, idle {starts[-1]['idle_cpu_percent']:.2f} %")
        _log("machine mirror (PLC emulator) ...")
        mirror = bench_mirror(args.seconds)
        _log(f"  {mirror['mirror_updates_per_s']:.1f} updates/s, {mirror['mirror_plc_writes']} PLC writes")
    finally:
        browser.close()

    def median(rows: list[dict[str, Any]], key: str) -> float:
        return float(statistics.median(row[key] for row in rows))

    result = {
        "benchmark": "view",
        "browser": "system chromium, headless, software WebGL",
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "movers": updates[0]["movers"],
        "magbots": updates[0]["magbots"],
        "bodies_moving": updates[0]["bodies_moving"],
        "repeats": args.repeats,
        "updates_offered_per_s": RATE,
        "updates_shown_per_s": median(updates, "updates_shown_per_s"),
        "updates_shown_per_s_on_2_free_cores_estimate": median(updates, "updates_shown_per_s_on_2_free_cores_estimate"),
        "browser_cpu_s_per_frame": median(updates, "browser_cpu_s_per_frame"),
        "browser_busiest_process_cpu_s_per_frame": median(updates, "browser_busiest_process_cpu_s_per_frame"),
        "server_cpu_percent_updating": median(updates, "server_cpu_percent_updating"),
        "updates_received_per_s": median(updates, "updates_received_per_s"),
        "frames_drawn_idle_per_s": median(updates, "frames_drawn_idle_per_s"),
        "updates_sent_per_s": median(updates, "updates_sent_per_s"),
        "frames_drawn_per_s": median(updates, "frames_drawn_per_s"),
        "mirror_updates_per_s": mirror["mirror_updates_per_s"],
        "mirror_plc_writes": mirror["mirror_plc_writes"],
        "first_frame_s": median(starts, "first_frame_s"),
        "first_frame_s_on_2_free_cores_estimate": median(starts, "first_frame_s_on_2_free_cores_estimate"),
        "command_cpu_s_to_url": median(starts, "command_cpu_s_to_url"),
        "command_cpu_s_to_first_frame": median(starts, "command_cpu_s_to_first_frame"),
        "browser_cpu_s_to_first_frame": median(starts, "browser_cpu_s_to_first_frame"),
        "url_printed_s": median(starts, "url_s"),
        "idle_cpu_percent": median(starts, "idle_cpu_percent"),
        "targets": {
            "updates_per_s_min": TARGET_UPDATES,
            "mirror_plc_writes": 0,
            "first_frame_s_max": TARGET_FIRST_FRAME_S,
            "idle_cpu_percent_max": TARGET_IDLE_CPU,
        },
    }
    result["meets_targets"] = bool(
        result["updates_shown_per_s"] >= TARGET_UPDATES
        and result["first_frame_s"] <= TARGET_FIRST_FRAME_S
        and result["idle_cpu_percent"] < TARGET_IDLE_CPU
        and result["mirror_updates_per_s"] >= TARGET_UPDATES
        and result["mirror_plc_writes"] == 0
    )
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        r = result
        print(
            f"{r['movers']} movers, {r['magbots']} MagBots: {r['updates_shown_per_s']:.1f} scene updates/s shown "
            f"by the browser (offered {RATE:.0f}/s, sent {r['updates_sent_per_s']:.1f}/s, received "
            f"{r['updates_received_per_s']:.1f}/s, {r['frames_drawn_per_s']:.1f} frames/s drawn); first frame "
            f"{r['first_frame_s']:.2f} s after the command (URL at {r['url_printed_s']:.2f} s); idle server "
            f"{r['idle_cpu_percent']:.2f} % of a core; machine mirror {r['mirror_updates_per_s']:.1f} updates/s with "
            f"{r['mirror_plc_writes']} PLC writes; load average {r['load_average_1min']:.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
