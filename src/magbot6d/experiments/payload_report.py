"""The payload study's report and plot: ``report.md`` (setup, mean wrenches, Eq. 8 and its PCA, the moment's load
path, the estimator) and ``payload_pca.png``."""

from __future__ import annotations

from pathlib import Path

from magbot6d.experiments.payload_analysis import PcaOfDeltas
from magbot6d.experiments.payload_protocol import BASELINE, ESTIMATE_NOTE, WRENCH_COMPONENTS
from magbot6d.experiments.payload_results import PayloadJson, PayloadResult
from magbot6d.files import save_figure


def plot_pca(path: Path, grid: dict[str, tuple[float, float]], pca: PcaOfDeltas) -> None:
    """``payload_pca.png``: the PCA projection of Delta_F, the grid positions and the components' importance."""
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
    save_figure(fig, path, dpi=90)


def delta_table(metrics: PayloadJson) -> str:
    """Markdown table of ``metrics["delta_f"]`` (Eq. 8 per position) with each position's PCA projection."""
    from magbot6d.report import markdown_table

    rows = [
        [label]
        + [f"{d[c]:.4f}" for c in WRENCH_COMPONENTS]
        + [", ".join(f"{v:.3f}" for v in metrics["pca_projection"][label])]
        for label, d in metrics["delta_f"].items()
    ]
    return markdown_table(["position", *WRENCH_COMPONENTS, "PC1, PC2"], rows)


def write_report(out_dir: Path, result: PayloadResult) -> None:
    """``report.md`` in ``out_dir`` from ``result``."""
    from magbot6d.report import markdown_table, write_markdown

    metrics = result.to_json()
    setup = metrics["setup"]
    est = metrics["estimate"]
    lp = metrics["load_path"]
    grid = metrics["pca_grid"]
    importance = sorted(metrics["importance"].items(), key=lambda kv: -kv[1])
    sample_rows = []
    for label, s in {BASELINE: metrics["baseline"], **metrics["samples"]}.items():
        sample_rows.append(
            [label]
            + [f"{s['mover_1'][c]:.3f} / {s['mover_2'][c]:.3f}" for c in WRENCH_COMPONENTS]
            + [f"{max(max(s['std_mover_1'].values()), max(s['std_mover_2'].values())):.3g}"]
        )
    noise = (
        "with the assumed scope noise added (the simulation's wrenches are exact)"
        if setup["scope_noise"] is not None
        else "as the PLC reports them"
    )
    sections = [
        (
            "Setup",
            f"Backend `{result.backend}`. Set pose {[round(v, 3) for v in setup['pose_mm_deg']]} (mm, deg), reached "
            f"by a guarded approach; control parameter set: {setup['param_set_note']}. {setup['payload_kg']:g} kg "
            f"({setup['payload_note']}) on the empty platform and then at the nine positions of a 3 x 3 grid of "
            f"{setup['grid_spacing_mm']:g} mm spacing (assumed); each placement followed by a {setup['hold_s']:g} s "
            f"hold whose first {setup['settle_s']:g} s are left out. Wrenches: the controllers' forces and torques in "
            f"each mover's setpoint frame (N, Nm), {noise}. Records: `holds/<position>.npz`.",
        ),
        (
            "Mean wrenches (mover 1 / mover 2) and the largest standard deviation within a hold",
            markdown_table(["position", *WRENCH_COMPONENTS, "max std"], sample_rows),
        ),
        (
            "Δ_F per position (paper Eq. 8) and PCA",
            delta_table(metrics)
            + f"\n\nExplained variance ratio: {', '.join(f'{v:.4f}' for v in metrics['pca_explained_variance'])}. "
            + "Importance of the components: "
            + ", ".join(f"{k} {v:.3f}" for k, v in importance)
            + f" (paper: z and x). An affine map from (PC1, PC2) to the grid positions fits with R² "
            f"{grid['affine_r_squared']['x']:.4f} (x), {grid['affine_r_squared']['y']:.4f} (y)."
            "\n\n![payload PCA](payload_pca.png)",
        ),
        (
            "Where the payload's moment goes",
            f"From the grid samples less the empty baseline: ΣTy = {lp['sum_ty_per_mgx']:+.3f} × m g x, ΣTx = "
            f"{lp['sum_tx_per_mgy']:+.3f} × m g y; largest |ΔFz| {lp['max_abs_delta_fz_n']:.4f} N for moments up "
            f"to {lp['max_moment_nm']:.3f} Nm. With two ideal parallelograms (the simulation) the vertical load "
            "splits equally whatever the payload's position (ΣTy = -1, ΣTx = +1, no ΔFz); the moment goes into both "
            "movers' tilt torques and cancels in Eq. 8's difference, so the paper's finding that z and x dominate "
            "Δ_F is not reproduced by the model (docs/experiments.md discusses why).",
        ),
    ]
    if est is None:
        sections.append(("Estimating position and mass (past the paper)", "The estimator: " + ESTIMATE_NOTE + "."))
    else:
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
        sections.append(
            (
                "Estimating position and mass (past the paper)",
                "Linear estimator from the full 12-D mean wrench to (m, m x, m y), fitted on "
                f"{setup['fit_runs']} placements at random positions (±{setup['fit_position_range_mm']:.0f} mm) "
                f"and masses ({setup['fit_mass_range_kg'][0]}-{setup['fit_mass_range_kg'][1]} kg), scored on the "
                f"grid at {', '.join(str(m) for m in setup['test_masses_kg'])} kg. "
                f"Position error median {est['position_error_mm']['median']:.3f} mm, "
                f"max {est['position_error_mm']['max']:.3f} mm; "
                f"mass error median {est['mass_error_g']['median']:.2f} g, max {est['mass_error_g']['max']:.2f} g."
                + (
                    " These are simulation figures: the model's statics are exact and its only noise is the assumed "
                    "scope noise, so they are a lower bound of what a real machine gives."
                    if setup["scope_noise"] is not None
                    else ""
                )
                + "\n\n"
                + markdown_table(
                    ["position", "mass [g]", "est. [g]", "pos. [mm]", "est. [mm]", "pos. err [mm]", "mass err [g]"],
                    test_rows,
                ),
            )
        )
    write_markdown(out_dir / "report.md", "magbot6d experiment payload", sections)
