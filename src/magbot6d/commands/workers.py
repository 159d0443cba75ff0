"""The ``--workers`` and ``--ray`` options every sweep-like command shares (:mod:`magbot6d.experiments.parallel`)."""

from __future__ import annotations

from typing import Annotated

import typer

from magbot6d.experiments.parallel import Execution

WorkersOption = Annotated[
    int | None,
    typer.Option(
        "--workers",
        min=1,
        help="Local worker processes for independent trials (default: the cores); with --ray local, the CPUs of "
        "the Ray head started here. Results are the same for any number.",
        show_default=False,
    ),
]
RayOption = Annotated[
    str | None,
    typer.Option(
        "--ray",
        help="Run the trials on a Ray cluster: 'local' (a head on this machine) or its address "
        "(ray://HOST:10001, HOST:6379); needs the 'ray' extra. See docs/scaling.md.",
        show_default=False,
    ),
]


def execution(workers: int | None, ray: str | None) -> Execution:
    """The executor settings the two options give (checked: ConfigError on bad values)."""
    return Execution(workers=workers, ray=ray)
