"""Reconfiguration, the whole story: drop the MagBot at the station, transport on the movers alone, pick it up.

One simulation, one continuous timeline:

1. **drop-off** at the station (:func:`magbot6d.experiments.docking.drop_off_trial`, measured as there);
2. **transport**: the two movers, now free, work alone: mover 2 carries a workpiece (a 0.1 kg box lying on its
   top, held by friction) to a delivery spot near the near tile edge and back, while mover 1 makes its own
   round trip on the other side. Measured: the workpiece stays on mover 2 (slip), the movers reach their
   spots, and the docked MagBot does not move;
3. **pick-up** (:func:`magbot6d.experiments.docking.pick_up_trial`), including its test move.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.sim.docking import DEFAULT_STATION, Latches, Station, docking_scene_edit

if TYPE_CHECKING:
    from magbot6d.motion.docking import MoverPlan


@dataclass(frozen=True, slots=True)
class Workpiece:
    """The box mover 2 carries in the transport task (m, kg)."""

    size: tuple[float, float, float] = (0.05, 0.03, 0.01)
    mass: float = 0.1
    friction: float = 0.8
    """On the mover's top (assumed)."""
    offset: tuple[float, float] = (0.0, -0.052)
    """Where it lies on mover 2's top, mover frame (clear of the dovetail rail and the MagBot's parts)."""


WORKPIECE = Workpiece()
SLIP_LIMIT = 0.003
"""Largest workpiece displacement on mover 2 during the transport, m (MuJoCo's soft friction lets a held box
creep ~1.5 mm elastically at 5 m/s^2 and spring back; a real slip would keep growing)."""
SPOT_TOLERANCE = 0.002
"""Largest distance of a mover from its far spot at the end of the transport's way out, m."""
TRANSPORT_LIMITS = (1.0, 5.0)
"""Mover speed (m/s) and acceleration (m/s^2) limits of the transport."""


def add_workpiece(spec: mujoco.MjSpec, piece: Workpiece = WORKPIECE) -> None:
    body = spec.worldbody.add_body(name="workpiece", pos=[0.0, 0.0, 0.05])
    body.add_freejoint(name="workpiece")
    geom = body.add_geom(
        name="workpiece/box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * s for s in piece.size],
        mass=piece.mass,
        rgba=[0.85, 0.2, 0.2, 1.0],
        friction=[piece.friction, 0.005, 0.0001],
        solref=[0.004, 1.0],
    )
    geom.contype, geom.conaffinity = 1, 1  # like a mover: touches movers, tiles, station


def _workpiece_adr(sim: Any) -> tuple[int, int]:
    j = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "workpiece")
    return int(sim.model.jnt_qposadr[j]), int(sim.model.jnt_dofadr[j])


def place_workpiece(sim: Any, piece: Workpiece = WORKPIECE) -> None:
    """Lay the workpiece on mover 2's top (an operator loading it before the shift)."""
    q, v = _workpiece_adr(sim)
    m2 = sim.mover_poses(0)[1]
    c, s = math.cos(m2[5]), math.sin(m2[5])
    dx, dy = piece.offset
    top = sim.plant.platform.flight_height + sim.plant.mover.height
    sim.data.qpos[q : q + 3] = (m2[0] + c * dx - s * dy, m2[1] + s * dx + c * dy, top + 0.5 * piece.size[2] + 1e-4)
    sim.data.qpos[q + 3 : q + 7] = (math.cos(0.5 * m2[5]), 0.0, 0.0, math.sin(0.5 * m2[5]))
    sim.data.qvel[v : v + 6] = 0.0
    mujoco.mj_forward(sim.model, sim.data)


def workpiece_on_mover(sim: Any, piece: Workpiece = WORKPIECE) -> np.ndarray:
    """Workpiece position in mover 2's frame minus where it was laid (x, y, z), m."""
    q, _ = _workpiece_adr(sim)
    m2 = sim.mover_poses(0)[1]
    c, s = math.cos(m2[5]), math.sin(m2[5])
    d = np.array(sim.data.qpos[q : q + 3]) - np.array([m2[0], m2[1], 0.0])
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    top = sim.plant.platform.flight_height + sim.plant.mover.height
    return local - np.array([piece.offset[0], piece.offset[1], top + 0.5 * piece.size[2]])


def transport_spots(sim: Any, station: Station) -> tuple[np.ndarray, np.ndarray]:
    """(2, 3) mover poses: where the transport starts (the pick-up's start) and its far spots."""
    return spots_for(sim.plant, station)


def spots_for(plant: Plant, station: Station) -> tuple[np.ndarray, np.ndarray]:
    """:func:`transport_spots` for ``plant`` (no simulation needed: a real machine runs the same task)."""
    from magbot6d.motion.docking import retreat_movers

    start = retreat_movers(plant, station)
    far = start.copy()
    far[0, :2] = (0.20, 0.12)  # mover 1: a round trip on its own side
    far[1, :2] = (0.78, 0.12)  # mover 2: the delivery spot near the near tile edge
    return start, far


def transport_plan(plant: Plant, station: Station, here: Any) -> tuple[MoverPlan, np.ndarray, np.ndarray]:
    """The transport as a movers-only plan from mover poses ``here`` (2, 3): out to the far spots and back.

    Returns the plan (phases ``transport_out``, ``transport_back``), the start and the far spots.
    """
    from magbot6d.motion.docking import movers_only
    from magbot6d.motion.timing import MotionLimits

    start, far = spots_for(plant, station)
    velocity, acceleration = TRANSPORT_LIMITS
    limits = MotionLimits.from_plant(plant, velocity=velocity, acceleration=acceleration)
    plan = movers_only(here, [far, start], plant, limits=limits)
    plan.phases[0].name, plan.phases[1].name = "transport_out", "transport_back"
    return plan, start, far


def transport_task(sim: Any, latches: Latches, logs: list[Any], station: Station) -> dict[str, Any]:
    """The movers alone: out to their far spots and back, 1 m/s and 5 m/s^2; measured as in the module docstring."""
    from magbot6d.motion.docking import execute

    here = np.asarray(sim.get_state().setpoints)[0]
    plan, _start, far = transport_plan(sim.plant, station, here)
    magbot_before = np.array(tuple(sim.platform_pose(0)))
    worst = {"slip": 0.0, "magbot": 0.0}
    reached = {"error": math.inf}
    n_out = len(plan.phases[0])
    counter = [0]

    def watch() -> None:
        counter[0] += 1
        if counter[0] % 10 == 0:
            worst["slip"] = max(worst["slip"], float(np.linalg.norm(workpiece_on_mover(sim)[:2])))
            shift = np.linalg.norm(np.array(tuple(sim.platform_pose(0)))[:3] - magbot_before[:3])
            worst["magbot"] = max(worst["magbot"], float(shift))
        if counter[0] == n_out:
            actual = sim.mover_poses(0)[:, :2]
            reached["error"] = float(np.max(np.linalg.norm(actual - far[:, :2], axis=1)))

    log = execute(sim, latches, plan, on_step=watch)
    logs.append(log)
    slip = float(np.linalg.norm(workpiece_on_mover(sim)[:2]))
    ok = (
        log.error is None
        and worst["slip"] < SLIP_LIMIT
        and reached["error"] < SPOT_TOLERANCE
        and worst["magbot"] < 0.0003
        and not any(latches.latched)
    )
    if log.error is not None:
        detail = f"the movers failed: {log.error}"
    elif worst["slip"] >= SLIP_LIMIT:
        detail = f"the workpiece slipped {worst['slip'] * 1e3:.1f} mm on mover 2"
    elif reached["error"] >= SPOT_TOLERANCE:
        detail = f"a mover missed its spot by {reached['error'] * 1e3:.1f} mm"
    elif worst["magbot"] >= 0.0003:
        detail = f"the docked MagBot moved {worst['magbot'] * 1e3:.2f} mm"
    else:
        detail = "workpiece carried there and back on mover 2, MagBot untouched in the station"
    return {
        "success": bool(ok),
        "detail": detail,
        "duration_s": plan.duration,
        "workpiece_max_slip_mm": worst["slip"] * 1e3,
        "workpiece_final_slip_mm": slip * 1e3,
        "spot_error_mm": reached["error"] * 1e3,
        "docked_magbot_max_shift_mm": worst["magbot"] * 1e3,
        "max_following_error_mm": log.max_following_error * 1e3,
    }


def run_reconfiguration(
    *, plant: Plant = LAB_PLANT, station: Station = DEFAULT_STATION, seed: int = 0
) -> tuple[dict[str, Any], list[Any]]:
    """Drop-off, transport, pick-up on one simulation; returns the metrics and the execution logs."""
    from magbot6d.experiments.docking import drop_off_trial, pick_up_trial, start_pose, station_mm_deg
    from magbot6d.sim import Simulation

    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, 3)
    true = station.offset(noise[0] * 1e-4, noise[1] * 1e-4, noise[2] * math.radians(0.02))
    sim = Simulation(plant, seed=seed, scene_edit=docking_scene_edit(plant, (true,), extra=add_workpiece))
    latches = Latches(sim, [true])
    begin = start_pose(station, rng)
    sim.reset(begin)
    latches.reset_states()
    place_workpiece(sim)
    sim.step(100)
    logs: list[Any] = []
    drop = drop_off_trial(sim, latches, station, true, begin, plant, logs=logs)
    transport: dict[str, Any] = {"success": False, "detail": "not run: the drop-off failed"}
    pick = None
    if drop.success:
        transport = transport_task(sim, latches, logs, station)
        pick = pick_up_trial(sim, latches, station, true, plant, logs=logs)
    workpiece = workpiece_on_mover(sim)
    metrics = {
        "experiment": "reconfiguration",
        "plant": plant.name,
        "seed": seed,
        "station": station_mm_deg(true),
        "success": bool(drop.success and transport["success"] and pick is not None and pick.success),
        "drop_off": {"success": int(bool(drop.success)), "trials": 1, **drop.as_dict()},
        "transport": transport,
        "pick_up": {
            "success": int(bool(pick is not None and pick.success)),
            "trials": 1 if pick is not None else 0,
            **(pick.as_dict() if pick is not None else {}),
        },
        "workpiece_end_slip_mm": float(np.linalg.norm(workpiece[:2]) * 1e3),
        "story_time_s": float(sim.time),
        "wall_time_s": time.perf_counter() - started,
    }
    return metrics, logs


def plot_story(logs: list[Any], path: Path, station: Station = DEFAULT_STATION) -> Path:
    """Mover paths seen from above (left) and mover x, y with the latch states over time (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    arrays = [log.arrays() for log in logs if log.time]
    t = np.concatenate([a["time"] for a in arrays])
    movers = np.concatenate([a["mover_actual"] for a in arrays])
    latched = np.concatenate([a["latched"] for a in arrays])
    phases = [p for log in logs for p in log.phase]
    fig = Figure(figsize=(12.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    for i, colour in ((0, "tab:blue"), (1, "tab:red")):
        left.plot(movers[:, i, 0] * 1e3, movers[:, i, 1] * 1e3, color=colour, lw=1.0, label=f"mover {i + 1}")
    left.plot([station.x * 1e3], [station.y * 1e3], "k^", label="station (hold)")
    left.set_xlim(0, 960)
    left.set_ylim(0, 720)
    left.set_aspect("equal")
    left.set_xlabel("x [mm]")
    left.set_ylabel("y [mm]")
    left.grid(True, alpha=0.3)
    left.legend(fontsize="small", loc="lower center")
    for i, colour in ((0, "tab:blue"), (1, "tab:red")):
        right.plot(t, movers[:, i, 0] * 1e3, color=colour, lw=1.0, label=f"mover {i + 1} x")
        right.plot(t, movers[:, i, 1] * 1e3, color=colour, lw=1.0, ls="--", label=f"mover {i + 1} y")
    both = latched.all(axis=1)
    right.fill_between(t, 0, 960, where=both, color="tab:green", alpha=0.12, label="MagBot latched")
    last = None
    for k, name in enumerate(phases):
        base = name.split("[")[0]
        if base != last:
            right.axvline(t[k], color="0.85", lw=0.6)
            right.text(t[k], 0.99, base, rotation=90, va="top", fontsize=6, transform=right.get_xaxis_transform())
            last = base
    right.set_xlabel("time [s]")
    right.set_ylabel("mover position [mm]")
    right.grid(True, alpha=0.3)
    right.legend(fontsize="x-small", ncol=3, loc="lower right")
    fig.suptitle("Reconfiguration: drop-off, transport on the movers alone, pick-up")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def write_reconfiguration_report(metrics: dict[str, Any], logs: list[Any], out_dir: Path) -> Path:
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    plot = plot_story(logs, out_dir / "story.png")
    write_json(out_dir / "metrics.json", metrics)
    d, tr, p = metrics["drop_off"], metrics["transport"], metrics["pick_up"]
    rows = [
        ["drop-off", "ok" if d["success"] else d.get("failure"), d.get("detail", ""), f"{d.get('duration_s', 0):.2f}"],
        ["transport (movers alone)", "ok" if tr["success"] else "FAIL", tr["detail"], f"{tr.get('duration_s', 0):.2f}"],
        [
            "pick-up",
            "ok" if p["success"] else p.get("failure", "not run"),
            p.get("detail", ""),
            f"{p.get('duration_s', 0):.2f}",
        ],
    ]
    measures = []
    for key, value in {**d.get("metrics", {}), **{k: v for k, v in tr.items() if k.endswith("_mm")}}.items():
        measures.append([key, f"{value:.4f}"])
    for key, value in p.get("metrics", {}).items():
        measures.append([f"pick-up {key}", f"{value:.4f}"])
    sections = [
        (
            "Result",
            markdown_table(["step", "result", "detail", "planned duration [s]"], rows)
            + f"\n\nWhole story: {'success' if metrics['success'] else 'FAILED'}, {metrics['story_time_s']:.2f} s "
            "simulated (including the checks' test moves and dwells).",
        ),
        ("Measurements", markdown_table(["quantity", "value"], measures)),
        ("Timeline", f"![story]({plot.name})"),
    ]
    return write_markdown(out_dir / "report.md", "Reconfiguration: drop-off, transport, pick-up", sections)
