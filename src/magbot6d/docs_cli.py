"""Write docs/cli.md, the reference of every ``magbot6d`` command, from the command line's own definitions.

``python -m magbot6d.docs_cli`` rewrites the page; ``python -m magbot6d.docs_cli --check`` exits 1 when the
committed page differs from what the commands define (``tests/test_docs_cli.py`` runs that), so the reference
cannot drift from the code: change a command's help or options, then regenerate.

The page is built from the click objects typer makes (typer bundles its own click, so they are read by their
attributes) of :data:`magbot6d.cli.app` (names, arguments, options,
types, defaults, help texts), not from the rich help screen, so it does not depend on the terminal's width.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import IO, Any

import typer.main

HEADER = """# Command reference

Every `magbot6d` command with its arguments and options, generated from the command line's own definitions by
`python -m magbot6d.docs_cli` (a test fails when this page and the commands disagree, so edit the commands' help,
then regenerate). All values are millimetres and degrees; every command that measures takes `--json` and then
prints one JSON object on stdout. Exit codes: 0 done, 1 a check found a problem (`doctor`, `check` prints why),
2 bad input or a study that could not complete (the reason on stderr). `magbot6d COMMAND --help` shows the same
in the terminal. The pages in docs/ say what the commands do and what they measure; docs/walkthrough.md strings
them together.
"""


def _is_option(param: Any) -> bool:
    return getattr(param, "param_type_name", "") == "option"


def _default(param: Any) -> str:
    if _is_option(param) and param.is_flag and param.secondary_opts:
        chosen = param.opts if param.default else param.secondary_opts
        return f"`{chosen[0]}`"
    if _is_option(param) and param.is_flag:
        return "off" if not param.default else "on"
    default = param.default
    if default is None or callable(default):
        return "required" if param.required else "-"
    if isinstance(default, (list, tuple)):
        return ", ".join(str(d) for d in default) or "-"
    return f"`{default}`"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _names(param: Any) -> str:
    if _is_option(param):
        names = "/".join(param.opts + param.secondary_opts)
        if not param.is_flag:
            names += f" {_type_name(param)}"
        return f"`{names}`"
    return f"`{(param.name or '').upper()}`"


_TYPE_NAMES = {int: "INTEGER", float: "FLOAT", str: "TEXT", Path: "PATH", bool: "BOOLEAN"}


def _type_name(param: Any) -> str:
    annotation = getattr(getattr(param, "type_descriptor", None), "annotation", None)
    if annotation in _TYPE_NAMES:
        return _TYPE_NAMES[annotation]
    return getattr(annotation, "__name__", "VALUE").upper()


def _help(param: Any) -> str:
    return _cell(getattr(param, "help", None) or "")


def _usage(command: Any) -> list[str]:
    pieces = ["[OPTIONS]"] if any(_is_option(p) for p in command.params) else []
    for param in command.params:
        if not _is_option(param):
            name = (param.name or "").upper() + ("..." if param.nargs == -1 else "")
            pieces.append(name if param.required else f"[{name}]")
    return pieces


def _command_section(path: list[str], command: Any) -> list[str]:
    title = " ".join(path)
    lines = [f"## `{title}`", ""]
    for paragraph in (command.help or "").strip().split("\n\n"):
        if paragraph.strip():
            lines += [" ".join(paragraph.split()), ""]
    usage = " ".join(_usage(command))
    lines += ["```text", f"{title} {usage}".rstrip(), "```", ""]
    params = [p for p in command.params if not getattr(p, "hidden", False) and p.name != "help"]
    if params:
        lines += ["| argument / option | default | meaning |", "|---|---|---|"]
        lines += [f"| {_names(p)} | {_default(p)} | {_help(p)} |" for p in params]
        lines.append("")
    return lines


def _walk(path: list[str], command: Any) -> list[str]:
    if hasattr(command, "commands"):  # a group
        lines: list[str] = []
        if len(path) > 1:
            lines += [f"## `{' '.join(path)}` ...", "", " ".join((command.help or "").split()), ""]
        for name in sorted(command.commands):
            sub = command.commands[name]
            if not getattr(sub, "hidden", False):
                lines += _walk([*path, name], sub)
        return lines
    return _command_section(path, command)


def render() -> str:
    """The reference page as Markdown."""
    from magbot6d.cli import app

    root = typer.main.get_command(app)
    body = _walk(["magbot6d"], root)
    return HEADER + "\n" + "\n".join(body).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write docs/cli.md from the magbot6d commands.")
    parser.add_argument("--out", type=Path, default=Path("docs/cli.md"), help="the page to write or check")
    parser.add_argument("--check", action="store_true", help="exit 1 if the page differs, write nothing")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.is_file() else ""
        if current != text:
            print(f"{args.out} is out of date: run python -m magbot6d.docs_cli", file=sys.stderr)
            return 1
        return 0
    from magbot6d.files import atomic_write

    def write(file: IO[bytes]) -> None:
        file.write(text.encode("utf-8"))

    atomic_write(args.out, write)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
