"""Gymnasium ids of the magbot6d environments (registered when :mod:`magbot6d.envs` is imported)."""

from __future__ import annotations

import gymnasium as gym

REACH_ID = "magbot6d/PlatformReach-v0"
"""Reach or track a platform pose with one MagBot (:class:`~magbot6d.envs.reach.PlatformReachEnv`)."""
TRANSPORT_ID = "magbot6d/PayloadTransport-v0"
"""Carry a free payload to a goal (:class:`~magbot6d.envs.transport.PayloadTransportEnv`)."""

_ENTRY_POINTS = {
    REACH_ID: "magbot6d.envs.reach:PlatformReachEnv",
    TRANSPORT_ID: "magbot6d.envs.transport:PayloadTransportEnv",
}

_VECTOR_ENTRY_POINTS = {REACH_ID: "magbot6d.envs.vector:ReachVectorEnv"}
"""``gymnasium.make_vec(REACH_ID, num_envs=N, vectorization_mode="vector_entry_point")``: physics batched in C."""


def register_envs() -> None:
    """Register the ids with Gymnasium (idempotent). Episodes end by the environments' own ``time_limit``,
    so no ``TimeLimit`` wrapper is registered; keyword arguments of ``gymnasium.make`` go to the constructor."""
    for env_id, entry_point in _ENTRY_POINTS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                vector_entry_point=_VECTOR_ENTRY_POINTS.get(env_id),
                disable_env_checker=False,
            )
