"""``experiment control-params``: the XPlanar default gains against the MagBot's parameter sets, on any backend.

Paper, "Low-level Control Parameters": with 1 kg glued to the platform centre, parameter set 0 (XPlanar default)
makes the platform oscillate as soon as the movers levitate, set 2 keeps it still, and the oscillation shows
equally in the torque of mover 1's alpha axis.

Protocol (one implementation, :func:`run_control_params`): holds at a set pose, each a plan run through the one
execution loop (:func:`~magbot6d.experiments.machine.hold_at`); the metrics come from the record.

* On a backend that switches the parameter set and places a payload (the capabilities
  :class:`~magbot6d.cell.capabilities.ControlParameterSets` and :class:`~magbot6d.cell.capabilities.PayloadPlacement`:
  the simulation), the paper's runs: set 0 with 1 kg at the platform centre, set 2 with 1 kg, set 1 without payload
  (the set the paper uses for its other experiments), and set 0 without payload at :data:`EXTRA_HEIGHTS`. In the
  simulation every placement resets the scene with a small random velocity kick of the movers
  (:data:`PERTURBATION`, seeded), as the movers start levitating.
* On a machine (the set is configured in the XPlanar driver; the user states which, ``--set``): one hold at the
  pose the platform stands at, with whatever it carries.

Metrics after ``settle`` s, on every backend: RMS of mover 1's alpha-axis torque about its mean (Nm), its dominant
frequency (Hz) and the torque-only verdict of :mod:`magbot6d.experiments.oscillation`. Where the record carries the
platform's true pose (the simulation), the report adds beside them the RMS of the platform alpha (deg), the
ground-truth verdict (alpha RMS above :data:`PLATFORM_OSCILLATION_DEG`) and how often the torque-only verdict
agrees with it. Nothing in the model is tuned for this: the published gains meet the MagBot's inertia and coupling
(docs/simulation.md).

``reproduces_paper`` (the paper's runs only) is True when set 0 oscillates, set 2 is still, and the torque-only
detector, with its threshold learnt on *other* runs (0.5 kg 40 mm off-centre, set 0 / 1 / 2; in the simulation
with another seed), reaches the same verdicts from the torques alone. On a machine the detector keeps its default
threshold.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, missing, require
from magbot6d.cell.record import Record
from magbot6d.errors import ConfigError
from magbot6d.experiments.machine import NO_WRENCH_MESSAGE, check_hold, hold_window
from magbot6d.experiments.oscillation import OscillationDetector, features
from magbot6d.geometry import LAB_PLANT, Plant

FloatArray = NDArray[np.float64]

STUDY = "experiment control-params"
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
"""Assumed standard deviation of one scope sample of a mover torque in the simulation, Nm (as in the payload study;
a machine's torques are measured and keep their own noise)."""
PERTURBATION = 0.01
"""Standard deviation of the simulation's random mover velocity kick after each placement, m/s."""
TRAINING_RUNS = ((0, 0.5), (1, 0.5), (2, 0.5))
"""Detector training runs: (parameter set, payload kg) with the payload 40 mm off-centre."""
TRAINING_POSITION = (0.04, 0.0)
"""Where the training runs' payload sits on the platform, m."""


@dataclass(frozen=True)
class HoldRun:
    """One hold: traces of every cycle, sampled every ``period`` s."""

    param_set: int | None
    """The parameter set of the hold (None: the one configured on the machine, not stated)."""
    payload_kg: float | None
    """The payload placed for it, kg (None: not placed by the study, whatever the platform carries)."""
    time: FloatArray
    platform_alpha: FloatArray | None
    """Platform alpha, rad, where the record carries the platform's true pose (the simulation); else None."""
    torque: FloatArray
    """Mover 1 alpha-axis torque (controller output), Nm."""
    period: float
    record: Record | None = field(default=None, compare=False)
    """The hold's record (the executed plan with actual poses and wrenches)."""


def simulated_plant(plant: Plant = LAB_PLANT, *, seed: int = 0, pose: tuple[float, ...] = STUDY_POSE) -> Backend:
    """The study's simulated plant: a simulation backend at ``pose`` whose placements kick the movers
    (:data:`PERTURBATION`, seeded with ``seed``); close it after use.

    Without the MagBot's wrench feed-forward: at rest it is the static load, which the integrators hold anyway.
    """
    from magbot6d.backends.factory import open_backend

    return open_backend(
        "sim", plant=plant, start_pose=pose, seed=seed, perturbation=PERTURBATION, wrench_feedforward=False
    )


def hold_run(
    backend: Backend,
    param_set: int | None,
    payload_kg: float | None,
    *,
    plant: Plant = LAB_PLANT,
    duration: float = 4.0,
    seed: int = 0,
    payload_position: tuple[float, float] = (0.0, 0.0),
    pose: tuple[float, ...] = STUDY_POSE,
    torque_noise: float = 0.0,
    name: str = "hold",
    progress: Any = None,
) -> HoldRun:
    """Hold ``pose`` for ``duration`` s on ``backend``; mover 1's alpha torque and, where known, the platform alpha.

    ``param_set``: switch to it first (the backend must offer ControlParameterSets), or None: leave the set as
    configured. ``payload_kg``: place that payload at ``payload_position`` first (0: take it off; PayloadPlacement),
    or None: leave the platform as it is. The approach to ``pose`` runs before both. ``torque_noise`` Nm of white
    scope noise (seeded by ``seed``, the set and the payload) is added to the torque: the simulation's assumed scope
    noise; 0 for measured torques.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration must be > 0 s, got {duration!r}")
    from magbot6d.experiments.machine import approach, hold_at

    if param_set is not None:
        require(backend, f"{STUDY} (a hold with parameter set {param_set})", ControlParameterSets)
    if payload_kg is not None:
        require(backend, f"{STUDY} (a hold with {payload_kg:g} kg placed)", PayloadPlacement)
    if backend.current_state().mover_wrench is None:
        raise ConfigError(NO_WRENCH_MESSAGE)
    approach(backend, pose, plant=plant, name=name)
    if param_set is not None and isinstance(backend, ControlParameterSets):
        backend.set_param_set(param_set)
    if payload_kg is not None and isinstance(backend, PayloadPlacement):
        if payload_kg > 0.0:
            backend.place_payload(payload_kg, payload_position)
        else:
            backend.remove_payload()
    record = hold_at(backend, pose, duration, plant=plant, name=name, progress=progress)
    if record.wrench is None or not np.isfinite(record.wrench[:, 0, 3]).all():
        raise ConfigError(NO_WRENCH_MESSAGE + f" (some cycles of the {name} hold came without wrenches)")
    torque = np.array(record.wrench[:, 0, 3], dtype=float)
    if torque_noise > 0.0:
        kg = 0.0 if payload_kg is None else payload_kg
        rng = np.random.default_rng([seed, 0 if param_set is None else param_set, round(kg * 1000)])
        torque = torque + rng.normal(0.0, torque_noise, torque.shape)
    alpha = None if record.platform_actual is None else np.array(record.platform_actual[:, 0, 3], dtype=float)
    return HoldRun(param_set, payload_kg, np.array(record.time), alpha, torque, backend.cycle_period, record)


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one hold after settling: the torque-only ones on every backend, the platform's where known."""

    param_set: int | None
    payload_kg: float | None
    torque_rms_nm: float
    dominant_hz: float
    torque_band_rms_nm: float
    torque_growth_per_s: float
    torque_prominence: float
    torque_detector_oscillating: bool
    torque_detector_unstable: bool
    alpha_rms_deg: float | None = None
    """Platform alpha RMS about its mean, deg (ground truth; None where the platform is not measured)."""
    alpha_growth_per_s: float | None = None
    platform_oscillates: bool | None = None
    """The ground-truth verdict: alpha RMS above :data:`PLATFORM_OSCILLATION_DEG`."""

    @property
    def agrees(self) -> bool | None:
        """Whether the torque-only verdict agrees with the platform's (None where the platform is not known)."""
        if self.platform_oscillates is None:
            return None
        return self.torque_detector_oscillating == self.platform_oscillates

    def to_json(self) -> dict[str, Any]:
        return {
            "param_set": self.param_set,
            "payload_kg": self.payload_kg,
            "alpha_rms_deg": self.alpha_rms_deg,
            "torque_rms_nm": self.torque_rms_nm,
            "dominant_hz": self.dominant_hz,
            "torque_band_rms_nm": self.torque_band_rms_nm,
            "torque_growth_per_s": self.torque_growth_per_s,
            "torque_prominence": self.torque_prominence,
            "alpha_growth_per_s": self.alpha_growth_per_s,
            "platform_oscillates": self.platform_oscillates,
            "torque_detector_oscillating": self.torque_detector_oscillating,
            "torque_detector_unstable": self.torque_detector_unstable,
            "torque_agrees_with_platform": self.agrees,
        }


def run_metrics(run: HoldRun, settle: float, detector: OscillationDetector) -> RunMetrics:
    """Metrics of a hold after ``settle`` s (see the module docstring)."""
    window = hold_window(run.time, settle, float(run.time[-1] - run.time[0]))
    torque = run.torque[window]
    f = features(torque, run.period, detector.band)
    truth: dict[str, Any] = {}
    if run.platform_alpha is not None:
        alpha = run.platform_alpha[window]
        alpha_rms = math.degrees(float(np.std(alpha)))
        truth = {
            "alpha_rms_deg": alpha_rms,
            "alpha_growth_per_s": features(alpha, run.period, detector.band).growth_per_s,
            "platform_oscillates": alpha_rms > PLATFORM_OSCILLATION_DEG,
        }
    return RunMetrics(
        param_set=run.param_set,
        payload_kg=run.payload_kg,
        torque_rms_nm=float(np.std(torque)),
        dominant_hz=f.dominant_hz,
        torque_band_rms_nm=f.band_rms,
        torque_growth_per_s=f.growth_per_s,
        torque_prominence=f.prominence,
        torque_detector_oscillating=detector.is_oscillating(torque, run.period),
        torque_detector_unstable=detector.is_unstable(torque, run.period),
        **truth,
    )


@dataclass(frozen=True)
class TrainingRun:
    """One labelled run the detector's threshold was learnt on."""

    param_set: int
    payload_kg: float
    alpha_rms_deg: float
    oscillating: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "param_set": self.param_set,
            "payload_kg": self.payload_kg,
            "alpha_rms_deg": self.alpha_rms_deg,
            "oscillating": self.oscillating,
        }


def train_detector(
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 1,
    duration: float = 3.0,
    settle: float = 1.0,
    torque_noise: float = 0.0,
) -> tuple[OscillationDetector, list[TrainingRun]]:
    """Learn the torque threshold on :data:`TRAINING_RUNS` held on ``backend``, labelled by the platform's alpha RMS
    (the backend must switch sets, place payloads and report the platform's true pose)."""
    stable: list[FloatArray] = []
    ringing: list[FloatArray] = []
    rows: list[TrainingRun] = []
    for param_set, load in TRAINING_RUNS:
        run = hold_run(
            backend,
            param_set,
            load,
            plant=plant,
            duration=duration,
            seed=seed,
            payload_position=TRAINING_POSITION,
            torque_noise=torque_noise,
            name=f"training set {param_set}",
        )
        if run.platform_alpha is None:
            raise ConfigError(f"{STUDY}: training the detector needs the platform's true pose in the record")
        window = hold_window(run.time, settle, duration)
        alpha_rms = math.degrees(float(np.std(run.platform_alpha[window])))
        label = alpha_rms > PLATFORM_OSCILLATION_DEG
        (ringing if label else stable).append(run.torque[window])
        rows.append(TrainingRun(param_set, load, alpha_rms, label))
    if not stable or not ringing:
        return OscillationDetector(), rows  # one class only: keep the default threshold
    return OscillationDetector.fit(stable, ringing, backend.cycle_period), rows


@dataclass(frozen=True)
class Findings:
    """The paper's verdicts, from the ground truth of its runs (the simulation)."""

    set0_no_payload_unstable_at: list[str]
    set0_oscillates: bool
    set2_stable: bool
    set1_no_payload_stable: bool
    torque_detector_agrees_with_platform: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "set0_no_payload_unstable_at": list(self.set0_no_payload_unstable_at),
            "set0_oscillates": self.set0_oscillates,
            "set2_stable": self.set2_stable,
            "set1_no_payload_stable": self.set1_no_payload_stable,
            "torque_detector_agrees_with_platform": self.torque_detector_agrees_with_platform,
        }


@dataclass(frozen=True)
class ControlParamsResult:
    """What ``experiment control-params`` found (``to_json``: the ``metrics.json`` object)."""

    sets: dict[str, RunMetrics]
    extra: dict[str, RunMetrics]
    reproduces_paper: bool | None
    """None where the paper's runs could not be made (a machine: no set switching, no payload placement)."""
    findings: Findings | None
    detector: OscillationDetector
    threshold_source: str
    training_runs: list[TrainingRun]
    backend: str
    param_set_note: str
    pose: tuple[float, ...]
    duration_s: float
    settle_s: float
    seed: int
    plant: str
    records: dict[str, str]
    runtime_s: float = 0.0

    @property
    def runs(self) -> dict[str, RunMetrics]:
        return {**self.sets, **self.extra}

    @property
    def agreement(self) -> dict[str, Any] | None:
        """How often the torque-only verdict agrees with the platform's, over the runs whose platform is known."""
        known = [m.agrees for m in self.runs.values() if m.agrees is not None]
        if not known:
            return None
        return {"runs": len(known), "agree": sum(known), "fraction": sum(known) / len(known)}

    @property
    def measures_platform(self) -> bool:
        return any(m.alpha_rms_deg is not None for m in self.runs.values())

    def to_json(self) -> dict[str, Any]:
        pose = self.pose
        return {
            "sets": {k: v.to_json() for k, v in self.sets.items()},
            "reproduces_paper": self.reproduces_paper,
            "extra": {k: v.to_json() for k, v in self.extra.items()},
            "findings": None if self.findings is None else self.findings.to_json(),
            "agreement": self.agreement,
            "detector": {
                "threshold_nm": self.detector.threshold,
                "band_hz": list(self.detector.band),
                "min_prominence": self.detector.min_prominence,
                "threshold_source": self.threshold_source,
                "training_runs": [r.to_json() for r in self.training_runs],
            },
            "backend": self.backend,
            "platform_alpha": "simulation truth" if self.measures_platform else None,
            "platform_alpha_note": (
                "platform alpha from the simulation's true platform pose, beside the torque-only verdict"
                if self.measures_platform
                else "no platform alpha trace: the backend does not measure the platform (no motion capture); "
                "the verdict comes from mover 1's alpha torque alone"
            ),
            "param_set_note": self.param_set_note,
            "pose_mm_deg": [v * 1e3 for v in pose[:3]] + [math.degrees(v) for v in pose[3:]],
            "duration_s": self.duration_s,
            "settle_s": self.settle_s,
            "seed": self.seed,
            "plant": self.plant,
            "records": dict(self.records),
            "record": next(iter(self.records.values())) if len(self.records) == 1 else None,
            "runtime_s": self.runtime_s,
        }


def _paper_runs() -> dict[str, tuple[int | None, float | None, tuple[float, ...]]]:
    """Name -> (set, payload kg, pose) of the paper's runs and the extra heights."""
    runs: dict[str, tuple[int | None, float | None, tuple[float, ...]]]
    runs = {name: (s, kg, STUDY_POSE) for name, (s, kg) in STUDY_RUNS.items()}
    for z in EXTRA_HEIGHTS:
        runs[f"0_no_payload_z{z * 1e3:.0f}"] = (0, 0.0, (STUDY_POSE[0], STUDY_POSE[1], z, 0.0, 0.0, 0.0))
    return runs


def run_control_params(
    out_dir: Path,
    backend: Backend | None = None,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    duration: float = 4.0,
    settle: float = 1.0,
    param_set: int | None = None,
    progress: bool = True,
    backend_name: str | None = None,
) -> ControlParamsResult:
    """Run the study on ``backend`` (None: the study's :func:`simulated_plant`, closed at the end); write
    ``report.md``, ``control_params.png``, ``records/<run>.npz`` and ``metrics.json``; return the result.

    ``param_set``: on a backend that cannot switch sets, the set the user states is configured (reported, not
    applied). Raises ConfigError before anything moves for bad options or a backend without controller wrenches.
    """
    from contextlib import ExitStack

    from magbot6d.experiments.runner import ProgressBars, write_json
    from magbot6d.motion.run import platform_pose_now

    check_hold(duration, settle)
    started = time.perf_counter()
    with ExitStack() as stack:
        simulated = backend is None
        if backend is None:
            backend = simulated_plant(plant, seed=seed)
            stack.callback(backend.close)
        name = backend_name or ("sim" if simulated else type(backend).__name__)
        paper = not missing(backend, ControlParameterSets, PayloadPlacement)
        if paper and param_set is not None:
            raise ConfigError(
                f"param_set names the set configured on a machine; this backend switches sets itself (0, 1, 2): "
                f"drop it ({param_set!r})"
            )
        if backend.current_state().mover_wrench is None:
            raise ConfigError(NO_WRENCH_MESSAGE)
        noise = TORQUE_NOISE_NM if simulated else 0.0
        out_dir.mkdir(parents=True, exist_ok=True)
        training: list[TrainingRun] = []
        detector, source = OscillationDetector(), "default (oscillation.DEFAULT_THRESHOLD_NM), not learnt here"
        protocol: dict[str, tuple[int | None, float | None, tuple[float, ...]]]
        if paper:
            if backend.measures_platform:  # labels need the platform's true alpha
                trainer = backend
                if simulated:  # the training runs kick the movers with another seed
                    trainer = simulated_plant(plant, seed=seed + 1)
                    stack.callback(trainer.close)
                detector, training = train_detector(
                    trainer, plant=plant, seed=seed + 1, duration=min(duration, 3.0), settle=settle, torque_noise=noise
                )
                source = (
                    "learnt on the training runs: the log-midpoint between their classes, labelled by the true alpha"
                )
            protocol = _paper_runs()
            pose: tuple[float, ...] = STUDY_POSE
        else:
            pose = tuple(float(v) for v in platform_pose_now(backend, plant))
            protocol = {"configured" if param_set is None else str(param_set): (None, None, pose)}
        runs: dict[str, HoldRun] = {}
        bars = ProgressBars(enabled=progress)
        label = {
            n: f"{name}: " + (f"hold {duration:g} s" if s is None else f"set {s}, {kg:g} kg, z {p[2] * 1e3:.0f} mm")
            for n, (s, kg, p) in protocol.items()
        }
        tasks = {n: bars.add(label[n], 1) for n in protocol}
        with bars:
            for run_name, (s, kg, where) in protocol.items():

                def update(done: int, total: int, _name: str = run_name) -> None:
                    bars.update(tasks[_name], done, total)

                run = hold_run(
                    backend,
                    s,
                    kg,
                    plant=plant,
                    duration=duration,
                    seed=seed,
                    pose=where,
                    torque_noise=noise,
                    name=f"run {run_name}",
                    progress=update,
                )
                runs[run_name] = run if s is not None else replace(run, param_set=param_set)
    records = {}
    for run_name, run in runs.items():
        assert run.record is not None
        records[run_name] = str(run.record.save(out_dir / "records" / f"{run_name}.npz"))
    metrics = {n: run_metrics(r, settle, detector) for n, r in runs.items()}
    sets = {n: m for n, m in metrics.items() if not paper or n in STUDY_RUNS}
    extra = {n: m for n, m in metrics.items() if paper and n not in STUDY_RUNS}
    findings, reproduces = None, None
    if paper and all(m.platform_oscillates is not None for m in metrics.values()):
        torque_ok = all(bool(m.agrees) for m in sets.values())
        findings = Findings(
            set0_no_payload_unstable_at=[
                n.rsplit("_z", 1)[1] + " mm" for n, e in extra.items() if (e.alpha_growth_per_s or 0.0) > 0.0
            ],
            set0_oscillates=bool(sets["0"].platform_oscillates),
            set2_stable=not sets["2"].platform_oscillates,
            set1_no_payload_stable=not sets["1"].platform_oscillates,
            torque_detector_agrees_with_platform=torque_ok,
        )
        reproduces = bool(findings.set0_oscillates and findings.set2_stable and torque_ok)
    if paper:
        note = "the study switched the sets itself (0, 1, 2)"
    else:
        note = "the parameter set is configured in the XPlanar driver on the machine, not from Python; " + (
            "not stated (--set)" if param_set is None else f"the user states set {param_set} is configured"
        )
    result = ControlParamsResult(
        sets=sets,
        extra=extra,
        reproduces_paper=reproduces,
        findings=findings,
        detector=detector,
        threshold_source=source,
        training_runs=training,
        backend=name,
        param_set_note=note,
        pose=pose,
        duration_s=duration,
        settle_s=settle,
        seed=seed,
        plant=plant.name,
        records=records,
    )
    _plot(out_dir / "control_params.png", runs)
    _report(out_dir, result)
    result = replace(result, runtime_s=time.perf_counter() - started)
    write_json(out_dir / "metrics.json", result.to_json())
    return result


def _plot(path: Path, runs: dict[str, HoldRun]) -> None:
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
    fig.savefig(path, dpi=90)


def _yes(value: bool | None) -> str:
    return "–" if value is None else ("yes" if value else "no")


def _num(value: float | None, spec: str) -> str:
    return "–" if value is None or not math.isfinite(value) else format(value, spec)


def _report(out_dir: Path, result: ControlParamsResult) -> None:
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
