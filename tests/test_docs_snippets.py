"""The docs are true and runnable: every code block of README.md and docs/*.md runs here, and examples/*.py too.

The convention a page follows (docs/conventions.md, "Docs under test"):

- `````python`` blocks are executed; the blocks of one page run in order in one namespace and one working folder,
  so a page builds on its own earlier blocks and never on another page's.
- `````console`` / `````bash`` / `````sh`` / `````shell`` blocks are commands: a ``$ `` prompt marks each command,
  the lines after it up to the next prompt are its expected output (compared, numbers within a tolerance); without
  any prompt every line is a command and no output is compared. ``magbot6d ...`` runs through the CLI (in this
  process), ``magbot6d plc-emulator ...`` in a background process for the rest of the page, ``python FILE ...``
  with this interpreter (``examples/``, ``benchmarks/`` and ``src/`` are reachable from the working folder).
- `````toml`` blocks are loaded as a plant file (and its ``[ads]`` table) or, with movers or tasks, a cell
  scenario, `````json`` and `````yaml`` blocks parsed.
- `````text`` blocks (diagrams, layouts) are not code and not run.
- A block that cannot run as written carries ``<!-- not-run: REASON -->`` on the line just before its fence; the
  reason is required.
- Shown output is compared number by number: by default a number may differ by one unit of its last shown digit
  (plus 1e-9 relative); ``<!-- tolerance: 5% -->`` or ``<!-- tolerance: 0.01 -->`` just before the fence widens
  that for the block. ``...`` on a line of its own stands for any lines, inside a line for any text.

Blocks that simulate, run studies or start the emulator are marked slow (``make test-all``); the rest are in the
default set.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import itertools
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parents[1]
PYTHON_LANGS = {"python", "py"}
SHELL_LANGS = {"console", "bash", "sh", "shell"}
DATA_LANGS = {"toml", "json", "yaml"}
NOT_CODE_LANGS = {"text"}
LINKED_DIRS = ("examples", "benchmarks", "src", "plc")
"""Folders of the repository the working folder of a page links to, so ``python examples/...`` runs as written."""

NOT_RUN = re.compile(r"<!--\s*not-run\s*(?::\s*(?P<reason>.*?))?\s*-->")
TOLERANCE = re.compile(r"<!--\s*tolerance:\s*(?P<value>[0-9.eE+-]+)\s*(?P<percent>%?)\s*-->")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")

SLOW_COMMANDS = {"demo", "experiment", "run", "render", "plc-emulator", "calibrate", "workspace", "cell", "view"}
"""``magbot6d`` sub-commands that simulate, study or serve for seconds: slow set."""
SLOW_PYTHON = re.compile(
    r"Simulation\(|SimBackend|run_demo|run_study|PlcEmulator|open_ads_backend|AdsBackend|\.learn\(|"
    r"gym\.make|parallel_env|experiments\.|render_"
)
"""Python that builds a MuJoCo model, an environment or an emulator, or runs a study: slow set (each takes
seconds; the default set's budget is a few seconds for every page together)."""
FAST_EXAMPLES = {"01_inverse_kinematics.py"}
"""Examples cheap enough for the default set; every other one (simulations, training, a browser) runs in the slow
set, so a new example cannot blow the default set's time."""


@dataclass(frozen=True)
class Block:
    page: str
    index: int
    line: int
    lang: str
    text: str
    not_run: str | None
    tolerance: tuple[float, bool] | None  # (value, relative)

    @property
    def runs(self) -> bool:
        return self.not_run is None and self.lang in PYTHON_LANGS | SHELL_LANGS | DATA_LANGS

    @property
    def own_cost_is_slow(self) -> bool:
        if not self.runs:
            return False
        if self.lang in PYTHON_LANGS:
            return bool(SLOW_PYTHON.search(self.text))
        if self.lang in SHELL_LANGS:
            return any(_is_slow_command(c.argv) for c in parse_commands(self.text))
        return False

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def _is_slow_command(argv: list[str]) -> bool:
    if not argv:
        return False
    if argv[0] == "magbot6d":
        return len(argv) > 1 and argv[1] in SLOW_COMMANDS
    return argv[0] in ("python", "python3")


def doc_pages() -> list[str]:
    pages = ["README.md", *(p.relative_to(ROOT).as_posix() for p in sorted((ROOT / "docs").rglob("*.md")))]
    return [p for p in pages if (ROOT / p).is_file()]


def _comments_above(lines: list[str], fence_line: int) -> list[str]:
    """The HTML comment lines directly above a fence (0-based line of the fence), nearest first."""
    found = []
    i = fence_line - 1
    while i >= 0 and lines[i].strip().startswith("<!--") and lines[i].strip().endswith("-->"):
        found.append(lines[i].strip())
        i -= 1
    return found


@functools.cache
def page_blocks(page: str) -> tuple[Block, ...]:
    source = (ROOT / page).read_text(encoding="utf-8")
    lines = source.splitlines()
    blocks = []
    for token in MarkdownIt("commonmark").parse(source):
        if token.type not in ("fence", "code_block") or token.map is None:
            continue
        first = token.map[0]
        lang = token.info.strip().split()[0].lower() if token.type == "fence" and token.info.strip() else ""
        if token.type == "code_block":
            lang = "<indented>"
        not_run = tolerance = None
        for comment in _comments_above(lines, first):
            if (m := NOT_RUN.fullmatch(comment)) is not None:
                not_run = m.group("reason") or ""
            elif (t := TOLERANCE.fullmatch(comment)) is not None:
                tolerance = (float(t.group("value")) / (100.0 if t.group("percent") else 1.0), bool(t.group("percent")))
        blocks.append(Block(page, len(blocks), first + 1, lang, token.content, not_run, tolerance))
    return tuple(blocks)


# ---------------------------------------------------------------------------------------------- shell blocks
@dataclass
class Command:
    argv: list[str]
    expected: list[str] | None  # None: output not compared
    text: str


def _join_continued(lines: list[str]) -> list[str]:
    joined: list[str] = []
    pending = ""
    for line in lines:
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        joined.append(pending + line)
        pending = ""
    if pending:
        joined.append(pending)
    return joined


def parse_commands(text: str) -> list[Command]:
    lines = text.splitlines()
    if not any(line.startswith("$ ") for line in lines):
        commands = []
        for line in _join_continued(lines):
            argv = shlex.split(line, comments=True)
            if argv:
                commands.append(Command(argv, None, line.strip()))
        return commands
    commands = []
    i = 0
    while i < len(lines):
        if not lines[i].startswith("$ "):
            i += 1
            continue
        command_lines = [lines[i][2:]]
        while command_lines[-1].rstrip().endswith("\\") and i + 1 < len(lines):
            i += 1
            command_lines.append(lines[i])
        line = _join_continued(command_lines)[0]
        i += 1
        expected = []
        while i < len(lines) and not lines[i].startswith("$ "):
            expected.append(lines[i])
            i += 1
        while expected and not expected[-1].strip():
            expected.pop()
        commands.append(Command(shlex.split(line, comments=True), expected or None, line.strip()))
    return commands


def _line_pattern(expected: str) -> tuple[re.Pattern[str], list[str]]:
    """A regex for one expected line (numbers captured, ``...`` any text, runs of spaces any spaces)."""
    parts: list[str] = []
    numbers: list[str] = []
    position = 0
    for match in re.finditer(rf"\.\.\.|{NUMBER.pattern}|\s+", expected.strip()):
        parts.append(re.escape(expected.strip()[position : match.start()]))
        token = match.group()
        if token == "...":
            parts.append(".*?")
        elif token.isspace():
            parts.append(r"\s+")
        else:
            parts.append(f"({NUMBER.pattern})")
            numbers.append(token)
        position = match.end()
    parts.append(re.escape(expected.strip()[position:]))
    return re.compile("".join(parts)), numbers


def _number_close(actual: str, expected: str, tolerance: tuple[float, bool] | None) -> bool:
    a, e = float(actual), float(expected)
    mantissa = re.split("[eE]", expected)[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(re.split("[eE]", expected)[1]) if re.search("[eE]", expected) else 0
    bound = (10.0**-decimals if decimals else 0.0) * 10.0**exponent + 1e-9 * abs(e)
    if tolerance is not None:
        value, relative = tolerance
        bound = max(bound, value * abs(e) if relative else value)
    return abs(a - e) <= bound


def _line_matches(actual: str, expected: str, tolerance: tuple[float, bool] | None) -> bool:
    pattern, numbers = _line_pattern(expected)
    match = pattern.fullmatch(actual.strip())
    if match is None:
        return False
    return all(_number_close(a, e, tolerance) for a, e in zip(match.groups(), numbers, strict=True))


def output_matches(actual: str, expected: list[str], tolerance: tuple[float, bool] | None = None) -> bool:
    """Whether the printed ``actual`` text is what the doc shows (``...`` lines match any lines)."""
    got = [line for line in actual.splitlines()]
    while got and not got[-1].strip():
        got.pop()

    def match(i: int, j: int) -> bool:
        if j == len(expected):
            return i == len(got)
        if expected[j].strip() == "...":
            return any(match(k, j + 1) for k in range(i, len(got) + 1))
        return i < len(got) and _line_matches(got[i], expected[j], tolerance) and match(i + 1, j + 1)

    return match(0, 0)


# ---------------------------------------------------------------------------------------------- a page's session
@dataclass
class PageSession:
    """The state the blocks of one page share: a namespace, a working folder, background processes."""

    page: str
    folder: Path = field(default_factory=lambda: Path(tempfile.mkdtemp(prefix="magbot6d-docs-")))
    namespace: dict[str, Any] = field(default_factory=lambda: {"__name__": "__docs__"})
    done: int = -1
    left_out: bool = False  # whether slow blocks were left out before a fast one
    background: list[subprocess.Popen[str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in LINKED_DIRS:
            (self.folder / name).symlink_to(ROOT / name, target_is_directory=True)

    def close(self) -> None:
        for process in self.background:
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
        self.background.clear()
        shutil.rmtree(self.folder, ignore_errors=True)

    def run(self, block: Block) -> None:
        previous = Path.cwd()
        os.chdir(self.folder)
        try:
            if block.lang in PYTHON_LANGS:
                code = compile(block.text, f"{block.where} (python block)", "exec")
                exec(code, self.namespace)
            elif block.lang in SHELL_LANGS:
                for command in parse_commands(block.text):
                    self._command(block, command)
            elif block.lang == "toml":
                self._toml(block)
            elif block.lang == "json":
                import json

                json.loads(block.text)
            elif block.lang == "yaml":
                yaml = pytest.importorskip("yaml", reason="PyYAML parses the docs' yaml blocks (it comes with ray)")
                yaml.safe_load(block.text)
        finally:
            os.chdir(previous)

    def _toml(self, block: Block) -> None:
        data = tomllib.loads(block.text)  # a syntax error names the line
        path = self.folder / f"block{block.index}.toml"
        path.write_text(block.text, encoding="utf-8")
        if "mover" in data or "task" in data:  # a cell scenario (docs/cell.md), not a plant file
            from magbot6d.planning.scenario import load_scenario

            load_scenario(path)
            return
        from magbot6d.config import load_plant

        load_plant(str(path))
        if "[ads" in block.text:
            from magbot6d.backends.ads_config import load_ads_config

            load_ads_config(str(path))

    def _command(self, block: Block, command: Command) -> None:
        argv = [a for a in command.argv if a != "&"]
        if argv[:1] == ["magbot6d"] and argv[1:2] == ["plc-emulator"]:
            self._background(block, command, argv)
            return
        if argv[:1] == ["magbot6d"]:
            from typer.testing import CliRunner

            from magbot6d.cli import app

            result = CliRunner().invoke(app, argv[1:], prog_name="magbot6d")
            code, stdout, stderr = result.exit_code, result.stdout, result.stderr
            if result.exception is not None and not isinstance(result.exception, SystemExit):
                raise AssertionError(f"{block.where}: `{command.text}` raised {result.exception!r}")
        elif argv[:1] in (["python"], ["python3"]):
            done = subprocess.run([sys.executable, *argv[1:]], capture_output=True, text=True, timeout=600)
            code, stdout, stderr = done.returncode, done.stdout, done.stderr
        else:
            raise AssertionError(
                f"{block.where}: the test cannot run `{command.text}`; run only magbot6d/python commands, or put "
                "<!-- not-run: REASON --> on the line before the fence"
            )
        shows_error = command.expected is not None and any(line.startswith("error:") for line in command.expected)
        if code != 0 and not (code == 2 and shows_error):
            raise AssertionError(f"{block.where}: `{command.text}` exited {code}\n{stdout}\n{stderr}")
        if command.expected is not None:
            printed = stdout if code == 0 else stdout + stderr
            assert output_matches(printed, command.expected, block.tolerance), (
                f"{block.where}: `{command.text}` printed\n{printed}\nthe doc shows\n" + "\n".join(command.expected)
            )

    def _background(self, block: Block, command: Command, argv: list[str]) -> None:
        runner = "from magbot6d.cli import main; import sys; sys.argv[0] = 'magbot6d'; main()"
        process = subprocess.Popen(
            [sys.executable, "-c", runner, *argv[1:]],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            cwd=self.folder,
        )
        self.background.append(process)
        assert process.stdout is not None
        wanted = len(command.expected) if command.expected else 1
        lines: list[str] = []
        deadline = time.monotonic() + 120.0
        while len(lines) < wanted and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
        if command.expected is not None:
            assert output_matches("\n".join(lines), command.expected, block.tolerance), (
                f"{block.where}: `{command.text}` printed\n"
                + "\n".join(lines)
                + "\nthe doc shows\n\n".join(command.expected)
            )
        assert lines, f"{block.where}: `{command.text}` printed nothing (exit {process.poll()})"


_SESSIONS: dict[str, PageSession] = {}


@pytest.fixture(scope="module", autouse=True)
def _close_sessions() -> Any:
    yield
    for session in _SESSIONS.values():
        session.close()
    _SESSIONS.clear()


def run_through(page: str, index: int) -> None:
    """Run block ``index`` of ``page`` after the page's earlier blocks (reusing what this process already ran)."""
    blocks = page_blocks(page)
    slow = slow_blocks(page)
    leave_out = frozenset() if index in slow else slow  # a fast block needs none of the slow ones before it
    session = _SESSIONS.get(page)
    if session is None or session.done >= index or (session.left_out and index in slow):
        if session is not None:
            session.close()
        session = _SESSIONS[page] = PageSession(page)
    for block in blocks[session.done + 1 : index]:
        if block.index in leave_out:
            session.left_out = True
        elif block.runs:
            try:
                session.run(block)
            except Exception as exc:
                raise AssertionError(f"an earlier block of the page failed: {block.where}: {exc!r}") from exc
        session.done = block.index
    session.run(blocks[index])
    session.done = index


# ---------------------------------------------------------------------------------------------- the tests
FILE_LIKE = re.compile(r"^[\w.-]+(/[\w.<>-]*)*\.(npz|csv|json|toml|png|md|mp4|gif)$|/")
ADDRESS = re.compile(r"127\.0\.0\.1:\d+")


def resources(block: Block) -> set[str]:
    """What a block makes or uses outside its namespace: files and folders (by their first path component) and
    emulator addresses. A block that shares one with an earlier slow block depends on it."""
    found = set(ADDRESS.findall(block.text))
    words: list[str] = []
    if block.lang in PYTHON_LANGS:
        words = re.findall(r"[\"']([^\"'\s]+)[\"']", block.text)
    elif block.lang in SHELL_LANGS:
        for command in parse_commands(block.text):
            argv = command.argv
            found |= {v.split("/")[0] for k, v in itertools.pairwise(argv) if k in ("--out", "--plan", "--runs")}
            words += [a for a in argv[1:] if not a.startswith("-")]
    found |= {w.split("/")[0] for w in words if FILE_LIKE.search(w) and not w.startswith(("http", "<"))}
    return found


@functools.cache
def slow_blocks(page: str) -> frozenset[int]:
    """Indices of the page's slow blocks: slow themselves, or needing an earlier slow block (an earlier slow python
    block, for the namespace, or one that shares a file, folder or emulator address with it)."""
    slow: list[Block] = []
    for block in page_blocks(page):
        if not block.runs:
            continue
        mine = resources(block)
        needs_slow = any((a.lang in PYTHON_LANGS and block.lang in PYTHON_LANGS) or (resources(a) & mine) for a in slow)
        if block.own_cost_is_slow or needs_slow:
            slow.append(block)
    return frozenset(b.index for b in slow)


def _block_params() -> list[Any]:
    """One test per runnable block; its test runs the page's earlier blocks first (a fast block's test leaves out
    the earlier slow ones, which it does not need)."""
    params = []
    for page in doc_pages():
        slow = slow_blocks(page)
        for block in page_blocks(page):
            if block.runs:
                marks = [pytest.mark.slow] if block.index in slow else []
                params.append(pytest.param(page, block.index, id=f"{page}:{block.line}", marks=marks))
    return params


@pytest.mark.parametrize(("page", "index"), _block_params())
def test_doc_block_runs(page: str, index: int) -> None:
    run_through(page, index)


def test_every_block_is_fenced_with_a_language_and_every_marker_has_a_reason() -> None:
    problems = []
    for page in doc_pages():
        for block in page_blocks(page):
            if block.lang == "<indented>":
                problems.append(f"{block.where}: indented code block; fence it (```console, ```python, ```text)")
            elif not block.lang:
                problems.append(f"{block.where}: fence without a language; name it (```python, ```console, ```text)")
            elif block.lang not in PYTHON_LANGS | SHELL_LANGS | DATA_LANGS | NOT_CODE_LANGS:
                problems.append(f"{block.where}: ```{block.lang} is not a language the docs test knows")
            if block.not_run is not None and not block.not_run.strip():
                problems.append(f"{block.where}: <!-- not-run --> without a reason: <!-- not-run: REASON -->")
        source = (ROOT / page).read_text(encoding="utf-8").splitlines()
        fences = {b.line - 1 for b in page_blocks(page)}
        for number, line in enumerate(source):
            if NOT_RUN.fullmatch(line.strip()) and not any(f > number and f - number <= 3 for f in fences):
                problems.append(f"{page}:{number + 1}: a not-run marker that is not just before a fence")
    assert not problems, "\n".join(problems)


def test_the_docs_test_sees_every_page_and_runs_most_blocks() -> None:
    pages = doc_pages()
    assert "README.md" in pages and "docs/conventions.md" in pages
    blocks = [b for p in pages for b in page_blocks(p)]
    code = [b for b in blocks if b.lang not in NOT_CODE_LANGS]
    assert sum(b.runs for b in code) >= 0.6 * len(code), "most code blocks run; not-run is for the few that cannot"


def test_output_comparison_catches_a_changed_figure() -> None:
    shown = ["mover distance d_m = 454.247 mm; checked: mechanism limits"]
    assert output_matches("mover distance d_m = 454.2471 mm; checked: mechanism limits\n", shown)
    assert not output_matches("mover distance d_m = 454.249 mm; checked: mechanism limits\n", shown)
    assert not output_matches("mover distance d_m = 454.247 mm; checked: plant 'lab'\n", shown)
    assert output_matches("a\nb\nc\n", ["a", "...", "c"])
    assert output_matches("took 12.5 s\n", ["took 10 s"], (0.5, True))
    assert not output_matches("took 12.5 s\n", ["took 10 s"], (0.1, True))


# ---------------------------------------------------------------------------------------------- examples
def _missing_imports(path: Path) -> list[str]:
    missing = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            top = name.split(".")[0]
            if importlib.util.find_spec(top) is None and top not in missing:
                missing.append(top)
    return missing


def _example_params() -> list[Any]:
    return [
        pytest.param(p.name, id=p.name, marks=[] if p.name in FAST_EXAMPLES else [pytest.mark.slow])
        for p in sorted((ROOT / "examples").glob("*.py"))
    ]


@pytest.mark.parametrize("name", _example_params())
def test_example_runs(name: str, tmp_path: Path) -> None:
    path = ROOT / "examples" / name
    missing = _missing_imports(path)
    if missing:
        pytest.skip(f"{name} needs {', '.join(missing)}, which magbot6d does not install (see its docstring)")
    done = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert done.returncode == 0, f"{name} exited {done.returncode}\n{done.stdout}\n{done.stderr}"


def test_a_block_that_needs_a_slow_block_is_slow_and_others_stay_fast() -> None:
    run = Block("p.md", 0, 1, "console", "$ magbot6d run helix --out helix\n", None, None)
    uses = Block("p.md", 1, 5, "python", 'Record.load("helix/record.npz")\n', None, None)
    other = Block("p.md", 2, 9, "python", 'load_plant("lab")\n', None, None)
    assert run.own_cost_is_slow and not uses.own_cost_is_slow
    assert resources(run) & resources(uses) == {"helix"}
    assert not resources(run) & resources(other)
