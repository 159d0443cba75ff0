"""Benchmark figures in the docs are the benchmarks' own output: each ``<!-- bench:NAME -->`` region is what
``benchmarks/docs_figures.py`` writes from the stored ``--json`` results of its sources (with the command, the
machine, its load and the date), not a hand edit. The fast path: rendering from the stored results, never
rerunning the benchmarks here."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def figures() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_figures", ROOT / "benchmarks" / "docs_figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["docs_figures"] = module
    spec.loader.exec_module(module)
    return module


def test_every_figure_region_is_what_its_stored_results_give(figures: ModuleType) -> None:
    assert figures.main(["--check"]) == 0


def test_every_region_has_its_sources_stored_with_command_machine_load_and_date(figures: ModuleType) -> None:
    text = "\n".join(page.read_text(encoding="utf-8") for page in figures.pages())
    regions = [m.group("name") for m in figures.REGION.finditer(text)]
    assert set(regions) == set(figures.REGIONS)  # no region without a writer, no writer without its region
    used = {source for sources, _ in figures.REGIONS.values() for source in sources}
    assert used == set(figures.SOURCES)  # nothing is measured that no page shows
    for source in figures.SOURCES:
        saved = figures.stored(source)
        assert saved is not None and saved["result"], source
        meta = saved["meta"]
        assert {"cpus", "date", "load_average", "load_average_end", "wall_s"} <= set(meta), source
        assert meta["command"] == figures.command_line(source), f"{source} was stored from another command"


def test_a_hand_edited_figure_is_found(figures: ModuleType) -> None:
    page = (ROOT / "docs" / "motion.md").read_text(encoding="utf-8")
    filled, problems = figures.rendered(page)
    assert not problems and figures.rendered(filled)[0] == filled  # rendering is idempotent
    edited = filled.replace("| helix | on |", "| helix | on | 0.0001 |", 1)
    assert edited != filled and figures.rendered(edited)[0] != edited  # rendering restores it: --check reports it


def test_a_malformed_or_unknown_region_is_reported(figures: ModuleType) -> None:
    _, problems = figures.rendered("a <!-- bench:kinematics --> figure without its end")
    assert problems and "no nesting" in problems[0]
    _, problems = figures.rendered("<!-- bench:nonsense -->1 ms<!-- /bench -->")
    assert problems and "unknown figure 'nonsense'" in problems[0]
