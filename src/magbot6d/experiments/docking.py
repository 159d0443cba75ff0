"""Docking experiment: 10 drop-offs and 10 pick-ups (paper: 10/10 each), then success against station misplacement.

Every trial is measured, never assumed (thresholds in :class:`SuccessCriteria`):

* **drop-off** succeeds when, after the manoeuvre, both pins are out, the MagBot rests on the forks (platform
  pose within tolerance of the *true* station's hold pose, speed ~ 0) and a move of the movers alone leaves it
  where it is;
* **pick-up** succeeds when both pins are in and the platform follows the movers through a test move (platform
  pose vs forward kinematics of the actual movers within tolerance).

Failures are named: ``jam`` (the simulation's following-error guard tripped, or contact forces / mover
following errors during the contact phases beyond the limits: the mover controller fights the station),
``miss`` (a pin did not release or did not snap in, the forks did not take the MagBot, or the MagBot ended
off the hold pose), ``fall`` (the MagBot dropped below the forks or tipped).

The robustness sweep moves the *true* station by dx, dy (world) or dyaw while the planner keeps believing the
nominal pose. Pick-up trials of the sweep start from a MagBot that a drop-off planned with the true pose left
in the station (a drop-off into a misplaced station usually fails, and a pick-up needs a docked MagBot).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics
from magbot6d.sim.docking import DEFAULT_STATION, Latches, Station, docking_scene_edit

FAILURES = ("jam", "miss", "fall")
"""Named failure classes."""

CONTACT_PHASES = ("insert", "release", "slide_out", "under_forks", "seat", "extract")
"""Phases in which the movers or the MagBot touch the station (jam detection looks at these)."""


TEST_MOVE = (0.05, -0.12, -0.03, 0.0, 0.0, math.radians(8.0))
"""Pick-up test move (platform x, y, z, alpha, beta, gamma; there and back), m and rad."""
TEST_SPEED = 0.25
"""Mover speed limit of the test move, m/s: gentle, since the FK ignores the movers' own tilt, which the
MagBot's inertia causes on the soft tilt axes (parameter set 1) under acceleration: 0.5 deg at 5 m/s^2."""
TEST_ACCELERATION = 1.0
SETTLE_BEFORE_TEST = 0.3
"""Hold before the test move, s (the MagBot rings briefly when the pins snap in)."""


@dataclass(frozen=True, slots=True)
class SuccessCriteria:
    """Thresholds of success and of the failure classes (m, rad, N, m/s)."""

    rest_position: float = 0.0015
    """Docked platform position within this of the true hold pose (it sinks ~0.45 mm onto the prongs)."""
    rest_angle: float = math.radians(0.5)
    rest_speed: float = 0.001
    """Largest platform speed of a MagBot at rest, m/s."""
    free_shift: float = 0.0003
    """Largest MagBot displacement while the movers move alone after the drop-off."""
    follow_position: float = 0.001
    """Pick-up test move: platform vs FK of the movers, position norm."""
    follow_angle: float = math.radians(0.3)
    jam_force: float = 80.0
    """Largest normal force between station and MagBot/movers in the contact phases, held for
    ``jam_force_duration`` (the few-ms impact when a released MagBot drops onto the prongs is not a jam)."""
    jam_force_duration: float = 0.03
    jam_following_error: float = 0.0015
    """Largest mover following error in the contact phases (~0.7 mm at 1 m/s travel, less at 0.15 m/s)."""
    fall_drop: float = 0.005
    """Platform this far below the hold height: the MagBot fell off the forks."""
    fall_tilt: float = math.radians(3.0)


@dataclass
class Trial:
    """One drop-off or pick-up, with what was measured."""

    kind: str
    success: bool | None
    """None: not verified (a machine run without a sensor or an operator to tell; never in the simulation)."""
    failure: str | None
    detail: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """True station minus believed station: dx, dy (m, world), dyaw (rad)."""
    duration_s: float = 0.0
    """Planned duration of the manoeuvre, s."""
    metrics: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["offset_mm_deg"] = [self.offset[0] * 1e3, self.offset[1] * 1e3, math.degrees(self.offset[2])]
        del out["offset"]
        return out


def make_simulation(true_station: Station, plant: Plant = LAB_PLANT, seed: int = 0) -> tuple[Any, Latches]:
    """A simulation with the station at its true pose, and the latch state machine."""
    from magbot6d.sim import Simulation

    sim = Simulation(plant, seed=seed, scene_edit=docking_scene_edit(plant, (true_station,)))
    return sim, Latches(sim, [true_station])


def _pose(sim: Any) -> np.ndarray:
    return np.array(tuple(sim.platform_pose(0)), dtype=float)


def _hold(sim: Any, latches: Latches, seconds: float) -> None:
    for _ in range(round(seconds / sim.timestep)):
        sim.step()
        latches.update()


def _speed(sim: Any, latches: Latches, seconds: float = 0.1) -> float:
    before = _pose(sim)[:3]
    _hold(sim, latches, seconds)
    return float(np.linalg.norm(_pose(sim)[:3] - before) / seconds)


def following_jam(phase: str, error: float, criteria: SuccessCriteria) -> str | None:
    """Why a mover following error of ``error`` (m) in ``phase`` is a jam, or None."""
    if error > criteria.jam_following_error:
        return (
            f"mover following error {error * 1e3:.2f} mm in {phase} (limit {criteria.jam_following_error * 1e3:.2f} mm)"
        )
    return None


def contact_following_error(phase_errors: Mapping[str, float]) -> float:
    """The largest of ``phase_errors`` (phase name -> m) over :data:`CONTACT_PHASES`, m."""
    return max((phase_errors.get(p, 0.0) for p in CONTACT_PHASES), default=0.0)


def station_mm_deg(station: Station) -> dict[str, float]:
    """``station`` for reports: x, y in mm, yaw in deg."""
    return {"x_mm": station.x * 1e3, "y_mm": station.y * 1e3, "yaw_deg": math.degrees(station.yaw)}


def _jam(log: Any, criteria: SuccessCriteria) -> str | None:
    if log.error is not None:
        return f"simulation guard: {log.error}"
    for phase in CONTACT_PHASES:
        force = log.phase_sustained_force.get(phase, 0.0)
        if force > criteria.jam_force:
            return (
                f"station contact force {force:.0f} N held for {criteria.jam_force_duration * 1e3:.0f} ms in {phase} "
                f"(limit {criteria.jam_force:.0f} N)"
            )
        jam = following_jam(phase, log.phase_following_error.get(phase, 0.0), criteria)
        if jam:
            return jam
    return None


def _fell(pose: np.ndarray, station: Station, criteria: SuccessCriteria) -> str | None:
    if pose[2] < station.z_hold - criteria.fall_drop:
        return f"platform {(station.z_hold - pose[2]) * 1e3:.1f} mm below the hold height"
    tilt = max(abs(pose[3]), abs(pose[4]))
    if tilt > criteria.fall_tilt:
        return f"platform tipped {math.degrees(tilt):.1f} deg"
    return None


def _offset(true: Station, believed: Station) -> tuple[float, float, float]:
    """True station minus believed station: dx, dy (m, world), dyaw (rad)."""
    return (true.x - believed.x, true.y - believed.y, true.yaw - believed.yaw)


def _execute(sim: Any, latches: Latches, plan: Any, logs: list[Any] | None, **options: Any) -> Any:
    """:func:`magbot6d.motion.docking.execute` of ``plan`` (with ``options``); its log also goes to ``logs``."""
    from magbot6d.motion.docking import execute

    log = execute(sim, latches, plan, **options)
    if logs is not None:
        logs.append(log)
    return log


def _metrics_of(log: Any) -> dict[str, float]:
    return {
        "max_station_force_N": float(log.max_station_force),
        "max_contact_following_error_mm": float(contact_following_error(log.phase_following_error) * 1e3),
    }


def drop_off_trial(
    sim: Any,
    latches: Latches,
    believed: Station,
    true: Station,
    start_pose: Sequence[float] | np.ndarray,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = SuccessCriteria(),
    logs: list[Any] | None = None,
) -> Trial:
    """Drop the MagBot off (planned for ``believed``) and measure the result against the ``true`` station.

    ``logs`` (optional) receives the :class:`~magbot6d.motion.docking.ExecutionLog` of every executed plan.
    """
    from magbot6d.motion.docking import drop_off, movers_only, retreat_movers
    from magbot6d.motion.timing import MotionLimits

    offset = _offset(true, believed)
    plan = drop_off(start_pose, believed, plant)
    log = _execute(sim, latches, plan, logs, sustain=criteria.jam_force_duration)
    metrics = _metrics_of(log)

    def result(success: bool, failure: str | None, detail: str) -> Trial:
        return Trial("drop_off", success, failure, detail, offset, plan.duration, metrics)

    jam = _jam(log, criteria)
    released = {e.side for e in latches.events if e.event == "released"}
    if log.error is not None:
        if len(released) < 2:
            missing = ", ".join(str(i) for i in (1, 2) if i not in released)
            return result(
                False,
                "miss",
                f"the counter pin never pushed spring pin {missing} back; the movers then jammed: {log.error}",
            )
        return result(False, "jam", jam or log.error)
    pose = _pose(sim)
    fell = _fell(pose, true, criteria)
    if fell:
        return result(False, "fall", fell)
    if any(latches.latched):
        return result(False, "miss", "a spring pin was never pushed back (the MagBot stayed on the movers)")
    if jam:
        return result(False, "jam", jam)
    # Movers alone: back off further and return; the MagBot must not move.
    start = retreat_movers(plant, believed)
    away = start.copy()
    away[:, 1] -= 0.08
    test = movers_only(
        start, [away, start], plant, limits=MotionLimits.from_plant(plant, velocity=1.0, acceleration=5.0)
    )
    before = _pose(sim)
    shifts: list[float] = []

    def watch() -> None:
        if len(shifts) % 10 == 0:
            shifts.append(float(np.linalg.norm(_pose(sim)[:3] - before[:3])))
        else:
            shifts.append(shifts[-1])

    test_log = _execute(sim, latches, test, logs, on_step=watch)
    speed = _speed(sim, latches)
    pose = _pose(sim)
    hold = np.array(true.hold_pose)
    position_error = float(np.linalg.norm(pose[:3] - hold[:3]))
    angle_error = float(np.max(np.abs((pose[3:] - hold[3:] + math.pi) % (2 * math.pi) - math.pi)))
    metrics.update(
        {
            "rest_position_error_mm": position_error * 1e3,
            "rest_angle_error_deg": math.degrees(angle_error),
            "rest_speed_mm_s": speed * 1e3,
            "free_move_shift_mm": max(shifts, default=0.0) * 1e3,
            "rest_z_below_hold_mm": (hold[2] - pose[2]) * 1e3,
        }
    )
    if test_log.error is not None:
        return result(False, "jam", f"movers could not move away: {test_log.error}")
    fell = _fell(pose, true, criteria)
    if fell:
        return result(False, "fall", fell)
    if max(shifts, default=0.0) > criteria.free_shift:
        return result(False, "miss", f"the MagBot moved {max(shifts) * 1e3:.2f} mm with the movers (not free)")
    if position_error > criteria.rest_position or angle_error > criteria.rest_angle:
        return result(
            False,
            "miss",
            f"MagBot rests {position_error * 1e3:.2f} mm / {math.degrees(angle_error):.2f} deg off the hold pose",
        )
    if speed > criteria.rest_speed:
        return result(False, "miss", f"MagBot still moving at {speed * 1e3:.2f} mm/s")
    return result(True, None, "resting on the forks, pins out, movers free")


def pick_up_trial(
    sim: Any,
    latches: Latches,
    believed: Station,
    true: Station,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = SuccessCriteria(),
    logs: list[Any] | None = None,
) -> Trial:
    """Pick the docked MagBot up (planned for ``believed``), then check that it follows a test move."""
    from magbot6d.motion.docking import pick_up, platform_phase
    from magbot6d.motion.timing import MotionLimits

    offset = _offset(true, believed)
    start = np.asarray(sim.get_state().setpoints)[0]
    plan = pick_up(start, believed, plant)
    log = _execute(sim, latches, plan, logs, sustain=criteria.jam_force_duration)
    metrics = _metrics_of(log)

    def result(success: bool, failure: str | None, detail: str) -> Trial:
        return Trial("pick_up", success, failure, detail, offset, plan.duration, metrics)

    jam = _jam(log, criteria)
    if log.error is not None:
        return result(False, "jam", jam or log.error)
    pose = _pose(sim)
    if not all(latches.latched):
        fell = _fell(pose, true, criteria)
        if fell and not any(latches.latched):
            return result(False, "miss", f"no pin snapped in ({fell})")
        if fell:
            return result(False, "fall", fell)
        missing = [str(i + 1) for i, on in enumerate(latches.latched) if not on]
        return result(False, "miss", f"spring pin(s) {', '.join(missing)} did not snap in")
    if jam:
        return result(False, "jam", jam)
    # Test move with the MagBot on the movers: down, sideways and turned, and back (after the latch snap settles).
    _hold(sim, latches, SETTLE_BEFORE_TEST)
    pre = np.array(plan.phases[-1].platform[-1]) if plan.phases[-1].platform is not None else pose
    target = pre + np.array(TEST_MOVE)
    limits = MotionLimits.from_plant(plant, velocity=TEST_SPEED, acceleration=TEST_ACCELERATION)
    test = type(plan)("test_move", period=plan.period)
    test.add(platform_phase("test_out", pre, target, plant, limits, plan.period))
    test.add(platform_phase("test_back", target, pre, plant, limits, plan.period))
    kin = Kinematics(plant.platform)
    errors: list[tuple[float, float]] = []

    def watch() -> None:
        if len(errors) % 5:
            errors.append(errors[-1])
            return
        m = sim.mover_poses(0)
        try:
            fk = np.array(tuple(kin.forward(m[0, [0, 1, 5]], m[1, [0, 1, 5]])))
        except Exception:
            errors.append((math.inf, math.inf))
            return
        actual = _pose(sim)
        diff = actual - fk
        diff[3:] = (diff[3:] + math.pi) % (2 * math.pi) - math.pi
        errors.append((float(np.linalg.norm(diff[:3])), float(np.max(np.abs(diff[3:])))))

    test_log = _execute(sim, latches, test, logs, on_step=watch)
    follow_p = max((e[0] for e in errors), default=math.inf)
    follow_a = max((e[1] for e in errors), default=math.inf)
    metrics.update({"follow_position_error_mm": follow_p * 1e3, "follow_angle_error_deg": math.degrees(follow_a)})
    if test_log.error is not None:
        return result(False, "jam", f"test move failed: {test_log.error}")
    pose = _pose(sim)
    if _fell(pose, Station(true.x, true.y, true.yaw, pre[2]), criteria) or not all(latches.latched):
        return result(False, "fall", "the MagBot came off the movers during the test move")
    if follow_p > criteria.follow_position or follow_a > criteria.follow_angle:
        return result(
            False,
            "fall",
            f"platform {follow_p * 1e3:.2f} mm / {math.degrees(follow_a):.2f} deg off the movers' FK in the test move",
        )
    return result(True, None, "latched, follows the movers")


def start_pose(station: Station, rng: np.random.Generator | None = None) -> np.ndarray:
    """Where a drop-off starts: 100 mm before the pre-dock pose (+-5 mm, +-1 deg with ``rng``)."""
    from magbot6d.motion.docking import pre_dock_pose

    pose = pre_dock_pose(station)
    c, s = math.cos(station.yaw), math.sin(station.yaw)
    pose[0] += 0.1 * s
    pose[1] -= 0.1 * c
    if rng is not None:
        pose[0] += rng.uniform(-0.005, 0.005)
        pose[1] += rng.uniform(-0.005, 0.005)
        pose[5] += math.radians(rng.uniform(-1.0, 1.0))
    return pose


def cycle(
    believed: Station,
    true: Station,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    informed_drop_off: bool = False,
    criteria: SuccessCriteria = SuccessCriteria(),
) -> tuple[Trial, Trial | None]:
    """A drop-off and, if the MagBot is docked, a pick-up, on one fresh simulation.

    ``informed_drop_off``: plan the drop-off for the true station (to test a pick-up under misplacement).
    """
    rng = np.random.default_rng(seed)
    sim, latches = make_simulation(true, plant, seed)
    start = start_pose(believed, rng)
    sim.reset(start)
    latches.reset_states()
    drop = drop_off_trial(sim, latches, true if informed_drop_off else believed, true, start, plant, criteria)
    if informed_drop_off:
        drop.offset = _offset(true, believed)
    if not drop.success:
        return drop, None
    return drop, pick_up_trial(sim, latches, believed, true, plant, criteria)


def _rate(trials: Sequence[Trial]) -> dict[str, Any]:
    failures = {name: sum(1 for t in trials if t.failure == name) for name in FAILURES}
    return {"success": sum(1 for t in trials if t.success), "trials": len(trials), "failures": failures}


SWEEP_OFFSETS: dict[str, tuple[float, ...]] = {
    "x": (-0.003, -0.002, -0.001, -0.0005, 0.0, 0.0005, 0.001, 0.002, 0.003),
    "y": (-0.003, -0.002, -0.001, -0.0005, 0.0, 0.0005, 0.001, 0.002, 0.003),
    "yaw": tuple(math.radians(v) for v in (-1.0, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0)),
}
"""Station misplacements of the sweep (m, m, rad)."""


def run_docking(
    trials: int = 10,
    *,
    plant: Plant = LAB_PLANT,
    station: Station = DEFAULT_STATION,
    seed: int = 0,
    placement_noise: tuple[float, float] = (0.0001, math.radians(0.02)),
    sweep: Mapping[str, Sequence[float]] | None = None,
    sweep_trials: int = 1,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The docking experiment; returns the metrics dict (see module docstring). No files written."""
    rng = np.random.default_rng(seed)
    offsets: Mapping[str, Sequence[float]] = SWEEP_OFFSETS if sweep is None else sweep
    drops: list[Trial] = []
    picks: list[Trial] = []
    started = time.perf_counter()
    for k in range(trials):
        noise = rng.normal(0.0, 1.0, 3)
        true = station.offset(
            noise[0] * placement_noise[0], noise[1] * placement_noise[0], noise[2] * placement_noise[1]
        )
        drop, pick = cycle(station, true, plant=plant, seed=seed * 1000 + k)
        drops.append(drop)
        if pick is None:  # the drop-off failed: pick up from a MagBot docked by an informed drop-off
            _, pick = cycle(station, true, plant=plant, seed=seed * 1000 + k, informed_drop_off=True)
        if pick is not None:
            picks.append(pick)
        if progress:
            progress(f"trial {k + 1}/{trials}: drop-off {_label(drop)}, pick-up {_label(pick)}")
    sweep_rows: list[dict[str, Any]] = []
    for axis, values in offsets.items():
        for value in values:
            for j in range(sweep_trials):
                kwargs = {"dx": 0.0, "dy": 0.0, "dyaw": 0.0}
                kwargs["dx" if axis == "x" else "dy" if axis == "y" else "dyaw"] = float(value)
                true = station.offset(**kwargs)
                s = seed * 1000 + 500 + j
                drop, _ = cycle(station, true, plant=plant, seed=s)
                _, pick = cycle(station, true, plant=plant, seed=s, informed_drop_off=True)
                row = {
                    "axis": axis,
                    "offset": float(value),
                    "offset_display": float(math.degrees(value) if axis == "yaw" else value * 1e3),
                    "unit": "deg" if axis == "yaw" else "mm",
                    "drop_off": drop.as_dict(),
                    "pick_up": pick.as_dict() if pick is not None else None,
                }
                sweep_rows.append(row)
                if progress:
                    progress(
                        f"sweep {axis} {row['offset_display']:+.2f} {row['unit']}: drop-off {_label(drop)}, "
                        f"pick-up {_label(pick)}"
                    )
    return {
        "experiment": "docking",
        "plant": plant.name,
        "station": station_mm_deg(station),
        "seed": seed,
        "placement_noise": {"xy_mm": placement_noise[0] * 1e3, "yaw_deg": math.degrees(placement_noise[1])},
        "drop_off": {**_rate(drops), "runs": [t.as_dict() for t in drops]},
        "pick_up": {**_rate(picks), "runs": [t.as_dict() for t in picks]},
        "paper": {"drop_off": {"success": 10, "trials": 10}, "pick_up": {"success": 10, "trials": 10}},
        "sweep": sweep_rows,
        "sweep_summary": _sweep_summary(sweep_rows),
        "criteria": {k: float(v) for k, v in asdict(SuccessCriteria()).items()},
        "wall_time_s": time.perf_counter() - started,
    }


def _label(trial: Trial | None) -> str:
    if trial is None:
        return "-"
    return "ok" if trial.success else f"{trial.failure} ({trial.detail})"


def _sweep_summary(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        entry = next(
            (e for e in out.setdefault(row["axis"], []) if e["offset"] == row["offset_display"]),
            None,
        )
        if entry is None:
            entry = {"offset": row["offset_display"], "unit": row["unit"], "drop_off": [0, 0], "pick_up": [0, 0]}
            out[row["axis"]].append(entry)
        for kind in ("drop_off", "pick_up"):
            trial = row[kind]
            if trial is not None:
                entry[kind][1] += 1
                entry[kind][0] += int(trial["success"])
    return out


def plot_sweep(metrics: dict[str, Any], path: Path) -> Path:
    """Success rate against station misplacement, one panel per axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    summary = metrics["sweep_summary"]
    axes = [a for a in ("x", "y", "yaw") if a in summary]
    fig = Figure(figsize=(4.0 * max(1, len(axes)), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(1, max(1, len(axes)), squeeze=False)[0]
    for ax, axis in zip(grid, axes, strict=False):
        rows = sorted(summary[axis], key=lambda e: e["offset"])
        xs = [e["offset"] for e in rows]
        for kind, style in (("drop_off", "o-"), ("pick_up", "s--")):
            rate = [100.0 * e[kind][0] / e[kind][1] if e[kind][1] else math.nan for e in rows]
            ax.plot(xs, rate, style, label=kind.replace("_", "-"))
        unit = rows[0]["unit"] if rows else ""
        ax.set_xlabel(f"station offset {axis} [{unit}]")
        ax.set_ylabel("success [%]")
        ax.set_ylim(-5, 105)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Docking success vs station misplacement (planner believes the nominal pose)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def write_docking_report(metrics: dict[str, Any], out_dir: Path) -> Path:
    """``report.md``, ``sweep.png`` and ``metrics.json`` in ``out_dir``."""
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    plot = plot_sweep(metrics, out_dir / "sweep.png")
    write_json(out_dir / "metrics.json", metrics)
    rows = []
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        rows.append([kind.replace("_", "-"), f"{r['success']}/{r['trials']}", "10/10", f["jam"], f["miss"], f["fall"]])
    headline = markdown_table(["manoeuvre", "simulated", "paper (hardware)", "jam", "miss", "fall"], rows)
    details = []
    for kind in ("drop_off", "pick_up"):
        for i, t in enumerate(metrics[kind]["runs"], start=1):
            m = t["metrics"]

            def cell(key: str, digits: int, m: dict[str, float] = m) -> str:
                value = m.get(key)
                return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"

            details.append(
                [
                    kind.replace("_", "-"),
                    i,
                    "ok" if t["success"] else t["failure"],
                    cell("max_station_force_N", 1),
                    cell("max_contact_following_error_mm", 3),
                    cell("rest_position_error_mm", 3),
                    cell("free_move_shift_mm", 4),
                    cell("follow_position_error_mm", 4),
                    f"{t['duration_s']:.2f}",
                ]
            )
    detail_table = markdown_table(
        [
            "manoeuvre",
            "#",
            "result",
            "max station force [N]",
            "max following error in contact [mm]",
            "rest pose error [mm]",
            "MagBot shift, movers alone [mm]",
            "test move platform vs FK [mm]",
            "duration [s]",
        ],
        details,
    )
    sweep_rows = []
    for axis, entries in metrics["sweep_summary"].items():
        for e in sorted(entries, key=lambda e: e["offset"]):
            sweep_rows.append(
                [
                    axis,
                    f"{e['offset']:+.2f} {e['unit']}",
                    f"{e['drop_off'][0]}/{e['drop_off'][1]}",
                    f"{e['pick_up'][0]}/{e['pick_up'][1]}",
                ]
            )
    failures = [
        [
            r["axis"],
            f"{r['offset_display']:+.2f} {r['unit']}",
            kind.replace("_", "-"),
            r[kind]["failure"],
            r[kind]["detail"],
        ]
        for r in metrics["sweep"]
        for kind in ("drop_off", "pick_up")
        if r[kind] is not None and not r[kind]["success"]
    ]
    c = metrics["criteria"]
    rest = f"{c['rest_position'] * 1e3:.1f} mm / {math.degrees(c['rest_angle']):.1f} deg"
    follow = f"{c['follow_position'] * 1e3:.1f} mm / {math.degrees(c['follow_angle']):.1f} deg"
    criteria = (
        f"Drop-off: pins out, platform within {rest} of the true hold pose, speed below "
        f"{c['rest_speed'] * 1e3:.1f} mm/s, and the MagBot moves less than {c['free_shift'] * 1e3:.2f} mm while "
        "the movers back off 80 mm and return. Pick-up: both pins in, and in a test move (50 mm x, -120 mm y, "
        f"-30 mm z, 8 deg gamma and back, {TEST_SPEED} m/s, {TEST_ACCELERATION} m/s^2) the platform stays within "
        f"{follow} of the FK of the actual movers. Jam: simulation guard tripped, or in a contact phase a station "
        f"force above {c['jam_force']:.0f} N held for {c['jam_force_duration'] * 1e3:.0f} ms or a mover following "
        "error above "
        f"{c['jam_following_error'] * 1e3:.1f} mm. Miss: a pin did not release / snap in, or the MagBot is off the "
        f"hold pose. Fall: platform more than {c['fall_drop'] * 1e3:.0f} mm below the hold height or tilted more "
        f"than {math.degrees(c['fall_tilt']):.0f} deg."
    )
    noise = metrics["placement_noise"]
    sections = [
        (
            "Result",
            headline
            + f"\n\nStation placement noise per trial (seed {metrics['seed']}): {noise['xy_mm']:.2f} mm (x, y) and "
            f"{noise['yaw_deg']:.3f} deg (yaw), one standard deviation; the start pose varies by +-5 mm, +-1 deg.",
        ),
        ("Success criteria", criteria),
        ("Trials", detail_table),
        (
            "Robustness: station misplacement",
            markdown_table(["axis", "offset", "drop-off", "pick-up"], sweep_rows) + f"\n\n![sweep]({plot.name})",
        ),
        (
            "Failures in the sweep",
            markdown_table(["axis", "offset", "manoeuvre", "failure", "detail"], failures) if failures else "none",
        ),
    ]
    return write_markdown(out_dir / "report.md", "Docking: drop-off and pick-up", sections)
