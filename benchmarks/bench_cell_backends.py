"""Whole cells on the backends: following errors of K movers, M MagBots and free movers carrying products.

Three cells, each one guarded plan of independent moves side by side (:mod:`magbot6d.motion.cell_moves`), run
through the one execution loop (:func:`magbot6d.motion.run.run_plan`):

* ``1 MagBot + 2 free`` (lab, 4 x 3 tiles, K = 4): the MagBot lifts by 20 mm while moving 40 mm in y; the free movers
  carry a 0.3 kg and a 0.5 kg box 130 and 120 mm (0.5 m/s, 3 m/s^2);
* ``2 MagBots`` (6 x 4 tiles, K = 4): both MagBots move 100 mm and change height by 20 mm at the same time;
* ``2 MagBots + 2 free`` (6 x 4 tiles, K = 6): the same with two free movers with products at 1 m/s, 5 m/s^2.

On ``sim`` (:class:`~magbot6d.backends.sim_cell.CellSimBackend`) and, with ``--ads``, the first cell on the PLC
emulator with the simulated cell behind it (real ADS, the Python twin of the PLC program configured for K = 4, in
real time). Figures per mover: the largest and RMS x-y following error (mm), the products' slip on their movers
(mm), the wall time of the run (s).

    python benchmarks/bench_cell_backends.py            # readable lines with units
    python benchmarks/bench_cell_backends.py --json     # one JSON object on stdout, progress on stderr
    python benchmarks/bench_cell_backends.py --ads      # also the PLC emulator
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np

from magbot6d.backends.base import Backend
from magbot6d.backends.factory import open_backend
from magbot6d.cell import Cell, Plan
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.cell_moves import magbot_move, mover_line, side_by_side
from magbot6d.motion.run import run_plan
from magbot6d.sim.free_movers import Product

BIG = replace(LAB_PLANT, tiles=replace(LAB_PLANT.tiles, columns=6, rows=4), name="6 x 4")
PRODUCTS = {"light": Product(mass=0.3), "heavy": Product(mass=0.5)}


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def cells() -> dict[str, tuple[Cell, Plan, dict[int, Product]]]:
    lift = ((0.36, 0.36, 0.24, 0, 0, 0), (0.36, 0.40, 0.26, 0, 0, 0))
    one = side_by_side(
        [
            magbot_move(*lift, LAB_PLANT),
            mover_line((0.84, 0.12), (0.84, 0.25), LAB_PLANT),
            mover_line((0.84, 0.60), (0.84, 0.48), LAB_PLANT),
        ],
        [(0, 1)],
    )
    moves = [
        ((0.36, 0.30, 0.24, 0, 0, 0), (0.46, 0.34, 0.26, 0, 0, 0)),
        ((1.08, 0.66, 0.24, 0, 0, 0), (0.98, 0.62, 0.22, 0, 0, 0)),
    ]
    two = side_by_side([magbot_move(a, b, BIG) for a, b in moves], [(0, 1), (2, 3)])
    fast = {"speed": 1.0, "accel": 5.0}
    six = side_by_side(
        [magbot_move(a, b, BIG) for a, b in moves]
        + [mover_line((1.30, 0.12), (1.30, 0.40), BIG, **fast), mover_line((0.72, 0.84), (0.40, 0.84), BIG, **fast)],
        [(0, 1), (2, 3)],
    )
    return {
        "1 MagBot + 2 free": (Cell(LAB_PLANT, 4, ((0, 1),)), one, {2: PRODUCTS["light"], 3: PRODUCTS["heavy"]}),
        "2 MagBots": (Cell(BIG, 4, ((0, 1), (2, 3))), two, {}),
        "2 MagBots + 2 free": (Cell(BIG, 6, ((0, 1), (2, 3))), six, {4: PRODUCTS["light"], 5: PRODUCTS["heavy"]}),
    }


def figures(plan: Plan, backend: Backend, cell: Cell, slip: Any) -> dict[str, Any]:
    start = time.perf_counter()
    record = run_plan(plan, backend, cell, lookahead=500)
    wall = time.perf_counter() - start
    error = record.following_error() * 1e3
    out: dict[str, Any] = {
        "movers": cell.movers,
        "magbots": cell.magbot_count,
        "rows": len(record),
        "motion_s": round(float(plan.duration), 3),
        "wall_s": round(wall, 3),
        "following_error_max_mm": [round(float(v), 4) for v in error.max(axis=0)],
        "following_error_rms_mm": [round(float(v), 4) for v in np.sqrt((error**2).mean(axis=0))],
    }
    offsets = slip()
    if offsets is not None and np.isfinite(offsets).any():
        out["product_slip_max_mm"] = round(float(np.nanmax(np.abs(offsets[:, :2])) * 1e3), 4)
    return out


def on_sim(cell: Cell, plan: Plan, products: dict[int, Product]) -> dict[str, Any]:
    backend = open_backend("sim", cell=cell, start_movers=plan.position[0], products=products)
    try:
        return figures(plan, backend, cell, getattr(backend, "product_offsets", lambda: None))
    finally:
        backend.close()


def on_ads(cell: Cell, plan: Plan, products: dict[int, Product]) -> dict[str, Any]:
    from magbot6d.backends.ads import AdsBackend
    from magbot6d.backends.ads_config import AdsConfig
    from magbot6d.backends.plc_emulator import PlcEmulator
    from magbot6d.backends.sim_cell import cell_simulation
    from magbot6d.backends.sim_plant import SimulatedCellPlant

    simulation = cell_simulation(cell, plan.position[0], products)
    plant = SimulatedCellPlant(simulation, cell)
    # ADS timeouts above the defaults: the emulator keeps real time only as well as the host lets it
    config = AdsConfig(movers=cell.movers, timeout_ms=2000, watchdog_ms=1000)
    with (
        PlcEmulator(config, model=plant, initial_pose=plant.initial_mover_poses(), lifetime_s=120.0) as emulator,
        AdsBackend(emulator.net_id, emulator.address, config=config, cell=cell) as backend,
    ):
        return figures(plan, backend, cell, simulation.product_offsets)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--ads", action="store_true", help="also run the first cell on the PLC emulator")
    args = parser.parse_args()
    results: dict[str, Any] = {"sim": {}, "machine": platform.machine(), "python": platform.python_version()}
    for name, (cell, plan, products) in cells().items():
        _log(f"sim: {name} ...")
        results["sim"][name] = on_sim(cell, plan, products)
    if args.ads:
        name = "1 MagBot + 2 free"
        cell, plan, products = cells()[name]
        _log(f"PLC emulator with the simulated cell: {name} ...")
        results["ads_emulator"] = {name: on_ads(cell, plan, products)}
    if args.json:
        print(json.dumps(results))
        return
    for backend in ("sim", "ads_emulator"):
        for name, r in results.get(backend, {}).items():
            print(
                f"{backend:12s} {name:20s} K={r['movers']} M={r['magbots']} {r['motion_s']:.3f} s of motion in "
                f"{r['wall_s']:.2f} s; following error max {r['following_error_max_mm']} mm, rms "
                f"{r['following_error_rms_mm']} mm"
                + (f"; product slip {r['product_slip_max_mm']} mm" if "product_slip_max_mm" in r else "")
            )


if __name__ == "__main__":
    main()
