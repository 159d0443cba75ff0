"""Users' docs stand alone: nothing a user reads points at the project's private spec or seed files.

A user of the package has the source, docs/, README.md, examples/ and benchmarks/, but not the project's own
specification (``SPEC.md``) or the folder it lives in; conventions belong in docs/conventions.md and docstrings cite
the paper or the docs.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("src", "docs", "examples", "benchmarks", "README.md")
FORBIDDEN = re.compile(r"\bSPEC\b|\.\./shared|shared/seed")  # SPEC.md, "SPEC section 2"; not _STATE_SPEC
SKIPPED_DIRS = {"__pycache__", ".mypy_cache", ".pytest_cache", ".ruff_cache"}
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".rst", ".xml", ".json", ".csv", ".cfg", ".ini", ".yaml", ".yml"}


def _user_files() -> list[Path]:
    files: list[Path] = []
    for name in SCANNED:
        path = ROOT / name
        if path.is_file():
            files.append(path)
        elif path.is_dir():
            for item in sorted(path.rglob("*")):
                parts = set(item.relative_to(ROOT).parts)
                if (
                    item.is_file()
                    and item.suffix in TEXT_SUFFIXES
                    and not parts & SKIPPED_DIRS
                    and not any(p.endswith(".egg-info") for p in parts)  # build output, copied from README
                ):
                    files.append(item)
    return files


def test_the_scan_sees_the_docs_and_the_sources() -> None:
    files = {f.relative_to(ROOT).as_posix() for f in _user_files()}
    assert {"README.md", "docs/conventions.md", "src/magbot6d/kinematics.py", "src/magbot6d/data/lab.toml"} <= files


def test_no_user_file_cites_the_private_spec_or_seed() -> None:
    hits = []
    for path in _user_files():
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, "cite the paper or docs/ (e.g. docs/conventions.md) instead:\n" + "\n".join(hits)


def test_readme_links_the_conventions() -> None:
    assert "(docs/conventions.md)" in (ROOT / "README.md").read_text(encoding="utf-8")
