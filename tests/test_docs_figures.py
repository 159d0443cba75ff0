"""Benchmark figures in the docs are the benchmarks' own output: each ``<!-- bench:NAME -->`` region is what
``benchmarks/docs_figures.py`` writes from the stored ``--json`` result (with machine and date), not a hand edit."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_figures", ROOT / "benchmarks" / "docs_figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["docs_figures"] = module
    spec.loader.exec_module(module)
    return module


def test_every_figure_region_is_what_its_stored_benchmark_result_gives() -> None:
    assert _script().main(["--check"]) == 0


def test_every_figure_has_a_region_and_a_stored_result_with_machine_and_date() -> None:
    figures = _script()
    text = "\n".join(page.read_text(encoding="utf-8") for page in figures.pages())
    regions = {m.group("name") for m in figures.REGION.finditer(text)}
    assert regions == set(figures.FIGURES)
    for name in figures.FIGURES:
        saved = json.loads((ROOT / "benchmarks" / "results" / f"{name}.json").read_text(encoding="utf-8"))
        assert {"benchmark", "cpus", "date", "load_average"} <= set(saved["meta"])
        assert saved["result"], name


def test_a_hand_edited_figure_is_found(tmp_path: Path) -> None:
    figures = _script()
    page = (ROOT / "docs" / "kinematics.md").read_text(encoding="utf-8")
    filled, problems = figures.rendered(page)
    assert not problems
    edited = figures.REGION.sub("<!-- bench:kinematics -->about 1 us per call<!-- /bench -->", filled)
    assert figures.rendered(edited)[0] != edited  # rendering restores it, so --check reports the edit
