"""Bad input at the command line, one regression test per class: the error boundary, range checks where numbers
enter, files (atomic, never overwritten, edited in place), strict JSON. The fuzz is in test_cli_fuzz.py."""

from __future__ import annotations

import functools
import json
import os
import stat
from pathlib import Path

import pytest
import typer.main
import typer.testing
from typer.testing import CliRunner

from magbot6d import files
from magbot6d.cli import app
from magbot6d.commands.boundary import describe
from magbot6d.config import load_plant, update_gear_ratios

runner = CliRunner()


@functools.cache
def _command() -> object:
    return typer.main.get_command(app)


@pytest.fixture(autouse=True)
def _build_the_command_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """typer rebuilds magbot6d's click command tree (~30 commands) on every CliRunner.invoke; build it once."""
    monkeypatch.setattr(typer.testing, "_get_command", lambda _app: _command())


def run(*args: str, env: dict[str, str] | None = None) -> tuple[int, str, str]:
    result = runner.invoke(app, list(args), env=env)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.stdout, result.stderr


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------------------------------- 1. the boundary
def test_os_and_decoding_errors_end_in_one_line(tmp_path: Path) -> None:
    binary = tmp_path / "plant.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    code, out, err = run("ik", "480", "360", "205", "0", "0", "0", "--plant", str(binary))
    assert code == 2 and out == "" and "not UTF-8" in one_error_line(err)
    code, _, err = run("ik", "480", "360", "205", "0", "0", "0", "--plant", str(tmp_path))
    assert code == 2 and "is a directory" in one_error_line(err)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run("workspace", "--out", str(blocker / "w.png"))  # a folder cannot be made under a file
    assert code == 2 and str(blocker) in one_error_line(err)
    assert describe(OverflowError("math range error")) is not None
    assert "not found" in (describe(FileNotFoundError(2, "No such file", "x.csv")) or "")


def test_a_bug_asks_for_a_report_and_shows_the_traceback_only_with_debug(monkeypatch: pytest.MonkeyPatch) -> None:
    import magbot6d.workspace as workspace

    def broken(*_args: object) -> None:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(workspace, "check_pose", broken)
    result = runner.invoke(app, ["ik", "480", "360", "205", "0", "0", "0"])
    assert result.exit_code == 1 and "internal error (ZeroDivisionError: a bug)" in result.stderr
    assert "please report" in result.stderr and "Traceback" not in result.stderr
    result = runner.invoke(app, ["--debug", "ik", "480", "360", "205", "0", "0", "0"])
    assert result.exit_code == 1 and "Traceback" in result.stderr
    result = runner.invoke(app, ["ik", "480", "360", "205", "0", "0", "0"], env={"MAGBOT6D_DEBUG": "1"})
    assert "Traceback" in result.stderr


def test_user_text_prints_literally(tmp_path: Path) -> None:
    name = tmp_path / "[bold]x[/]:smile:.toml"
    code, _, err = run("ik", "480", "360", "205", "0", "0", "0", "--plant", str(name))
    assert code == 2 and "[bold]x[/]:smile:.toml" in one_error_line(err)
    log = tmp_path / "[bold]x[b]:smile:.csv"
    log.write_text("time_s,x_set_mm,x_meas_mm\n0,1,1\n1,2,2.5\n")
    code, out, _ = run("analyze", "accuracy", str(log))
    assert code == 0 and f"{log}: all rows" in out  # a table title, as written


def test_usage_errors_are_one_line_naming_the_option() -> None:
    code, _, err = run("experiment", "accuracy", "--seed", "-1")
    line = one_error_line(err)
    assert code == 2 and "'--seed'" in line and "greater than or equal to 0" in line


# ---------------------------------------------------------------------------------------------- 2. ranges
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("experiment", "control-params", "--duration", "1e308"), "'--duration'"),
        (("doctor", "--timeout", "1e308"), "'--timeout'"),
        (("render", "--seconds", "inf"), "--seconds is inf"),
        (("fk", "252.9", "360", "0", "707.1", "360", "0", "--z-mover", "-1"), "'--z-mover'"),
        (("doctor", "--plc", "1.2.3"), "--plc '1.2.3' is not an AMS net id"),  # before any connection
        (("doctor", "--plc", "1.2.3.4.1.1", "--ip", "1.2.3.4:70000"), "1-65535"),
        (("ik", "1e17", "360", "205", "0", "0", "0"), "platform x = 1e+17 mm is beyond"),
        (("fk", "1e17", "360", "0", "1e17", "360", "0"), "mover1 x"),
    ],
)
def test_numbers_are_checked_where_they_enter(args: tuple[str, ...], needle: str) -> None:
    code, out, err = run(*args)
    assert code == 2 and out == "" and needle in one_error_line(err), err


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[platform]\ngear_ratio_alpha = 1e-300\n", "gear_ratio_alpha"),
        ("[platform]\ngear_ratio_beta = 50\n", "gear_ratio_beta"),
        ("[tiles]\ncolumns = 100000\nrows = 100000\n", "100 x 100"),
        ("[tiles]\ncolumns = 1\nrows = 1\ntile_size_mm = 60\n", "smaller than one mover"),
        ("[ads]\nport = 70000\n", "1-65535"),
        ('[ads]\nip = "1.2.3"\n', "not an IP address"),
    ],
)
def test_the_plant_loader_refuses_absurd_values(tmp_path: Path, toml: str, needle: str) -> None:
    path = tmp_path / "p.toml"
    path.write_text(toml)
    code, _, err = run("ik", "480", "360", "205", "0", "0", "0", "--plant", str(path))
    line = one_error_line(err)
    assert code == 2 and needle in line and str(path) in line


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("time_s,x_set_mm,x_meas_mm\n0,1,1,9\n", "3 columns"),
        ("time_s,x_set_mm,x_meas_mm,x_meas_mm\n0,1,1,2\n", "appears twice"),
        ("time_s,x_set_mm,x_meas_mm\n0,1,1\n0,1,1\n", "does not increase"),
        ("time_s,x_set_mm,x_meas_mm\nsoon,1,1\n", "time_s = 'soon' is not a number"),
    ],
)
def test_csv_rows_and_columns_are_checked(tmp_path: Path, text: str, needle: str) -> None:
    log = tmp_path / "log.csv"
    log.write_text(text)
    code, _, err = run("analyze", "accuracy", str(log))
    assert code == 2 and needle in one_error_line(err)


def test_ik_at_a_huge_x_does_not_claim_the_limits_were_checked() -> None:
    code, out, _ = run("ik", "1e17", "360", "205", "0", "0", "0")
    assert code == 2 and "checked: mechanism limits" not in out


# ---------------------------------------------------------------------------------------------- 3. files
def test_a_write_that_fails_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "record.csv"
    target.write_text("the user's merged motion capture\n")

    def crash(handle: object) -> None:
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        files.atomic_write(target, crash)  # type: ignore[arg-type]
    assert target.read_text() == "the user's merged motion capture\n"
    assert [p.name for p in tmp_path.iterdir()] == ["record.csv"]


def test_existing_outputs_are_never_overwritten(tmp_path: Path) -> None:
    picture = tmp_path / "w.png"
    picture.write_bytes(b"the user's picture")
    code, out, err = run("workspace", "--out", str(picture), "--json")
    assert code == 0 and picture.read_bytes() == b"the user's picture"
    assert json.loads(out)["plot"] == str(tmp_path / "w-2.png") and "nothing is overwritten" in err
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "record.csv").write_text("merged")
    assert files.claim_out_dir(folder) == tmp_path / "run-2"
    assert files.claim_out_dir(tmp_path / "empty") == tmp_path / "empty"
    files.forget_out_dirs()
    files.take_notes()


def test_a_failed_run_leaves_no_empty_folder(tmp_path: Path) -> None:
    out_dir = tmp_path / "runs" / "x"
    code, _, _ = run("run", "helix", "--out", str(out_dir), "--plant", str(tmp_path / "missing.toml"))
    assert code == 2 and not out_dir.exists()
    made = files.claim_out_dir(tmp_path / "made")
    (made / "sub").mkdir(parents=True)
    assert files.discard_unused_out_dirs() == [made] and not made.exists()


def test_gear_ratio_write_keeps_link_mode_crlf_and_multiline_strings(tmp_path: Path) -> None:
    real = tmp_path / "real.toml"
    real.write_bytes(
        b'# my plant\r\n[plant]\r\nname = """\r\ngear_ratio_alpha = 0.5\r\n"""\r\n\r\n'
        b"[platform]\r\ngear_ratio_alpha = 0.119 # calibrated\r\n"
    )
    os.chmod(real, 0o640)
    link = tmp_path / "link.toml"
    link.symlink_to(real.name)
    plant = update_gear_ratios(link, s_a=0.125, s_b=0.135)
    assert link.is_symlink() and os.readlink(link) == real.name
    assert stat.S_IMODE(real.stat().st_mode) == 0o640
    data = real.read_bytes()
    assert b"\n" not in data.replace(b"\r\n", b"")  # only CRLF
    assert b'name = """\r\ngear_ratio_alpha = 0.5\r\n"""' in data and b"# calibrated" in data
    assert plant.platform.gear_ratio_alpha == 0.125 and load_plant(real).platform.gear_ratio_beta == 0.135


# ---------------------------------------------------------------------------------------------- 4. strict JSON
def test_json_is_strict_and_a_flat_gear_fit_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        files.json_text({"r2": float("nan")})
    flat = tmp_path / "flat.csv"
    flat.write_text("axis,mover_deg,tilt_deg\nalpha,0,1\nalpha,10,1\nalpha,20,1\n")
    code, out, err = run("calibrate", "gear-ratio", str(flat), "--json")
    assert code == 2 and out == "" and "no gear ratio follows" in one_error_line(err)


def test_commands_print_no_rich_markup() -> None:
    """The consoles print text literally (a user's ``[/]`` stays ``[/]``), so markup or ``escape()`` in a command
    would print as brackets and backslashes: style with ``style=`` or :class:`rich.text.Text` instead."""
    root = Path(__file__).resolve().parents[1] / "src" / "magbot6d"
    offenders = []
    for path in [root / "cli.py", *sorted((root / "commands").glob("*.py"))]:
        text = path.read_text(encoding="utf-8")
        if "rich.markup" in text or "[bold" in text or "[red]" in text or "[/]" in text.replace("``[/]``", ""):
            offenders.append(path.name)
    assert not offenders, offenders


def test_a_file_that_cannot_be_made_is_named_as_the_user_gave_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A folder that takes no new file (no permission, a full disk): the error names the user's file, not the
    temporary one the atomic write makes beside it."""
    import tempfile

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(tmp_path / ".ws.png.abc.tmp.png"))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    target = tmp_path / "ws.png"
    code, _, err = run("workspace", "--out", str(target))
    assert code == 2
    line = one_error_line(err)
    assert str(target) in line and ".tmp" not in line and "permission denied" in line.lower(), line
