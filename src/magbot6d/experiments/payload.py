"""``experiment payload``: where the payload sits, read from the movers' wrenches (paper Eq. 8, PCA), and more.

Paper, "Mover Wrenches and Payload Placement": 0.5 kg at nine positions of a 3 x 3 grid on the platform, movers
levitating at 1 mm, set pose (480, 360, 205, 0, 0, 0) mm/deg, control set 2; per position the mean difference
of the two movers' 6D wrenches, ``Delta_F = mean_j(F_j1 - F_j2)`` (Eq. 8); a PCA of the nine ``Delta_F`` to 2D
shows the grid, and the z and x components matter most.

One implementation on every backend (:func:`run_payload`): the platform holds the set pose, reached by a guarded
approach; the payload is placed through the :class:`~magbot6d.cell.capabilities.PayloadPlacement` capability
(the simulation edits its scene; on a machine :class:`ManualPlacement` asks a person at a prompt); each placement
is followed by a hold (:func:`~magbot6d.experiments.machine.hold_at`, a plan through the one execution loop), whose
last ``hold - settle`` s of the controllers' wrenches in the record are averaged. First the empty platform (the
baseline), then the grid; with ``train`` > 0 also random placements to fit, and the grid at other masses to score,
an estimator of the payload's position (x, y on the platform) and mass from the *full* 12-D mean wrench. The
statics are linear in (m, m x, m y) at a fixed pose (the controllers' integrators hold the pose), so the
estimator is a linear least-squares map from the wrench to (m, m x, m y), then x = (m x) / m. Every verdict comes
from the wrenches, so it is made the same way on a machine.

The simulation's wrenches are exact model outputs: the study adds an assumed scope noise (:data:`SCOPE_NOISE`) to
them; a machine's wrenches are measured and keep their own. The grid spacing is not published;
:data:`GRID_SPACING` (60 mm on the 200 mm simulated platform) is assumed.

Finding (docs/experiments.md): with two ideal parallelograms the vertical load splits equally between the
movers whatever the payload's x; its moment goes into both movers' tilt torques and cancels in Eq. 8's
difference, so Delta_F keeps only the tilt transmissions' yaw-torque signature (Fy, Tz), not the paper's z and
x components. The full 12-D wrench keeps the moment, hence the estimator uses it.

The study is split by concept: its protocol's constants (:mod:`~magbot6d.experiments.payload_protocol`), the
placement by hand (:mod:`~magbot6d.experiments.payload_placement`), the analysis of the wrenches
(:mod:`~magbot6d.experiments.payload_analysis`), the typed results (:mod:`~magbot6d.experiments.payload_results`)
and the report (:mod:`~magbot6d.experiments.payload_report`); this module runs it (:func:`measure`,
:func:`run_payload`) and keeps every name importable from here.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, require
from magbot6d.errors import ConfigError
from magbot6d.experiments.payload_analysis import FloatArray as FloatArray
from magbot6d.experiments.payload_analysis import PayloadEstimator as PayloadEstimator
from magbot6d.experiments.payload_analysis import WrenchSample as WrenchSample
from magbot6d.experiments.payload_analysis import error_stats as _stats
from magbot6d.experiments.payload_analysis import pca_grid as pca_grid
from magbot6d.experiments.payload_analysis import pca_of_deltas as pca_of_deltas
from magbot6d.experiments.payload_placement import ManualPlacement as ManualPlacement
from magbot6d.experiments.payload_placement import Place as Place
from magbot6d.experiments.payload_placement import placement_prompt as placement_prompt
from magbot6d.experiments.payload_protocol import BASELINE as BASELINE
from magbot6d.experiments.payload_protocol import ESTIMATE_NOTE as ESTIMATE_NOTE
from magbot6d.experiments.payload_protocol import GRID_SPACING as GRID_SPACING
from magbot6d.experiments.payload_protocol import HOLD_S as HOLD_S
from magbot6d.experiments.payload_protocol import NOBODY_TO_PLACE as NOBODY_TO_PLACE
from magbot6d.experiments.payload_protocol import PAPER_MASS as PAPER_MASS
from magbot6d.experiments.payload_protocol import PAPER_POSE as PAPER_POSE
from magbot6d.experiments.payload_protocol import PAPER_SET as PAPER_SET
from magbot6d.experiments.payload_protocol import SCOPE_NOISE as SCOPE_NOISE
from magbot6d.experiments.payload_protocol import SETTLE_S as SETTLE_S
from magbot6d.experiments.payload_protocol import SIM_HOLD_S as SIM_HOLD_S
from magbot6d.experiments.payload_protocol import SIM_SETTLE_S as SIM_SETTLE_S
from magbot6d.experiments.payload_protocol import STUDY as STUDY
from magbot6d.experiments.payload_protocol import TEST_MASSES as TEST_MASSES
from magbot6d.experiments.payload_protocol import TRAIN_RANGE as TRAIN_RANGE
from magbot6d.experiments.payload_protocol import TRAIN_RUNS as TRAIN_RUNS
from magbot6d.experiments.payload_protocol import WRENCH_COMPONENTS as WRENCH_COMPONENTS
from magbot6d.experiments.payload_protocol import WRENCH_NEED as WRENCH_NEED
from magbot6d.experiments.payload_protocol import grid_positions as grid_positions
from magbot6d.experiments.payload_report import delta_table as delta_table
from magbot6d.experiments.payload_report import plot_pca as _plot
from magbot6d.experiments.payload_report import write_report as _report
from magbot6d.experiments.payload_results import EstimatorTest, PayloadEstimate
from magbot6d.experiments.payload_results import Hold as Hold
from magbot6d.experiments.payload_results import PayloadResult as PayloadResult
from magbot6d.experiments.payload_results import PayloadSetup as PayloadSetup
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.motion.run import ProgressCallback


def measure(
    backend: Backend,
    mass: float,
    position: tuple[float, float] | None,
    *,
    plant: Plant = LAB_PLANT,
    pose: tuple[float, ...] = PAPER_POSE,
    hold: float = SIM_HOLD_S,
    settle: float = SIM_SETTLE_S,
    rng: np.random.Generator | None = None,
    noise: tuple[float, ...] | None = None,
    label: str = "hold",
    save: Path | None = None,
    progress: ProgressCallback | None = None,
) -> Hold:
    """Place ``mass`` at ``position`` (None or mass 0: take the payload off), hold ``pose`` for ``hold`` s; the mean
    wrenches of the hold's last ``hold - settle`` s, with ``noise`` (per component, drawn from ``rng``) added."""
    from magbot6d.experiments.machine import hold_at, no_wrench_message

    require(backend, STUDY, PayloadPlacement)
    placement = cast(PayloadPlacement, backend)
    if position is None or mass == 0.0:
        placement.remove_payload()
        mass, position = 0.0, (0.0, 0.0)
    else:
        placement.place_payload(mass, position)
    record = hold_at(backend, pose, hold, plant=plant, name=label, progress=progress)
    n = round((hold - settle) / backend.cycle_period)
    if record.wrench is None or not np.isfinite(record.wrench[-n:]).all():
        raise ConfigError(no_wrench_message(WRENCH_NEED) + f" (some cycles of the {label} hold came without)")
    trace = np.array(record.wrench[-n:], dtype=float)
    if rng is not None and noise is not None:
        trace = trace + rng.normal(0.0, 1.0, trace.shape) * np.asarray(noise)
    path = None if save is None else str(record.save(save))
    sample = WrenchSample(float(mass), (float(position[0]), float(position[1])), trace.mean(axis=0))
    return Hold(label, sample, trace.std(axis=0), int(trace.shape[0]), path)


def run_payload(
    out_dir: Path,
    backend: Backend | None = None,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    train: int | None = None,
    quick: bool = False,
    progress: bool = True,
    mass: float = PAPER_MASS,
    spacing: float = GRID_SPACING,
    hold: float | None = None,
    settle: float | None = None,
    pose: tuple[float, ...] = PAPER_POSE,
    backend_name: str | None = None,
) -> PayloadResult:
    """Run the study on ``backend`` (None: a simulation at ``pose``, closed at the end); write ``report.md``,
    ``payload_pca.png``, ``holds/<label>.npz`` (baseline and grid) and ``metrics.json``; return the result.

    ``backend`` must offer PayloadPlacement (a machine: wrap it in a :class:`ManualPlacement`). ``train``: fit
    runs of the estimator (default :data:`TRAIN_RUNS` in the simulation, 0 elsewhere: no estimator); ``quick``: at
    most 12 fit runs and one test mass. ``mass`` (kg) and ``spacing`` (m): the payload and the grid. ``hold`` and
    ``settle`` (s): each hold and its start left out (defaults :data:`SIM_HOLD_S`/:data:`SIM_SETTLE_S` in the
    simulation, :data:`HOLD_S`/:data:`SETTLE_S` elsewhere). Raises ConfigError before anything moves for bad
    options, a backend without the capability or without controller wrenches.
    """
    from contextlib import ExitStack

    from magbot6d.experiments.machine import approach, check_hold, no_wrench_message
    from magbot6d.experiments.runner import ProgressBars, write_json

    started = time.perf_counter()
    simulated = backend is None
    hold = (SIM_HOLD_S if simulated else HOLD_S) if hold is None else hold
    settle = (SIM_SETTLE_S if simulated else SETTLE_S) if settle is None else settle
    n_train = (TRAIN_RUNS if simulated else 0) if train is None else train
    if not (math.isfinite(mass) and mass > 0.0):
        raise ConfigError(f"the payload mass must be > 0 kg, got {mass!r}")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ConfigError(f"the grid spacing must be > 0 mm, got {spacing * 1e3!r} mm")
    if n_train < 0 or 0 < n_train < 4:
        raise ConfigError(f"train is 0 (no estimator) or at least 4 fit runs, got {n_train}")
    check_hold(hold, settle, ("hold", "settle"))
    if round((hold - settle) * 1e3) < 16:
        raise ConfigError(f"hold - settle must leave at least 16 ms to average, got {(hold - settle) * 1e3:g} ms")
    n_train = min(n_train, 12) if quick else n_train
    test_masses = (TEST_MASSES[:1] if quick else TEST_MASSES) if n_train else ()
    noise = SCOPE_NOISE if simulated else None
    with ExitStack() as stack:
        if backend is None:
            from magbot6d.backends.factory import open_backend

            # no wrench feed-forward: at rest it is the static load, which the integrators hold anyway
            backend = open_backend("sim", plant=plant, start_pose=pose, param_set=PAPER_SET, wrench_feedforward=False)
            stack.callback(backend.close)
        name = backend_name or ("sim" if simulated else type(backend).__name__)
        require(backend, STUDY, PayloadPlacement)
        if backend.current_state().mover_wrench is None:
            raise ConfigError(no_wrench_message(WRENCH_NEED))
        out_dir.mkdir(parents=True, exist_ok=True)
        param_set = None
        if isinstance(backend, ControlParameterSets):
            backend.set_param_set(PAPER_SET)
            param_set = PAPER_SET
        rng = np.random.default_rng(seed)
        grid = grid_positions(spacing)
        half, (m_lo, m_hi) = TRAIN_RANGE
        common = partial(measure, backend, plant=plant, pose=pose, hold=hold, settle=settle, noise=noise)
        bars = ProgressBars(enabled=progress and simulated)  # on a machine the prompts come between the holds
        t_grid = bars.add(f"{name}: empty platform and the grid ({mass:g} kg, 9 positions)", 1 + len(grid))
        t_train = bars.add(f"{name}: estimator fit set ({n_train} runs)", max(n_train, 1))
        t_test = bars.add(
            f"{name}: estimator test set ({len(grid) * len(test_masses)} runs)", max(1, 9 * len(test_masses))
        )
        with bars:
            approach(backend, pose, plant=plant, name="the set pose")
            holds = out_dir / "holds"
            own = np.random.default_rng([seed, 1])  # the baseline's noise: the grid's and the sets' draws stay
            baseline = common(0.0, None, label=BASELINE, rng=own, save=holds / "empty.npz")
            bars.update(t_grid, 1)
            paper: dict[str, Hold] = {}
            for k, (label, pos) in enumerate(grid.items()):
                paper[label] = common(mass, pos, label=label, rng=rng, save=holds / f"{label}.npz")
                bars.update(t_grid, k + 2)
            fit_set = []
            for k in range(n_train):
                pos = (float(rng.uniform(-half, half)), float(rng.uniform(-half, half)))
                fit_set.append(common(float(rng.uniform(m_lo, m_hi)), pos, label=f"fit {k + 1}", rng=rng))
                bars.update(t_train, k + 1)
            test_set = []
            for k, (m, (label, pos)) in enumerate((m, item) for m in test_masses for item in grid.items()):
                test_set.append(common(m, pos, label=f"test {label} {m:g} kg", rng=rng))
                bars.update(t_test, k + 1)
    pca = pca_of_deltas(np.array([h.sample.delta for h in paper.values()]))
    estimate: PayloadEstimate | None = None
    rows: list[EstimatorTest] = []
    if fit_set:
        estimator = PayloadEstimator.fit([h.sample for h in fit_set])
        pos_err, mass_err = [], []
        for h in test_set:
            sample = h.sample
            m_hat, x_hat, y_hat = estimator.predict(sample.full)
            e_pos = math.hypot(x_hat - sample.position[0], y_hat - sample.position[1]) * 1e3
            e_mass = abs(m_hat - sample.mass) * 1e3
            pos_err.append(e_pos)
            mass_err.append(e_mass)
            rows.append(
                {
                    "label": h.label.split()[1],
                    "mass_g": sample.mass * 1e3,
                    "position_mm": [sample.position[0] * 1e3, sample.position[1] * 1e3],
                    "estimate_mass_g": m_hat * 1e3,
                    "estimate_position_mm": [x_hat * 1e3, y_hat * 1e3],
                    "position_error_mm": e_pos,
                    "mass_error_g": e_mass,
                }
            )
        estimate = {"position_error_mm": _stats(pos_err), "mass_error_g": _stats(mass_err)}
    setup = PayloadSetup(
        pose=tuple(pose),
        param_set=param_set,
        payload_kg=mass,
        grid_spacing=spacing,
        fit_runs=n_train,
        test_masses=tuple(test_masses),
        scope_noise=noise,
        seed=seed,
        hold_s=hold,
        settle_s=settle,
        placements=(BASELINE, *grid),
    )
    result = PayloadResult(paper, baseline, pca, estimate, rows, setup, name, plant.name)
    _plot(out_dir / "payload_pca.png", grid, pca)
    _report(out_dir, result)
    result = replace(result, runtime_s=time.perf_counter() - started)
    write_json(out_dir / "metrics.json", result.to_json())
    return result
