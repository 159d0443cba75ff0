"""docs/cli.md is what the commands define: regenerate it with ``python -m magbot6d.docs_cli`` after changing one."""

from __future__ import annotations

from pathlib import Path

import pytest

from magbot6d.docs_cli import main, render

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def page() -> str:
    return render()


def test_the_committed_command_reference_is_the_generated_one(page: str) -> None:
    committed = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert committed == page, "docs/cli.md is out of date: run python -m magbot6d.docs_cli"


def test_the_reference_names_every_command_and_the_options_users_asked_about(page: str) -> None:
    for heading in (
        "magbot6d run",
        "magbot6d demo",
        "magbot6d render",
        "magbot6d experiment payload",
        "magbot6d doctor",
        "magbot6d plc-emulator",
    ):
        assert f"## `{heading}`" in page
    for option in (
        "`--runs PATH`",
        "`--seconds FLOAT`",
        "`--fps INTEGER`",
        "`--train INTEGER`",
        "`--timeout FLOAT`",
        "`--port INTEGER`",
        "`--model TEXT`",
    ):
        assert option in page, option


def test_check_mode_fails_on_a_stale_page(tmp_path: Path) -> None:
    stale = tmp_path / "cli.md"
    stale.write_text("# old\n", encoding="utf-8")
    assert main(["--check", "--out", str(stale)]) == 1
    assert stale.read_text(encoding="utf-8") == "# old\n"  # --check writes nothing
    assert main(["--out", str(stale)]) == 0
    assert main(["--check", "--out", str(stale)]) == 0


def test_no_help_text_holds_brackets_the_help_screen_would_eat() -> None:
    """The help screen renders Rich markup: ``its [ads] table`` showed as ``its  table`` (a newcomer reading
    ``--help`` lost the word). Help texts name TOML tables without square brackets."""
    import re

    import typer

    from magbot6d.cli import app

    tag = re.compile(r"\[/?[a-zA-Z_.][^\[\]]*\]")
    found = []

    def walk(path: str, command: object) -> None:
        texts = [getattr(command, "help", None) or ""]
        texts += [getattr(p, "help", None) or "" for p in getattr(command, "params", [])]
        found.extend(f"{path}: {m}" for text in texts for m in tag.findall(text) if not m.startswith("[default"))
        for name, sub in (getattr(command, "commands", None) or {}).items():
            walk(f"{path} {name}", sub)

    walk("magbot6d", typer.main.get_command(app))
    assert not found, found
