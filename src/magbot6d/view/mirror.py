"""A read-only ADS client of the magbot6d PLC contract, for the viewer's live mirror of a machine.

It connects, checks the PLC runs, resolves the contract's symbols (:meth:`AdsTransport._connect`, the reads the
streaming backend also starts with) and then only reads the status. It never arms streaming (no reset, no stream
command, no heartbeat) and, unlike the streaming backend, it does not request the safe stop on an error either:
the client that streams the motion owns the machine, and the PLC's own watchdog guards it.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.ads_config import PLC_TO_SI, AdsConfig, load_ads_config
from magbot6d.backends.ads_transport import AdsTransport

FloatArray = NDArray[np.float64]


class AdsMirror(AdsTransport):
    """Read the actual mover poses of a machine; writes nothing."""

    def __init__(self, plc: str | None, ip: str | None, config: AdsConfig | None = None) -> None:
        super().__init__(plc, ip, config)
        # the transport's streaming state, declared for its shared code; nothing is ever queued or written
        self._queue = deque()
        self._queued = 0
        self._write_count = self._read_count = 0
        self._armed = False
        try:
            self._connect()
        except BaseException:
            self._close_connection()
            raise

    def _request_safe_stop(self) -> None:
        """Never write, not even the stop (see the module docstring)."""

    def read(self) -> tuple[float, FloatArray]:
        """(PLC time in s, (2, 6) actual mover poses in m and rad) from one status read."""
        st = self._read_status_raw()
        return float(st["time"]), np.asarray(st["act"], dtype=float).reshape(-1, 6) * PLC_TO_SI

    def close(self) -> None:
        self._close_connection()


def open_mirror(plc: str | None, ip: str | None, plant_path: str | None = None) -> AdsMirror:
    """The read-only mirror of the PLC at ``plc``/``ip`` (config from the plant TOML's ``[ads]`` table)."""
    return AdsMirror(plc, ip, load_ads_config(plant_path))
