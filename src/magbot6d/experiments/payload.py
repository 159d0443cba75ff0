"""``experiment payload``: where the payload sits, read from the movers' wrenches (paper Eq. 8, PCA), and more.

Paper, "Mover Wrenches and Payload Placement": 0.5 kg at nine positions of a 3 x 3 grid on the platform, movers
levitating at 1 mm, set pose (480, 360, 205, 0, 0, 0) mm/deg, control set 2; per position the mean difference
of the two movers' 6D wrenches, ``Delta_F = mean_j(F_j1 - F_j2)`` (Eq. 8); a PCA of the nine ``Delta_F`` to 2D
shows the grid, and the z and x components matter most.

Here the same in the simulation (the controllers' wrenches, with an assumed scope noise), then past the paper:
an estimator of the payload's position (x, y on the platform) and mass from the *full* 12-D mean wrench. The
statics are linear in (m, m x, m y) at a fixed pose (the controllers' integrators hold the pose), so the
estimator is a linear least-squares map from the wrench to (m, m x, m y), then x = (m x) / m. It is fitted on
random positions and masses and scored on the 3 x 3 grid at masses that are not in the fit set.

The grid spacing is not published; :data:`GRID_SPACING` (60 mm on the 200 mm simulated platform) is assumed.

Finding (docs/experiments.md): with two ideal parallelograms the vertical load splits equally between the
movers whatever the payload's x; its moment goes into both movers' tilt torques and cancels in Eq. 8's
difference, so Delta_F keeps only the tilt transmissions' yaw-torque signature (Fy, Tz), not the paper's z and
x components. The full 12-D wrench keeps the moment, hence the estimator uses it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

FloatArray = NDArray[np.float64]

PAPER_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
"""The paper's set pose (480, 360, 205, 0, 0, 0) mm/deg, m and rad."""
GRID_SPACING = 0.06
"""Spacing of the 3 x 3 grid on the platform, m (assumed)."""
PAPER_MASS = 0.5
"""The paper's payload, kg."""
WRENCH_COMPONENTS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
SCOPE_NOISE = (0.05, 0.05, 0.05, 0.005, 0.005, 0.005)
"""Assumed standard deviation of one scope sample of the controller output (N, N, N, Nm, Nm, Nm)."""
TRAIN_RANGE = (0.08, (0.2, 1.5))
"""Estimator fit set: positions uniform in +-80 mm, masses uniform in 0.2-1.5 kg."""
TEST_MASSES = (0.3, 0.75, 1.2)
"""Estimator test masses on the grid, kg (none of them in the fit set, whose masses are random)."""


def grid_positions(spacing: float = GRID_SPACING) -> dict[str, tuple[float, float]]:
    """The nine positions by the paper's labels (``x-y+`` .. ``x+y-``; x along mover 1 -> mover 2), m."""
    out = {}
    for ly, y in (("+", spacing), ("0", 0.0), ("-", -spacing)):
        for lx, x in (("-", -spacing), ("0", 0.0), ("+", spacing)):
            out[f"x{lx}y{ly}"] = (x, y)
    return out


@dataclass(frozen=True)
class WrenchSample:
    """Mean wrenches of both movers with one payload (N, Nm; each mover's setpoint frame)."""

    mass: float
    position: tuple[float, float]
    mean: FloatArray
    """(2, 6) mean wrench of mover 1 and mover 2."""

    @property
    def delta(self) -> FloatArray:
        """Eq. 8: mean(F1 - F2), (6,)."""
        return self.mean[0] - self.mean[1]

    @property
    def full(self) -> FloatArray:
        """Both movers' mean wrenches, (12,)."""
        return self.mean.reshape(12)


def measure(
    mass: float,
    position: tuple[float, float],
    *,
    plant: Plant = LAB_PLANT,
    pose: tuple[float, ...] = PAPER_POSE,
    param_set: int = 2,
    hold: float = 0.5,
    record: float = 0.5,
    rng: np.random.Generator | None = None,
    noise: tuple[float, ...] = SCOPE_NOISE,
) -> WrenchSample:
    """Levitate with ``mass`` at ``position`` on the platform; mean wrenches over ``record`` s after ``hold`` s."""
    from magbot6d.sim import Payload, Simulation

    loads = (Payload(mass, position),) if mass > 0.0 else ()
    sim = Simulation(plant, param_set=param_set, payloads=loads)
    sim.reset(pose)
    sim.set_platform_target(pose)
    steps = max(1, round(hold / sim.timestep))
    sim.step(steps)
    n = max(1, round(record / sim.timestep))
    trace = sim.record_wrenches(n)[:, 0]
    if rng is not None:
        trace = trace + rng.normal(0.0, 1.0, trace.shape) * np.asarray(noise)
    return WrenchSample(mass, (float(position[0]), float(position[1])), trace.mean(axis=0))


def pca_of_deltas(deltas: FloatArray) -> dict[str, Any]:
    """PCA to 2D of the (9, 6) Delta_F (raw units, as the paper): projection, explained variance, importance.

    ``importance``: per wrench component, sum over the two components of |loading| x explained variance ratio,
    normalised to 1.
    """
    from sklearn.decomposition import PCA

    if deltas.ndim != 2 or deltas.shape[1] != 6 or deltas.shape[0] < 3:
        raise ConfigError(f"PCA needs at least 3 six-component wrench differences, got {deltas.shape}")
    pca = PCA(n_components=2)
    projected = pca.fit_transform(deltas)
    evr = pca.explained_variance_ratio_
    weights = (np.abs(pca.components_) * evr[:, None]).sum(axis=0)
    importance = weights / weights.sum()
    return {
        "projected": projected,
        "explained_variance_ratio": [float(v) for v in evr],
        "components": pca.components_,
        "importance": {c: float(v) for c, v in zip(WRENCH_COMPONENTS, importance, strict=True)},
    }


@dataclass(frozen=True)
class PayloadEstimator:
    """Linear map from the 12-D mean wrench to (m, m x, m y); see the module docstring."""

    coef: FloatArray
    """(3, 12)."""
    intercept: FloatArray
    """(3,)."""
    scale: FloatArray
    """(12,) feature scale used in the fit."""

    @classmethod
    def fit(cls, samples: list[WrenchSample], ridge: float = 1e-6) -> PayloadEstimator:
        if len(samples) < 4:
            raise ConfigError(f"the estimator needs at least 4 fit samples, got {len(samples)}")
        from sklearn.linear_model import Ridge

        x = np.array([s.full for s in samples])
        y = np.array([[s.mass, s.mass * s.position[0], s.mass * s.position[1]] for s in samples])
        scale = np.where(x.std(axis=0) > 0.0, x.std(axis=0), 1.0)
        model = Ridge(alpha=ridge).fit(x / scale, y)
        return cls(np.array(model.coef_), np.array(model.intercept_), scale)

    def predict(self, wrench: FloatArray) -> tuple[float, float, float]:
        """(mass kg, x m, y m) from one (12,) or (2, 6) mean wrench."""
        m, mx, my = (self.coef @ (np.asarray(wrench, dtype=float).reshape(12) / self.scale)) + self.intercept
        if m <= 0.0:
            return float(m), math.nan, math.nan
        return float(m), float(mx / m), float(my / m)


def _stats(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values, dtype=float)
    return {"median": float(np.median(arr)), "max": float(np.max(arr)), "mean": float(np.mean(arr))}


def run_payload(
    out_dir: Path,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    train: int = 40,
    quick: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the study; write ``report.md``, ``payload_pca.png`` and ``metrics.json``; return the metrics."""
    from magbot6d.experiments.runner import ProgressBars, write_json

    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    grid = grid_positions()
    test_masses = TEST_MASSES[:1] if quick else TEST_MASSES
    n_train = min(train, 12) if quick else train
    half, (m_lo, m_hi) = TRAIN_RANGE
    bars = ProgressBars(enabled=progress)
    t_grid = bars.add("paper grid (0.5 kg, 9 positions)", len(grid))
    t_train = bars.add(f"estimator fit set ({n_train} runs)", n_train)
    t_test = bars.add(f"estimator test set ({len(grid) * len(test_masses)} runs)", len(grid) * len(test_masses))
    with bars:
        paper_samples = {}
        for k, (label, pos) in enumerate(grid.items()):
            paper_samples[label] = measure(PAPER_MASS, pos, plant=plant, rng=rng)
            bars.update(t_grid, k + 1)
        fit_set = []
        for k in range(n_train):
            pos = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
            fit_set.append(measure(float(rng.uniform(m_lo, m_hi)), pos, plant=plant, rng=rng))
            bars.update(t_train, k + 1)
        test_set = []
        for k, (mass, (label, pos)) in enumerate((m, item) for m in test_masses for item in grid.items()):
            test_set.append((label, measure(mass, pos, plant=plant, rng=rng)))
            bars.update(t_test, k + 1)
    deltas = np.array([s.delta for s in paper_samples.values()])
    load_path = _load_path(list(paper_samples.values()))
    pca = pca_of_deltas(deltas)
    estimator = PayloadEstimator.fit(fit_set)
    rows = []
    pos_err, mass_err = [], []
    for label, sample in test_set:
        m_hat, x_hat, y_hat = estimator.predict(sample.full)
        e_pos = math.hypot(x_hat - sample.position[0], y_hat - sample.position[1]) * 1e3
        e_mass = abs(m_hat - sample.mass) * 1e3
        pos_err.append(e_pos)
        mass_err.append(e_mass)
        rows.append(
            {
                "label": label,
                "mass_g": sample.mass * 1e3,
                "position_mm": [sample.position[0] * 1e3, sample.position[1] * 1e3],
                "estimate_mass_g": m_hat * 1e3,
                "estimate_position_mm": [x_hat * 1e3, y_hat * 1e3],
                "position_error_mm": e_pos,
                "mass_error_g": e_mass,
            }
        )
    metrics: dict[str, Any] = {
        "pca_explained_variance": pca["explained_variance_ratio"],
        "estimate": {"position_error_mm": _stats(pos_err), "mass_error_g": _stats(mass_err)},
        "importance": pca["importance"],
        "load_path": load_path,
        "delta_f": {
            label: dict(zip(WRENCH_COMPONENTS, (float(v) for v in s.delta), strict=True))
            for label, s in paper_samples.items()
        },
        "pca_projection": {label: [float(v) for v in p] for label, p in zip(grid, pca["projected"], strict=True)},
        "estimator_test": rows,
        "setup": {
            "pose_mm_deg": [480.0, 360.0, 205.0, 0.0, 0.0, 0.0],
            "param_set": 2,
            "payload_kg": PAPER_MASS,
            "grid_spacing_mm": GRID_SPACING * 1e3,
            "fit_runs": n_train,
            "fit_position_range_mm": half * 1e3,
            "fit_mass_range_kg": [m_lo, m_hi],
            "test_masses_kg": list(test_masses),
            "scope_noise": list(SCOPE_NOISE),
            "seed": seed,
        },
        "plant": plant.name,
    }
    _plot(out_dir / "payload_pca.png", grid, pca)
    _report(out_dir, metrics)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _load_path(samples: list[WrenchSample]) -> dict[str, float]:
    """Where the payload's moment goes: slopes of the movers' summed tilt torques against m g x and m g y,
    and the largest Fz difference (see the module docstring)."""
    g = 9.80665
    mgx = np.array([s.mass * g * s.position[0] for s in samples])
    mgy = np.array([s.mass * g * s.position[1] for s in samples])
    sum_tx = np.array([s.mean[0, 3] + s.mean[1, 3] for s in samples])
    sum_ty = np.array([s.mean[0, 4] + s.mean[1, 4] for s in samples])
    return {
        "sum_ty_per_mgx": float(np.polyfit(mgx, sum_ty, 1)[0]),
        "sum_tx_per_mgy": float(np.polyfit(mgy, sum_tx, 1)[0]),
        "max_abs_delta_fz_n": float(max(abs(s.delta[2]) for s in samples)),
        "max_moment_nm": float(max(np.abs(mgx).max(), np.abs(mgy).max())),
    }


def _plot(path: Path, grid: dict[str, tuple[float, float]], pca: dict[str, Any]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    spec = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    left = fig.add_subplot(spec[:, 0])
    top = fig.add_subplot(spec[0, 1])
    bottom = fig.add_subplot(spec[1, 1])
    projected = pca["projected"]
    colours = [f"C{i}" for i in range(len(grid))]
    for (label, _), p, c in zip(grid.items(), projected, colours, strict=True):
        left.scatter(p[0], p[1], color=c, s=60)
        left.annotate(label, (p[0], p[1]), textcoords="offset points", xytext=(6, 4))
    evr = pca["explained_variance_ratio"]
    left.set_xlabel(f"PC 1 ({evr[0] * 100:.1f} %)")
    left.set_ylabel(f"PC 2 ({evr[1] * 100:.1f} %)")
    left.set_title("PCA of Δ_F = mean(F1 − F2)")
    left.grid(True, alpha=0.3)
    for (label, (x, y)), c in zip(grid.items(), colours, strict=True):
        top.scatter(x * 1e3, y * 1e3, color=c, s=80, marker="s")
        top.annotate(label, (x * 1e3, y * 1e3), textcoords="offset points", xytext=(6, 4), fontsize="small")
    top.set_xlabel("payload x on platform [mm] (mover 1 → mover 2)")
    top.set_ylabel("y [mm]")
    top.set_title("payload positions")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    names = list(pca["importance"])
    bottom.bar(names, [pca["importance"][n] for n in names], color="tab:gray")
    bottom.set_ylabel("importance")
    bottom.set_title("wrench components in the PCA model")
    fig.savefig(path, dpi=90)


def delta_table(metrics: dict[str, Any]) -> str:
    """Markdown table of ``metrics["delta_f"]`` (Eq. 8 per position) with each position's PCA projection."""
    from magbot6d.report import markdown_table

    rows = [
        [label]
        + [f"{d[c]:.4f}" for c in WRENCH_COMPONENTS]
        + [", ".join(f"{v:.3f}" for v in metrics["pca_projection"][label])]
        for label, d in metrics["delta_f"].items()
    ]
    return markdown_table(["position", *WRENCH_COMPONENTS, "PC1, PC2"], rows)


def _report(out_dir: Path, metrics: dict[str, Any]) -> None:
    from magbot6d.report import markdown_table, write_markdown

    setup = metrics["setup"]
    est = metrics["estimate"]
    importance = sorted(metrics["importance"].items(), key=lambda kv: -kv[1])
    test_rows = [
        [
            r["label"],
            f"{r['mass_g']:.0f}",
            f"{r['estimate_mass_g']:.1f}",
            f"({r['position_mm'][0]:.0f}, {r['position_mm'][1]:.0f})",
            f"({r['estimate_position_mm'][0]:.1f}, {r['estimate_position_mm'][1]:.1f})",
            f"{r['position_error_mm']:.2f}",
            f"{r['mass_error_g']:.1f}",
        ]
        for r in metrics["estimator_test"]
    ]
    sections = [
        (
            "Setup",
            "Set pose (480, 360, 205, 0, 0, 0) mm/deg, control set 2, movers levitating at 1 mm; "
            f"{setup['payload_kg']} kg at the nine positions of a 3 x 3 grid of {setup['grid_spacing_mm']:.0f} mm "
            "spacing (assumed). Wrenches: "
            "the controllers' outputs in each mover's setpoint frame (N, Nm), 0.5 s after the reset's settling, "
            "mean over 0.5 s, with assumed scope noise.",
        ),
        (
            "Δ_F per position (paper Eq. 8) and PCA",
            delta_table(metrics)
            + f"\n\nExplained variance ratio: {', '.join(f'{v:.4f}' for v in metrics['pca_explained_variance'])}. "
            + "Importance of the components: "
            + ", ".join(f"{k} {v:.3f}" for k, v in importance)
            + ".\n\n![payload PCA](payload_pca.png)",
        ),
        (
            "Where the payload's moment goes",
            f"Summed tilt torques of the two movers against the payload's moment: ΣTy = "
            f"{metrics['load_path']['sum_ty_per_mgx']:+.3f} × m g x, "
            f"ΣTx = {metrics['load_path']['sum_tx_per_mgy']:+.3f} "
            f"× m g y; largest |ΔFz| {metrics['load_path']['max_abs_delta_fz_n']:.4f} N for moments up to "
            f"{metrics['load_path']['max_moment_nm']:.3f} Nm. With two ideal parallelograms the vertical load splits "
            "equally whatever the payload's position; the moment goes into both movers' tilt torques and cancels "
            "in Eq. 8's difference. The paper's finding that z and x dominate Δ_F is therefore not reproduced "
            "by this model (docs/experiments.md discusses why).",
        ),
        (
            "Estimating position and mass (past the paper)",
            "Linear estimator from the full 12-D mean wrench to (m, m x, m y), fitted on "
            f"{setup['fit_runs']} runs with random positions (±{setup['fit_position_range_mm']:.0f} mm) and masses "
            f"({setup['fit_mass_range_kg'][0]}-{setup['fit_mass_range_kg'][1]} kg), scored on the grid at "
            f"{', '.join(str(m) for m in setup['test_masses_kg'])} kg. "
            f"Position error median {est['position_error_mm']['median']:.3f} mm, "
            f"max {est['position_error_mm']['max']:.3f} mm; "
            f"mass error median {est['mass_error_g']['median']:.2f} g, max {est['mass_error_g']['max']:.2f} g. "
            "These are simulation figures: the model's statics are exact and its only noise is the assumed scope "
            "noise, so they are a lower bound of what a real machine gives.\n\n"
            + markdown_table(
                ["position", "mass [g]", "est. [g]", "pos. [mm]", "est. [mm]", "pos. err [mm]", "mass err [g]"],
                test_rows,
            ),
        ),
    ]
    write_markdown(out_dir / "report.md", "magbot6d experiment payload", sections)
