"""``magbot6d check PLAN.npz``: the one guard on a plan file, before any machine moves."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from magbot6d.commands.app import EXIT_USER_ERROR, app, out, print_error, user_errors
from magbot6d.commands.run import JsonOption, PlantOption
from magbot6d.files import json_text


@app.command("check")
@user_errors
def check_command(
    plan_file: Annotated[Path, typer.Argument(help="The plan file (.npz, see docs/files.md).")],
    plant: PlantOption = None,
    as_json: JsonOption = False,
) -> None:
    """Check every row of a plan file with the guard every backend uses (exit 0 if it passes, 2 naming the first
    violation): limits, tiles, pairs of movers, MagBot poses."""

    from magbot6d.cell import Cell, Plan
    from magbot6d.config import load_plant
    from magbot6d.errors import GuardViolation
    from magbot6d.motion.guard import check_plan

    plant_obj = load_plant(plant or "lab")
    plan = Plan.load(plan_file)
    cell = Cell.for_plan(plan, plant_obj)
    try:
        summary = check_plan(plan, cell)
    except GuardViolation as exc:
        if as_json:
            typer.echo(json_text({"ok": False, "violation": _violation_json(exc)}))
        print_error(str(exc))
        raise typer.Exit(EXIT_USER_ERROR) from None
    if as_json:
        typer.echo(json_text({"plan": str(plan_file), **summary.to_json()}))
        return
    out.print(
        f"{plan_file}: passes the guard: {summary.rows} rows ({summary.duration:.3f} s at "
        f"{summary.period * 1e3:.4g} ms), {_count(summary.movers, 'mover')}, {_count(summary.magbots, 'MagBot')}"
    )
    if summary.min_clearance is not None and summary.min_clearance_between is not None:
        a, b = summary.min_clearance_between
        out.print(
            f"smallest clearance {summary.min_clearance * 1e3:.2f} mm between {a} and {b} at "
            f"t = {summary.min_clearance_time:.3f} s (at least {plant_obj.mover_clearance * 1e3:.1f} mm needed)"
        )
    if summary.derived:
        out.print(f"derived from the positions (the file has none): {', '.join(summary.derived)}")


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _violation_json(exc: object) -> dict[str, object]:
    from magbot6d.errors import GuardViolation

    assert isinstance(exc, GuardViolation)

    def finite(value: float | None) -> float | None:
        return value if value is not None and math.isfinite(value) else None

    return {
        "time": exc.time,
        "movers": [f"mover{k + 1}" for k in exc.movers],
        "limit": exc.limit,
        "value": finite(exc.value),
        "bound": finite(exc.bound),
        "message": str(exc.cause),
    }
