"""Tracking accuracy: mean absolute error +- standard deviation between set and actual platform pose.

Definition (paper, section "Single-Axis Positioning Accuracy"): for every sample of a motion, the absolute
difference between the set and the actual platform pose per axis; the figure is the mean over the samples and
the standard deviation of the same per-sample absolute errors (population standard deviation, ddof = 0).
Positions in mm, angles in degrees; angle differences are wrapped into [-180, 180) deg. The paper's multi-axis
rows quote one figure per motion: for translational motions we also give the 3D position error norm
(``position_norm_mm``) and for rotational ones the norm over the three angles (``rotation_norm_deg``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import TypedDict, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.run import ProgressCallback, RunRecord, run
from magbot6d.motion.trajectory import PlatformTrajectory

FloatArray = NDArray[np.float64]

TRACKING_AXES = ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")
"""Metric keys per platform axis, in pose order."""

PAPER_SINGLE_AXIS = {
    "x_mm": (0.44625, 0.33566),
    "y_mm": (0.73238, 0.58874),
    "z_mm": (0.298, 0.29879),
    "alpha_deg": (0.66504, 0.59081),
    "beta_deg": (0.37873, 0.30644),
    "gamma_deg": (0.03046, 0.02348),
}
"""The paper's single-axis accuracy on hardware (VICON), mean absolute error and std (Tab. "Platform
positioning accuracy")."""

PAPER_MULTI_AXIS = {
    "circle_sine_z": (0.64346, 0.27036, "mm"),
    "helix": (0.73013, 0.51699, "mm"),
    "tilt_cos_sin": (1.11194, 0.31887, "deg"),
}
"""The paper's multi-axis accuracy on hardware: (mean, std, unit) per motion."""


@final
class ErrorStats(TypedDict):
    """One axis' (or norm's) absolute tracking errors over a motion's samples (mm or deg)."""

    mae: float
    std: float
    max: float


class ErrorFigure(TypedDict):
    """A headline accuracy figure: mean absolute error and std, with its unit (``mm`` or ``deg``)."""

    mae: float
    std: float
    unit: str


_SCALES = np.array([1e3, 1e3, 1e3, 180.0 / math.pi, 180.0 / math.pi, 180.0 / math.pi])


def pose_errors(set_pose: ArrayLike, actual_pose: ArrayLike) -> FloatArray:
    """(N, 6) signed errors actual - set in mm and deg, angles wrapped into [-180, 180)."""
    s = np.asarray(set_pose, dtype=float)
    a = np.asarray(actual_pose, dtype=float)
    if s.shape != a.shape or s.ndim != 2 or s.shape[1] != 6:
        raise ConfigError(f"set and actual poses must both have shape (N, 6), got {s.shape} and {a.shape}")
    err = a - s
    err[:, 3:] = (err[:, 3:] + math.pi) % (2.0 * math.pi) - math.pi
    return err * _SCALES


def _stat(values: FloatArray) -> ErrorStats:
    return {"mae": float(np.mean(values)), "std": float(np.std(values)), "max": float(np.max(values))}


def tracking_errors(set_pose: ArrayLike, actual_pose: ArrayLike) -> dict[str, ErrorStats]:
    """Per axis ``{"mae", "std", "max"}`` of the absolute errors (mm, deg), plus the two norms.

    Keys: :data:`TRACKING_AXES`, ``position_norm_mm`` (norm of the x, y, z errors) and ``rotation_norm_deg``
    (norm of the alpha, beta, gamma errors).
    """
    err = pose_errors(set_pose, actual_pose)
    if err.shape[0] == 0:
        raise ConfigError("no samples to evaluate")
    if not np.isfinite(err).all():
        raise ConfigError("the actual pose holds NaN (unmeasured samples); evaluate measured samples only")
    out = {key: _stat(np.abs(err[:, i])) for i, key in enumerate(TRACKING_AXES)}
    out["position_norm_mm"] = _stat(np.linalg.norm(err[:, :3], axis=1))
    out["rotation_norm_deg"] = _stat(np.linalg.norm(err[:, 3:], axis=1))
    return out


def record_errors(record: RunRecord, segments: Iterable[str] | str | None = None) -> dict[str, ErrorStats]:
    """:func:`tracking_errors` over the samples of a :class:`~magbot6d.motion.run.RunRecord`.

    ``segments``: a segment name, several names, or a name prefix ending in ``*`` (e.g. ``"sweep *"``); the
    samples of all matching segments are pooled. None: every sample.
    """
    if not isinstance(record, RunRecord):
        raise ConfigError(f"record_errors needs a RunRecord, got {type(record).__name__}")
    index = segment_indices(record, segments)
    return tracking_errors(record.platform_set[index], record.platform_actual[index])


def segment_indices(record: RunRecord, segments: Iterable[str] | str | None) -> NDArray[np.intp]:
    """Sample indices of the named segments of a record (see :func:`record_errors`)."""
    n = len(record)
    if segments is None:
        return np.arange(n)
    names = [segments] if isinstance(segments, str) else list(segments)
    chosen = np.zeros(n, dtype=bool)
    found = False
    for seg in record.segments:
        for name in names:
            if (name.endswith("*") and seg.name.startswith(name[:-1])) or seg.name == name:
                chosen[seg.start : seg.stop] = True
                found = True
    if not found:
        raise ConfigError(f"no segment matches {names!r}")
    return np.nonzero(chosen)[0]


def format_accuracy(metrics: Mapping[str, ErrorStats], axes: Iterable[str] = TRACKING_AXES) -> str:
    """``"x 0.0012 +- 0.0008 mm, ..."`` for the given axes."""
    parts = []
    for key in axes:
        name, unit = key.rsplit("_", 1)
        m = metrics[key]
        parts.append(f"{name} {m['mae']:.4f} +- {m['std']:.4f} {unit}")
    return ", ".join(parts)


def run_simulated(
    trajectory: PlatformTrajectory,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    param_set: int = 1,
    progress: ProgressCallback | None = None,
) -> RunRecord:
    """Run ``trajectory`` on a fresh simulation of ``plant`` reset to the trajectory's start pose.

    The simulation's timestep is the trajectory's period (one physics step per setpoint); alpha/beta use
    control parameter set ``param_set`` (the paper's experiments: 1). Needs the ``sim`` extra (MuJoCo).
    """
    from magbot6d.backends.factory import open_backend

    backend = open_backend(
        "sim",
        plant=plant,
        start_pose=tuple(trajectory.start_pose),
        cycle_period=trajectory.period,
        seed=seed,
        param_set=param_set,
    )
    try:
        return run(trajectory, backend, plant=plant, progress=progress)
    finally:
        backend.close()
