"""ADS backend latency and throughput against the emulated PLC (pyads AdsTestServer on 127.0.0.1).

Measures, with the PLC emulator in its own process (so it does not share the client's interpreter):

* latency of one "buffer write plus state read" (``write_setpoints`` of a chunk, then ``read_states``), ms,
  median and p99, and of one bare status read;
* the largest setpoint rate that streams without an underrun: the emulated PLC's cycle is shortened step by step
  (1 ms = 1000 setpoints/s, 0.5 ms = 2000/s, ...) and a smooth move is streamed like ``motion.run`` does;
* the host cost of ``[ads] wrench_feedforward`` (the MagBot's load encoded into the acceleration setpoints): the
  dynamic load of a whole motion, computed once before it streams, and its conversion per written chunk (the part
  inside the streaming loop, which must stay far above the PLC's 1000 setpoints per second).

Loopback numbers: they bound the Python/ADS side only; on a real machine add the network and the TwinCAT router.

    python benchmarks/bench_ads.py [--json] [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import AdsConfig
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses, smooth_move_block
from magbot6d.errors import BackendError

START = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])


def _serve(config: AdsConfig, conn: Any, lifetime_s: float) -> None:
    emulator = PlcEmulator(config, initial_pose=mover_poses(START), lifetime_s=lifetime_s).start()
    conn.send((emulator.net_id, emulator.address))
    conn.poll(lifetime_s)  # any message, or the end of the lifetime, ends the emulator
    emulator.close()


class EmulatorProcess:
    """A PlcEmulator in a child process (spawned, so it shares nothing with this interpreter)."""

    def __init__(self, config: AdsConfig, lifetime_s: float = 60.0) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(config, child, lifetime_s), daemon=True)
        self._proc.start()
        if not self._conn.poll(30.0):
            self._proc.kill()
            raise RuntimeError("the emulator process did not start")
        self.net_id, self.address = self._conn.recv()

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self._conn.send("stop")
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.kill()

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _stats(samples: list[float]) -> dict[str, float]:
    ms = np.array(samples) * 1e3
    return {
        "median": round(float(np.median(ms)), 4),
        "p99": round(float(np.percentile(ms, 99)), 4),
        "mean": round(float(ms.mean()), 4),
        "count": len(samples),
    }


def latency(chunk: int, repeats: int, lead: int = 300) -> dict[str, Any]:
    """Time ``write_setpoints(chunk)`` + ``read_states()`` with the ring kept ``lead``-``2 lead`` setpoints ahead."""
    config = AdsConfig(buffer_size=1024, log_size=4096)
    with EmulatorProcess(config) as emu, AdsBackend(emu.net_id, emu.address, config=config) as backend:
        plan = smooth_move_block(START, np.array([0.05, 0, 0, 0, 0, 0]), (chunk * repeats + 4 * lead) * 1e-3)
        write_read: list[float] = []
        status: list[float] = []
        backend.write_setpoints(plan.slice(0, lead))
        sent = lead
        for _ in range(repeats):
            while backend.pending() > 2 * lead:  # keep pace with the 1 ms PLC (untimed)
                time.sleep(0.001)
            t0 = time.perf_counter()
            backend.write_setpoints(plan.slice(sent, sent + chunk))
            backend.read_states()
            t1 = time.perf_counter()
            backend.current_state()
            t2 = time.perf_counter()
            write_read.append(t1 - t0)
            status.append(t2 - t1)
            sent += chunk
            while backend.pending() < lead and sent + chunk <= len(plan):  # refill after a stall (untimed)
                backend.write_setpoints(plan.slice(sent, sent + chunk))
                sent += chunk
        backend.stop()
    return {"write_plus_read": _stats(write_read), "status_read": _stats(status), "setpoints_per_write": chunk}


def stream_trial(rate: float, duration: float, lookahead: int) -> dict[str, Any]:
    period = 1.0 / rate
    config = AdsConfig(cycle_time_ms=period * 1e3, buffer_size=1024, log_size=32768, watchdog_ms=500.0)
    n_total = int(rate * duration)
    plan = smooth_move_block(START, np.array([0.02, 0, 0, 0, 0, 0]), n_total * period, period)
    result: dict[str, Any] = {"rate_per_s": rate, "cycle_ms": round(period * 1e3, 4), "setpoints": len(plan)}
    with EmulatorProcess(config) as emu, AdsBackend(emu.net_id, emu.address, config=config) as backend:
        done = 0
        sent = 0
        t0 = time.perf_counter()
        try:
            while done < len(plan):
                room = lookahead - backend.pending()
                if room > 0 and sent < len(plan):
                    count = min(room, len(plan) - sent)
                    backend.write_setpoints(plan.slice(sent, sent + count))
                    sent += count
                done += len(backend.read_states())
                if time.perf_counter() - t0 > 10 * duration + 5:
                    raise BackendError("trial timed out")
            result.update(ok=True, underruns=backend.underruns)
        except BackendError as exc:
            result.update(ok=False, error=str(exc)[:160], executed=done)
        result["wall_s"] = round(time.perf_counter() - t0, 3)
    return result


def encoding_rate(repeats: int) -> dict[str, Any]:
    """Host cost of the acceleration-encoded feed-forward, split as the ADS backend splits it: the MagBot's dynamic
    load of a whole motion, once before streaming (``AdsBackend.prepare``, with the MuJoCo-free
    :class:`~magbot6d.mechanism.load.MagBotLoad` it uses; the simulation's MuJoCo model alongside where MuJoCo is
    installed), and its conversion into accelerations per written chunk (the run loop writes a few setpoints at a
    time)."""
    from magbot6d.mechanism.load import MagBotLoad
    from magbot6d.motion.feedforward import LoadModel, dynamic_load, wrench_as_acceleration
    from magbot6d.motion.motions import single_axis_sweep
    from magbot6d.motion.timing import MotionLimits

    block = single_axis_sweep("y", count=1, repeats=1, limits=MotionLimits.paper_single_axis()).to_setpoints()
    models: dict[str, LoadModel] = {"numpy": MagBotLoad()}
    try:
        from magbot6d.sim.dynamics import MagBotDynamics

        models["mujoco"] = MagBotDynamics.from_plant()
    except ImportError:  # pragma: no cover - without the sim extra
        pass
    kffa = (1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051)
    chunk = 5
    prepare_rates: dict[str, list[float]] = {name: [] for name in models}
    convert_rates = []
    wrench = np.zeros((len(block), 2, 6))
    for _ in range(repeats):
        for name, model in models.items():
            t = time.perf_counter()
            wrench = dynamic_load(block, model, kffa)
            prepare_rates[name].append(len(block) / (time.perf_counter() - t))
        wrench = dynamic_load(block, models["numpy"], kffa)
        t = time.perf_counter()
        for start in range(0, len(block), chunk):
            part = block.slice(start, start + chunk)
            wrench_as_acceleration(part, wrench[start : start + chunk], kffa)
        convert_rates.append(len(block) / (time.perf_counter() - t))
    mujoco_rate = statistics.median(prepare_rates["mujoco"]) if "mujoco" in models else None
    return {
        "prepare_setpoints_per_s": statistics.median(prepare_rates["numpy"]),
        "prepare_setpoints_per_s_mujoco_model": mujoco_rate,
        "convert_setpoints_per_s": statistics.median(convert_rates),
        "convert_chunk": chunk,
        "rows": len(block),
        "repeats": repeats,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and rates (smoke run)")
    parser.add_argument("--chunk", type=int, default=10, help="setpoints per write in the latency test")
    args = parser.parse_args(argv)
    repeats = 200 if args.quick else 1000
    rates = [1000.0, 4000.0, 16000.0] if args.quick else [1000.0, 2000.0, 4000.0, 8000.0, 16000.0, 32000.0, 64000.0]
    duration = 0.5 if args.quick else 1.0
    t0 = time.perf_counter()
    lat = latency(args.chunk, repeats)
    trials = []
    best = 0.0
    for rate in rates:
        trial = stream_trial(rate, duration, lookahead=1024)
        trials.append(trial)
        if not args.json:
            print(
                f"  stream {rate:>8.0f} setpoints/s: {'ok' if trial['ok'] else 'FAILED: ' + trial['error']}",
                file=sys.stderr,
            )
        if not trial["ok"]:
            break
        best = rate
    report = {
        "benchmark": "bench_ads",
        "transport": "AMS/ADS over TCP on 127.0.0.1: pyads 3.6.0 native AdsLib -> AdsTestServer + PlcEmulator "
        "(separate process)",
        "host": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "cpu_count": mp.cpu_count(),
            "load_average_1min": round(os.getloadavg()[0], 2),
        },
        "latency_ms": lat,
        "max_setpoint_rate_per_s": best,
        "wrench_feedforward_encoding": encoding_rate(3 if args.quick else 7),
        "max_setpoint_rate_note": "largest tried rate (doubling from 1000/s) that streamed a smooth move with "
        "a 1024-setpoint ring and no underrun; the next rate failed or was not tried",
        "trials": trials,
        "units": {
            "latency_ms": "ms",
            "max_setpoint_rate_per_s": "setpoints/s",
            "cycle_ms": "ms",
            "wrench_feedforward_encoding.prepare_setpoints_per_s": "setpoints/s (once per motion, before it runs)",
            "wrench_feedforward_encoding.prepare_setpoints_per_s_mujoco_model": "setpoints/s (the MuJoCo model, for "
            "comparison; null without MuJoCo)",
            "wrench_feedforward_encoding.convert_setpoints_per_s": "setpoints/s (per written chunk)",
        },
        "elapsed_s": round(time.perf_counter() - t0, 2),
    }
    if args.json:
        print(json.dumps(report))
    else:
        wr, st = lat["write_plus_read"], lat["status_read"]
        print(
            f"write {lat['setpoints_per_write']} setpoints + read states: median {wr['median']:.3f} ms, "
            f"p99 {wr['p99']:.3f} ms ({wr['count']} samples)"
        )
        print(f"status read:                      median {st['median']:.3f} ms, p99 {st['p99']:.3f} ms")
        print(f"largest setpoint rate without underrun: {best:.0f} setpoints/s (1 ms PLC cycle = 1000 setpoints/s)")
        enc = report["wrench_feedforward_encoding"]
        print(
            f"wrench feed-forward: prepare {enc['prepare_setpoints_per_s']:.0f} setpoints/s (once per motion), "
            f"convert {enc['convert_setpoints_per_s']:.0f} setpoints/s ({enc['convert_chunk']}-row chunks)"
        )
        if enc["prepare_setpoints_per_s_mujoco_model"] is not None:
            print(f"  (prepare with the MuJoCo model: {enc['prepare_setpoints_per_s_mujoco_model']:.0f} setpoints/s)")
        print(f"elapsed {statistics.fmean([report['elapsed_s']]):.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
