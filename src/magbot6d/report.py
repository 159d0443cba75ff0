"""Reports: Markdown tables and set-versus-actual plots (PNG) shared by the experiments.

Plots use matplotlib's Agg canvas (no display needed); matplotlib is imported only when a plot is drawn.
Values are printed in mm and degrees, as the paper prints them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from magbot6d.files import atomic_write_text, save_figure
from magbot6d.kinematics import AXES

_SCALES = (1e3, 1e3, 1e3, 180.0 / math.pi, 180.0 / math.pi, 180.0 / math.pi)
_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table."""
    head = "| " + " | ".join(str(h) for h in headers) + " |"
    rule = "|" + "|".join("---" for _ in headers) + "|"
    body = ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join([head, rule, *body])


class MeanStd(TypedDict):
    """What :func:`mae_std` prints: a mean absolute error and its standard deviation (any figure that has them)."""

    mae: float
    std: float


def mae_std(metric: MeanStd, digits: int = 4) -> str:
    """``"0.0012 +- 0.0008"`` from a ``{"mae", "std"}`` dict."""
    return f"{metric['mae']:.{digits}f} ± {metric['std']:.{digits}f}"


def write_markdown(path: str | Path, title: str, sections: Sequence[tuple[str, str]]) -> Path:
    """Write ``# title`` and ``## heading`` + body for each section to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = [f"# {title}", ""]
    for heading, body in sections:
        parts += [f"## {heading}", "", body.rstrip(), ""]
    atomic_write_text(path, "\n".join(parts))
    return path


def plot_set_vs_actual(
    record: Any,
    path: str | Path,
    *,
    title: str | None = None,
    axes: Sequence[str] = AXES,
    samples: slice | None = None,
    dpi: int = 90,
) -> Path:
    """Plot set and actual platform pose per axis (left) and their difference (right) over time; save PNG.

    ``record`` is a :class:`~magbot6d.motion.run.RunRecord`; ``samples`` restricts the plot to a range.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    window = samples or slice(None)
    t = np.asarray(record.time)[window]
    set_pose = np.asarray(record.platform_set)[window]
    actual = np.asarray(record.platform_actual)[window]
    chosen = [AXES.index(a) for a in axes]
    height = 1.9 * len(chosen) + 0.8
    fig = Figure(figsize=(11.0, height))
    # fixed margins (inches -> figure fractions): matplotlib's layout engines measure every tick label and cost
    # more than drawing the figure (seconds per plot in a study that writes a dozen)
    fig.subplots_adjust(left=0.075, right=0.99, wspace=0.22, bottom=0.55 / height, top=1.0 - 0.45 / height, hspace=0.12)
    FigureCanvasAgg(fig)
    grid = fig.subplots(len(chosen), 2, sharex=True, squeeze=False)
    for row, i in enumerate(chosen):
        scale, unit = _SCALES[i], _UNITS[i]
        error = actual[:, i] - set_pose[:, i]
        if i >= 3:
            error = (error + math.pi) % (2.0 * math.pi) - math.pi
        left, right = grid[row]
        left.plot(t, set_pose[:, i] * scale, "--", color="tab:blue", lw=1.2, label="set")
        left.plot(t, actual[:, i] * scale, color="tab:orange", lw=0.9, label="actual")
        left.set_ylabel(f"{AXES[i]} [{unit}]")
        right.plot(t, error * scale, color="tab:red", lw=0.8)
        right.set_ylabel(f"{AXES[i]} error [{unit}]")
        for ax in (left, right):
            ax.grid(True, alpha=0.3)
        if row == 0:
            left.legend(loc="upper right", fontsize="small")
    grid[-1][0].set_xlabel("time [s]")
    grid[-1][1].set_xlabel("time [s]")
    fig.suptitle(title or f"{record.name}: set vs actual platform pose")
    save_figure(fig, path, dpi=dpi)
    return path
