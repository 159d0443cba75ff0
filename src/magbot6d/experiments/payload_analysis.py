"""The payload study's analysis of the movers' mean wrenches: Eq. 8's difference, its PCA and how it shows the
grid, the linear position/mass estimator, and where the payload's moment goes (:mod:`magbot6d.experiments.payload`
explains the statics)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError
from magbot6d.experiments.payload_protocol import WRENCH_COMPONENTS

FloatArray = NDArray[np.float64]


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


class PcaOfDeltas(TypedDict):
    """:func:`pca_of_deltas`: the 2D projection of each Delta_F, how much variance each component explains, the
    components, and each wrench component's importance (sums to 1)."""

    projected: FloatArray
    """(N, 2) projection of each Delta_F."""
    explained_variance_ratio: list[float]
    components: FloatArray
    """(2, 6) principal axes."""
    importance: dict[str, float]


class PcaGrid(TypedDict):
    """:func:`pca_grid`: the affine map's R² to x and y, and each principal component's correlation with them."""

    affine_r_squared: dict[str, float]
    correlation: dict[str, dict[str, float]]


class ErrorSummary(TypedDict):
    """:func:`error_stats` of the estimator's errors."""

    median: float
    max: float
    mean: float


class LoadPath(TypedDict):
    """:func:`load_path_of`: where the payload's moment goes (slopes, N and Nm)."""

    sum_ty_per_mgx: float
    sum_tx_per_mgy: float
    max_abs_delta_fz_n: float
    max_moment_nm: float


def by_component(values: FloatArray) -> dict[str, float]:
    """``values`` (6,) by the names of :data:`WRENCH_COMPONENTS`."""
    return dict(zip(WRENCH_COMPONENTS, (float(v) for v in values), strict=True))


def pca_of_deltas(deltas: FloatArray) -> PcaOfDeltas:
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


def pca_grid(projected: FloatArray, positions: list[tuple[float, float]]) -> PcaGrid:
    """How well the 2D PCA projection shows the grid: correlation of each component with x and y, and the R² of
    the best affine map from (PC1, PC2) to the positions (1: the projection is the grid, up to an affine map)."""
    p = np.asarray(projected, dtype=float)
    xy = np.asarray(positions, dtype=float)
    design = np.column_stack([p, np.ones(len(p))])
    coef, *_ = np.linalg.lstsq(design, xy, rcond=None)
    fitted = design @ coef
    out: PcaGrid = {"affine_r_squared": {}, "correlation": {}}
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
    """Linear map from the 12-D mean wrench to (m, m x, m y); see :mod:`magbot6d.experiments.payload`."""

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


def error_stats(values: list[float]) -> ErrorSummary:
    """Median, max and mean of the estimator's errors."""
    arr = np.asarray(values, dtype=float)
    return {"median": float(np.median(arr)), "max": float(np.max(arr)), "mean": float(np.mean(arr))}


def load_path_of(samples: list[WrenchSample]) -> LoadPath:
    """Where the payload's moment goes: slopes of the movers' summed tilt torques against m g x and m g y,
    and the largest Fz difference (see :mod:`magbot6d.experiments.payload`)."""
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
