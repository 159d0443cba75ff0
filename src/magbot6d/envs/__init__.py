"""Gymnasium and PettingZoo environments for 6D-Platform MagBots (needs the ``rl`` extra).

Importing this package registers ``magbot6d/PlatformReach-v0`` and ``magbot6d/PayloadTransport-v0`` with
Gymnasium; ``parallel_env(...)`` makes the multi-MagBot PettingZoo environment. All are thin adapters over a
simulated cell driven through the one execution loop, the guard on every setpoint row (docs/rl.md).
"""

from magbot6d.envs.base import CONTROL_PERIOD, Failure, RateLimits, SimAdapter
from magbot6d.envs.multi import MultiReachParallelEnv, parallel_env
from magbot6d.envs.reach import PlatformReachEnv, ReachReward, ReachTask, TargetRange
from magbot6d.envs.registration import REACH_ID, TRANSPORT_ID, register_envs
from magbot6d.envs.transport import FreePayload, PayloadTransportEnv, TransportReward

register_envs()

__all__ = [
    "CONTROL_PERIOD",
    "REACH_ID",
    "TRANSPORT_ID",
    "Failure",
    "FreePayload",
    "MultiReachParallelEnv",
    "PayloadTransportEnv",
    "PlatformReachEnv",
    "RateLimits",
    "ReachReward",
    "ReachTask",
    "SimAdapter",
    "TargetRange",
    "TransportReward",
    "parallel_env",
    "register_envs",
]
