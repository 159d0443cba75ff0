"""The measured figures the docs quote, written from the benchmarks' and studies' own ``--json`` output, never by hand.

A figure in docs/ that a command measures sits in a marked region, ``<!-- bench:NAME -->...<!-- /bench -->``
(inline or over several lines). A *source* (:data:`SOURCES`) is one command with ``--json`` (a benchmark script
or ``magbot6d ...``); this script runs it and stores what it printed in ``benchmarks/results/SOURCE.json`` with
the command, the machine, the 1-minute load average at its start and end (other jobs on a shared machine slow
every timing), its wall time, the package versions and the date. A *region* (:data:`REGIONS`) is written from one
or more stored sources by a function of ``docs_figures_*.py`` and carries that stamp:

    python benchmarks/docs_figures.py              # run every source (long: the docking studies take many minutes)
    python benchmarks/docs_figures.py --only tracking --only tracking_no_ff
    python benchmarks/docs_figures.py --only docking --no-render   # measure and store, leave the docs
    python benchmarks/docs_figures.py --render     # rewrite the docs from the stored results only
    python benchmarks/docs_figures.py --check      # exit 1 if a region is not what its stored results give

``tests/test_docs_figures.py`` runs the check (never a benchmark), so a hand-edited figure, a malformed region, a
region without its results or a result without its region fails the tests. The figures are this machine's on
that date under that load: rerun the script where you want them to hold.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the renderers beside this script

import docs_figures_docking as docking
import docs_figures_motion as motion
import docs_figures_sim as simulation
from docs_figures_stamp import Results, stamp
from magbot6d.files import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
REGION = re.compile(r"<!-- bench:(?P<name>[a-z0-9_-]+) -->(?P<body>.*?)<!-- /bench -->", re.DOTALL)


def _kinematics(results: Results) -> str:
    data = results["kinematics"]["result"]
    return (
        f"about {data['ik_scalar_us']:.1f} us (inverse) and {data['fk_scalar_us']:.1f} us (forward) per call; "
        f"batched, {data['ik_batch_poses_per_s'] / 1e6:.1f} and {data['fk_batch_poses_per_s'] / 1e6:.1f} million "
        f"poses per second ({stamp(results['kinematics'])})"
    )


def _envs(results: Results) -> str:
    data = results["envs"]["result"]
    rows = [
        ("PlatformReach-v0", "reach_steps_per_s"),
        ("PayloadTransport-v0", "transport_steps_per_s"),
        ("parallel env, 2 MagBots (one step advances both)", "parallel_2_magbots_steps_per_s"),
    ]
    lines = ["| environment | steps/s | ms per step |", "|---|---|---|"]
    lines += [f"| {label} | {data[key]:.0f} | {1e3 / data[key]:.2f} |" for label, key in rows]
    reset = data["reset_ms"]
    split = (
        f"A reach step splits into {data['reach_simulation_us_per_step']:.0f} us in the simulation backend (its 10 "
        f"setpoint rows, the physics included), {data['reach_guard_us_per_step']:.0f} us in the guard, "
        f"{data['reach_filter_us_per_step']:.0f} us in the setpoint filter and {data['reach_adapter_us_per_step']:.0f} "
        f"us in the adapter (action, workspace check, plan, observation, reward, info). "
        f"Resets: {reset['home']:.1f} ms from the settled home "
        f"snapshot, {reset['start_pose']:.0f} ms when settling at a start pose, {reset['make']:.0f} ms to construct."
    )
    verdict = "met" if data["meets_target"] else "NOT met"
    target = f"The project's target (>= {data['target_steps_per_s']} steps/s for one environment) is {verdict} here."
    return "\n\n" + "\n".join(lines) + f"\n\n{split} {target} ({stamp(results['envs'])})\n\n"


GUARDED = ("docking_misplacement_guarded",)
"""The guarded misplacement sweep (about an hour of CPU on the loaded development machine: see its stamp)."""

SOURCES: dict[str, tuple[str, ...]] = {
    "kinematics": ("benchmarks/bench_kinematics.py", "--json"),
    "envs": ("benchmarks/bench_envs.py", "--json", "--steps", "500"),
    "ads": ("benchmarks/bench_ads.py", "--json"),
    "sim": ("benchmarks/bench_sim.py", "--json"),
    "scale_envs": ("benchmarks/bench_scale.py", "--json", "--docking-trials", "0", "--no-ray"),
    "tracking": ("benchmarks/bench_tracking.py", "--json"),
    "tracking_no_ff": ("benchmarks/bench_tracking.py", "--json", "--no-wrench-feedforward", "--no-study"),
    "docking": ("magbot6d", "experiment", "docking", "--json", "--quiet", "--out", "{tmp}/docking"),
    "docking_ads": ("benchmarks/bench_docking_ads.py", "--json"),
    "docking_misplacement_planned": ("benchmarks/bench_docking_misplacement.py", "--json"),
    "docking_misplacement_guarded": ("benchmarks/bench_docking_misplacement.py", "--json", "--insertion", "guarded"),
    "docking_felt_extremes": (
        "benchmarks/bench_docking_misplacement.py",
        "--json",
        "--insertion",
        "guarded",
        "--points",
        "extremes",
    ),
    "docking_felt_grid": (
        "benchmarks/bench_docking_misplacement.py",
        "--json",
        "--insertion",
        "guarded",
        "--points",
        "grid",
    ),
    "docking_felt_ten": (  # two hours of one core: measured as --part K/14 side by side, merged
        "benchmarks/bench_docking_misplacement.py",
        "--json",
        "--insertion",
        "guarded",
        "--points",
        "extremes",
        "--trials",
        "10",
        "--noise",
    ),
    "calibrate_station_a": ("magbot6d", "calibrate", "station", "--station-error=2,-1.5,0.6", "--json"),
    "calibrate_station_b": ("magbot6d", "calibrate", "station", "--station-error=1.5,2,-0.8", "--json"),
    "application": ("magbot6d", "experiment", "application", "--json", "--quiet", "--out", "{tmp}/application"),
    "reconfiguration": ("magbot6d", "experiment", "reconfiguration", "--json", "--out", "{tmp}/reconfiguration"),
}
"""Source name -> the command whose ``--json`` output it stores: a script of this repository (run with this
Python) or ``magbot6d`` (the CLI); ``{tmp}`` is a scratch folder removed afterwards."""


REGIONS: dict[str, tuple[tuple[str, ...], Callable[[Results], str]]] = {
    "kinematics": (("kinematics",), _kinematics),
    "envs": (("envs",), _envs),
    "tracking_multi_axis": (("tracking", "tracking_no_ff"), motion.tracking_multi_axis),
    "tracking_sweeps": (("tracking", "tracking_no_ff"), motion.tracking_sweeps),
    "tracking_lateral": (("tracking",), motion.tracking_lateral),
    "ads_latency": (("ads",), motion.ads_latency),
    "ads_encoding": (("ads",), motion.ads_encoding),
    "scaling": (("sim", "scale_envs"), simulation.scaling),
    "simulation_speed": (("sim",), simulation.simulation_speed),
    "docking_times": (("docking", "application", "reconfiguration", "calibrate_station_a"), docking.docking_times),
    "docking_nominal": (("docking",), docking.docking_nominal),
    "docking_sweep": (("docking",), docking.docking_sweep),
    "docking_ads": (("docking_ads",), docking.docking_ads),
    "application": (("application",), docking.application),
    "reconfiguration": (("reconfiguration",), docking.reconfiguration),
    "docking_misplacement": (("docking_misplacement_planned", *GUARDED), docking.misplacement),
    "docking_felt": (GUARDED, docking.felt),
    "docking_felt_extremes": (("docking_felt_extremes",), docking.felt_extremes),
    "docking_felt_grid": (("docking_felt_grid",), docking.felt_grid),
    "docking_felt_ten": (("docking_felt_ten",), docking.felt_ten),
    "calibration": (("calibrate_station_a", "calibrate_station_b"), docking.calibration),
}
"""Region name -> (the sources it is written from, how)."""


def command_line(name: str) -> str:
    """The command behind a source, as a user types it."""
    argv = [a.replace("{tmp}/", "") if a.startswith("{tmp}/") else a for a in SOURCES[name]]
    if argv[0].endswith(".py"):
        argv.insert(0, "python")
    return " ".join(argv)


def _argv(name: str, tmp: str) -> list[str]:
    first, *rest = (a.replace("{tmp}", tmp) for a in SOURCES[name])
    if first == "magbot6d":
        return [
            sys.executable,
            "-c",
            "import sys; from magbot6d.cli import main; sys.argv[0] = 'magbot6d'; main()",
            *rest,
        ]
    return [sys.executable, str(ROOT / first), *rest]


def _commit() -> str | None:
    """The code the figures came from: the checkout's commit, ``+changes`` when files differ from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    if head.returncode != 0:
        return None
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=ROOT, capture_output=True, text=True)
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def measure(name: str) -> dict[str, Any]:
    """Run a source's command; its JSON with the machine, the date and the load it ran under."""
    load_start = os.getloadavg()[0]
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="docs-figures-") as tmp:
        done = subprocess.run(_argv(name, tmp), capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"error: {command_line(name)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    meta = {
        "command": command_line(name),
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "load_average": load_start,
        "load_average_end": os.getloadavg()[0],
        "wall_s": time.perf_counter() - started,
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
        "packages": {name: _version(name) for name in ("mujoco", "numpy", "pyads")},
        "commit": _commit(),
    }
    return {"meta": meta, "result": json.loads(done.stdout)}


def stored(name: str) -> dict[str, Any] | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def rendered(text: str) -> tuple[str, list[str]]:
    """``text`` with every region written from its stored results, and the problems found."""
    problems: list[str] = []

    def fill(match: re.Match[str]) -> str:
        name = match.group("name")
        if name not in REGIONS:
            problems.append(f"unknown figure {name!r} (known: {', '.join(REGIONS)})")
            return match.group(0)
        sources, write = REGIONS[name]
        results: Results = {}
        for source in sources:
            saved = stored(source)
            if saved is None:
                problems.append(f"no stored result {source!r}: run python benchmarks/docs_figures.py --only {source}")
                return match.group(0)
            results[source] = saved
        return f"<!-- bench:{name} -->{write(results)}<!-- /bench -->"

    new = REGION.sub(fill, text)
    prose = re.sub(r"`[^`\n]*`", "", text)  # a marker quoted in inline code is prose about regions, not one
    opened, closed = prose.count("<!-- bench:"), prose.count("<!-- /bench -->")
    matched = len(REGION.findall(prose))
    if opened != matched or closed != matched:
        problems.append(
            f"{opened} region openings and {closed} closings, but {matched} well-formed regions: every "
            "'<!-- bench:NAME -->' needs its own '<!-- /bench -->' (no nesting)"
        )
    return new, problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", action="append", choices=sorted(SOURCES), help="measure only this source")
    parser.add_argument("--render", action="store_true", help="do not measure; rewrite from the stored results")
    parser.add_argument("--no-render", action="store_true", help="measure and store only; leave the docs")
    parser.add_argument("--check", action="store_true", help="exit 1 if the docs differ from the stored results")
    args = parser.parse_args(argv)
    if not (args.render or args.check):
        RESULTS.mkdir(parents=True, exist_ok=True)
        for name in args.only or sorted(SOURCES):
            print(f"measuring {name} ...", file=sys.stderr)
            atomic_write_text(RESULTS / f"{name}.json", json.dumps(measure(name), indent=1, allow_nan=False) + "\n")
    if args.no_render:
        return 0
    stale: list[str] = []
    for page in pages():
        text = page.read_text(encoding="utf-8")
        new, problems = rendered(text)
        stale += [f"{page.relative_to(ROOT)}: {p}" for p in problems]
        if new != text:
            if args.check:
                stale.append(f"{page.relative_to(ROOT)}: a figure differs from its stored result (edited by hand?)")
            else:
                atomic_write_text(page, new)
                print(f"wrote {page.relative_to(ROOT)}", file=sys.stderr)
    for problem in stale:
        print(problem, file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
