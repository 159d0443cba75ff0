"""Docking over ADS: ``magbot6d experiment docking --backend ads`` against the PLC emulator with the simulated plant.

What docs/docking.md quotes for "On the PLC emulator": the emulator (``magbot6d plc-emulator --station ...``, its
own process, real time) serves the simulated MagBot with a docking station; the study connects over ADS on
127.0.0.1 as it would to a machine, with its verdicts from what a PLC reports (load transfer in the controllers'
z forces, following errors, stops). Two cases:

* ``nominal``: the emulated station stands where the study believes it (480, 600 mm, 0 deg), ``--trials 2``;
* ``station_off``: the emulated station stands 2 mm closer in x (478 mm) than the study believes; the study stops
  at its first failure.

    python benchmarks/bench_docking_ads.py [--json] [--trials N]

Runs alone (about a minute of real time per trial).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CLI = "import sys; from magbot6d.cli import main; sys.argv[0] = 'magbot6d'; main()"
BELIEVED = "480,600,0"


def _magbot6d(*args: str) -> list[str]:
    return [sys.executable, "-c", CLI, *args]


def docking_on_emulator(emulated_station: str, trials: int, out: Path) -> dict[str, Any]:
    """One emulator with its station at ``emulated_station``, one docking study against it; the study's JSON."""
    emulator = subprocess.Popen(
        _magbot6d("plc-emulator", "--station", emulated_station, "--json", "--seconds", "1800"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert emulator.stdout is not None
        line = emulator.stdout.readline()
        if not line:
            raise SystemExit(f"error: the emulator did not start: {emulator.stderr.read() if emulator.stderr else ''}")
        info = json.loads(line)
        started = time.perf_counter()
        done = subprocess.run(
            _magbot6d(
                "experiment", "docking", "--backend", "ads", "--plc", info["net_id"], "--ip", info["address"],
                "--station", BELIEVED, "--trials", str(trials), "--json", "--quiet", "--out", str(out),
            ),
            capture_output=True,
            text=True,
            check=False,
        )  # fmt: skip
        wall = time.perf_counter() - started
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)
    if not done.stdout.strip():  # exit 2 after its JSON is a study a failure stopped: measured, reported below
        raise SystemExit(f"error: experiment docking --backend ads exited {done.returncode}: {done.stderr[-1500:]}")
    return {
        "emulated_station": emulated_station,
        "believed_station": BELIEVED,
        "trials": trials,
        "exit_code": done.returncode,
        "wall_s": wall,
        "study": json.loads(done.stdout),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--trials", type=int, default=2, help="drop-offs and pick-ups at the nominal station")
    args = parser.parse_args(argv)
    if args.trials < 1:
        print("error: --trials must be at least 1", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="bench-docking-ads-") as tmp:
        print("docking on the emulator, station where believed ...", file=sys.stderr)
        nominal = docking_on_emulator(BELIEVED, args.trials, Path(tmp) / "nominal")
        print("docking on the emulator, station 2 mm off in x ...", file=sys.stderr)
        off = docking_on_emulator("478,600,0", 1, Path(tmp) / "off")
    result = {"benchmark": "bench_docking_ads", "nominal": nominal, "station_off": off}
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        for name, case in (("nominal", nominal), ("station 2 mm off", off)):
            study = case["study"]
            print(
                f"{name}: drop-off {study['drop_off']['success']}/{study['drop_off']['trials']}, "
                f"pick-up {study['pick_up']['success']}/{study['pick_up']['trials']}, {case['wall_s']:.0f} s"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
