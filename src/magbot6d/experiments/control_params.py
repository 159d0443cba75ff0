"""``experiment control-params``: the XPlanar default gains against the MagBot's parameter sets.

Paper, "Low-level Control Parameters": with 1 kg glued to the platform centre, parameter set 0 (XPlanar default)
makes the platform oscillate as soon as the movers levitate, set 2 keeps it still, and the oscillation shows
equally in the torque of mover 1's alpha axis. Here: three runs of the simulation held at a fixed set pose,

* set 0 with 1 kg at the platform centre,
* set 2 with 1 kg at the platform centre,
* set 1 without payload (the set the paper uses for its other experiments),

each started with a small random velocity kick of the movers (``perturbation``, seeded) and recorded for
``duration`` seconds. Metrics after ``settle`` seconds: RMS of the platform alpha about its mean (deg), RMS of
mover 1's alpha-axis torque about its mean (Nm), and the dominant frequency of that torque (Hz), with the
torque-only detector of :mod:`magbot6d.experiments.oscillation`. Nothing in the model is tuned for this:
the published gains meet the MagBot's inertia and coupling (docs/simulation.md).

``reproduces_paper`` is True when set 0 oscillates (platform alpha RMS above :data:`PLATFORM_OSCILLATION_DEG`),
set 2 is still (below it), and the torque-only detector, with its threshold learnt on *other* simulated runs
(0.5 kg off-centre, set 0 / 1 / 2, different seed), reaches the same verdicts from the torques alone.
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
from magbot6d.experiments.oscillation import OscillationDetector, features
from magbot6d.geometry import LAB_PLANT, Plant

FloatArray = NDArray[np.float64]

STUDY_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
"""Set pose of the runs (the paper's payload pose: (480, 360, 205) mm, level), m and rad."""
PLATFORM_OSCILLATION_DEG = 0.05
"""Platform alpha RMS above which the platform counts as oscillating, deg (well within what VICON resolves)."""
STUDY_RUNS = {"0": (0, 1.0), "2": (2, 1.0), "1": (1, 0.0)}
"""Run name -> (parameter set, payload at the centre in kg)."""
EXTRA_HEIGHTS = (0.205, 0.24, 0.28)
"""Platform heights of the extra runs, m: set 0 without payload (paper: set 0 oscillates with and without
payload), reported under ``extra`` as ``0_no_payload_z<mm>``."""
TORQUE_NOISE_NM = 0.005
"""Assumed standard deviation of one scope sample of a mover torque, Nm (as in the payload study)."""
TRAINING_RUNS = ((0, 0.5), (1, 0.5), (2, 0.5))
"""Detector training runs: (parameter set, payload kg) with the payload 40 mm off-centre, another seed."""


@dataclass(frozen=True)
class HoldRun:
    """One hold at the set pose: traces sampled every ``period`` s."""

    param_set: int
    payload_kg: float
    time: FloatArray
    platform_alpha: FloatArray
    """Platform alpha, rad."""
    torque: FloatArray
    """Mover 1 alpha-axis torque (controller output), Nm."""
    period: float


def hold_run(
    param_set: int,
    payload_kg: float,
    *,
    plant: Plant = LAB_PLANT,
    duration: float = 4.0,
    seed: int = 0,
    perturbation: float = 0.01,
    payload_position: tuple[float, float] = (0.0, 0.0),
    pose: tuple[float, ...] = STUDY_POSE,
    timestep: float = 0.001,
    torque_noise: float = TORQUE_NOISE_NM,
    progress: Any = None,
) -> HoldRun:
    """Hold ``pose`` for ``duration`` s with the given parameter set and payload; record alpha and torque.

    The torque gets white scope noise of ``torque_noise`` Nm (seeded), as the driver's scope data has.
    """
    from magbot6d.sim import Payload, Simulation

    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration must be > 0 s, got {duration!r}")
    loads = (Payload(payload_kg, payload_position),) if payload_kg > 0.0 else ()
    sim = Simulation(
        plant, param_set=param_set, timestep=timestep, payloads=loads, seed=seed, perturbation=perturbation
    )
    sim.reset(pose)
    sim.set_platform_target(pose)
    n = round(duration / timestep)
    alpha = np.empty(n)
    torque = np.empty(n)
    times = np.empty(n)
    for k in range(n):
        sim.step()
        times[k] = sim.time
        alpha[k] = sim.platform_pose().alpha
        torque[k] = sim.mover_wrenches()[0, 3]
        if progress is not None and k % 200 == 0:
            progress(k + 1, n)
    if progress is not None:
        progress(n, n)
    if torque_noise > 0.0:
        rng = np.random.default_rng([seed, param_set, round(payload_kg * 1000)])
        torque = torque + rng.normal(0.0, torque_noise, n)
    return HoldRun(param_set, payload_kg, times, alpha, torque, timestep)


def run_metrics(run: HoldRun, settle: float, detector: OscillationDetector) -> dict[str, Any]:
    """Metrics of a hold after ``settle`` s (see the module docstring)."""
    window = run.time >= settle
    if window.sum() < 16:
        raise ConfigError(f"settle time {settle} s leaves too few samples of a {run.time[-1]:.2f} s run")
    alpha = run.platform_alpha[window]
    torque = run.torque[window]
    f = features(torque, run.period, detector.band)
    alpha_rms = math.degrees(float(np.std(alpha)))
    alpha_features = features(alpha, run.period, detector.band)
    return {
        "param_set": run.param_set,
        "payload_kg": run.payload_kg,
        "alpha_rms_deg": alpha_rms,
        "torque_rms_nm": float(np.std(torque)),
        "dominant_hz": f.dominant_hz,
        "torque_band_rms_nm": f.band_rms,
        "torque_growth_per_s": f.growth_per_s,
        "alpha_growth_per_s": alpha_features.growth_per_s,
        "platform_oscillates": alpha_rms > PLATFORM_OSCILLATION_DEG,
        "torque_detector_oscillating": detector.is_oscillating(torque, run.period),
        "torque_detector_unstable": detector.is_unstable(torque, run.period),
    }


def train_detector(
    plant: Plant = LAB_PLANT, *, seed: int = 1, duration: float = 3.0, settle: float = 1.0
) -> tuple[OscillationDetector, list[dict[str, Any]]]:
    """Learn the torque threshold on :data:`TRAINING_RUNS`, labelled by the platform's alpha RMS."""
    stable: list[FloatArray] = []
    ringing: list[FloatArray] = []
    rows: list[dict[str, Any]] = []
    for param_set, load in TRAINING_RUNS:
        run = hold_run(param_set, load, plant=plant, duration=duration, seed=seed, payload_position=(0.04, 0.0))
        window = run.time >= settle
        alpha_rms = math.degrees(float(np.std(run.platform_alpha[window])))
        label = alpha_rms > PLATFORM_OSCILLATION_DEG
        (ringing if label else stable).append(run.torque[window])
        rows.append({"param_set": param_set, "payload_kg": load, "alpha_rms_deg": alpha_rms, "oscillating": label})
    if not stable or not ringing:
        return OscillationDetector(), rows  # one class only: keep the default threshold
    return OscillationDetector.fit(stable, ringing, 0.001), rows


def run_control_params(
    out_dir: Path,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    duration: float = 4.0,
    settle: float = 1.0,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the study; write ``report.md``, ``control_params.png`` and ``metrics.json``; return the metrics."""
    from magbot6d.experiments.runner import ProgressBars, write_json

    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    detector, training = train_detector(plant, seed=seed + 1, duration=min(duration, 3.0), settle=settle)
    runs: dict[str, HoldRun] = {}
    bars = ProgressBars(enabled=progress)
    poses = {name: STUDY_POSE for name in STUDY_RUNS}
    every = dict(STUDY_RUNS)
    for z in EXTRA_HEIGHTS:
        name = f"0_no_payload_z{z * 1e3:.0f}"
        every[name] = (0, 0.0)
        poses[name] = (STUDY_POSE[0], STUDY_POSE[1], z, 0.0, 0.0, 0.0)
    tasks = {name: bars.add(f"set {s}, {m:g} kg, z {poses[name][2] * 1e3:.0f} mm", 1) for name, (s, m) in every.items()}
    with bars:
        for name, (param_set, load) in every.items():

            def update(done: int, total: int, _name: str = name) -> None:
                bars.update(tasks[_name], done, total)

            runs[name] = hold_run(
                param_set, load, plant=plant, duration=duration, seed=seed, pose=poses[name], progress=update
            )
    sets = {name: run_metrics(runs[name], settle, detector) for name in STUDY_RUNS}
    extra = {name: run_metrics(runs[name], settle, detector) for name in runs if name not in STUDY_RUNS}
    platform_ok = sets["0"]["platform_oscillates"] and not sets["2"]["platform_oscillates"]
    torque_ok = all(s["torque_detector_oscillating"] == s["platform_oscillates"] for s in sets.values())
    metrics: dict[str, Any] = {
        "sets": sets,
        "reproduces_paper": bool(platform_ok and torque_ok),
        "extra": extra,
        "findings": {
            "set0_no_payload_unstable_at": [
                name.rsplit("_z", 1)[1] + " mm" for name, e in extra.items() if e["alpha_growth_per_s"] > 0.0
            ],
            "set0_oscillates": sets["0"]["platform_oscillates"],
            "set2_stable": not sets["2"]["platform_oscillates"],
            "set1_no_payload_stable": not sets["1"]["platform_oscillates"],
            "torque_detector_agrees_with_platform": torque_ok,
        },
        "detector": {
            "threshold_nm": detector.threshold,
            "band_hz": list(detector.band),
            "min_prominence": detector.min_prominence,
            "training_runs": training,
        },
        "pose_mm_deg": [v * 1e3 for v in STUDY_POSE[:3]] + [0.0, 0.0, 0.0],
        "duration_s": duration,
        "settle_s": settle,
        "seed": seed,
        "plant": plant.name,
    }
    _plot(out_dir / "control_params.png", runs)
    _report(out_dir, metrics)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _plot(path: Path, runs: dict[str, HoldRun]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    for _name, run in runs.items():
        label = f"set {run.param_set}, {run.payload_kg:g} kg"
        left.plot(run.time, np.degrees(run.platform_alpha), lw=0.9, label=label)
        right.plot(run.time, run.torque, lw=0.9, label=label)
    left.set_xlabel("time [s]")
    left.set_ylabel("platform α [deg]")
    right.set_xlabel("time [s]")
    right.set_ylabel("mover 1 α-axis torque [Nm]")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Platform α (left) and mover 1 α torque (right), simulation")
    fig.savefig(path, dpi=90)


def _report(out_dir: Path, metrics: dict[str, Any]) -> None:
    from magbot6d.report import markdown_table, write_markdown

    rows = []
    for name, s in {**metrics["sets"], **metrics["extra"]}.items():
        rows.append(
            [
                f"set 0 (extra), z {name.rsplit('_z', 1)[1]} mm" if name not in metrics["sets"] else f"set {name}",
                f"{s['payload_kg']:g} kg",
                f"{s['alpha_rms_deg']:.4g}",
                f"{s['torque_rms_nm']:.4g}",
                f"{s['dominant_hz']:.1f}",
                "yes" if s["platform_oscillates"] else "no",
                "yes" if s["torque_detector_oscillating"] else "no",
                "yes" if s["torque_detector_unstable"] else "no",
                f"{s['alpha_growth_per_s']:+.2f}",
            ]
        )
    f = metrics["findings"]
    verdict = (
        "**The simulation reproduces the paper's finding**"
        if metrics["reproduces_paper"]
        else "**The simulation does not reproduce the paper's finding**"
    )
    text = (
        f"{verdict}: set 0 with 1 kg {'oscillates' if f['set0_oscillates'] else 'does not oscillate'}, set 2 with "
        f"1 kg is {'stable' if f['set2_stable'] else 'not stable'}, set 1 without payload is "
        f"{'stable' if f['set1_no_payload_stable'] else 'not stable'}; the torque-only detector "
        f"{'agrees' if f['torque_detector_agrees_with_platform'] else 'does not agree'} with the platform "
        "measurement on every run of the paper's figure. Beyond the figure (paper: set 0 oscillates with and "
        "without payload): set 0 without payload "
        + (
            "is unstable (platform α ring grows) at z = "
            + ", ".join(f["set0_no_payload_unstable_at"])
            + " and decays at the other heights, so in the simulation it depends on the pose."
            if f["set0_no_payload_unstable_at"]
            else "decays at every height tried: the simulation does not reproduce that part."
        )
    )
    det = metrics["detector"]
    training = markdown_table(
        ["set", "payload", "platform α RMS [deg]", "label"],
        [
            [
                r["param_set"],
                f"{r['payload_kg']:g} kg (40 mm off-centre)",
                f"{r['alpha_rms_deg']:.4g}",
                "oscillating" if r["oscillating"] else "stable",
            ]
            for r in det["training_runs"]
        ],
    )
    sections = [
        (
            "Setup",
            f"Set pose {metrics['pose_mm_deg'][:3]} mm, level; payload at the platform centre; movers kicked with "
            f"a random velocity (0.01 m/s std, seed {metrics['seed']}); {metrics['duration_s']:g} s hold, "
            f"metrics after {metrics['settle_s']:g} s. Platform oscillating: α RMS > {PLATFORM_OSCILLATION_DEG} deg.",
        ),
        ("Verdict", text),
        (
            "Metrics",
            markdown_table(
                [
                    "run",
                    "payload",
                    "α RMS [deg]",
                    "torque RMS [Nm]",
                    "dominant [Hz]",
                    "platform oscillates",
                    "torque detector: oscillating",
                    "torque detector: growing",
                    "α growth [1/s]",
                ],
                rows,
            ),
        ),
        (
            "Torque-only detector",
            f"Band {det['band_hz'][0]:g}-{det['band_hz'][1]:g} Hz, threshold {det['threshold_nm']:.4g} Nm on the "
            "band-limited torque RMS (learnt as the log-midpoint between the classes of these training runs, "
            f"which are not the study's runs), spectral prominence >= {det['min_prominence']:g}.\n\n" + training,
        ),
        ("Traces", "![control params](control_params.png)"),
    ]
    write_markdown(out_dir / "report.md", "magbot6d experiment control-params", sections)
