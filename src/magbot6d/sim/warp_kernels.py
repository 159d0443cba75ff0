"""The GPU path's own Warp kernel: every world checked on the device after every MuJoCo Warp step.

Imported only where the ``gpu`` extra is installed (:mod:`magbot6d.sim.warp_batch` imports it after checking).
Kept without ``from __future__ import annotations``: Warp reads the kernel's argument types from its annotations.
"""

import warp as wp


@wp.kernel
def check_worlds(
    length: wp.array2d(dtype=wp.float32),  # type: ignore[valid-type]
    act: wp.array2d(dtype=wp.float32),  # type: ignore[valid-type]
    qpos: wp.array2d(dtype=wp.float32),  # type: ignore[valid-type]
    qvel: wp.array2d(dtype=wp.float32),  # type: ignore[valid-type]
    scale: wp.array(dtype=wp.float32),  # type: ignore[valid-type]
    adr: wp.array(dtype=wp.int32),  # type: ignore[valid-type]
    bound: wp.array(dtype=wp.float32),  # type: ignore[valid-type]
    step: wp.int32,
    failed: wp.array(dtype=wp.int32),  # type: ignore[valid-type]
) -> None:
    """``failed[w] = 4 * step + kind`` at a world's first failing step (kind 1: a controller error beyond its
    divergence limit, NaN included, as the CPU simulation's guard; 2: a PID integral at its bound; 3: a non-finite
    position or velocity); worlds that failed before keep their first code."""
    w = wp.tid()
    if failed[w] != 0:
        return
    # One cause per world, the most basic first: a non-finite state, then the divergence guard, then an integral.
    kind = wp.int32(0)
    for j in range(adr.shape[0]):
        if wp.abs(act[w, adr[j]]) >= bound[j]:
            kind = wp.int32(2)
    for u in range(scale.shape[0]):
        if not (wp.abs(length[w, u]) * scale[u] < 1.0):
            kind = wp.int32(1)
    for q in range(qpos.shape[1]):
        if not wp.isfinite(qpos[w, q]):
            kind = wp.int32(3)
    for v in range(qvel.shape[1]):
        if not wp.isfinite(qvel[w, v]):
            kind = wp.int32(3)
    if kind != 0:
        failed[w] = step * 4 + kind
