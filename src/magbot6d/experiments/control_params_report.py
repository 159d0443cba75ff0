"""The control-params study's report and plot: ``report.md`` (setup, verdict, metrics, the torque-only detector)
and ``control_params.png`` (the traces)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from magbot6d.experiments.control_params_protocol import PERTURBATION, PLATFORM_OSCILLATION_DEG, HoldRun
from magbot6d.experiments.control_params_results import ControlParamsResult
from magbot6d.files import save_figure


def plot_traces(path: Path, runs: dict[str, HoldRun]) -> None:
    """``control_params.png``: mover 1's alpha torque of every run, the platform alpha beside it where known."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    truth = any(r.platform_alpha is not None for r in runs.values())
    fig = Figure(figsize=(11.0 if truth else 8.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2) if truth else [fig.subplots()]
    right = axes[-1]
    for name, run in runs.items():
        kg = "" if run.payload_kg is None else f", {run.payload_kg:g} kg"
        label = f"set {'?' if run.param_set is None else run.param_set}{kg}" + (f" ({name})" if "_z" in name else "")
        t = run.time - run.time[0]
        if truth and run.platform_alpha is not None:
            axes[0].plot(t, np.degrees(run.platform_alpha), lw=0.9, label=label)
        right.plot(t, run.torque, lw=0.9, label=label)
    if truth:
        axes[0].set_xlabel("time [s]")
        axes[0].set_ylabel("platform α [deg] (simulation truth)")
    right.set_xlabel("time [s]")
    right.set_ylabel("mover 1 α-axis torque [Nm]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Platform α (left) and mover 1 α torque (right)" if truth else "Mover 1 α torque")
    save_figure(fig, path, dpi=90)


def _yes(value: bool | None) -> str:
    return "–" if value is None else ("yes" if value else "no")


def _num(value: float | None, spec: str) -> str:
    return "–" if value is None or not math.isfinite(value) else format(value, spec)


def write_report(out_dir: Path, result: ControlParamsResult) -> None:
    """``report.md`` in ``out_dir`` from ``result``."""
    from magbot6d.report import markdown_table, write_markdown

    data = result.to_json()
    rows = []
    for name, s in result.runs.items():
        rows.append(
            [
                f"set 0 (extra), z {name.rsplit('_z', 1)[1]} mm" if name in result.extra else f"set {name}",
                "–" if s.payload_kg is None else f"{s.payload_kg:g} kg",
                f"{s.torque_rms_nm:.4g}",
                _num(s.dominant_hz, ".1f"),
                _yes(s.torque_detector_oscillating),
                _yes(s.torque_detector_unstable),
                _num(s.alpha_rms_deg, ".4g"),
                _yes(s.platform_oscillates),
                _num(s.alpha_growth_per_s, "+.2f"),
            ]
        )
    table = markdown_table(
        [
            "run",
            "payload",
            "torque RMS [Nm]",
            "dominant [Hz]",
            "torque detector: oscillating",
            "torque detector: growing",
            "truth: α RMS [deg]",
            "truth: platform oscillates",
            "α growth [1/s]",
        ],
        rows,
    )
    agreement = result.agreement
    agree_text = (
        "No ground truth on this backend: the verdicts come from mover 1's alpha torque alone."
        if agreement is None
        else f"The torque-only verdict agrees with the ground truth in {agreement['agree']} of {agreement['runs']} "
        "runs."
    )
    f = result.findings
    if f is not None:
        verdict = (
            "**The simulation reproduces the paper's finding**"
            if result.reproduces_paper
            else "**The simulation does not reproduce the paper's finding**"
        )
        text = (
            f"{verdict}: set 0 with 1 kg {'oscillates' if f.set0_oscillates else 'does not oscillate'}, set 2 with "
            f"1 kg is {'stable' if f.set2_stable else 'not stable'}, set 1 without payload is "
            f"{'stable' if f.set1_no_payload_stable else 'not stable'}; the torque-only detector "
            f"{'agrees' if f.torque_detector_agrees_with_platform else 'does not agree'} with the platform "
            "measurement on every run of the paper's figure. Beyond the figure (paper: set 0 oscillates with and "
            "without payload): set 0 without payload "
            + (
                "is unstable (platform α ring grows) at z = "
                + ", ".join(f.set0_no_payload_unstable_at)
                + " and decays at the other heights, so in the simulation it depends on the pose."
                if f.set0_no_payload_unstable_at
                else "decays at every height tried: the simulation does not reproduce that part."
            )
        )
    else:
        label, s = next(iter(result.sets.items()))
        text = (
            f"{'The configured set' if label == 'configured' else f'Set {label}'}: the torque-only detector finds "
            "mover 1's alpha axis "
            f"{'oscillating' if s.torque_detector_oscillating else 'still'}"
            + (" and the ring growing" if s.torque_detector_unstable else "")
            + ". The paper's comparison (set 0 against set 2 with 1 kg) needs a backend that switches the sets and "
            "places the payload (the simulation); on a machine run the study once per configured set."
        )
    det = data["detector"]
    training = markdown_table(
        ["set", "payload", "platform α RMS [deg]", "label"],
        [
            [
                r.param_set,
                f"{r.payload_kg:g} kg (40 mm off-centre)",
                f"{r.alpha_rms_deg:.4g}",
                "oscillating" if r.oscillating else "stable",
            ]
            for r in result.training_runs
        ],
    )
    setup = (
        f"Backend `{result.backend}`, set pose {[round(v, 3) for v in data['pose_mm_deg']]} (mm, deg); "
        + (
            "payload at the platform centre; in the simulation each placement kicks the movers with a random "
            f"velocity ({PERTURBATION} m/s std, seed {result.seed}); "
            if result.findings is not None or result.extra
            else ""
        )
        + f"{result.duration_s:g} s hold per run, metrics after {result.settle_s:g} s. "
        + f"{result.param_set_note[0].upper()}{result.param_set_note[1:]}. "
        f"Ground truth where known: platform oscillating when its α RMS > {PLATFORM_OSCILLATION_DEG} deg. "
        "Records: `records/<run>.npz`."
    )
    sections = [
        ("Setup", setup),
        ("Verdict", text + " " + agree_text),
        ("Metrics (torque-only verdicts; the ground truth beside them where the backend knows it)", table),
        (
            "Torque-only detector",
            f"Band {det['band_hz'][0]:g}-{det['band_hz'][1]:g} Hz, threshold {det['threshold_nm']:.4g} Nm on the "
            f"band-limited torque RMS ({result.threshold_source}"
            + ("; the training runs are not the study's runs" if result.training_runs else "")
            + f"), spectral prominence >= {det['min_prominence']:g}."
            + ("\n\n" + training if result.training_runs else ""),
        ),
        ("Traces", "![control params](control_params.png)"),
    ]
    write_markdown(out_dir / "report.md", "magbot6d experiment control-params", sections)
