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

import re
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


MOVERS_DECLARATION = re.compile(r"(\bcMovers\s*:\s*INT\s*:=\s*)\d+(\s*;)")
"""``GVL_MagBot.cMovers : INT := K;``, the number of movers per ring row."""
XPU_DECLARATION = re.compile(r"(\baXpuMover\s*:\s*ARRAY\s*\[1\.\.GVL_MagBot\.cMovers\]\s*OF\s*INT\s*:=\s*)\[[^\]]*\]")
"""``MAIN.aXpuMover ... := [1, 2];``, each mover's index in the processing unit."""


def st_sources_for_movers(movers: int, path: str | Path | None = None) -> list[tuple[str, str]]:
    """The PLC program's sources as (name, text) configured for ``movers`` movers per ring row: what an engineer
    edits for a cell of K movers (``GVL_MagBot.cMovers := K``, ``MAIN.aXpuMover := [1, ..., K]``, the movers in
    the processing unit's order). Raises ValueError when the sources do not have those two declarations."""
    if isinstance(movers, bool) or not isinstance(movers, int) or movers < 1:
        raise ValueError(f"movers must be a positive integer, got {movers!r}")
    out: list[tuple[str, str]] = []
    found = {"GVL_MagBot": False, "MAIN": False}
    for source in st_sources(path):
        text = source.read_text(encoding="utf-8")
        if source.stem == "GVL_MagBot":
            text, count = MOVERS_DECLARATION.subn(rf"\g<1>{movers}\g<2>", text)
            found["GVL_MagBot"] = count == 1
        elif source.stem == "MAIN":
            indices = ", ".join(str(k) for k in range(1, movers + 1))
            text, count = XPU_DECLARATION.subn(rf"\g<1>[{indices}]", text)
            found["MAIN"] = count == 1
        out.append((source.stem, text))
    missing = [name for name, ok in found.items() if not ok]
    if missing:
        raise ValueError(f"the PLC sources lack the mover-count declarations in {', '.join(missing)}")
    return out
