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

The study is split by concept: the protocol and one hold (:mod:`~magbot6d.experiments.control_params_protocol`), the
metrics and the detector's training (:mod:`~magbot6d.experiments.control_params_metrics`), the typed results
(:mod:`~magbot6d.experiments.control_params_results`) and the report
(:mod:`~magbot6d.experiments.control_params_report`); this module runs it (:func:`run_control_params`) and keeps
every name importable from here.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, missing
from magbot6d.errors import ConfigError
from magbot6d.experiments.control_params_metrics import RunMetrics as RunMetrics
from magbot6d.experiments.control_params_metrics import TrainingRun as TrainingRun
from magbot6d.experiments.control_params_metrics import run_metrics as run_metrics
from magbot6d.experiments.control_params_metrics import train_detector as train_detector
from magbot6d.experiments.control_params_protocol import EXTRA_HEIGHTS as EXTRA_HEIGHTS
from magbot6d.experiments.control_params_protocol import PERTURBATION as PERTURBATION
from magbot6d.experiments.control_params_protocol import PLATFORM_OSCILLATION_DEG as PLATFORM_OSCILLATION_DEG
from magbot6d.experiments.control_params_protocol import STUDY as STUDY
from magbot6d.experiments.control_params_protocol import STUDY_POSE as STUDY_POSE
from magbot6d.experiments.control_params_protocol import STUDY_RUNS as STUDY_RUNS
from magbot6d.experiments.control_params_protocol import TORQUE_NOISE_NM as TORQUE_NOISE_NM
from magbot6d.experiments.control_params_protocol import TRAINING_POSITION as TRAINING_POSITION
from magbot6d.experiments.control_params_protocol import TRAINING_RUNS as TRAINING_RUNS
from magbot6d.experiments.control_params_protocol import FloatArray as FloatArray
from magbot6d.experiments.control_params_protocol import HoldRun as HoldRun
from magbot6d.experiments.control_params_protocol import hold_run as hold_run
from magbot6d.experiments.control_params_protocol import paper_runs as _paper_runs
from magbot6d.experiments.control_params_protocol import simulated_plant as simulated_plant
from magbot6d.experiments.control_params_report import plot_traces as _plot
from magbot6d.experiments.control_params_report import write_report as _report
from magbot6d.experiments.control_params_results import ControlParamsResult as ControlParamsResult
from magbot6d.experiments.control_params_results import Findings as Findings
from magbot6d.experiments.machine import NO_WRENCH_MESSAGE, check_hold
from magbot6d.experiments.oscillation import OscillationDetector
from magbot6d.geometry import LAB_PLANT, Plant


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
