"""Figures of a cell plan: a top view of the cell over time (an animated GIF), planning times and task timings.

matplotlib (Agg) is imported only when a figure is drawn; lengths in mm, times in s and ms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from magbot6d.cell import Cell, Plan
from magbot6d.files import atomic_path
from magbot6d.planning.planner import TaskOutcome

MAX_FRAMES = 240
"""Frames of the animation at most (the plan is subsampled evenly to fit)."""


def animate_top_view(plan: Plan, cell: Cell, path: Path, *, fps: int = 12, max_frames: int = MAX_FRAMES) -> Path:
    """The cell seen from above over the plan (an animated GIF, drawn with Pillow: a frame costs a millisecond):
    tiles, every mover's footprint numbered, each riding MagBot's footprint (the hull of its movers) outlined
    in red, the time. 1 px = 2.5 mm."""
    from PIL import Image, ImageDraw

    from magbot6d.footprints import _corners

    plant = cell.plant
    tiles, spec = plant.tiles, plant.mover
    scale = 400.0  # px per m
    width, height = round(tiles.width * scale), round(tiles.depth * scale)
    top = 18

    def px(points: np.ndarray) -> list[tuple[float, float]]:
        return [(float(x * scale), float(top + height - y * scale)) for x, y in points]

    palette = [(255, 255, 255), (0, 0, 0), (236, 236, 236), (180, 180, 180), (250, 210, 210), (200, 0, 0),
               (200, 40, 40), (31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
               (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]  # fmt: skip
    white, black, tile_fill, tile_edge, hull_fill, hull_edge, magbot_mover = range(7)
    base = Image.new("P", (width, height + top), white)  # palette images: no quantisation per frame
    base.putpalette([v for rgb in palette for v in rgb])
    pen = ImageDraw.Draw(base)
    for c, r in tiles.tiles():
        s = tiles.tile_size
        pen.rectangle(
            [c * s * scale, top + height - (r + 1) * s * scale, (c + 1) * s * scale, top + height - r * s * scale],
            fill=tile_fill, outline=tile_edge,
        )  # fmt: skip
    rows = np.unique(np.linspace(0, len(plan) - 1, min(max_frames, len(plan))).round().astype(int))
    frames = []
    for row in rows.tolist():
        frame = base.copy()
        draw = ImageDraw.Draw(frame)
        xyg = plan.position[row][:, [0, 1, 5]]
        corners = _corners(xyg[:, 0], xyg[:, 1], xyg[:, 2], spec)
        for m, (a, b) in enumerate(cell.magbots):
            if plan.coupled[row, m]:
                pts = np.concatenate([corners[a], corners[b]])
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                draw.polygon(px(np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])),
                             fill=hull_fill, outline=hull_edge)  # fmt: skip
        for k in range(cell.movers):
            colour = magbot_mover if cell.magbot_of(k) is not None else 7 + k % (len(palette) - 7)
            draw.polygon(px(corners[k]), fill=colour, outline=black)
            x, y = px(xyg[k : k + 1, :2])[0]
            draw.text((x - 5, y - 5), str(k + 1), fill=white)
        draw.text((4, 3), f"{cell.name}   t = {plan.time[row]:7.2f} s", fill=black)
        frames.append(frame)
    with atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000 / fps), loop=0)
    return path


def plot_plan_times(outcomes: Sequence[TaskOutcome], path: Path) -> Path:
    """Planning time of every task (ms) against its arrival (s), with the median and the 99th percentile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = np.array([o.plan_ms for o in outcomes])
    arrival = np.array([o.arrival for o in outcomes])
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    a.plot(arrival, times, ".", ms=2)
    a.set_xlabel("task arrival [s]")
    a.set_ylabel("planning time [ms]")
    a.set_yscale("log")
    b.hist(times, bins=40)
    if times.size:
        for q, style in ((50, "--"), (99, ":")):
            b.axvline(
                float(np.percentile(times, q)), color="k", ls=style, label=f"p{q} {np.percentile(times, q):.1f} ms"
            )
        b.legend()
    b.set_xlabel("planning time per task [ms]")
    b.set_ylabel("tasks")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def plot_task_timeline(outcomes: Sequence[TaskOutcome], path: Path, limit: int = 400) -> Path:
    """When each agent worked on which task (the first ``limit`` tasks): one bar per task from start to end, s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [o for o in outcomes if o.done][:limit]
    agents = sorted({o.agent or "" for o in done}, key=lambda n: (n.startswith("mover"), len(n), n))
    fig, ax = plt.subplots(figsize=(10, 0.6 + 0.3 * max(1, len(agents))))
    for o in done:
        y = agents.index(o.agent or "")
        ax.barh(
            y, o.end - o.start, left=o.start, height=0.7, color="tab:blue" if "mover" in (o.agent or "") else "tab:red"
        )
    ax.set_yticks(range(len(agents)), agents, fontsize=7)
    ax.set_xlabel("time [s]")
    ax.set_title(f"tasks per agent (first {len(done)} done)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def write_cell_report(
    folder: Path, title: str, plan: Plan, cell: Cell, outcomes: Sequence[TaskOutcome], measures: dict[str, object]
) -> Path:
    """report.md with the measures and the figures (top view animation, planning times, task timeline)."""
    from magbot6d.report import markdown_table, write_markdown

    gif = animate_top_view(plan, cell, folder / "top_view.gif")
    times = plot_plan_times(outcomes, folder / "plan_times.png")
    timeline = plot_task_timeline(outcomes, folder / "tasks.png")
    rows = [[key, _fmt(value)] for key, value in measures.items() if not isinstance(value, dict | list)]
    for key, value in measures.items():
        if isinstance(value, dict):
            rows.extend([[f"{key}.{k}", _fmt(v)] for k, v in value.items() if not isinstance(v, dict | list)])
    refused = [o for o in outcomes if not o.done]
    sections = [
        ("Measures", markdown_table(["measure", "value"], rows)),
        ("Top view", f"![the cell over time]({gif.name})"),
        ("Planning time per task", f"![planning times]({times.name})"),
        ("Tasks", f"![tasks per agent]({timeline.name})"),
        ("Refused tasks", "\n".join(f"- {o.task.describe()}: {o.reason}" for o in refused[:50]) or "none"),
    ]
    return write_markdown(folder / "report.md", title, sections)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)
