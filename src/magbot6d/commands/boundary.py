"""The command line's one error boundary: every failure of every command ends in one line on stderr.

The root command group (:class:`BoundaryGroup`) wraps the whole app, so a command added anywhere gets the same
treatment without decorating it:

- an expected failure (a bad value, a usage error, a file that cannot be read or written, text that is not
  UTF-8, a number too large to compute with, a plan the guard refused, a machine that stopped answering) prints
  ``error: <what was wrong and how to fix it>`` and exits with :data:`EXIT_USER_ERROR` (2);
- anything else is a bug in magbot6d: one line asking for a report, exit :data:`EXIT_BUG` (1), and the
  traceback only with ``magbot6d --debug ...`` or the environment variable ``MAGBOT6D_DEBUG=1``.

Messages are printed as plain text (no Rich markup or emoji codes), so a path such as ``runs/[a]/:x:`` prints as
written.
"""

from __future__ import annotations

import errno
import math
import os
import sys
import traceback
from typing import Any, NoReturn

import typer
from rich.console import Console
from rich.text import Text
from typer import _click as click  # typer 0.29 carries its own click (pinned in pyproject.toml)
from typer.core import TyperGroup

from magbot6d import __version__, files
from magbot6d.errors import ConfigError, Magbot6dError

EXIT_USER_ERROR = 2
"""Exit code for anything the user can fix: bad input, files, the machine (the same as a usage error)."""

EXIT_BUG = 1
"""Exit code for an unexpected error (a bug in magbot6d)."""

DEBUG_ENV = "MAGBOT6D_DEBUG"
"""Environment variable that, set to 1, prints the traceback of every error (like ``--debug``)."""

err = Console(stderr=True, soft_wrap=True, highlight=False, markup=False, emoji=False)
"""Console for messages and progress on stderr; prints text literally (no markup, no emoji codes)."""


def debug_requested(flag: bool | None = None) -> bool:
    """True with ``--debug`` or ``MAGBOT6D_DEBUG`` set to anything but empty/0/false/no."""
    env = os.environ.get(DEBUG_ENV, "").strip().lower()
    return bool(flag) or env not in ("", "0", "false", "no")


def _path(exc: OSError) -> str:
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    return " -> ".join(names)


def describe_os_error(exc: OSError) -> str:
    """One line for a failed file or network operation: which path, what happened, what to do."""
    path = _path(exc)
    where = f"{path}: " if path else ""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if isinstance(exc, IsADirectoryError):
        return f"{path or 'the path'} is a directory; give a file"
    if isinstance(exc, NotADirectoryError):
        return f"{where}a part of this path is a file, not a folder; choose another path"
    if isinstance(exc, FileNotFoundError):
        return f"{where}not found; check the path (a folder in it must exist)"
    if isinstance(exc, FileExistsError):
        return f"{where}already exists; choose another name or remove it"
    if isinstance(exc, PermissionError):
        return f"{where}permission denied; choose a path you may read/write, or change its permissions"
    if isinstance(exc, ConnectionError | TimeoutError):
        return f"{where}connection failed ({reason}); check that the machine is on, reachable and the address right"
    if exc.errno == errno.ENOSPC:
        return f"{where}no space left on the device; free some space or choose another --out"
    if exc.errno == errno.ENAMETOOLONG:
        return f"{where}file name too long; choose a shorter path"
    return f"{where}{reason}; check the path and the device"


def describe(exc: BaseException) -> str | None:
    """The one-line message for an expected failure; None when ``exc`` is a bug."""
    if isinstance(exc, Magbot6dError):
        notes = [str(n) for n in getattr(exc, "__notes__", ())]  # e.g. a failed clean-up after the error
        return "; ".join([str(exc) or type(exc).__name__, *(f"note: {n}" for n in notes)])
    if isinstance(exc, typer.TyperException):  # a usage error: unknown option, a value of the wrong type
        context = getattr(exc, "ctx", None)
        param_help = getattr(getattr(exc, "param", None), "help", None)  # says the unit: "Hold time per run, s."
        what = f" ({param_help.rstrip('.')})" if isinstance(param_help, str) and param_help else ""
        hint = f"; see '{context.command_path} --help'" if isinstance(context, click.Context) else ""
        return f"{exc.format_message().rstrip('.')}{what}{hint}"
    if isinstance(exc, OSError):
        return describe_os_error(exc)
    if isinstance(exc, UnicodeError):
        reason = getattr(exc, "reason", str(exc))
        return f"an input file is not UTF-8 text ({reason}); give a text file saved as UTF-8"
    if isinstance(exc, OverflowError):
        return f"a number is too large to compute with ({exc}); give smaller values"
    if isinstance(exc, MemoryError):
        return "not enough memory for this input; give smaller sizes (tiles, durations, counts)"
    if type(exc).__module__.split(".")[0] == "pyads":  # a lost PLC the backend did not wrap
        return f"the PLC stopped answering ({exc}); check the connection, --plc and --ip, then run it again"
    return None


def print_error(message: str) -> None:
    """``error: message`` on stderr, the message printed literally."""
    err.print(Text.assemble(("error:", "bold red"), " ", message))


def fail(exc: BaseException, debug: bool) -> NoReturn:
    """Report ``exc`` in one line (the traceback before it with ``debug``) and exit 2 (expected) or 1 (bug)."""
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    message = describe(exc)
    if message is not None:
        print_error(message)
        raise typer.Exit(EXIT_USER_ERROR)
    hint = "" if debug else f"; run it again with --debug (or {DEBUG_ENV}=1) for the traceback"
    print_error(
        f"internal error ({type(exc).__name__}: {exc}): a bug in magbot6d {__version__}; please report it with the "
        f"command line{hint}"
    )
    raise typer.Exit(EXIT_BUG)


_PASS = (typer.Exit, typer.Abort)  # --help, --version, typer.Exit, Ctrl-C: click's own


def _option_name(param: click.Parameter) -> str:
    opts = [o for o in getattr(param, "opts", ()) if o.startswith("--")]
    return opts[0] if opts else f"--{(param.name or '').replace('_', '-')}"


def _finite_options(command: click.Command) -> None:
    """Wrap ``command``'s callback so that a float option holding NaN or an infinity is refused by name.

    Typer parses ``--duration inf`` as a float; a range on the option refuses it too, this covers every option
    of every command (added later included) without one.
    """
    callback = command.callback
    options = {
        param.name: _option_name(param)
        for param in command.params
        if param.param_type_name == "option" and param.name is not None
    }
    if callback is None or not options or getattr(callback, "_finite_options", False):
        return

    def checked(*args: Any, **kwargs: Any) -> Any:
        for name, value in kwargs.items():
            if name in options and isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{options[name]} is {value}; give a finite number (see --help for its unit)")
        return callback(*args, **kwargs)

    checked._finite_options = True  # type: ignore[attr-defined]
    command.callback = checked


def _walk(command: click.Command) -> None:
    _finite_options(command)
    for sub in getattr(command, "commands", {}).values():
        _walk(sub)


class BoundaryGroup(TyperGroup):
    """The root group: catches what any subcommand raises (and bad top-level usage) and reports it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for command in self.commands.values():
            _walk(command)

    def make_context(
        self, info_name: str | None, args: list[str], parent: click.Context | None = None, **extra: Any
    ) -> click.Context:
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except _PASS:
            raise
        except Exception as exc:
            fail(exc, debug_requested("--debug" in args))

    def invoke(self, ctx: click.Context) -> Any:
        files.forget_out_dirs()
        files.take_notes()
        try:
            result = super().invoke(ctx)
        except _PASS:
            _print_notes()
            files.forget_out_dirs()
            raise
        except Exception as exc:
            _print_notes()
            files.discard_unused_out_dirs()  # a folder the failed command made but wrote nothing into
            fail(exc, debug_requested(ctx.params.get("debug")))
        _print_notes()
        files.forget_out_dirs()
        return result


def _print_notes() -> None:
    for note in files.take_notes():
        err.print(Text.assemble(("note:", "yellow"), " ", note))
