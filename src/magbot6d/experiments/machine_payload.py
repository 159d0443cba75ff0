"""``experiment payload --backend ads``: the paper's payload placement study on a real machine.

Protocol (paper, "Mover Wrenches and Payload Placement"): the MagBot holds the set pose
:data:`~magbot6d.experiments.payload.PAPER_POSE`, reached by a guarded transfer
(:func:`~magbot6d.experiments.machine.run_in_sequence`). A person places the payload between the holds: first
the empty platform (the baseline), then each of the nine positions of the 3 x 3 grid
(:func:`~magbot6d.experiments.payload.grid_positions`). The library asks through a :data:`Placement` callback;
the CLI prompts on stderr and waits for Enter. Each hold lasts ``hold`` s; after its first ``settle`` s the
controllers' wrenches (``BackendState.mover_wrench``, what the PLC copies from the XPlanar driver's scope data)
are averaged into a :class:`~magbot6d.experiments.payload.WrenchSample`. Then as in the simulated study: Eq. 8's
Δ_F per position, the PCA of the nine (:func:`~magbot6d.experiments.payload.pca_of_deltas`), the components'
importance and where the payload's moment goes (``load_path``, from the samples less the baseline).

What this does not give: the position/mass estimator (it needs dozens of placements at random positions and
several masses; ``estimate`` is null), the control parameter set (configured in the XPlanar driver), and
anything about *why* the wrenches split as they do (no platform measurement on the ADS backend).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from magbot6d.backends.base import Backend
from magbot6d.errors import ConfigError
from magbot6d.experiments.payload import GRID_SPACING, PAPER_MASS, PAPER_POSE, WRENCH_COMPONENTS, WrenchSample
from magbot6d.geometry import LAB_PLANT, Plant

Placement = Callable[[str, tuple[float, float] | None], None]
"""Called before each hold: ``(label, (x, y) m on the platform)`` to place the payload there, or
``(BASELINE, None)`` for the empty platform; returns when it is in place."""

BASELINE = "empty"
"""Label of the empty-platform hold."""
HOLD_S = 3.0
"""Default hold per placement, s."""
SETTLE_S = 1.0
"""Default start of each hold left out of the means, s (the controllers settle after the placement)."""

NOBODY_TO_PLACE = (
    "a person must place the payload on the platform between the holds (ten times: empty, then nine grid "
    "positions) and press Enter each time; run `magbot6d experiment payload --backend ads ...` in a terminal at "
    "the machine (the input ended or is not interactive)"
)
ESTIMATE_NOTE = (
    "not fitted on the machine: the position/mass estimator needs dozens of placements at random positions and "
    "several masses (the simulation fits 40); this run has the nine grid placements of one mass. Record more "
    "placements with the same protocol and fit PayloadEstimator (magbot6d.experiments.payload) on them"
)
WRENCH_NEED = "experiment payload needs both movers' 6D controller wrenches"


def placement_prompt(mass: float, reader: TextIO | None = None, writer: TextIO | None = None) -> Placement:
    """A :data:`Placement` that asks a person (``writer``, default stderr) and waits for Enter (``reader``, stdin).

    The end of the input raises ConfigError (:data:`NOBODY_TO_PLACE`).
    """
    from magbot6d.experiments.machine import ask_operator

    def place(label: str, position: tuple[float, float] | None) -> None:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        if position is None:
            question = (
                "take every payload off the platform (the empty platform is the baseline), then press Enter "
                "[platform frame: x from mover 1 to mover 2, y to the left of x, seen from above]: "
            )
        else:
            question = (
                f"place the {mass:g} kg payload at {label} ({position[0] * 1e3:+.0f}, {position[1] * 1e3:+.0f}) mm "
                "from the platform centre, then press Enter: "
            )
        ask_operator(question, src, dst, NOBODY_TO_PLACE)

    return place


def _component_dict(values: np.ndarray) -> dict[str, float]:
    return dict(zip(WRENCH_COMPONENTS, (float(v) for v in values), strict=True))


def _sample_json(sample: WrenchSample, std: np.ndarray, cycles: int, record: str) -> dict[str, Any]:
    return {
        "position_mm": None if sample.mass == 0.0 else [sample.position[0] * 1e3, sample.position[1] * 1e3],
        "mass_kg": sample.mass,
        "mover_1": _component_dict(sample.mean[0]),
        "mover_2": _component_dict(sample.mean[1]),
        "std_mover_1": _component_dict(std[0]),
        "std_mover_2": _component_dict(std[1]),
        "cycles": cycles,
        "record": record,
    }


def pca_grid(projected: np.ndarray, positions: list[tuple[float, float]]) -> dict[str, Any]:
    """How well the 2D PCA projection shows the grid: correlation of each component with x and y, and the R² of
    the best affine map from (PC1, PC2) to the positions (1: the projection is the grid, up to an affine map)."""
    p = np.asarray(projected, dtype=float)
    xy = np.asarray(positions, dtype=float)
    design = np.column_stack([p, np.ones(len(p))])
    coef, *_ = np.linalg.lstsq(design, xy, rcond=None)
    fitted = design @ coef
    out: dict[str, Any] = {"affine_r_squared": {}, "correlation": {}}
    for k, axis in enumerate(("x", "y")):
        total = float(np.sum((xy[:, k] - xy[:, k].mean()) ** 2))
        out["affine_r_squared"][axis] = 1.0 - float(np.sum((xy[:, k] - fitted[:, k]) ** 2)) / total
    for c in range(p.shape[1]):
        out["correlation"][f"pc{c + 1}"] = {
            axis: float(np.corrcoef(p[:, c], xy[:, k])[0, 1]) if np.std(p[:, c]) > 0.0 else math.nan
            for k, axis in enumerate(("x", "y"))
        }
    return out


def run_machine_payload(
    out_dir: Path,
    backend: Backend,
    placement: Placement,
    *,
    plant: Plant = LAB_PLANT,
    mass: float = PAPER_MASS,
    spacing: float = GRID_SPACING,
    hold: float = HOLD_S,
    settle: float = SETTLE_S,
    pose: tuple[float, ...] = PAPER_POSE,
    progress: bool = True,
    backend_name: str = "ads",
) -> dict[str, Any]:
    """The payload placement study on ``backend``; writes ``holds/<label>.csv``, ``payload_pca.png``,
    ``report.md`` and ``metrics.json``; returns the metrics.

    ``mass`` (kg) and ``spacing`` (m) state the payload and the grid used (recorded, not checked: the machine
    cannot weigh). Raises ConfigError before anything moves for bad options or a PLC without wrenches; the
    first ``placement`` call (the empty platform) also comes before anything moves.
    """
    from magbot6d.experiments.machine import check_hold, hold_window, no_wrench_message, run_in_sequence
    from magbot6d.experiments.payload import _load_path, _plot, grid_positions, pca_of_deltas
    from magbot6d.experiments.runner import ProgressBars, write_json
    from magbot6d.motion.trajectory import PlatformTrajectory

    started = time.perf_counter()
    if not (math.isfinite(mass) and mass > 0.0):
        raise ConfigError(f"the payload mass must be > 0 kg, got {mass!r}")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ConfigError(f"the grid spacing must be > 0 mm, got {spacing * 1e3!r} mm")
    check_hold(hold, settle, ("hold", "settle"))
    if backend.current_state().mover_wrench is None:
        raise ConfigError(no_wrench_message(WRENCH_NEED))
    out_dir.mkdir(parents=True, exist_ok=True)
    period = backend.cycle_period
    grid = grid_positions(spacing)
    holds: dict[str, tuple[float, float] | None] = {BASELINE: None, **grid}
    samples: dict[str, WrenchSample] = {}
    details: dict[str, dict[str, Any]] = {}
    for label, position in holds.items():
        placement(label, position)
        trajectory = PlatformTrajectory.dwell(pose, hold, period, label)
        bars = ProgressBars(enabled=progress)  # per hold: live bars between the prompts would garble them
        task = bars.add(f"{backend_name}: hold {label} {hold:g} s", len(trajectory))

        def show(_name: str, done: int, total: int, _bars: ProgressBars = bars, _task: int = task) -> None:
            _bars.update(_task, done, total)

        with bars:
            record = run_in_sequence(backend, {label: trajectory}, plant=plant, progress=show)[label]
        path = record.save(out_dir / "holds" / f"{label}.csv")
        wrench = record.mover_wrench[hold_window(record.time, settle, hold)]
        if not np.isfinite(wrench).all():
            raise ConfigError(no_wrench_message(WRENCH_NEED) + f" (some cycles of the {label} hold came without)")
        where = (0.0, 0.0) if position is None else position
        samples[label] = WrenchSample(0.0 if position is None else mass, where, wrench.mean(axis=0))
        details[label] = _sample_json(samples[label], wrench.std(axis=0), int(wrench.shape[0]), str(path))
    baseline = samples.pop(BASELINE)
    deltas = np.array([s.delta for s in samples.values()])
    pca = pca_of_deltas(deltas)
    effects = [WrenchSample(s.mass, s.position, s.mean - baseline.mean) for s in samples.values()]
    baseline_json = details.pop(BASELINE)
    baseline_json["delta_f"] = _component_dict(baseline.delta)
    metrics: dict[str, Any] = {
        "pca_explained_variance": pca["explained_variance_ratio"],
        "estimate": None,
        "estimate_note": ESTIMATE_NOTE,
        "importance": pca["importance"],
        "load_path": _load_path(effects),
        "load_path_note": "from the grid samples less the empty-platform baseline (the payload's own share)",
        "delta_f": {label: _component_dict(s.delta) for label, s in samples.items()},
        "pca_projection": {label: [float(v) for v in p] for label, p in zip(grid, pca["projected"], strict=True)},
        "pca_grid": pca_grid(pca["projected"], list(grid.values())),
        "samples": details,
        "baseline": baseline_json,
        "backend": backend_name,
        "setup": {
            "pose_mm_deg": [v * 1e3 for v in pose[:3]] + [math.degrees(v) for v in pose[3:]],
            "param_set": None,
            "param_set_note": "configured in the XPlanar driver on the machine (the paper used set 2)",
            "payload_kg": mass,
            "payload_note": "the mass the user states (--mass); the machine does not weigh it",
            "grid_spacing_mm": spacing * 1e3,
            "hold_s": hold,
            "settle_s": settle,
            "placements": list(holds),
        },
        "plant": plant.name,
    }
    _plot(out_dir / "payload_pca.png", grid, pca)
    _report(out_dir, metrics)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _report(out_dir: Path, metrics: dict[str, Any]) -> None:
    from magbot6d.experiments.payload import delta_table
    from magbot6d.report import markdown_table, write_markdown

    setup = metrics["setup"]
    sample_rows = []
    for label, s in {BASELINE: metrics["baseline"], **metrics["samples"]}.items():
        sample_rows.append(
            [label]
            + [f"{s['mover_1'][c]:.3f} / {s['mover_2'][c]:.3f}" for c in WRENCH_COMPONENTS]
            + [f"{max(max(s['std_mover_1'].values()), max(s['std_mover_2'].values())):.3g}"]
        )
    importance = sorted(metrics["importance"].items(), key=lambda kv: -kv[1])
    grid = metrics["pca_grid"]
    lp = metrics["load_path"]
    sections = [
        (
            "Setup",
            f"Backend `{metrics['backend']}`. Set pose {[round(v, 3) for v in setup['pose_mm_deg']]} (mm, deg), "
            "reached by a guarded transfer; control parameter set: "
            f"{setup['param_set_note']}. A person placed {setup['payload_kg']:g} kg (stated, not weighed) on the "
            f"empty platform and then at the nine positions of a {setup['grid_spacing_mm']:g} mm grid; each hold "
            f"{setup['hold_s']:g} s, the first {setup['settle_s']:g} s left out; wrenches are the controllers' "
            "forces and torques as the PLC reports them (N, Nm). Raw data: `holds/<position>.csv`.",
        ),
        (
            "Mean wrenches (mover 1 / mover 2) and the largest standard deviation within a hold",
            markdown_table(["position", *WRENCH_COMPONENTS, "max std"], sample_rows),
        ),
        (
            "Δ_F per position (paper Eq. 8) and PCA",
            delta_table(metrics)
            + f"\n\nExplained variance ratio: {', '.join(f'{v:.4f}' for v in metrics['pca_explained_variance'])}. "
            "Importance of the components: "
            + ", ".join(f"{k} {v:.3f}" for k, v in importance)
            + f" (paper: z and x). An affine map from (PC1, PC2) to the grid positions fits with R² "
            f"{grid['affine_r_squared']['x']:.4f} (x), {grid['affine_r_squared']['y']:.4f} (y); PC1 correlates "
            f"{grid['correlation']['pc1']['x']:+.3f} with x and {grid['correlation']['pc1']['y']:+.3f} with y."
            "\n\n![payload PCA](payload_pca.png)",
        ),
        (
            "Where the payload's moment goes",
            f"From the samples less the empty baseline: ΣTy = {lp['sum_ty_per_mgx']:+.3f} × m g x, ΣTx = "
            f"{lp['sum_tx_per_mgy']:+.3f} × m g y; largest |ΔFz| {lp['max_abs_delta_fz_n']:.4f} N for moments up "
            f"to {lp['max_moment_nm']:.3f} Nm. The simulation's two ideal parallelograms give ΣTy = -1, ΣTx = +1 "
            "and no ΔFz (docs/experiments.md).",
        ),
        (
            "Not measured here",
            "The position/mass estimator: " + metrics["estimate_note"] + ". The platform itself (no motion "
            "capture on the ADS backend), so the report cannot say why the wrenches split as they do.",
        ),
    ]
    write_markdown(out_dir / "report.md", "magbot6d experiment payload (machine)", sections)
