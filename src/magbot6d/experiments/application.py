"""Application example: collect a product from a supply rack and deliver it into a container (paper: 10/10,
4.298 s per product, about 14 per minute).

One cycle, as platform point-to-point moves (ruckig, guarded, run through the simulation backend):

1. ``insert``: from home, the fork tool's tines slide under the product, between the rack's ledges;
2. ``lift``: the platform rises and lifts the product off the ledges (contact and friction only);
3. ``transfer``: over the container at carry height (above its walls);
4. ``lower``: the tines sink through the container's floor slots, the product settles on the floor;
5. ``withdraw``: the tines slide out through the slots in the near wall; the product stays;
6. ``return``: back to home, ready for the next product.

Moves with the product on the tines keep the movers below ``loaded_acceleration`` (the product is held by
friction only), the empty ones use the movers' full limits (2 m/s, 10 m/s^2). Success is measured from the
product's body pose after the cycle (inside the container's interior, at rest), never assumed, where the backend
offers :class:`~magbot6d.cell.capabilities.ProductTruth` (the simulation); on a machine the PLC does not see the
product, so delivery is the operator's answer (``ask``, ``--confirm``) or not verified. One implementation on
every backend: the cycle, the holds before and after it and the transfer to home are plans through the one
execution loop.

The cycle time is the executed cycle from home to home: its executed setpoints times the backend's cycle, first
to last (:data:`CYCLE_TIME_SOURCE`), the same on every backend; throughput is 60 s over it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import PlatformTruth, ProductTruth, require
from magbot6d.errors import BackendError, ConfigError, Magbot6dError
from magbot6d.experiments.application_results import (
    ApplicationHead,
    ApplicationJson,
    ApplicationTail,
    ApplicationTrialJson,
    CycleSummary,
    MachineOnly,
)
from magbot6d.files import save_figure
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.timing import MotionLimits, point_to_point
from magbot6d.motion.trajectory import PlatformTrajectory, concatenate
from magbot6d.sim.application import LAYOUT, ApplicationLayout

PAPER_CYCLE_S = 4.298
"""The paper's cycle time on hardware, s."""


@dataclass(frozen=True, slots=True)
class CyclePlan:
    """Heights and stand-offs of the cycle (m) and the limits of its moves."""

    home_y: float = 0.48
    """Platform y at home: tine tips 20 mm before the rack's ledges."""
    reach_y: float = 0.62
    """Platform y with the tines under the product (movers 22 mm inside the tile edge)."""
    withdraw_y: float = 0.475
    carry_z: float = 0.27
    """Platform height while carrying: product 13 mm above the container walls."""
    insert_clearance: float = 0.008
    """Tine top below the product's bottom while sliding in."""
    lower_depth: float = 0.012
    """Tine top below the container floor at the end of the lowering."""
    loaded_acceleration: float = 4.0
    """Mover acceleration limit while the product rides on the tines, m/s^2 (slip at mu g = 5.9 m/s^2)."""
    loaded_velocity: float = 2.0
    empty_acceleration: float = 10.0
    empty_velocity: float = 2.0
    settle: float = 0.05
    """Dwell after lowering, s (the product comes to rest on the floor)."""


def cycle_poses(layout: ApplicationLayout = LAYOUT, plan: CyclePlan = CyclePlan()) -> dict[str, np.ndarray]:
    """The cycle's waypoints (platform poses), by name."""
    tine = layout.tine_thickness
    z_in = layout.rack_top - plan.insert_clearance - tine
    z_low = layout.floor_top - plan.lower_depth - tine

    def pose(x: float, y: float, z: float) -> np.ndarray:
        return np.array([x, y, z, 0.0, 0.0, 0.0])

    return {
        "home": pose(layout.rack_x, plan.home_y, z_in),
        "inserted": pose(layout.rack_x, plan.reach_y, z_in),
        "lifted": pose(layout.rack_x, plan.reach_y, plan.carry_z),
        "over_container": pose(layout.container_x, plan.reach_y, plan.carry_z),
        "lowered": pose(layout.container_x, plan.reach_y, z_low),
        "withdrawn": pose(layout.container_x, plan.withdraw_y, z_low),
    }


def cycle_trajectory(
    plant: Plant = LAB_PLANT, layout: ApplicationLayout = LAYOUT, plan: CyclePlan = CyclePlan()
) -> PlatformTrajectory:
    """One home-to-home cycle, segments named after the steps (module docstring)."""
    p = cycle_poses(layout, plan)
    loaded = MotionLimits.from_plant(plant, velocity=plan.loaded_velocity, acceleration=plan.loaded_acceleration)
    empty = MotionLimits.from_plant(plant, velocity=plan.empty_velocity, acceleration=plan.empty_acceleration)
    moves = [
        ("insert", "home", "inserted", empty),
        ("lift", "inserted", "lifted", loaded),
        ("transfer", "lifted", "over_container", loaded),
        ("lower", "over_container", "lowered", loaded),
        ("withdraw", "lowered", "withdrawn", empty),
        ("return", "withdrawn", "home", empty),
    ]
    parts: list[PlatformTrajectory] = []
    for name, a, b, limits in moves:
        parts.append(point_to_point(p[a], p[b], plant, limits=limits, name=name))
        if name == "lower" and plan.settle > 0.0:
            parts.append(PlatformTrajectory.dwell(p[b], round(plan.settle / 0.001) * 0.001, name="settle"))
    return concatenate(parts, name="application_cycle")


APPLICATION_QUESTION = "Did the product land in the container?"
CYCLE_TIME_SOURCE = "executed setpoints x PLC cycle"
"""Where ``cycle_time_s`` comes from: the executed setpoints of a cycle times the backend's cycle, first to last."""
CYCLE_TIME_NOTE = (
    "the plant executes one setpoint per cycle and any stop (an underrun included) ends the run, so a completed "
    "cycle takes its executed setpoints times the PLC cycle, first to last (home to home): the plan's duration, by "
    "construction (deterministic streaming), not a timing measured on the mechanism; wall_cycle_s is the host's "
    "clock around each cycle (guard, buffer fill and read-back included)"
)
"""What ``cycle_time_s`` is, and what ``wall_cycle_s`` is (metrics and report)."""
SETTLE_BEFORE_S = 0.2
"""Hold at home after the product is placed (it settles on the ledges), s."""
SETTLE_AFTER_S = 0.3
"""Hold at home after the cycle (is the product at rest where it ended?), s."""
CONTACT_EVERY = 20
"""Control cycles between two looks at what touches the rack and the container (the simulation's queue depth)."""
LOOKAHEAD = 500
"""Setpoints kept queued ahead of a machine (0.5 s at 1 ms)."""


@dataclass
class ApplicationTrial:
    """One cycle: delivered or not (None: not verified), the cycle time, where the product ended."""

    success: bool | None
    detail: str
    cycle_time_s: float | None
    """Executed setpoints times the cycle, first to last (None: the plant stopped)."""
    product_final_mm: list[float] | None
    product_offset_mm_deg: list[float] | None
    """Placement perturbation of the product on the rack (x, y in mm, yaw in deg)."""
    max_tracking_error_mm: float | None
    """Platform set pose vs the platform's true pose (simulation) or the FK of the actual movers (machine)."""
    delivered_at_s: float | None
    """Time in the cycle at which the product was first at rest inside the container (None: never or unknown)."""
    executed_cycles: int | None = None
    wall_cycle_s: float | None = None
    verdict_source: str = "none"

    def to_json(self) -> ApplicationTrialJson:
        return {
            "success": self.success,
            "detail": self.detail,
            "cycle_time_s": self.cycle_time_s,
            "product_final_mm": self.product_final_mm,
            "product_offset_mm_deg": self.product_offset_mm_deg,
            "max_tracking_error_mm": self.max_tracking_error_mm,
            "delivered_at_s": self.delivered_at_s,
            "executed_cycles": self.executed_cycles,
            "wall_cycle_s": self.wall_cycle_s,
            "verdict_source": self.verdict_source,
        }

    as_dict = to_json


def _truth_of_cycle(
    backend: ProductTruth,
    layout: ApplicationLayout,
    collisions: set[str],
) -> tuple[bool, str, np.ndarray]:
    final, speed = backend.product_state()
    inside = layout.inside_container(final)
    if collisions:
        return False, f"the MagBot touched the rack or container with: {', '.join(sorted(collisions))}", final
    if inside and speed < 0.005:
        return True, "product inside the container", final
    if inside:
        return False, f"product inside the container but still moving ({speed * 1e3:.1f} mm/s)", final
    if final[2] < layout.rack_top - 0.05:
        return False, f"product dropped (z = {final[2] * 1e3:.0f} mm)", final
    if abs(final[0] - layout.rack_x) < 0.1 and final[1] > layout.ledge_y[0]:
        return False, "product left on the rack", final
    return False, f"product ended outside the container at ({final[0] * 1e3:.0f}, {final[1] * 1e3:.0f}) mm", final


def run_trial(
    backend: Backend,
    trajectory: PlatformTrajectory,
    offset: tuple[float, float, float] | None,
    *,
    layout: ApplicationLayout = LAYOUT,
    plant: Plant = LAB_PLANT,
    ask: Callable[[str], bool] | None = None,
) -> ApplicationTrial:
    """One cycle on ``backend``: where it offers :class:`ProductTruth`, place the product (perturbed by ``offset``),
    hold, run the cycle watching what touches the rack and the container, hold, and judge by where the product
    ended; elsewhere run the cycle and ask the operator (or leave it unverified)."""
    from magbot6d.motion.run import run

    truth = isinstance(backend, ProductTruth)
    home = trajectory.start_pose
    lookahead = CONTACT_EVERY if truth else LOOKAHEAD
    inside_since: list[float] = []
    collisions: set[str] = set()
    touched: set[str] = set()
    if truth:
        assert isinstance(backend, ProductTruth)
        backend.place_product(offset or (0.0, 0.0, 0.0))
        run(PlatformTrajectory.dwell(home, SETTLE_BEFORE_S, name="settle"), backend, plant=plant, lookahead=lookahead)

    def progress(done: int, total: int) -> None:
        del total
        if not truth:
            return
        assert isinstance(backend, ProductTruth)
        for name in backend.fixture_contacts():
            touched.add(name)
            if not (name.startswith("product/") or "/tine" in name):
                collisions.add(name)
        position, speed = backend.product_state()
        if not inside_since and speed < 0.01 and layout.inside_container(position):
            inside_since.append(done * trajectory.period)

    placed = None if offset is None else [offset[0] * 1e3, offset[1] * 1e3, math.degrees(offset[2])]
    begin = time.perf_counter()
    caught: type[Exception] = Magbot6dError if truth else BackendError  # a machine's guard refusal raises
    try:
        record = run(trajectory, backend, plant=plant, lookahead=lookahead, progress=progress)
    except caught as exc:
        what = f" (rack or container touched by {', '.join(sorted(touched))})" if touched else ""
        final = backend.product_state()[0] * 1e3 if isinstance(backend, ProductTruth) else None
        source = "simulation_truth" if truth else "backend_fault"
        return ApplicationTrial(
            False,
            f"jam{what}: the machine stopped: {exc}",
            None,
            None if final is None else final.tolist(),
            placed,
            None,
            None,
            verdict_source=source,
        )
    wall = time.perf_counter() - begin
    executed = len(record)
    error = np.linalg.norm(record.platform_actual[:, :3] - record.platform_set[:, :3], axis=1)
    tracking = float(np.nanmax(error)) * 1e3 if np.isfinite(error).any() else None
    cycle_time = (executed - 1) * backend.cycle_period
    if truth:
        assert isinstance(backend, ProductTruth)
        run(PlatformTrajectory.dwell(home, SETTLE_AFTER_S, name="settle"), backend, plant=plant, lookahead=lookahead)
        ok, detail, final = _truth_of_cycle(backend, layout, collisions)
        return ApplicationTrial(
            ok,
            detail,
            cycle_time,
            (final * 1e3).tolist(),
            placed,
            tracking,
            inside_since[0] if inside_since else None,
            executed,
            wall,
            "simulation_truth",
        )
    if ask is None:
        success: bool | None = None
        detail = "not verified: the PLC does not see the product"
        source = "none"
    else:
        success = ask(APPLICATION_QUESTION)
        detail = f"operator: {'yes' if success else 'no'} to {APPLICATION_QUESTION!r}"
        source = "operator"
    return ApplicationTrial(success, detail, cycle_time, None, placed, tracking, None, executed, wall, source)


@dataclass
class ApplicationResult:
    """The application study's result (:meth:`to_json`: today's keys)."""

    plant: str
    seed: int
    backend: str
    verdict_source: str
    runs: list[ApplicationTrial]
    trajectory: PlatformTrajectory
    plan: CyclePlan
    period: float
    trials_requested: int
    truth: bool
    stopped: str | None = None
    wall_time_s: float = 0.0

    def to_json(self) -> ApplicationJson:
        cycles = np.array([r.cycle_time_s for r in self.runs if r.cycle_time_s is not None], dtype=float)
        walls = [r.wall_cycle_s for r in self.runs if r.wall_cycle_s is not None]
        unverified = sum(1 for r in self.runs if r.success is None)
        head: ApplicationHead = {
            "experiment": "application",
            "plant": self.plant,
            "seed": self.seed,
            "backend": self.backend,
            "verdict_source": self.verdict_source,
            "success": None if unverified else sum(1 for r in self.runs if r.success),
            "trials": len(self.runs),
            "trials_requested": self.trials_requested,
            "unverified": unverified,
        }
        tail: ApplicationTail = {
            "planned_cycle_s": self.trajectory.duration,
            "cycle_time_source": CYCLE_TIME_SOURCE,
            "cycle_time_note": CYCLE_TIME_NOTE,
            "wall_cycle_s": {"median": float(np.median(walls)), "max": float(max(walls))} if walls else None,
            "runs": [r.to_json() for r in self.runs],
            "stopped": self.stopped,
            "wall_time_s": self.wall_time_s,
        }
        machine: MachineOnly = {}
        if not self.truth:
            from magbot6d.experiments.machine import PLATFORM_SOURCE

            machine["platform_source"] = PLATFORM_SOURCE
            machine["not_measured"] = [
                "no platform pose (no motion capture): the tracking error is the set pose against the movers' "
                "forward kinematics",
                "no product sensing: its delivery is the operator's word (--confirm) or unknown",
            ]
        return {**head, **cycle_summary(cycles, self.trajectory, self.plan), **tail, **machine}


def run_application(
    trials: int = 10,
    *,
    backend: Backend | None = None,
    plant: Plant = LAB_PLANT,
    layout: ApplicationLayout = LAYOUT,
    plan: CyclePlan = CyclePlan(),
    seed: int = 0,
    placement_noise: tuple[float, float] = (0.002, math.radians(2.0)),
    ask: Callable[[str], bool] | None = None,
    progress: Callable[[str], None] | None = None,
    backend_name: str = "sim",
) -> ApplicationResult:
    """``trials`` cycles on ``backend`` (default the simulated application scene, each cycle with a new product
    placement, uniform +-``placement_noise``: m, rad). On a backend without :class:`ProductTruth` (a machine) the
    platform first goes to the cycle's home (guarded transfer), and a plant stop ends the run."""
    from magbot6d.experiments.machine import go_to

    if trials < 1:
        raise ConfigError(f"trials must be at least 1, got {trials}")
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    trajectory = cycle_trajectory(plant, layout, plan)
    owned = backend is None
    if backend is None:
        from magbot6d.backends.sim_scenes import application_backend

        backend = application_backend(trajectory.start_pose, plant, layout, seed=seed)
        require(backend, "the simulated application", ProductTruth, PlatformTruth)
    truth = isinstance(backend, ProductTruth)
    results: list[ApplicationTrial] = []
    stopped: str | None = None
    try:
        if not truth:
            go_to(backend, trajectory.start_pose, plant, "to the cycle's home", lookahead=LOOKAHEAD)
        for k in range(trials):
            offset = None
            if truth:
                offset = (
                    float(rng.uniform(-placement_noise[0], placement_noise[0])),
                    float(rng.uniform(-placement_noise[0], placement_noise[0])),
                    float(rng.uniform(-placement_noise[1], placement_noise[1])),
                )
            trial = run_trial(backend, trajectory, offset, layout=layout, plant=plant, ask=ask)
            results.append(trial)
            if trial.cycle_time_s is None and not truth:
                stopped = f"stopped in cycle {k + 1}: the machine stopped ({trial.detail.split(': ', 2)[-1]})"
                break
            if progress:
                word = "not verified" if trial.success is None else "ok" if trial.success else "FAIL"
                cycle = "-" if trial.cycle_time_s is None else f"{trial.cycle_time_s:.3f} s"
                progress(f"trial {k + 1}/{trials}: {word} ({trial.detail}), {cycle}")
    finally:
        if owned:
            backend.close()
    source = "simulation_truth" if truth else ("operator" if ask is not None else "none")
    return ApplicationResult(
        plant.name,
        seed,
        backend_name,
        source,
        results,
        trajectory,
        plan,
        backend.cycle_period,
        trials,
        truth,
        stopped,
        time.perf_counter() - started,
    )


def cycle_summary(cycles: np.ndarray, trajectory: PlatformTrajectory, plan: CyclePlan) -> CycleSummary:
    """The metrics of ``cycles`` (cycle times, s) of ``trajectory``: ``cycle_time_s`` (median, max, min),
    ``throughput_per_min``, ``paper``, ``segments_s`` (planned step durations) and ``limits``."""
    median = float(np.median(cycles)) if cycles.size else math.nan
    return {
        "cycle_time_s": {
            "median": median,
            "max": float(cycles.max()) if cycles.size else math.nan,
            "min": float(cycles.min()) if cycles.size else math.nan,
        },
        "throughput_per_min": 60.0 / median,
        "paper": {"success": 10, "trials": 10, "cycle_time_s": PAPER_CYCLE_S, "throughput_per_min": 14},
        "segments_s": {s.name: round((s.stop - s.start) * trajectory.period, 4) for s in trajectory.segments},
        "limits": {
            "loaded_acceleration_m_s2": plan.loaded_acceleration,
            "empty_acceleration_m_s2": plan.empty_acceleration,
            "velocity_m_s": max(plan.loaded_velocity, plan.empty_velocity),
        },
    }


def plot_cycle(trajectory: PlatformTrajectory, path: Path, layout: ApplicationLayout = LAYOUT) -> Path:
    """Platform x, y, z over the cycle (left) and the path seen from the side of the tiles (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    t = trajectory.time
    for i, axis in enumerate(("x", "y", "z")):
        left.plot(t, trajectory.pose[:, i] * 1e3, label=axis)
    for seg in trajectory.segments:
        left.axvline(t[min(seg.start, len(t) - 1)], color="0.8", lw=0.6)
        left.text(
            t[min(seg.start, len(t) - 1)],
            0.98,
            seg.name,
            rotation=90,
            va="top",
            fontsize=7,
            transform=left.get_xaxis_transform(),
        )
    left.set_xlabel("time [s]")
    left.set_ylabel("platform position [mm]")
    left.legend(fontsize="small")
    left.grid(True, alpha=0.3)
    right.plot(trajectory.pose[:, 0] * 1e3, trajectory.pose[:, 2] * 1e3, color="tab:blue")
    right.axhline(layout.rack_top * 1e3, color="tab:brown", lw=0.8, ls="--", label="rack ledge top")
    right.axhline(layout.wall_top * 1e3, color="tab:purple", lw=0.8, ls="--", label="container wall top")
    right.axhline(layout.floor_top * 1e3, color="tab:purple", lw=0.8, ls=":", label="container floor")
    right.set_xlabel("platform x [mm]")
    right.set_ylabel("platform z (plate top) [mm]")
    right.legend(fontsize="small")
    right.grid(True, alpha=0.3)
    fig.suptitle("Application cycle: rack -> container -> home")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    return path


def write_application_report(result: ApplicationResult, out_dir: Path) -> Path:
    """``report.md``, ``cycle.png`` (the planned cycle) and ``metrics.json`` in ``out_dir``."""
    from magbot6d.experiments.docking_report import cell, setup_text
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    metrics, trajectory = result.to_json(), result.trajectory
    out_dir.mkdir(parents=True, exist_ok=True)
    plot = plot_cycle(trajectory, out_dir / "cycle.png")
    write_json(out_dir / "metrics.json", metrics)
    truth = metrics["verdict_source"] == "simulation_truth"
    c = metrics["cycle_time_s"]
    done = "not verified" if metrics["success"] is None else f"{metrics['success']}/{metrics['trials']}"
    headline = markdown_table(
        ["", "simulated" if truth else "machine", "paper (hardware)"],
        [
            ["success", done, "10/10"],
            [
                "cycle time [s] (executed setpoints x cycle, home to home)",
                f"{cell(c['median'], 3)} (max {cell(c['max'], 3)})",
                f"{PAPER_CYCLE_S}",
            ],
            ["throughput [1/min]", cell(metrics["throughput_per_min"], 1), "~14"],
        ],
    )

    def listed(values: list[float] | None, digits: int = 1) -> str:
        return "-" if values is None else ", ".join(f"{v:.{digits}f}" for v in values)

    rows = [
        [
            i,
            "not verified" if r["success"] is None else "ok" if r["success"] else "FAIL",
            r["detail"],
            listed(r["product_offset_mm_deg"]),
            listed(r["product_final_mm"]),
            cell(r["cycle_time_s"], 3),
            cell(r.get("wall_cycle_s"), 3),
            cell(r["max_tracking_error_mm"], 3),
            "-" if r["delivered_at_s"] is None else f"{r['delivered_at_s']:.3f}",
        ]
        for i, r in enumerate(metrics["runs"], start=1)
    ]
    trials = markdown_table(
        [
            "#",
            "result",
            "detail",
            "placement offset x, y [mm], yaw [deg]",
            "product end x, y, z [mm]",
            "cycle [s]",
            "host clock [s]",
            "max platform tracking error [mm]",
            "product at rest in container at [s]",
        ],
        rows,
    )
    segs = markdown_table(["step", "duration [s]"], [[k, f"{v:.3f}"] for k, v in metrics["segments_s"].items()])
    lim = metrics["limits"]
    tracking = (
        "the platform's true pose (simulation)"
        if truth
        else "the forward kinematics of the actual movers (mover_fk), not a platform measurement"
    )
    sections = [
        ("Setup", setup_text({**metrics, "station": None})),
        ("Result", headline),
        (
            "Cycle",
            segs + f"\n\nMover limits: {lim['velocity_m_s']} m/s; {lim['empty_acceleration_m_s2']} m/s^2 empty, "
            f"{lim['loaded_acceleration_m_s2']} m/s^2 with the product on the tines (held by friction only)."
            + (f"\n\n![cycle]({plot.name})" if plot else ""),
        ),
        ("Trials", trials),
        (
            "What the cycle time is",
            f"`cycle_time_source: {metrics['cycle_time_source']}`. The plant executes one setpoint per cycle and any "
            "stop (an underrun included) ends the run, so a completed cycle takes its executed setpoints times the "
            f"PLC cycle, first to last: the plan's {metrics['planned_cycle_s']:.3f} s, by construction "
            "(deterministic streaming). It is not a timing measured on the mechanism; the paper's hardware figure is "
            "shown for reference. The host clock column (`wall_cycle_s`) is the host's time around each cycle, guard, "
            f"buffer fill and read-back included. The platform tracking error is the set pose against {tracking}.",
        ),
    ]
    if truth:
        sections.append(
            (
                "Success criterion",
                "The product's body pose after the cycle and 0.3 s at home: its centre within the container's "
                "interior (between the walls, above the floor, below the walls' top) and its speed below 5 mm/s. A "
                "trial also fails if any part of the MagBot other than the tines touches the rack or the container "
                f"(contacts checked every {CONTACT_EVERY} control cycles).",
            )
        )
    else:
        sections.append(("Not measured", "\n".join(f"- {line}" for line in metrics["not_measured"])))
    return write_markdown(out_dir / "report.md", "Application: rack to container", sections)
