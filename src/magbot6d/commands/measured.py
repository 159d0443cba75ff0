"""CLI on a user's measured data: ``calibrate gear-ratio DATA.csv [--write]`` and ``analyze accuracy LOG.csv``.

Heavy imports stay inside the functions.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, NotRequired, TypedDict

import typer
from rich.table import Table

from magbot6d.commands.app import analyze_app, calibrate_app, out, user_errors
from magbot6d.files import json_text

JsonOut = Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object on stdout, nothing else.")]


class WrittenRatios(TypedDict):
    """The ratios ``calibrate gear-ratio --write`` put into a plant file (None: that axis was not in the data)."""

    plant: str
    s_a: float | None
    s_b: float | None


class GearRatioResult(TypedDict):
    """What ``calibrate gear-ratio --json`` prints: each axis' fit, and what was written where."""

    fits: dict[str, dict[str, object]]
    written: NotRequired[WrittenRatios]


@calibrate_app.command("gear-ratio")
@user_errors
def gear_ratio_command(
    data: Annotated[Path, typer.Argument(help="CSV with columns axis, mover_deg, tilt_deg (docs/experiments.md).")],
    plant: Annotated[
        Path | None, typer.Option("--plant", help="Plant TOML file to write the ratios into (with --write).")
    ] = None,
    write: Annotated[bool, typer.Option("--write", help="Write the fitted ratios into the --plant file.")] = False,
    as_json: JsonOut = False,
) -> None:
    """Fit platform tilt against mover rotation (IMU readings): gear ratios with 95 % CI and R²."""
    from magbot6d.config import update_gear_ratios
    from magbot6d.errors import ConfigError
    from magbot6d.experiments.gear_calibration import fit_calibration_file

    fits = fit_calibration_file(data)
    result: GearRatioResult = {"fits": {axis: fit.to_dict() for axis, fit in fits.items()}}
    if write:
        if plant is None:
            raise ConfigError("--write needs --plant FILE: the plant TOML to write the ratios into")
        s_a = fits["alpha"].ratio if "alpha" in fits else None
        s_b = fits["beta"].ratio if "beta" in fits else None
        update_gear_ratios(plant, s_a=s_a, s_b=s_b)
        result["written"] = {"plant": str(plant), "s_a": s_a, "s_b": s_b}
    if as_json:
        sys.stdout.write(json_text(result) + "\n")
        return
    table = Table(title=f"Gear ratios from {data}", title_justify="left")
    for column in ("axis", "ratio", "95 % CI", "R²", "intercept [deg]", "readings"):
        table.add_column(column, justify="right")
    for axis, fit in fits.items():
        table.add_row(
            f"{'s_a' if axis == 'alpha' else 's_b'} ({axis})",
            f"{fit.ratio:.5f}",
            f"{fit.ratio_ci95[0]:.5f} - {fit.ratio_ci95[1]:.5f}",
            f"{fit.r_squared:.6f}",
            f"{fit.intercept_deg:.3f}",
            str(fit.samples),
        )
    out.print(table)
    for fit in fits.values():
        if fit.sign_flipped:
            out.print(f"warning: {fit.axis} slope is positive: the IMU axis or the mover numbering is reversed")
    if write:
        assert plant is not None
        linked = f" (the file the link names: {plant.resolve()})" if plant.is_symlink() else ""
        out.print(f"written to {plant}{linked}")
    elif plant is not None:
        out.print("not written (add --write)")


@analyze_app.command("accuracy")
@user_errors
def analyze_accuracy_command(
    log: Annotated[Path, typer.Argument(help="CSV of set and measured platform poses (docs/experiments.md).")],
    as_json: JsonOut = False,
) -> None:
    """Accuracy table (mean abs. error ± std, max) from a log of set and measured platform poses."""
    from magbot6d.experiments.analyze import accuracy_table
    from magbot6d.experiments.tracking import PAPER_SINGLE_AXIS

    result = accuracy_table(log)
    if as_json:
        sys.stdout.write(json_text(result) + "\n")
        return
    groups = {"all rows": result["overall"], **result.get("segments", {})}
    for title, metrics in groups.items():
        samples = metrics["samples"]
        count = samples.get("count", 0)
        table = Table(title=f"{log}: {title} ({count} rows)", title_justify="left")
        for column in ("axis", "mean abs. error", "std", "max", "paper (single-axis)"):
            table.add_column(column, justify="right")
        for key, m in metrics.items():
            if "mae" not in m:  # the group's sample count
                continue
            name, unit = key.rsplit("_", 1)
            paper = PAPER_SINGLE_AXIS.get(key)
            table.add_row(
                name,
                f"{m['mae']:.4f} {unit}",
                f"{m['std']:.4f}",
                f"{m['max']:.4f}",
                f"{paper[0]:.3f} ± {paper[1]:.3f}" if paper else "",
            )
        out.print(table)
