"""The demo: the paper's three multi-axis motions on the simulated plant, with their tracking accuracy.

:func:`run_demo` is what ``magbot6d demo`` (and ``make demo``) calls. For each motion (circle in x, y plus sine
in z; extending-radius helix; cosine in alpha plus sine in beta) it times the path to the movers' limits, runs
it closed loop on a MuJoCo simulation through :class:`~magbot6d.backends.sim.SimBackend` (XPlanar-like PID with
velocity and acceleration feed-forward, control parameter set 1 as in the paper), measures the mean absolute
error +- standard deviation between set and actual platform pose, prints the accuracy table next to the
paper's hardware figures, and writes ``report.md``, one set-versus-actual PNG per motion, ``metrics.json`` and
the raw records (``<motion>.npz``, see :class:`~magbot6d.motion.run.RunRecord`).
"""

from __future__ import annotations

import time
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, NotRequired, TypedDict

from magbot6d.experiments.runner import clean_json
from magbot6d.files import claim_out_dir, write_json
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.motions import MULTI_AXIS_MOTIONS, multi_axis_motion
from magbot6d.motion.run import ProgressCallback, RunRecord
from magbot6d.motion.trajectory import PlatformTrajectory

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.experiments.tracking import ErrorFigure, ErrorStats

MOTION_TITLES = {
    "circle_sine_z": "x,y-Circle + Sine in z",
    "helix": "Helix",
    "tilt_cos_sin": "Cosine in α + Sine in β",
}
"""Row labels as the paper's table prints them."""

HEADLINE = {"circle_sine_z": "position_norm_mm", "helix": "position_norm_mm", "tilt_cos_sin": "rotation_norm_deg"}
"""The one figure per motion compared with the paper's: 3D position error norm, or the norm over the angles."""


class DemoDetails(TypedDict):
    """How one motion of the demo ran: its timing, which figure is its headline, and its files."""

    duration_s: float
    samples: int
    headline: str
    """The key in the motion's errors compared with the paper (:data:`HEADLINE`)."""
    record: str
    plot: str


class DemoResult(TypedDict):
    """What :func:`run_demo` returns and ``magbot6d demo --json`` prints (``metrics.json``), mm and deg."""

    motions: dict[str, dict[str, ErrorStats]]
    """Per motion, :func:`~magbot6d.experiments.tracking.tracking_errors` (per axis and the two norms)."""
    details: dict[str, DemoDetails]
    paper: dict[str, ErrorFigure]
    plant: str
    seed: int
    param_set: int
    out_dir: str
    runtime_s: NotRequired[float]
    """Wall time of the whole demo, s (set once the report is written)."""


def demo_trajectories(plant: Plant = LAB_PLANT) -> dict[str, PlatformTrajectory]:
    """The three motions with the demo's (default) parameters."""
    return {name: multi_axis_motion(name, plant) for name in MULTI_AXIS_MOTIONS}


def run_demo(
    out_dir: Path | None = None,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    progress: bool = True,
    echo: bool = True,
    runs: Path = Path("runs"),
) -> DemoResult:
    """Run the demo and write its report; returns the metrics.

    Args:
        out_dir: directory to write into (created); None: ``<runs>/<UTC timestamp>/``.
        runs: parent folder of the timestamped run folders (used when ``out_dir`` is None).
        plant: the plant to simulate (default: the paper's lab).
        seed: simulation seed.
        progress: show a progress bar (on stderr).
        echo: print the accuracy table (on stdout); the CLI's ``--json`` turns it off.

    Returns:
        ``{"motions": {NAME: {AXIS: {"mae", "std", "max"}, "position_norm_mm": .., "rotation_norm_deg": ..}},
        "details": {NAME: {"duration_s", "samples", "headline", ...}}, "paper": {...}, "runtime_s": ..,
        "out_dir": ..}`` with NAME in :data:`~magbot6d.motion.motions.MULTI_AXIS_MOTIONS` and AXIS in
        :data:`~magbot6d.experiments.tracking.TRACKING_AXES` (mm, deg).
    """
    from magbot6d.experiments.tracking import PAPER_MULTI_AXIS, record_errors, run_simulated

    started = time.perf_counter()
    out = Path(runs) / datetime.now(UTC).strftime("%Y%m%d-%H%M%S") if out_dir is None else Path(out_dir)
    out = claim_out_dir(out)  # never into a folder that holds files already
    out.mkdir(parents=True, exist_ok=True)
    trajectories = demo_trajectories(plant)
    records: dict[str, RunRecord] = {}
    bar = _ProgressBar(trajectories) if progress else None
    try:
        for name, trajectory in trajectories.items():
            callback: ProgressCallback | None = bar.callback(name) if bar is not None else None
            records[name] = run_simulated(trajectory, plant=plant, seed=seed, progress=callback)
    finally:
        if bar is not None:
            bar.close()
    motions: dict[str, dict[str, ErrorStats]] = {}
    details: dict[str, DemoDetails] = {}
    for name, record in records.items():
        motions[name] = record_errors(record, name)
        traj = trajectories[name]
        details[name] = {
            "duration_s": traj.duration,
            "samples": len(traj),
            "headline": HEADLINE[name],
            "record": f"{name}.npz",
            "plot": f"{name}.png",
        }
    paper: dict[str, ErrorFigure] = {
        name: {"mae": m, "std": s, "unit": u} for name, (m, s, u) in PAPER_MULTI_AXIS.items()
    }
    result: DemoResult = {
        "motions": motions,
        "details": details,
        "paper": paper,
        "plant": plant.name,
        "seed": seed,
        "param_set": 1,
        "out_dir": str(out),
    }
    _write_outputs(out, records, result)
    result["runtime_s"] = time.perf_counter() - started
    write_json(out / "metrics.json", clean_json(result))
    if echo:
        print_accuracy_table(result)
    return result


def _write_outputs(out: Path, records: dict[str, RunRecord], result: DemoResult) -> None:
    from magbot6d.report import plot_set_vs_actual, write_markdown

    for name, record in records.items():
        record.save(out / f"{name}.npz")
        plot_set_vs_actual(record, out / f"{name}.png", title=f"{MOTION_TITLES[name]} (simulation)")
    write_markdown(out / "report.md", "magbot6d demo: multi-axis tracking in simulation", _sections(result))


def _sections(result: DemoResult) -> list[tuple[str, str]]:
    from magbot6d.report import mae_std, markdown_table

    motions, details, paper = result["motions"], result["details"], result["paper"]
    headline_rows = []
    for name, metrics in motions.items():
        key = details[name]["headline"]
        unit = key.rsplit("_", 1)[1]
        headline_rows.append(
            [
                MOTION_TITLES[name],
                f"{mae_std(metrics[key])} {unit}",
                f"{paper[name]['mae']:.5f} ± {paper[name]['std']:.5f} {paper[name]['unit']}",
            ]
        )
    axis_rows = []
    for name, metrics in motions.items():
        axis_rows.append(
            [MOTION_TITLES[name]]
            + [mae_std(metrics[k]) for k in ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")]
        )
    plots = "\n\n".join(f"### {MOTION_TITLES[n]}\n\n![{n}]({details[n]['plot']})" for n in motions)
    setup = (
        f"Plant `{result['plant']}` (4 x 3 tiles in the paper's lab), simulated in MuJoCo with the modelled XPlanar "
        f"PID, velocity and acceleration feed-forward, alpha/beta parameter set {result['param_set']}, seed "
        f"{result['seed']}, 1 ms cycle. Each motion is timed to the movers' limits (2 m/s, 10 m/s^2) and starts "
        "and ends at rest. Error: per-sample absolute difference between set and actual (simulated) platform "
        "pose; mean ± standard deviation over the motion's samples. The paper's figures were measured on "
        "hardware with VICON motion capture."
    )
    durations = ", ".join(f"{MOTION_TITLES[n]} {d['duration_s']:.1f} s" for n, d in details.items())
    return [
        ("Setup", setup + f"\n\nSimulated durations: {durations}."),
        ("Accuracy (paper's layout)", markdown_table(["Motion", "Simulation", "Paper (hardware)"], headline_rows)),
        ("Accuracy per axis (mm, deg)", markdown_table(["Motion", "x", "y", "z", "α", "β", "γ"], axis_rows)),
        ("Set vs actual", plots),
        ("Files", "`metrics.json` (all figures), `<motion>.npz` (every cycle; `magbot6d.motion.run.RunRecord.load`)."),
    ]


def print_accuracy_table(result: DemoResult) -> None:
    """Print the accuracy tables (paper's layout, mm and deg) to stdout."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    head = Table(title="Multi-axis positioning accuracy (mean abs. error ± std)")
    head.add_column("Motion")
    head.add_column("Simulation", justify="right")
    head.add_column("Paper, hardware", justify="right")
    for name, metrics in result["motions"].items():
        key = result["details"][name]["headline"]
        unit = key.rsplit("_", 1)[1]
        p = result["paper"][name]
        head.add_row(
            MOTION_TITLES[name],
            f"{metrics[key]['mae']:.4f} ± {metrics[key]['std']:.4f} {unit}",
            f"{p['mae']:.3f} ± {p['std']:.3f} {p['unit']}",
        )
    console.print(head)
    axes = Table(title="Simulation per axis: mean abs. error (x, y, z mm; α, β, γ deg)")
    axes.add_column("Motion")
    keys = ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")
    for label in ("x", "y", "z", "α", "β", "γ"):
        axes.add_column(label, justify="right")
    for name, metrics in result["motions"].items():
        axes.add_row(MOTION_TITLES[name], *(f"{metrics[k]['mae']:.4f}" for k in keys))
    console.print(axes)
    console.print(f"report: {result['out_dir']}/report.md")


class _ProgressBar:
    """A rich progress bar (stderr) with one task per motion, in simulated cycles."""

    def __init__(self, trajectories: dict[str, PlatformTrajectory]) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self._progress = Progress(
            TextColumn("{task.description:<28}"),
            BarColumn(),
            TextColumn("{task.percentage:>5.1f} %"),
            TimeElapsedColumn(),
            console=Console(stderr=True),
            transient=False,
        )
        self._tasks = {
            name: self._progress.add_task(f"{MOTION_TITLES[name]}", total=len(t)) for name, t in trajectories.items()
        }
        self._progress.start()

    def callback(self, name: str) -> ProgressCallback:
        task = self._tasks[name]

        def update(done: int, total: int) -> None:
            self._progress.update(task, completed=done, total=total)

        return update

    def close(self) -> None:
        self._progress.stop()
