"""The studies' typed JSON results: each ``to_json`` gives the keys its TypedDict declares, in the order the
dataclass declares its fields (the JSON contract: same keys, same order), and the row readers refuse the wrong kind.
"""

from __future__ import annotations

import math
from dataclasses import fields

import pytest

from magbot6d.errors import ConfigError
from magbot6d.experiments.accuracy_results import AccuracyRow, figure, ratio
from magbot6d.experiments.application import ApplicationTrial
from magbot6d.experiments.application_results import ApplicationTrialJson
from magbot6d.experiments.docking import FAILURES, rate
from magbot6d.experiments.docking_report import sweep_summary
from magbot6d.experiments.docking_results import SweepRow, SweepRowJson, TrialJson, counted, sweep_row_json, trial_ran
from magbot6d.experiments.docking_trials import Trial
from magbot6d.experiments.hardware_like import IDENTIFIED, HardwareLikeJson, HardwareLikeProfile
from magbot6d.experiments.reconfiguration import Transport, TransportJson


def test_application_trial_json_is_its_fields_in_order() -> None:
    trial = ApplicationTrial(True, "product inside the container", 2.66, [1.0, 2.0, 3.0], [0.5, -0.5, 1.0], 0.2, 1.9)
    out = trial.to_json()
    names = [f.name for f in fields(ApplicationTrial)]
    assert list(out) == names == list(ApplicationTrialJson.__annotations__)
    assert out == {name: getattr(trial, name) for name in names}


def test_transport_json_is_its_fields_and_the_agreement_where_the_truth_decided() -> None:
    names = [f.name for f in fields(Transport)]
    alone = Transport(True, "both movers reached their spots and came back", 3.2, 0.4, 0.3, 0.9)
    assert list(alone.to_json()) == names == [k for k in TransportJson.__annotations__ if k != "agree"]
    judged = Transport(
        False, "the workpiece slipped", 3.2, machine={"success": True, "detail": "", "verdict_source": ""}
    )
    out = judged.to_json()
    assert list(out) == [*names, "agree"] and out["agree"] is False
    assert {k: v for k, v in out.items() if k != "agree"} == {name: getattr(judged, name) for name in names}


def test_hardware_like_profile_json_is_every_field_then_readable() -> None:
    out = IDENTIFIED.to_dict()
    names = [f.name for f in fields(HardwareLikeProfile)]
    assert list(out) == [*names, "readable"] == list(HardwareLikeJson.__annotations__)
    assert all(out[name] == getattr(IDENTIFIED, name) for name in names)
    assert out["readable"]["mover_lag_ms"] == pytest.approx(IDENTIFIED.mover_lag * 1e3)
    assert out["readable"]["alpha_play_deg"] == pytest.approx(math.degrees(IDENTIFIED.alpha_play))


def test_with_parameters_sets_the_fitted_four_and_refuses_another_count() -> None:
    values = (2e-3, 1e-4, 3e-4, math.radians(0.5))
    changed = IDENTIFIED.with_parameters(values)
    assert changed.parameters() == pytest.approx(values)
    assert changed.belt_stiffness == IDENTIFIED.belt_stiffness and changed.alpha_belts == IDENTIFIED.alpha_belts
    with pytest.raises(ConfigError, match="4 values"):
        IDENTIFIED.with_parameters(values[:3])


def test_an_accuracy_row_gives_figures_and_ratios_by_their_kind() -> None:
    row: AccuracyRow = {
        "ideal": {"mae": 0.1, "std": 0.05, "unit": "mm"},
        "paper": {"mae": 0.4, "std": 0.3, "unit": "mm"},
        "hardware_like_over_paper": 1.25,
    }
    assert figure(row, "paper")["mae"] == 0.4
    assert ratio(row, "hardware_like_over_paper") == 1.25
    with pytest.raises(TypeError, match="ratio"):
        figure(row, "hardware_like_over_paper")
    with pytest.raises(TypeError, match="figure"):
        ratio(row, "ideal")


def _docking_trial(kind: str, success: bool | None, failure: str | None = None) -> Trial:
    from magbot6d.experiments.docking_verdicts import Verdict

    machine = Verdict(success, failure, "machine", "load_transfer", {"expected_share_N": 1.5})
    return Trial(kind, success, failure, "truth", (0.001, 0.0, 0.0), 2.0, {"max_station_force_N": 3.0}, machine=machine)


def test_docking_trial_json_is_the_typed_keys_in_order_and_counted_leads_with_success() -> None:
    trial = _docking_trial("pick_up", False, "jam")
    out = trial.to_json()
    assert list(out) == list(TrialJson.__annotations__)
    assert out["metrics"] == trial.metrics and out["metrics"] is not trial.metrics
    assert out["peak_contact_force_N"] == 3.0 and out["offset_mm_deg"] == pytest.approx([1.0, 0.0, 0.0])
    one = counted(out)
    assert list(one) == ["success", "trials", *[k for k in out if k != "success"]]
    assert one["trials"] == 1 and {k: v for k, v in one.items() if k != "trials"} == out
    assert trial_ran(one) and not trial_ran({"success": 0, "trials": 0})


def test_docking_rate_counts_each_failure_class_and_a_sweep_row_json_leaves_its_trials_out() -> None:
    trials = [_docking_trial("drop_off", True), _docking_trial("drop_off", False, "miss")]
    assert rate(trials) == {"success": 1, "trials": 2, "failures": {"jam": 0, "miss": 1, "fall": 0}, "unverified": 0}
    assert list(rate(trials)["failures"]) == list(FAILURES)
    assert rate([*trials, _docking_trial("drop_off", None)])["success"] is None
    row: SweepRow = {
        "axis": "x",
        "offset": 0.001,
        "offset_display": 1.0,
        "unit": "mm",
        "drop_off": trials[1].to_json(),
        "pick_up": None,
        "_trials": trials[1:],
    }
    out = sweep_row_json(row)
    assert list(out) == list(SweepRowJson.__annotations__) == [k for k in row if k != "_trials"]
    assert sweep_summary([row]) == {"x": [{"offset": 1.0, "unit": "mm", "drop_off": [0, 1], "pick_up": [0, 0]}]}
