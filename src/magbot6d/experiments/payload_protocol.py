"""The payload study's protocol: the paper's set pose, control set, grid and payload, the assumed scope noise, the
estimator's fit and test sets, the hold times, and the study's fixed texts (:mod:`magbot6d.experiments.payload`)."""

from __future__ import annotations

STUDY = "experiment payload"
PAPER_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)
"""The paper's set pose (480, 360, 205, 0, 0, 0) mm/deg, m and rad."""
PAPER_SET = 2
"""The paper's control parameter set (switched to where the backend can; on a machine configured in the driver)."""
GRID_SPACING = 0.06
"""Spacing of the 3 x 3 grid on the platform, m (assumed)."""
PAPER_MASS = 0.5
"""The paper's payload, kg."""
WRENCH_COMPONENTS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
SCOPE_NOISE = (0.05, 0.05, 0.05, 0.005, 0.005, 0.005)
"""Assumed standard deviation of one scope sample of the controller output in the simulation (N, N, N, Nm, Nm,
Nm)."""
TRAIN_RANGE = (0.08, (0.2, 1.5))
"""Estimator fit set: positions uniform in +-80 mm, masses uniform in 0.2-1.5 kg."""
TEST_MASSES = (0.3, 0.75, 1.2)
"""Estimator test masses on the grid, kg (none of them in the fit set, whose masses are random)."""
TRAIN_RUNS = 40
"""Fit runs of the estimator in the simulation (on a machine 0 by default: each is a placement by hand)."""
BASELINE = "empty"
"""Label of the empty-platform hold."""
HOLD_S, SETTLE_S = 3.0, 1.0
"""Default hold per placement and its start left out of the means on a machine, s (the controllers settle after a
person put the payload on)."""
SIM_HOLD_S, SIM_SETTLE_S = 1.0, 0.5
"""The same in the simulation, whose placement already lets the controllers settle, s."""
WRENCH_NEED = "experiment payload needs both movers' 6D controller wrenches"
NOBODY_TO_PLACE = (
    "a person must place the payload on the platform between the holds (ten times: empty, then nine grid "
    "positions) and press Enter each time; run `magbot6d experiment payload --backend ads ...` in a terminal at "
    "the machine (the input ended or is not interactive)"
)
ESTIMATE_NOTE = (
    "not fitted: the position/mass estimator needs dozens of placements at random positions and several masses "
    "(the simulation fits 40); this run has the grid placements of one mass. Run with train > 0 to place more"
)


def grid_positions(spacing: float = GRID_SPACING) -> dict[str, tuple[float, float]]:
    """The nine positions by the paper's labels (``x-y+`` .. ``x+y-``; x along mover 1 -> mover 2), m."""
    out = {}
    for ly, y in (("+", spacing), ("0", 0.0), ("-", -spacing)):
        for lx, x in (("-", -spacing), ("0", 0.0), ("+", spacing)):
            out[f"x{lx}y{ly}"] = (x, y)
    return out
