"""The command-line apps, consoles and the error boundary that every command module attaches to.

They live here, below :mod:`magbot6d.cli` and the command modules, so that both import them and neither imports
the other (``magbot6d.cli`` registers the command modules and holds the entry point).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from typer._click.globals import get_current_context  # typer 0.29 carries its own click

from magbot6d import __version__
from magbot6d.commands.boundary import EXIT_BUG as EXIT_BUG
from magbot6d.commands.boundary import EXIT_USER_ERROR as EXIT_USER_ERROR
from magbot6d.commands.boundary import BoundaryGroup, debug_requested, fail
from magbot6d.commands.boundary import err as err
from magbot6d.commands.boundary import print_error as print_error

EXIT_INCOMPLETE = 2
"""Exit code for a study that could not complete (a machine fault, a plant failure stopped it): the same as bad
input, because neither measured what was asked. A study that ran to its end exits 0, failures it measured
included (its output says how many)."""


def exit_incomplete(reason: str, report: object | None = None) -> None:
    """End a study that could not complete: ``error: ...`` with the reason on stderr, exit :data:`EXIT_INCOMPLETE`
    (what it measured up to there is in its report and JSON, already written)."""
    where = f"; what ran is in {report}" if report is not None else ""
    print_error(f"the study could not complete: {reason}{where}")
    raise typer.Exit(EXIT_INCOMPLETE)


app = typer.Typer(
    name="magbot6d",
    cls=BoundaryGroup,  # the one error boundary around every command (magbot6d.commands.boundary)
    help="Kinematics, motion, simulation and experiments of the 6D-Platform MagBot. Units: mm and degrees.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)

out = Console(soft_wrap=True, highlight=False, markup=False, emoji=False)
"""Console for results on stdout; like ``err`` it prints text literally (a user's path may hold ``[/]``)."""

F = TypeVar("F", bound=Callable[..., Any])


def user_errors(func: F) -> F:
    """The error boundary of :class:`~magbot6d.commands.boundary.BoundaryGroup` on one command.

    The root app applies it to every command already; this keeps a command right when a sub-app is invoked on
    its own (a test, an embedding program): an expected failure prints ``error: ...`` and exits 2, a bug one
    line asking for a report and exits 1.
    """

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except Exception as exc:
            context = get_current_context(silent=True)
            flag = None if context is None else context.find_root().params.get("debug")
            fail(exc, debug_requested(flag))

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        out.print(f"magbot6d {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Print the traceback of an error (also: MAGBOT6D_DEBUG=1).")
    ] = False,
) -> None:
    """Kinematics, workspace and (later) simulation of the 6D-Platform MagBot. Units: mm and degrees."""


experiment_app = typer.Typer(help="The paper's studies, run on a backend (default: the simulated lab plant).")
calibrate_app = typer.Typer(help="Calibrate the plant description from measured data.")
analyze_app = typer.Typer(help="Analyse measured logs (motion capture, PLC traces).")
cell_app = typer.Typer(help="A whole cell: many movers and MagBots planned together online (docs/cell.md).")
app.add_typer(experiment_app, name="experiment", no_args_is_help=True)
app.add_typer(calibrate_app, name="calibrate", no_args_is_help=True)
app.add_typer(analyze_app, name="analyze", no_args_is_help=True)
app.add_typer(cell_app, name="cell", no_args_is_help=True)
