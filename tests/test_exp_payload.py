"""experiment payload: grid labels, PCA, the linear estimator, and a quick run's contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.experiments import payload
from magbot6d.experiments.payload import PayloadEstimator, WrenchSample, grid_positions, pca_of_deltas


def test_grid_labels() -> None:
    grid = grid_positions(0.05)
    assert len(grid) == 9
    assert grid["x-y+"] == (-0.05, 0.05) and grid["x0y0"] == (0.0, 0.0) and grid["x+y-"] == (0.05, -0.05)


def test_pca_importance_follows_the_varying_component() -> None:
    rng = np.random.default_rng(0)
    deltas = np.zeros((9, 6))
    deltas[:, 2] = np.linspace(-1.0, 1.0, 9)  # Fz varies most
    deltas[:, 0] = rng.normal(0.0, 0.2, 9)  # Fx less
    result = pca_of_deltas(deltas)
    assert result["explained_variance_ratio"][0] > 0.8
    assert max(result["importance"], key=result["importance"].get) == "Fz"
    assert sum(result["importance"].values()) == pytest.approx(1.0)
    with pytest.raises(ConfigError):
        pca_of_deltas(np.zeros((2, 6)))


def test_estimator_recovers_a_linear_statics_model() -> None:
    rng = np.random.default_rng(1)
    mixing = rng.normal(size=(12, 3))
    samples = []
    for _ in range(20):
        m, x, y = rng.uniform(0.2, 1.5), rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08)
        wrench = mixing @ np.array([m, m * x, m * y]) + 3.0
        samples.append(WrenchSample(m, (x, y), wrench.reshape(2, 6)))
    est = PayloadEstimator.fit(samples)
    wrench = mixing @ np.array([0.7, 0.7 * 0.03, 0.7 * -0.02]) + 3.0
    m, x, y = est.predict(wrench)
    assert (
        m == pytest.approx(0.7, abs=1e-3) and x == pytest.approx(0.03, abs=1e-4) and y == pytest.approx(-0.02, abs=1e-4)
    )
    with pytest.raises(ConfigError, match="at least 4"):
        PayloadEstimator.fit(samples[:2])


def test_quick_payload_run_contract(tmp_path) -> None:
    pytest.importorskip("mujoco")
    metrics = payload.run_payload(tmp_path, quick=True, progress=False)
    assert len(metrics["pca_explained_variance"]) == 2
    est = metrics["estimate"]
    for key in ("position_error_mm", "mass_error_g"):
        assert set(est[key]) >= {"median", "max"}
    # The simulated statics are linear: positions within a few mm, masses within tens of grams.
    assert est["position_error_mm"]["max"] < 5.0
    assert est["mass_error_g"]["max"] < 30.0
    assert len(metrics["delta_f"]) == 9
    # Ideal parallelograms: equal vertical split, the moment in both movers' tilt torques (docs/experiments.md).
    path = metrics["load_path"]
    assert path["sum_ty_per_mgx"] == pytest.approx(-1.0, abs=0.03)
    assert path["sum_tx_per_mgy"] == pytest.approx(1.0, abs=0.03)
    assert path["max_abs_delta_fz_n"] < 0.05
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["estimate"]["position_error_mm"]["median"] == pytest.approx(est["position_error_mm"]["median"])
    assert (tmp_path / "payload_pca.png").stat().st_size > 10_000
    assert "Eq. 8" in (tmp_path / "report.md").read_text()
