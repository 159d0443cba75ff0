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
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import Backend, BackendState, SetpointBlock
from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement, require
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

FloatArray = NDArray[np.float64]

STUDY = "experiment payload"
PAPER_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
"""The paper's set pose (480, 360, 205, 0, 0, 0) mm/deg, m and rad."""
PAPER_SET = 2
"""The paper's control parameter set (switched to where the backend can; on a machine configured in the driver)."""
GRID_SPACING = 0.06
"""Spacing of the 3 x 3 grid on the platform, m (assumed)."""
PAPER_MASS = 0.5
"""The paper's payload, kg."""
WRENCH_COMPONENTS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
SCOPE_NOISE = (0.05, 0.05, 0.05, 0.005, 0.005, 0.005)
"""Assumed standard deviation of one scope sample of the controller output in the simulation (N, N, N, Nm, Nm,
Nm)."""
TRAIN_RANGE = (0.08, (0.2, 1.5))
"""Estimator fit set: positions uniform in +-80 mm, masses uniform in 0.2-1.5 kg."""
TEST_MASSES = (0.3, 0.75, 1.2)
"""Estimator test masses on the grid, kg (none of them in the fit set, whose masses are random)."""
TRAIN_RUNS = 40
"""Fit runs of the estimator in the simulation (on a machine 0 by default: each is a placement by hand)."""
BASELINE = "empty"
"""Label of the empty-platform hold."""
HOLD_S, SETTLE_S = 3.0, 1.0
"""Default hold per placement and its start left out of the means on a machine, s (the controllers settle after a
person put the payload on)."""
SIM_HOLD_S, SIM_SETTLE_S = 1.0, 0.5
"""The same in the simulation, whose placement already lets the controllers settle, s."""
WRENCH_NEED = "experiment payload needs both movers' 6D controller wrenches"
NOBODY_TO_PLACE = (
    "a person must place the payload on the platform between the holds (ten times: empty, then nine grid "
    "positions) and press Enter each time; run `magbot6d experiment payload --backend ads ...` in a terminal at "
    "the machine (the input ended or is not interactive)"
)
ESTIMATE_NOTE = (
    "not fitted: the position/mass estimator needs dozens of placements at random positions and several masses "
    "(the simulation fits 40); this run has the grid placements of one mass. Run with train > 0 to place more"
)


def grid_positions(spacing: float = GRID_SPACING) -> dict[str, tuple[float, float]]:
    """The nine positions by the paper's labels (``x-y+`` .. ``x+y-``; x along mover 1 -> mover 2), m."""
    out = {}
    for ly, y in (("+", spacing), ("0", 0.0), ("-", -spacing)):
        for lx, x in (("-", -spacing), ("0", 0.0), ("+", spacing)):
            out[f"x{lx}y{ly}"] = (x, y)
    return out


# ---------------------------------------------------------------------------------------------- placement by hand
Place = Callable[[float, tuple[float, float] | None], None]
"""Put ``mass`` kg at ``(x, y)`` m on the platform, or (0, None) take it off; returns when it is done."""


def placement_prompt(reader: TextIO | None = None, writer: TextIO | None = None) -> Place:
    """A :data:`Place` that asks a person (``writer``, default stderr) and waits for Enter (``reader``, stdin).

    The end of the input raises ConfigError (:data:`NOBODY_TO_PLACE`).
    """
    from magbot6d.experiments.machine import ask_operator

    def place(mass: float, position: tuple[float, float] | None) -> None:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        if position is None:
            question = (
                "take every payload off the platform (the empty platform is the baseline), then press Enter "
                "[platform frame: x from mover 1 to mover 2, y to the left of x, seen from above]: "
            )
        else:
            question = (
                f"place the {mass:g} kg payload at ({position[0] * 1e3:+.0f}, {position[1] * 1e3:+.0f}) mm from "
                "the platform centre, then press Enter: "
            )
        ask_operator(question, src, dst, NOBODY_TO_PLACE)

    return place


class ManualPlacement:
    """``backend`` with someone who places the payload (``place``): offers PayloadPlacement where the plant itself
    cannot (a machine: :func:`placement_prompt`). Everything else is the backend's."""

    def __init__(self, backend: Backend, place: Place) -> None:
        self.backend = backend
        self._place = place

    def place_payload(self, mass: float, position: tuple[float, float]) -> None:
        self._place(float(mass), (float(position[0]), float(position[1])))

    def remove_payload(self) -> None:
        self._place(0.0, None)

    @property
    def cycle_period(self) -> float:
        return self.backend.cycle_period

    @property
    def measures_platform(self) -> bool:
        return self.backend.measures_platform

    def current_state(self) -> BackendState:
        return self.backend.current_state()

    def write_setpoints(self, block: SetpointBlock) -> None:
        self.backend.write_setpoints(block)

    def pending(self) -> int:
        return self.backend.pending()

    def read_states(self) -> list[BackendState]:
        return self.backend.read_states()

    def stop(self) -> None:
        self.backend.stop()

    def close(self) -> None:
        self.backend.close()

    def __getattr__(self, name: str) -> Any:  # the backend's extras (prepare, faulted, ...)
        if name == "backend":
            raise AttributeError(name)
        return getattr(self.backend, name)


# ---------------------------------------------------------------------------------------------- analysis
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


def _components(values: FloatArray) -> dict[str, float]:
    return dict(zip(WRENCH_COMPONENTS, (float(v) for v in values), strict=True))


@dataclass(frozen=True)
class Hold:
    """One placement and the hold after it."""

    label: str
    sample: WrenchSample
    std: FloatArray
    """(2, 6) standard deviation of the wrenches within the averaged window."""
    cycles: int
    record: str | None = None
    """The hold's record file (``holds/<label>.npz``; the grid and the baseline), or None."""

    def to_json(self) -> dict[str, Any]:
        s = self.sample
        return {
            "position_mm": None if s.mass == 0.0 else [s.position[0] * 1e3, s.position[1] * 1e3],
            "mass_kg": s.mass,
            "mover_1": _components(s.mean[0]),
            "mover_2": _components(s.mean[1]),
            "std_mover_1": _components(self.std[0]),
            "std_mover_2": _components(self.std[1]),
            "cycles": self.cycles,
            "record": self.record,
        }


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
    progress: Any = None,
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


def pca_grid(projected: FloatArray, positions: list[tuple[float, float]]) -> dict[str, Any]:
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


# ---------------------------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class PayloadSetup:
    """How the study ran (``to_json``: ``metrics["setup"]``)."""

    pose: tuple[float, ...]
    param_set: int | None
    payload_kg: float
    grid_spacing: float
    fit_runs: int
    test_masses: tuple[float, ...]
    scope_noise: tuple[float, ...] | None
    seed: int
    hold_s: float
    settle_s: float
    placements: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        half, (m_lo, m_hi) = TRAIN_RANGE
        return {
            "pose_mm_deg": [v * 1e3 for v in self.pose[:3]] + [math.degrees(v) for v in self.pose[3:]],
            "param_set": self.param_set,
            "param_set_note": (
                f"switched to set {self.param_set} by the study (the paper's)"
                if self.param_set is not None
                else "configured in the XPlanar driver on the machine (the paper used set 2)"
            ),
            "payload_kg": self.payload_kg,
            "payload_note": "placed by the study, which the simulation weighs exactly"
            if self.scope_noise is not None
            else "the mass the user states (--mass); the machine does not weigh it",
            "grid_spacing_mm": self.grid_spacing * 1e3,
            "fit_runs": self.fit_runs,
            "fit_position_range_mm": half * 1e3,
            "fit_mass_range_kg": [m_lo, m_hi],
            "test_masses_kg": list(self.test_masses),
            "scope_noise": None if self.scope_noise is None else list(self.scope_noise),
            "seed": self.seed,
            "hold_s": self.hold_s,
            "settle_s": self.settle_s,
            "placements": list(self.placements),
        }


@dataclass(frozen=True)
class PayloadResult:
    """What ``experiment payload`` found (``to_json``: the ``metrics.json`` object)."""

    grid: dict[str, Hold]
    baseline: Hold
    pca: dict[str, Any]
    estimate: dict[str, dict[str, float]] | None
    estimator_test: list[dict[str, Any]]
    setup: PayloadSetup
    backend: str
    plant: str
    runtime_s: float = 0.0

    @property
    def explained_variance(self) -> list[float]:
        return list(self.pca["explained_variance_ratio"])

    def load_path(self) -> dict[str, float]:
        """From the grid samples less the empty-platform baseline (the payload's own share)."""
        base = self.baseline.sample.mean
        return _load_path([replace(h.sample, mean=h.sample.mean - base) for h in self.grid.values()])

    def to_json(self) -> dict[str, Any]:
        baseline = self.baseline.to_json()
        baseline["delta_f"] = _components(self.baseline.sample.delta)
        return {
            "pca_explained_variance": self.explained_variance,
            "estimate": self.estimate,
            "estimate_note": None if self.estimate is not None else ESTIMATE_NOTE,
            "importance": dict(self.pca["importance"]),
            "load_path": self.load_path(),
            "load_path_note": "from the grid samples less the empty-platform baseline (the payload's own share)",
            "delta_f": {label: _components(h.sample.delta) for label, h in self.grid.items()},
            "pca_projection": {
                label: [float(v) for v in p] for label, p in zip(self.grid, self.pca["projected"], strict=True)
            },
            "pca_grid": pca_grid(self.pca["projected"], [h.sample.position for h in self.grid.values()]),
            "estimator_test": list(self.estimator_test),
            "samples": {label: h.to_json() for label, h in self.grid.items()},
            "baseline": baseline,
            "backend": self.backend,
            "setup": self.setup.to_json(),
            "plant": self.plant,
            "runtime_s": self.runtime_s,
        }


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
    estimate, rows = None, []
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


def _report(out_dir: Path, result: PayloadResult) -> None:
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
