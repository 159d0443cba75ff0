"""Shared fixtures. ``make_emulator``: PLC emulators (pyads' AdsTestServer on 127.0.0.1) for the experiment tests
on ``--backend ads``, started at the lab's level pose (480, 360, 240) mm unless told otherwise, each closed at the
end of its test and stopping by itself after ``lifetime_s``. A test module may define its own ``make_emulator``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest


@pytest.fixture
def make_emulator() -> Iterator[Callable[..., Any]]:
    pytest.importorskip("pyads")
    from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses

    started: list[PlcEmulator] = []

    def make(**kwargs: object) -> PlcEmulator:
        kwargs.setdefault("initial_pose", mover_poses(np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])))
        kwargs.setdefault("lifetime_s", 40.0)
        emulator = PlcEmulator(**kwargs).start()  # type: ignore[arg-type]
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.close()
