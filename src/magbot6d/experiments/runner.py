"""What every experiment shares: output folders, the backend choice, progress bars and ``metrics.json``.

Progress bars go to stderr (rich), so ``--json`` keeps stdout for the one JSON object. ``metrics.json`` is
written with NaN and infinities turned into ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from rich.progress import Progress, TaskID

from magbot6d import files
from magbot6d.backends.factory import BACKEND_NAMES, check_machine_address
from magbot6d.errors import ConfigError

BACKENDS = BACKEND_NAMES
"""Backends the experiment commands accept by name (those :func:`~magbot6d.backends.factory.open_backend` opens)."""


def resolve_out_dir(out_dir: Path | None, study: str, runs: Path = Path("runs")) -> Path:
    """``out_dir``, or ``runs/<study>-<UTC timestamp>/``; a folder that holds files already is not reused (the next
    free ``NAME-2`` ..., :func:`magbot6d.files.claim_out_dir`). Made when the first file is written."""
    if out_dir is None:
        out_dir = Path(runs) / f"{study}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"
    return files.claim_out_dir(out_dir)


MACHINE_STUDIES = (
    "accuracy",
    "control-params",
    "payload",
    "gear-calibration",
    "docking",
    "calibrate station",
    "application",
    "reconfiguration",
)
"""Studies that run on a real machine too (``--backend ads``): one implementation each, on every backend that
offers what it needs (:mod:`magbot6d.cell.capabilities`)."""

ADS_REFUSALS: dict[str, str] = {}
"""Why a simulation-only study refuses ``--backend ads`` (none of the registered studies does now)."""

NEEDS_PERSON = {
    "payload": (
        "needs a person at the machine to place the payload ten times (empty, then nine grid positions) and "
        "press Enter each time: run `magbot6d experiment payload --backend ads --plc ID [--ip ADDR]` on its own, "
        "in a terminal at the machine"
    ),
}
"""Machine studies that wait for a person; ``experiment all`` skips them with this reason instead of blocking
(``experiment gear-calibration`` runs there with ``--imu plc``; ``--imu prompt`` needs a person too)."""


def machine_skip(study: str) -> str | None:
    """Why ``experiment all --backend ads`` does not run ``study`` (refused, or it needs a person), else None."""
    return ads_refusal(study) or NEEDS_PERSON.get(study)


def ads_refusal(study: str) -> str | None:
    """Why ``study`` cannot run on ``--backend ads`` (None: it can)."""
    if study in MACHINE_STUDIES:
        return None
    return ADS_REFUSALS.get(
        study,
        f"experiment {study} runs on the simulation only for now: what it measures does not reach Python through "
        "the ADS backend yet; on a real machine record runs with `magbot6d run MOTION --backend ads --plc ID` "
        "and analyse them with `magbot6d analyze accuracy LOG.csv`, or run with --backend sim",
    )


def check_backend(name: str, study: str, plc: str | None = None, ip: str | None = None) -> str:
    """Accept ``sim`` (without ``--plc``/``--ip``) and, for :data:`MACHINE_STUDIES`, ``ads``; explain a refusal."""
    if name == "sim":
        if plc is not None or ip is not None:
            raise ConfigError("--plc and --ip address a real machine; drop them or use --backend ads")
        return name
    if name == "ads":
        refusal = ads_refusal(study)
        if refusal is not None:
            raise ConfigError(refusal)
        check_machine_address(plc, ip)  # before the study opens the machine
        return name
    raise ConfigError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def clean_json(value: object) -> object:
    """``value`` with NaN/inf floats as None and tuples as lists (strict JSON); anything else as it is."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean_json(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # NumPy scalars
        return clean_json(value.item())
    return value


def write_json(path: Path, metrics: Mapping[str, object]) -> Path:
    """Write ``metrics`` as indented strict JSON."""
    return files.write_json(path, clean_json(metrics))


class ProgressBars:
    """A rich progress display on stderr with named tasks; a no-op when disabled. Use as a context manager."""

    def __init__(self, enabled: bool = True) -> None:
        self._enabled = enabled
        self._progress: Progress | None = None
        self._pending: list[tuple[str, float]] = []
        self._ids: list[TaskID | None] = []
        if enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(
                TextColumn("{task.description:<36}"),
                BarColumn(),
                TextColumn("{task.percentage:>5.1f} %"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
            )

    def add(self, description: str, total: float) -> int:
        """A new task; returns its handle."""
        if self._progress is not None:
            self._ids.append(self._progress.add_task(description, total=total))
        else:
            self._ids.append(None)
        return len(self._ids) - 1

    def update(self, task: int, completed: float, total: float | None = None) -> None:
        task_id = self._ids[task]
        if self._progress is not None and task_id is not None:
            self._progress.update(task_id, completed=completed, total=total)

    def __enter__(self) -> ProgressBars:
        if self._progress is not None:
            self._progress.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.stop()
