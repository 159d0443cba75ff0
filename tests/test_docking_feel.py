"""Docking by feel: the loop's online decisions, the guarded insertion's outcomes, the station in the plant file.

The insertion's logic is checked against a plant whose only "physics" is a stop the movers' controllers push
against (a spring on the platform's y beyond a wall): where it seats, that it never exceeds its force limit, that a
station out of reach is said so and backed out of. The simulation checks (a misplaced drop-off that today's plan
misses and the guarded one docks; the calibration's accuracy) follow, the long ones in the slow set.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from magbot6d.backends.replay import KinematicBackend
from magbot6d.cell.backend import BackendState
from magbot6d.cell.plan import Plan, Segment
from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.errors import ConfigError, GuardViolation
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.chunks import splice
from magbot6d.motion.docking import as_plan, pre_dock_pose
from magbot6d.motion.guarded_docking import guarded_drop_off
from magbot6d.motion.insertion import CONTACT_FORCE_LIMIT, InsertionParameters
from magbot6d.motion.run import run_plan


class WallBackend(KinematicBackend):
    """An ideal plant whose movers push on a stop: each mover's controller y force is ``stiffness`` times how far
    the platform (FK of the setpoints) stands beyond ``wall_y``, half each; 0.05 N of noise. With ``release_before``
    the spring pins let go that far before the wall: each mover's z force (5.34 N, the MagBot's share) drops to 0
    from there on (the MagBot rests on the prongs); ``bump`` = (y, N): a z force dip of that size for 10 ms where
    the platform passes y (a prong edge bumping a saddle), which is not a release."""

    def __init__(
        self,
        start: np.ndarray,
        wall_y: float,
        stiffness: float = 3.0e4,
        release_before: float | None = None,
        bump: tuple[float, float] | None = None,
    ) -> None:
        super().__init__(LAB_PLANT, initial_pose=start)
        self.wall_y, self.stiffness = wall_y, stiffness
        self.release_before, self.bump = release_before, bump
        self._noise_rng = np.random.default_rng(1)
        self.largest = 0.0
        self.released_y: float | None = None
        self._bump_rows = 0
        self.speed_at_contact: float | None = None
        self._last_y: float | None = None

    def read_states(self) -> list[BackendState]:
        from magbot6d.motion.run import platform_from_movers

        states = super().read_states()
        if not states:
            return states
        poses = platform_from_movers(np.array([s.mover_setpoint for s in states]), LAB_PLANT)
        out = []
        for state, pose in zip(states, poses, strict=True):
            y = float(pose[1])
            wrench = np.zeros((2, 6))
            wrench[:, 2] = 5.34
            if self.release_before is not None and (
                self.released_y is not None or y > self.wall_y - self.release_before
            ):
                self.released_y = y if self.released_y is None else self.released_y
                wrench[:, 2] = 0.0
            if self.bump is not None and self._last_y is not None and self._last_y < self.bump[0] <= y:
                self._bump_rows = 10
            if self._bump_rows > 0:
                wrench[:, 2] -= self.bump[1] if self.bump is not None else 0.0
                self._bump_rows -= 1
            if self.speed_at_contact is None and self._last_y is not None and y > self.wall_y:
                self.speed_at_contact = (y - self._last_y) / self.cycle_period
            self._last_y = y
            push = max(0.0, y - self.wall_y) * self.stiffness * 0.5
            wrench[:, 1] = push + self._noise_rng.normal(0.0, 0.05, 2)
            self.largest = max(self.largest, push)
            out.append(replace(state, mover_wrench=wrench))
        return out


FAST = InsertionParameters(chunk=0.02, lookahead=0.02)
"""Decisions every 20 ms with 20 ms queued (a tenth as many as the default's, for test time); the logic is the
same."""


def _drop(  # type: ignore[no-untyped-def]
    wall_offset: float, parameters: InsertionParameters = FAST, release_before: float | None = 0.001, bump=None
):
    """A guarded drop-off at the default station against a wall ``wall_offset`` beyond the believed stop, the pins
    letting go ``release_before`` before it (None: never)."""
    start = pre_dock_pose(DEFAULT_STATION)
    plan, policy = guarded_drop_off(start, DEFAULT_STATION, LAB_PLANT, insertion=parameters)
    backend = WallBackend(start, DEFAULT_STATION.y + wall_offset, release_before=release_before, bump=bump)
    chunk = policy.chunk_rows
    record = run_plan(
        as_plan(plan, LAB_PLANT),
        backend,
        LAB_PLANT,
        lookahead=policy.lookahead_rows,
        policy=policy,
        chunk=chunk,
        history=policy.history_rows,
    )
    return record, policy, backend


def test_splice_keeps_the_sent_rows_and_moves_the_new_phases_behind_them() -> None:
    n = 6
    pos = np.zeros((n, 2, 6))
    pos[:, :, 0] = np.arange(n)[:, None] * 1e-4
    plan = Plan(
        np.arange(n) * 1e-3,
        pos,
        np.zeros_like(pos),
        np.zeros_like(pos),
        [[0, 1]],
        np.ones((n, 1), bool),
        phases=(Segment("a", 0, 4), Segment("b", 4, 6)),
    )
    rest = Plan(
        np.zeros(3) + np.arange(3) * 1e-3,
        pos[:3] + 1.0,
        pos[:3] * 0,
        pos[:3] * 0,
        [[0, 1]],
        np.zeros((3, 1), bool),
        phases=(Segment("c", 0, 3),),
    )
    joined = splice(plan, 3, rest)
    assert len(joined) == 6
    np.testing.assert_allclose(joined.position[:3], plan.position[:3])
    np.testing.assert_allclose(joined.position[3:], rest.position)
    np.testing.assert_allclose(np.diff(joined.time), 1e-3)
    assert joined.phases == (Segment("a", 0, 3), Segment("c", 3, 6))
    assert not joined.coupled[3:].any() and joined.coupled[:3].all()


def test_a_replacement_that_breaks_a_limit_is_refused_before_any_of_it_is_sent() -> None:
    start = pre_dock_pose(DEFAULT_STATION)
    plan, _ = guarded_drop_off(start, DEFAULT_STATION, LAB_PLANT)
    lowered = as_plan(plan, LAB_PLANT)
    backend = KinematicBackend(LAB_PLANT, initial_pose=start)
    calls = []

    def jump(recent, first, current, sent):  # type: ignore[no-untyped-def]
        calls.append(sent)
        bad = current.position[sent - 1 : sent + 4].copy()
        bad[:, :, 0] += 0.01  # 10 mm in one cycle
        return Plan(current.time[:5], bad, bad * 0, bad * 0, current.magbots, current.coupled[:5])

    with pytest.raises(GuardViolation):
        run_plan(lowered, backend, LAB_PLANT, lookahead=10, policy=jump, chunk=10)
    assert calls == [10] and backend.executed == 10 and backend.stopped


def test_guarded_drop_off_seats_on_a_stop_2_mm_beyond_the_believed_one_without_exceeding_its_force() -> None:
    record, policy, backend = _drop(0.002)
    outcome = policy.outcome
    assert outcome is not None and outcome.kind == "seated", outcome
    felt = outcome.station
    assert felt is not None
    # the movers stand where they press the wall with the press force (3 N on 15 N/mm each: 0.2 mm in); the
    # estimate takes the dovetail's play (0.3 mm) off, which this plant does not have: wall - 0.3 + 0.2 mm
    press = FAST.press_force / (0.5 * backend.stiffness)
    assert felt.y == pytest.approx(backend.wall_y - 0.0003 + press, abs=1e-4)
    assert abs(felt.x - DEFAULT_STATION.x) < 1e-5 and abs(felt.yaw) < 1e-4
    assert backend.largest < InsertionParameters().force_limit <= CONTACT_FORCE_LIMIT
    names = [seg.name for seg in record.plan.phases]
    assert names[-3:] == ["release", "slide_out", "retreat"]
    # after the release the movers stand off the stop (insert_short before it: nothing pressed while sliding out)
    rows = record.plan.phase("release")
    assert (
        backend.largest > 0.0 and backend.wall_y - 0.0012 < record.plan.platform[rows.start - 1, 0, 1] < backend.wall_y
    )


def test_a_slower_host_gets_slower_contact_speeds_and_stiffer_admittances() -> None:
    base = InsertionParameters()
    assert base.latency <= base.rated_latency  # the defaults hold as they are
    within = base.for_host(chunk=0.005, lookahead=0.005)
    assert (within.search_speed, within.lateral_damping, within.timeout) == (
        base.search_speed,
        base.lateral_damping,
        base.timeout,
    )
    slow = base.for_host(chunk=0.01, lookahead=0.03)
    assert slow.latency == pytest.approx(0.035)
    # what runs into a contact before a decision acts, and the admittance loop's gain, are the rated latency's
    for speed in ("tip_speed", "mouth_speed", "search_speed", "max_lateral_speed"):
        assert getattr(slow, speed) * slow.latency == pytest.approx(getattr(base, speed) * base.rated_latency)
    for damping in ("lateral_damping", "yaw_damping"):
        assert getattr(slow, damping) / slow.latency == pytest.approx(getattr(base, damping) / base.rated_latency)
    assert slow.seek_speed * slow.latency == pytest.approx(base.seek_speed * base.rated_latency)
    assert slow.press_damping == base.press_damping  # its loop gain stays below 1 (for_host's docstring)
    assert slow.travel_speed == base.travel_speed and slow.force_limit == base.force_limit
    assert slow.timeout == pytest.approx(base.timeout * slow.latency / base.rated_latency)
    with pytest.raises(ConfigError, match="positive seconds"):
        base.for_host(0.0, 0.01)


def test_rows_no_decision_changes_stream_with_more_queued() -> None:
    """Before the guarded phase the loop keeps ``lookahead`` queued (a machine over a network needs it); from its
    first row on, only the decisions' lookahead, so a decision acts that soon."""
    start = pre_dock_pose(DEFAULT_STATION)
    plan, policy = guarded_drop_off(start, DEFAULT_STATION, LAB_PLANT, insertion=FAST)
    queued: list[tuple[int, int]] = []  # (last row written, setpoints queued after the write)

    class Logging(WallBackend):
        def write_setpoints(self, block) -> None:  # type: ignore[no-untyped-def]
            super().write_setpoints(block)
            queued.append((self.executed + self.pending() - 1, self.pending()))

    backend = Logging(start, DEFAULT_STATION.y + 0.002)
    run_plan(
        as_plan(plan, LAB_PLANT),
        backend,
        LAB_PLANT,
        lookahead=200,
        decision_lookahead=policy.lookahead_rows,
        policy=policy,
        chunk=policy.chunk_rows,
        history=policy.history_rows,
    )
    assert policy.outcome is not None and policy.outcome.kind == "seated"
    early = [n for last, n in queued if last < policy.decisions_from]
    late = [n for last, n in queued if last >= policy.decisions_from]
    assert max(early) == policy.decisions_from > policy.lookahead_rows  # all of them at once (fewer than 200)
    assert late and max(late) <= policy.lookahead_rows


def test_guarded_drop_off_says_out_of_reach_and_backs_out_when_no_stop_is_felt() -> None:
    record, policy, _ = _drop(0.009)  # beyond the search (6.5 mm): never touched
    assert policy.outcome is not None and policy.outcome.kind == "out_of_reach"
    assert record.plan.phases[-1].name == "back_out"
    end = record.plan.position[-1]
    from magbot6d.motion.insertion import fk_pose

    np.testing.assert_allclose(fk_pose(end[:, [0, 1, 5]], LAB_PLANT)[:2], pre_dock_pose(DEFAULT_STATION)[:2], atol=1e-6)


def test_guarded_drop_off_stops_at_its_force_limit_on_a_stiff_stop() -> None:
    params = replace(FAST, force_limit=3.0, contact_force=20.0)  # the stop would be felt only beyond the limit
    record, policy, backend = _drop(0.0, params)
    assert policy.outcome is not None and policy.outcome.kind == "force_limit"
    assert record.plan.phases[-1].name == "back_out"
    # beyond the limit by at most what two chunks of latency add at the search speed (2 x 20 ms x 10 mm/s on the
    # wall's 15 N/mm per mover: the chunk that saw it, and the one already queued): why the insertion stops at 60 %
    assert 3.0 < backend.largest < 3.0 + 2 * FAST.chunk * FAST.search_speed * 0.5 * backend.stiffness


def test_the_search_seeks_fast_until_the_pins_let_go_then_meets_the_stop_at_the_search_speed() -> None:
    """The pins let go 1 mm before the wall (the movers' z forces drop by the MagBot's share): from the seek speed
    the insertion slows to the search speed before the wall, and of the release dwell (the planned drop-off's wait
    for the pins at the hold pose) only what is left after the measured release remains. A z force dip far before
    the search (a bump) is not a release; a plant whose pins never let go meets the wall at the seek speed, still
    seats, and waits the whole dwell."""
    from magbot6d.motion.guarded_docking import DOCKING

    def dwell(record) -> float:  # type: ignore[no-untyped-def]
        rows = record.plan.phase("release")
        return (rows.stop - rows.start) * record.plan.period

    assert FAST.seek_speed > FAST.search_speed
    felt, policy, backend = _drop(0.002, bump=(DEFAULT_STATION.y - 0.02, 5.0))
    assert policy.outcome is not None and policy.outcome.kind == "seated", policy.outcome
    events = policy.events
    assert events["search_zone"] < events["both_released"] <= events["first_stop"]
    assert backend.speed_at_contact is not None and backend.speed_at_contact <= FAST.search_speed * 1.01
    assert policy.released_at == events["both_released"]
    assert dwell(felt) < DOCKING.release_dwell - 0.1
    never, policy, wall = _drop(0.002, release_before=None)
    assert policy.outcome is not None and policy.outcome.kind == "seated" and policy.released_at is None
    assert wall.speed_at_contact is not None and wall.speed_at_contact > 1.2 * FAST.search_speed
    assert wall.largest < FAST.force_limit
    assert dwell(never) == pytest.approx(DOCKING.release_dwell, abs=2e-3)


def test_station_in_the_plant_file_is_written_in_place_and_read_back(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from importlib import resources

    from magbot6d.config import load_plant
    from magbot6d.station_file import load_station, write_station

    source = resources.files("magbot6d") / "data" / "lab.toml"
    text = source.read_text(encoding="utf-8")
    path = tmp_path / "plant.toml"
    path.write_text(text, encoding="utf-8")
    assert load_station(path) is None
    station = Station(0.4812345, 0.5987, math.radians(0.4321), 0.27)
    write_station(path, station, comment="measured")
    new = path.read_text(encoding="utf-8")
    assert new.startswith(text.rstrip("\n"))  # everything before is kept as it was, comments included
    back = load_station(path)
    assert back is not None
    assert back.x == pytest.approx(0.481235, abs=1e-9) and back.y == pytest.approx(0.5987)
    assert math.degrees(back.yaw) == pytest.approx(0.432, abs=1e-9)
    load_plant(path)  # still a valid plant
    write_station(path, DEFAULT_STATION)  # a second write replaces the table, keeps one
    assert path.read_text(encoding="utf-8").count("[station]") == 1
    path.write_text(text + "\n[station]\nx_mm = 480\ny_mm = 600\nyaw = 0\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"\[station\] has unknown key"):
        load_plant(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [("1,2", "not 3"), ("a,b,c", "not three numbers"), ("1,nan,0", "finite"), ("30,0,0", "beyond")],
)
def test_station_error_refuses_what_it_cannot_mean(text: str, message: str) -> None:
    from magbot6d.experiments.confirm import parse_station_error

    with pytest.raises(ConfigError, match=message):
        parse_station_error(text)


def test_station_error_is_mm_mm_deg() -> None:
    from magbot6d.experiments.confirm import parse_station_error

    dx, dy, dyaw = parse_station_error("1.5,-2,0.5")
    assert (dx, dy) == pytest.approx((0.0015, -0.002)) and dyaw == pytest.approx(math.radians(0.5))


def test_calibrate_station_write_needs_a_plant_file_and_moves_nothing_without_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from typer.testing import CliRunner

    from magbot6d.cli import app

    result = CliRunner().invoke(app, ["calibrate", "station", "--write", "--plant", str(tmp_path / "none.toml")])
    assert result.exit_code == 2 and "not found" in result.output
    result = CliRunner().invoke(app, ["experiment", "docking", "--station-error", "1,0,0", "--sweep-trials", "1"])
    assert result.exit_code == 2 and "without a sweep" in result.output
    # on a machine a station error plans for a station that is not where it stands: by feel only
    ads = ["--backend", "ads", "--plc", "5.1.2.3.1.1", "--out", str(tmp_path)]
    result = CliRunner().invoke(app, ["experiment", "docking", "--station-error", "1,0,0", *ads])
    assert result.exit_code == 2 and "add --insertion guarded" in " ".join(result.output.split())


# ---------------------------------------------------------------------------------------------- simulation
def _until_released(plan: Plan) -> Plan:
    """``plan`` up to the end of its release dwell (the MagBot let go in the station; the slide-out and retreat that
    follow are the planned manoeuvre's, the same for every insertion)."""
    return plan.rows(0, next(seg.stop for seg in plan.phases if seg.name == "release"))


def _sim_drop(true: Station, insertion: str, until_released: bool = False):  # type: ignore[no-untyped-def]
    """A drop-off from the pre-dock pose (no settle dwells: the manoeuvre only) at a station truly at ``true``;
    ``until_released`` (guarded): only up to the end of the release dwell."""
    from magbot6d.backends.sim_scenes import docking_backend
    from magbot6d.experiments.docking_trials import run_manoeuvre
    from magbot6d.motion.docking import drop_off
    from magbot6d.motion.guarded_docking import GuardedDropOff

    class UntilReleased(GuardedDropOff):
        def _finish(self, sent: int) -> Plan:
            return _until_released(super()._finish(sent))

    begin = pre_dock_pose(DEFAULT_STATION)
    backend = docking_backend(true, begin)
    try:
        if insertion == "guarded":
            plan, policy = guarded_drop_off(begin, DEFAULT_STATION, LAB_PLANT)
            if until_released:
                policy.__class__ = UntilReleased
        else:
            plan, policy = drop_off(begin, DEFAULT_STATION, LAB_PLANT), None
        _, stopped = run_manoeuvre(plan, backend, LAB_PLANT, policy=policy)
        return policy, stopped, backend.latched(), backend.docking_trace(), backend.platform_truth()
    finally:
        backend.close()


def test_a_drop_off_at_a_station_2_mm_further_docks_by_feel() -> None:
    """Today's plan misses this station (the counter pins are out of reach, ``test_..._planned_misses`` in the slow
    set); the guarded insertion finds the stops, the pins let go, and nothing pushed hard. (Up to the release: the
    slide-out after it is the planned manoeuvre's, run by the study's tests.)"""
    true = DEFAULT_STATION.offset(0.0, 0.002, 0.0)
    policy, stopped, latched, trace, _ = _sim_drop(true, "guarded", until_released=True)
    assert stopped is None
    assert policy.outcome is not None and policy.outcome.kind == "seated", policy.outcome
    assert latched == (False, False)  # both spring pins pushed out: the MagBot is in the station
    felt = policy.outcome.station
    assert felt is not None and abs(felt.y - true.y) < 3e-4 and abs(math.degrees(felt.yaw - true.yaw)) < 0.1
    assert policy.peak_force < InsertionParameters().force_limit
    from magbot6d.experiments.docking_verdicts import sustained_station_force

    held = sustained_station_force(trace, (Segment("all", 0, 10**9),))["all"]  # the truth, held for 30 ms
    assert held < CONTACT_FORCE_LIMIT


@pytest.mark.slow
def test_a_drop_off_at_a_station_2_mm_further_planned_misses() -> None:
    policy, _, latched, _, _ = _sim_drop(DEFAULT_STATION.offset(0.0, 0.002, 0.0), "planned")
    assert policy is None and latched == (True, True)  # the counter pins never reached the spring pins


@pytest.mark.slow
@pytest.mark.parametrize("error", [(0.003, -0.003, 1.0), (-0.003, 0.003, -1.0)])
def test_docking_by_feel_at_a_combined_misplacement(error: tuple[float, float, float]) -> None:
    from magbot6d.experiments.docking import run_docking

    result = run_docking(
        1, placement_noise=(0.0, 0.0), station_error=(error[0], error[1], math.radians(error[2])), insertion="guarded"
    )
    metrics = result.to_json()
    for kind in ("drop_off", "pick_up"):
        assert metrics[kind]["success"] == 1, metrics[kind]["runs"][0]["detail"]
        run = metrics[kind]["runs"][0]
        assert run["machine"]["success"] is True  # the machine's verdict says the same


@pytest.mark.slow
def test_calibrate_station_finds_a_misplaced_station_within_0_3_mm_and_0_1_deg() -> None:
    from magbot6d.experiments.station_calibration import calibrate_station

    true = DEFAULT_STATION.offset(0.002, -0.0015, math.radians(0.6))
    result = calibrate_station(DEFAULT_STATION, true=true)
    assert result.success
    error = result.error()
    assert error is not None
    assert abs(error["dx_mm"]) < 0.3 and abs(error["dy_mm"]) < 0.3 and abs(error["dyaw_deg"]) < 0.1


def test_a_pick_up_after_a_drop_off_by_feel_looks_for_its_stops_only_near_the_felt_ones() -> None:
    """For a station just felt the slow zones shrink to the margin around it (the stops are where the drop-off left
    the MagBot), and a stop not found within that margin is out of reach: a miss, never a search on and on."""
    from magbot6d.motion.guarded_docking import GuardedPickUp
    from magbot6d.motion.insertion import FELT_MARGIN

    felt = FAST.for_felt_station()
    assert felt.search_before == felt.search_beyond == felt.mouth_margin == FELT_MARGIN < FAST.search_before
    assert (felt.search_speed, felt.force_limit, felt.chunk) == (FAST.search_speed, FAST.force_limit, FAST.chunk)
    plan, policy = guarded_pick_up_at_the_station(felt)
    ((near, far, _),) = policy._lead_in_zones()
    assert far - near == pytest.approx(2 * FELT_MARGIN) and isinstance(policy, GuardedPickUp)
    assert plan.duration > 0.0
    # a wall 3 mm beyond the believed stop, which the default search (6.5 mm beyond) seats on (as it does at 2 mm,
    # test_guarded_drop_off_seats_on_a_stop_2_mm_beyond...): the felt one (2 mm beyond) says out of reach
    _, missed, backend = _drop(0.003, felt)
    assert missed.outcome is not None and missed.outcome.kind == "out_of_reach" and backend.largest == 0.0
    with pytest.raises(ConfigError, match="positive metres"):
        FAST.for_felt_station(0.0)


def guarded_pick_up_at_the_station(parameters: InsertionParameters):  # type: ignore[no-untyped-def]
    """The guarded pick-up's plan and policy from the movers slid out under the default station's forks."""
    from magbot6d.motion.docking import slid_out_movers
    from magbot6d.motion.guarded_docking import guarded_pick_up

    start = slid_out_movers(LAB_PLANT, DEFAULT_STATION)
    return guarded_pick_up(start, DEFAULT_STATION, LAB_PLANT, insertion=parameters)


def test_the_machine_presses_on_its_stops_more_slowly_than_the_simulation() -> None:
    """With 35 ms of latency the rated press regulation (1500 N s/m) went round a limit cycle on the two stops until
    the timeout (docs/docking.md); the machine's set regulates the mean force and, slower still, the forks'
    difference. The simulation (7.5 ms) regulates both faster than the rated one."""
    from magbot6d.motion.guarded_docking import INSERTION, MACHINE_INSERTION

    assert INSERTION.latency <= INSERTION.rated_latency < MACHINE_INSERTION.latency
    # the simulation's 7.5 ms (half the rated latency) regulates twice as fast as the rated one, both the same
    assert INSERTION.press_turn_damping == INSERTION.press_damping == 0.5 * InsertionParameters().press_damping
    assert MACHINE_INSERTION.press_turn_damping > MACHINE_INSERTION.press_damping > INSERTION.press_damping
    # its loop gain on one stop (a servo's ~23 kN/m x latency / damping) is well below the rated one's
    assert 23e3 * MACHINE_INSERTION.latency / MACHINE_INSERTION.press_damping < 0.25
