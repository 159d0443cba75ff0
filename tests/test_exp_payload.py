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
    metrics = payload.run_payload(tmp_path, quick=True, progress=False).to_json()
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
    # one implementation: the empty baseline and the grid were held through the one loop, their records kept
    assert metrics["baseline"]["position_mm"] is None and metrics["setup"]["param_set"] == 2
    assert metrics["baseline"]["cycles"] == 500 and metrics["backend"] == "sim"
    assert metrics["pca_grid"]["affine_r_squared"]["x"] > 0.9
    from magbot6d.cell.record import Record

    record = Record.load(metrics["samples"]["x+y-"]["record"])
    assert record.wrench is not None and len(record) == 1001
    assert record.platform_actual is not None  # the simulation's truth beside the controllers' wrenches


def test_sim_backend_places_a_payload_as_a_scene_edit() -> None:
    pytest.importorskip("mujoco")
    from magbot6d.backends.factory import open_backend
    from magbot6d.cell.capabilities import ControlParameterSets, PayloadPlacement
    from magbot6d.errors import BackendError
    from magbot6d.motion.run import platform_pose_now

    backend = open_backend("sim", start_pose=payload.PAPER_POSE, wrench_feedforward=False)
    assert isinstance(backend, PayloadPlacement) and isinstance(backend, ControlParameterSets)
    empty = backend.current_state().mover_wrench
    backend.set_param_set(2)
    backend.place_payload(0.5, (0.06, 0.0))
    sim = backend.simulation  # type: ignore[attr-defined]
    assert sim.param_set == 2 and [(p.mass, p.position) for p in sim.index.payloads] == [(0.5, (0.06, 0.0))]
    assert platform_pose_now(backend) == pytest.approx(payload.PAPER_POSE, abs=1e-9)  # reset where it stood
    loaded = backend.current_state().mover_wrench
    assert empty is not None and loaded is not None
    # 0.5 kg: about m g more on the two movers' z forces together, the moment in the tilt torques
    assert (loaded[:, 2].sum() - empty[:, 2].sum()) == pytest.approx(0.5 * 9.80665, rel=0.02)
    backend.remove_payload()
    assert backend.simulation.index.payloads == ()  # type: ignore[attr-defined]
    from magbot6d.motion.trajectory import PlatformTrajectory

    backend.write_setpoints(PlatformTrajectory.dwell(payload.PAPER_POSE, 0.01).to_setpoints())
    with pytest.raises(BackendError, match="queued"):
        backend.place_payload(0.5, (0.0, 0.0))
    backend.close()


def test_a_backend_without_placement_is_refused_before_anything_moves(tmp_path) -> None:
    pytest.importorskip("mujoco")
    from magbot6d.backends.factory import open_backend

    inner = open_backend("sim", start_pose=payload.PAPER_POSE, wrench_feedforward=False)
    moved: list[int] = []

    class Plain(payload.ManualPlacement):
        """The backend protocol only: no PayloadPlacement."""

        place_payload = None  # type: ignore[assignment]
        remove_payload = None  # type: ignore[assignment]

        def write_setpoints(self, block) -> None:  # type: ignore[no-untyped-def]
            moved.append(len(block))
            super().write_setpoints(block)

    with pytest.raises(ConfigError, match="experiment payload needs PayloadPlacement"):
        payload.run_payload(tmp_path, Plain(inner, lambda m, p: None), progress=False)
    assert moved == []
    inner.close()
