"""The stamp every generated figure carries: the command that measured it, the machine, its load, the date."""

from __future__ import annotations

from typing import Any

Saved = dict[str, Any]
"""One stored result: ``{"meta": {...}, "result": the command's JSON}``."""
Results = dict[str, Saved]
"""Source name -> its stored result."""


def stamp(*saved: Saved) -> str:
    """Where and when each result was measured: its command, the CPUs, the 1-minute load average at its start and
    end (other jobs on a shared machine slow timings and nothing else), its wall time, MuJoCo, the date."""
    parts = []
    for one in saved:
        meta = one["meta"]
        if meta.get("provenance"):  # a result this script did not measure: say so instead of a machine stamp
            parts.append(f"`{meta['command']}`: {meta['provenance']}")
            continue
        mujoco = meta.get("packages", {}).get("mujoco")
        parts.append(
            f"`{meta['command']}` on {meta['cpus']} CPUs ({meta['processor']}), load average "
            f"{meta['load_average']:.1f} at the start, {meta['load_average_end']:.1f} at the end, "
            f"{meta['wall_s']:.0f} s{f', MuJoCo {mujoco}' if mujoco else ''}"
            f"{f', code {commit}' if (commit := meta.get('commit')) else ''}, {meta['date']}"
        )
    return "; ".join(parts)
