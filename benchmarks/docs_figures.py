"""The benchmark figures the docs quote, written from the benchmarks' own ``--json`` output, never by hand.

A figure in docs/ that a benchmark measures sits in a marked region, ``<!-- bench:NAME -->...<!-- /bench -->``
(inline or over several lines). This script runs the benchmark behind each region with ``--json``, stores what it
printed with the machine and the date in ``benchmarks/results/NAME.json``, and rewrites the regions from the stored
results:

    python benchmarks/docs_figures.py              # run the benchmarks, store their results, rewrite the docs
    python benchmarks/docs_figures.py --only kinematics
    python benchmarks/docs_figures.py --render     # rewrite the docs from the stored results only
    python benchmarks/docs_figures.py --check      # exit 1 if a region is not what its stored result gives

``tests/test_docs_figures.py`` runs the check, so a hand-edited figure, a region without a result or a result
without its region fails the tests. The figures are this machine's on that date (load average included):
rerun the script where you want them to hold.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
REGION = re.compile(r"<!-- bench:(?P<name>[a-z0-9_-]+) -->(?P<body>.*?)<!-- /bench -->", re.DOTALL)


def _machine(meta: dict[str, Any]) -> str:
    return (
        f"`benchmarks/{meta['benchmark']}` on {meta['cpus']} CPUs ({meta['processor']}), load average "
        f"{meta['load_average']:.1f}, {meta['date']}"
    )


def _kinematics(data: dict[str, Any], meta: dict[str, Any]) -> str:
    return (
        f"about {data['ik_scalar_us']:.1f} us (inverse) and {data['fk_scalar_us']:.1f} us (forward) per call; "
        f"batched, {data['ik_batch_poses_per_s'] / 1e6:.1f} and {data['fk_batch_poses_per_s'] / 1e6:.1f} million "
        f"poses per second ({_machine(meta)})"
    )


def _envs(data: dict[str, Any], meta: dict[str, Any]) -> str:
    rows = [
        ("PlatformReach-v0", "reach_steps_per_s"),
        ("PayloadTransport-v0", "transport_steps_per_s"),
        ("parallel env, 2 MagBots (one step advances both)", "parallel_2_magbots_steps_per_s"),
    ]
    lines = ["| environment | steps/s | ms per step |", "|---|---|---|"]
    lines += [f"| {label} | {data[key]:.0f} | {1e3 / data[key]:.2f} |" for label, key in rows]
    reset = data["reset_ms"]
    split = (
        f"A reach step splits into {data['reach_simulation_us_per_step']:.0f} us inside the Simulation (10 x "
        f"`set_platform_target` + `step`) and {data['reach_adapter_us_per_step']:.0f} us in the adapter (action, "
        f"workspace check, observation, reward, info). Resets: {reset['home']:.1f} ms from the settled home "
        f"snapshot, {reset['start_pose']:.0f} ms when settling at a start pose, {reset['make']:.0f} ms to construct."
    )
    verdict = "met" if data["meets_target"] else "NOT met"
    target = f"The project's target (>= {data['target_steps_per_s']} steps/s for one environment) is {verdict} here."
    return "\n\n" + "\n".join(lines) + f"\n\n{split} {target} ({_machine(meta)})\n\n"


FIGURES: dict[str, tuple[str, list[str], Callable[[dict[str, Any], dict[str, Any]], str]]] = {
    "kinematics": ("bench_kinematics.py", ["--json"], _kinematics),
    "envs": ("bench_envs.py", ["--json", "--steps", "500"], _envs),
}
"""Region name -> (benchmark, its arguments, how its JSON is written into the docs)."""


def measure(name: str) -> dict[str, Any]:
    script, args, _ = FIGURES[name]
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), *args], capture_output=True, text=True, check=True
    )
    meta = {
        "benchmark": script,
        "arguments": args,
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "load_average": os.getloadavg()[0],
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
    }
    return {"meta": meta, "result": json.loads(done.stdout)}


def stored(name: str) -> dict[str, Any] | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def rendered(text: str) -> tuple[str, list[str]]:
    """``text`` with every region written from its stored result, and the problems found."""
    problems: list[str] = []

    def fill(match: re.Match[str]) -> str:
        name = match.group("name")
        if name not in FIGURES:
            problems.append(f"unknown figure {name!r} (known: {', '.join(FIGURES)})")
            return match.group(0)
        saved = stored(name)
        if saved is None:
            problems.append(f"no stored result for {name!r}: run python benchmarks/docs_figures.py --only {name}")
            return match.group(0)
        body = FIGURES[name][2](saved["result"], saved["meta"])
        return f"<!-- bench:{name} -->{body}<!-- /bench -->"

    return REGION.sub(fill, text), problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", action="append", choices=sorted(FIGURES), help="measure only this figure")
    parser.add_argument("--render", action="store_true", help="do not measure; rewrite from the stored results")
    parser.add_argument("--check", action="store_true", help="exit 1 if the docs differ from the stored results")
    args = parser.parse_args(argv)
    if not (args.render or args.check):
        RESULTS.mkdir(parents=True, exist_ok=True)
        for name in args.only or sorted(FIGURES):
            print(f"measuring {name} ...", file=sys.stderr)
            (RESULTS / f"{name}.json").write_text(json.dumps(measure(name), indent=2) + "\n", encoding="utf-8")
    stale: list[str] = []
    for page in pages():
        text = page.read_text(encoding="utf-8")
        new, problems = rendered(text)
        stale += [f"{page.relative_to(ROOT)}: {p}" for p in problems]
        if new != text:
            if args.check:
                stale.append(f"{page.relative_to(ROOT)}: a figure differs from its stored result (edited by hand?)")
            else:
                page.write_text(new, encoding="utf-8")
                print(f"wrote {page.relative_to(ROOT)}", file=sys.stderr)
    for problem in stale:
        print(problem, file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
