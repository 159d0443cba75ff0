"""Shared fixtures. ``make_emulator``: PLC emulators (pyads' AdsTestServer on 127.0.0.1) for the experiment tests
on ``--backend ads``, started at the lab's level pose (480, 360, 240) mm unless told otherwise, each closed at the
end of its test and stopping by itself after ``lifetime_s``. A test module may define its own ``make_emulator``.
``make_emulator(clock="reads")``: the PLC task steps once per ADS read of the client instead of on the wall clock
(a study's logic over real ADS, immune to a stalled host; :meth:`PlcEmulator.start`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

CYCLES_PER_READ = 4
"""PLC cycles per ADS read of the client with ``clock="reads"``: a study's loop polls a few times between two
writes and keeps tens of setpoints queued, so the ring never runs dry (4 cycles a read keeps the tests short)."""


@pytest.fixture
def make_emulator() -> Iterator[Callable[..., Any]]:
    pytest.importorskip("pyads")
    from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses

    started: list[PlcEmulator] = []

    def make(clock: str = "wall", **kwargs: object) -> PlcEmulator:
        kwargs.setdefault("initial_pose", mover_poses(np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])))
        kwargs.setdefault("lifetime_s", 40.0)
        if clock == "reads":
            # the PLC cycles once per ADS read of its client: its heartbeat timeout counts reads, of which a client
            # makes thousands between two heartbeats it writes on the wall clock (a lost heartbeat is tested on
            # the wall clock, test_ads_backend.py)
            kwargs.setdefault("heartbeat_timeout_s", 30.0)
        emulator = PlcEmulator(**kwargs).start(clock, cycles_per_read=CYCLES_PER_READ)  # type: ignore[arg-type]
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.close()
