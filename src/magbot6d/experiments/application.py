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
product's body pose after the cycle (inside the container's interior, at rest), never assumed. The cycle time is
the duration of the executed cycle from home to home; throughput is 60 s over it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.timing import MotionLimits, point_to_point
from magbot6d.motion.trajectory import PlatformTrajectory, concatenate
from magbot6d.sim.application import LAYOUT, ApplicationLayout, ProductHandle, application_scene_edit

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


@dataclass
class ApplicationTrial:
    success: bool
    detail: str
    cycle_time_s: float
    product_final_mm: list[float]
    product_offset_mm_deg: list[float]
    """Placement perturbation of the product on the rack (x, y in mm, yaw in deg)."""
    max_tracking_error_mm: float
    delivered_at_s: float | None
    """Time in the cycle at which the product was first at rest inside the container (None: never)."""

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _fixture_geoms(sim: Any) -> tuple[set[int], set[int]]:
    """Geoms of rack and container, and the geoms allowed to touch them (product, tines)."""
    fixtures, allowed = set(), set()
    for g in range(sim.model.ngeom):
        name = sim.model.geom(g).name or ""
        if name.startswith(("rack/", "container/")):
            fixtures.add(g)
        elif name.startswith("product/") or "/tine" in name:
            allowed.add(g)
    return fixtures, allowed


def run_trial(
    sim: Any,
    product: ProductHandle,
    trajectory: PlatformTrajectory,
    layout: ApplicationLayout,
    offset: tuple[float, float, float],
    plant: Plant = LAB_PLANT,
) -> ApplicationTrial:
    """Reset, place the product (perturbed by ``offset``), run one cycle, measure where the product ends."""
    from magbot6d.backends.sim import SimBackend
    from magbot6d.errors import Magbot6dError
    from magbot6d.motion.run import run

    sim.reset(trajectory.start_pose)
    home = layout.product_home + np.array([offset[0], offset[1], 0.0])
    product.place(sim.data, home, offset[2])
    sim.step(200)  # the product settles on the ledges; the movers hold home
    backend = SimBackend(sim)
    inside_since: list[float] = []
    collisions: set[str] = set()
    touched: set[str] = set()
    fixtures, allowed = _fixture_geoms(sim)

    def progress(done: int, total: int) -> None:
        del total
        d = sim.data
        for c in d.contact[: d.ncon]:
            a, b = int(c.geom1), int(c.geom2)
            if a in fixtures or b in fixtures:
                other = b if a in fixtures else a
                name = sim.model.geom(other).name or f"geom {other}"
                touched.add(name)
                if other not in allowed:
                    collisions.add(name)
        if not inside_since and product.speed(d) < 0.01 and layout.inside_container(product.position(d)):
            inside_since.append(done * trajectory.period)

    try:
        record = run(trajectory, backend, plant=plant, lookahead=20, progress=progress)
    except Magbot6dError as exc:
        what = f" (rack or container touched by {', '.join(sorted(touched))})" if touched else ""
        return ApplicationTrial(
            False,
            f"jam{what}: {exc}",
            trajectory.duration,
            (product.position(sim.data) * 1e3).tolist(),
            [offset[0] * 1e3, offset[1] * 1e3, math.degrees(offset[2])],
            math.nan,
            None,
        )
    finally:
        backend.close()
    sim.step(300)  # 0.3 s at home: is the product at rest where it ended?
    final = product.position(sim.data)
    speed = product.speed(sim.data)
    error = np.linalg.norm(record.platform_actual[:, :3] - record.platform_set[:, :3], axis=1)
    inside = layout.inside_container(final)
    if collisions:
        return ApplicationTrial(
            False,
            f"the MagBot touched the rack or container with: {', '.join(sorted(collisions))}",
            trajectory.duration,
            (final * 1e3).tolist(),
            [offset[0] * 1e3, offset[1] * 1e3, math.degrees(offset[2])],
            float(error.max() * 1e3),
            inside_since[0] if inside_since else None,
        )
    if inside and speed < 0.005:
        detail = "product inside the container"
    elif inside:
        detail = f"product inside the container but still moving ({speed * 1e3:.1f} mm/s)"
    elif final[2] < layout.rack_top - 0.05:
        detail = f"product dropped (z = {final[2] * 1e3:.0f} mm)"
    elif abs(final[0] - layout.rack_x) < 0.1 and final[1] > layout.ledge_y[0]:
        detail = "product left on the rack"
    else:
        detail = f"product ended outside the container at ({final[0] * 1e3:.0f}, {final[1] * 1e3:.0f}) mm"
    return ApplicationTrial(
        inside and speed < 0.005,
        detail,
        trajectory.duration,
        (final * 1e3).tolist(),
        [offset[0] * 1e3, offset[1] * 1e3, math.degrees(offset[2])],
        float(error.max() * 1e3),
        inside_since[0] if inside_since else None,
    )


def run_application(
    trials: int = 10,
    *,
    plant: Plant = LAB_PLANT,
    layout: ApplicationLayout = LAYOUT,
    plan: CyclePlan = CyclePlan(),
    seed: int = 0,
    placement_noise: tuple[float, float] = (0.002, math.radians(2.0)),
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """``trials`` cycles, each with a new product placement (uniform +-``placement_noise``: m, rad)."""
    from magbot6d.sim import Simulation

    rng = np.random.default_rng(seed)
    trajectory = cycle_trajectory(plant, layout, plan)
    sim = Simulation(plant, seed=seed, scene_edit=application_scene_edit(layout), payloads=())
    product = ProductHandle.of(sim.model)
    results: list[ApplicationTrial] = []
    started = time.perf_counter()
    for k in range(trials):
        offset = (
            float(rng.uniform(-placement_noise[0], placement_noise[0])),
            float(rng.uniform(-placement_noise[0], placement_noise[0])),
            float(rng.uniform(-placement_noise[1], placement_noise[1])),
        )
        trial = run_trial(sim, product, trajectory, layout, offset, plant)
        results.append(trial)
        if progress:
            progress(f"trial {k + 1}/{trials}: {'ok' if trial.success else 'FAIL'} ({trial.detail})")
    cycles = np.array([t.cycle_time_s for t in results])
    success = sum(1 for t in results if t.success)
    return {
        "experiment": "application",
        "plant": plant.name,
        "seed": seed,
        "success": success,
        "trials": trials,
        **cycle_summary(cycles, trajectory, plan),
        "runs": [t.as_dict() for t in results],
        "wall_time_s": time.perf_counter() - started,
        "_trajectory": trajectory,
    }


def cycle_summary(cycles: np.ndarray, trajectory: PlatformTrajectory, plan: CyclePlan) -> dict[str, Any]:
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
    fig.savefig(path, dpi=90)
    return path


def write_application_report(metrics: dict[str, Any], out_dir: Path) -> Path:
    """``report.md``, ``cycle.png`` and ``metrics.json`` in ``out_dir``."""
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    trajectory = metrics.pop("_trajectory", None)
    plot = plot_cycle(trajectory, out_dir / "cycle.png") if trajectory is not None else None
    write_json(out_dir / "metrics.json", metrics)
    c = metrics["cycle_time_s"]
    headline = markdown_table(
        ["", "simulated", "paper (hardware)"],
        [
            ["success", f"{metrics['success']}/{metrics['trials']}", "10/10"],
            ["cycle time [s]", f"{c['median']:.3f} (max {c['max']:.3f})", f"{PAPER_CYCLE_S}"],
            ["throughput [1/min]", f"{metrics['throughput_per_min']:.1f}", "~14"],
        ],
    )
    rows = [
        [
            i,
            "ok" if r["success"] else "FAIL",
            r["detail"],
            ", ".join(f"{v:.1f}" for v in r["product_offset_mm_deg"]),
            ", ".join(f"{v:.1f}" for v in r["product_final_mm"]),
            f"{r['max_tracking_error_mm']:.3f}",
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
            "max platform tracking error [mm]",
            "product at rest in container at [s]",
        ],
        rows,
    )
    segs = markdown_table(["step", "duration [s]"], [[k, f"{v:.3f}"] for k, v in metrics["segments_s"].items()])
    lim = metrics["limits"]
    sections = [
        ("Result", headline),
        (
            "Cycle",
            segs + f"\n\nMover limits: {lim['velocity_m_s']} m/s; {lim['empty_acceleration_m_s2']} m/s^2 empty, "
            f"{lim['loaded_acceleration_m_s2']} m/s^2 with the product on the tines (held by friction only)."
            + (f"\n\n![cycle]({plot.name})" if plot else ""),
        ),
        ("Trials", trials),
        (
            "Success criterion",
            "The product's body pose after the cycle and 0.3 s at home: its centre within the container's interior "
            "(between the walls, above the floor, below the walls' top) and its speed below 5 mm/s. A trial also "
            "fails if any part of the MagBot other than the tines touches the rack or the container (contacts "
            "checked every 20 control cycles).",
        ),
    ]
    return write_markdown(out_dir / "report.md", "Application: rack to container", sections)
