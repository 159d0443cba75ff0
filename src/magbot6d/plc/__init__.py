"""The shipped TwinCAT PLC program (``plc/``) as Python sees it: its sources, the TwinCAT-native files generated from
them, and an interpreter that executes them.

* :mod:`magbot6d.plc.sources`: the one source of truth is one ``.st`` file per POU, DUT or GVL in ``plc/``
  (declaration, then implementation, as TwinCAT separates them); ``python -m magbot6d.plc`` writes the
  ``.TcPOU``/``.TcDUT``/``.TcGVL`` files an engineer adds to an XAE project (``plc/TwinCAT/``), and
  ``python -m magbot6d.plc --check`` says whether they are up to date.
* :mod:`magbot6d.plc.interpreter` (needs ``blark``, the ``plc`` extra): runs the Structured Text itself, with
  TwinCAT's arithmetic (64-bit intermediates, undefined conversions trapped).
* :mod:`magbot6d.backends.plc_runtime`: stubs of the Beckhoff interfaces the program uses (TF5430 movers and command
  feedbacks, TF5890 scope data) that behave as Beckhoff documents them, and a harness that runs ``MAIN`` cycle by
  cycle in simulated time.
"""

from __future__ import annotations

from pathlib import Path

PLC_DIR = Path(__file__).resolve().parents[3] / "plc"
"""The repository's ``plc/`` folder (the package is used from a checkout: ``pip install -e``)."""


def plc_dir(path: str | Path | None = None) -> Path:
    """``path``, or the repository's ``plc/`` folder."""
    folder = Path(path) if path is not None else PLC_DIR
    if not folder.is_dir():
        raise FileNotFoundError(
            f"no PLC sources at {folder}; the PLC program ships in the repository's plc/ folder, not in the wheel"
        )
    return folder


def st_sources(path: str | Path | None = None) -> list[Path]:
    """The ``.st`` files of the PLC program, sorted by name."""
    return sorted(plc_dir(path).glob("*.st"))
