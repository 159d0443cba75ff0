"""plc/: one source of truth (one .st per TwinCAT object) and the TwinCAT-native files generated from it.

The generated .TcPOU/.TcDUT/.TcGVL files must be up to date (``python -m magbot6d.plc`` writes them), well-formed
XML with the declaration and the implementation in separate CDATA sections, and read by blark's TwinCAT project
loader into exactly the code of the sources (which blark parses: tests/test_ads_plc_st.py).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from magbot6d.plc import PLC_DIR, st_sources
from magbot6d.plc.__main__ import main as plc_main
from magbot6d.plc.sources import GENERATED_DIR, SourceError, generated, load_objects, render, split_source, stale

ROOT = PLC_DIR.parent


def test_the_generated_twincat_files_are_up_to_date() -> None:
    assert stale() == [], "run: python -m magbot6d.plc"


def test_the_check_command_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    assert plc_main(["--check"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_a_changed_source_makes_the_check_fail(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for path in st_sources():
        (tmp_path / path.name).write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    assert plc_main([str(tmp_path)]) == 0  # writes tmp_path/TwinCAT
    assert stale(tmp_path) == []
    main = tmp_path / "MAIN.st"
    main.write_text(main.read_text(encoding="utf-8").replace("bWrenchValid := FALSE;", "bWrenchValid := TRUE;"))
    assert stale(tmp_path) == ["TwinCAT/POUs/MAIN.TcPOU differs from its source"]
    (tmp_path / "TwinCAT" / "POUs" / "OLD.TcPOU").write_text("x")
    assert plc_main(["--check", str(tmp_path)]) == 1
    assert "OLD.TcPOU has no source" in capsys.readouterr().out


@pytest.mark.parametrize("rel", sorted(generated()), ids=lambda p: p.name)
def test_each_generated_file_is_well_formed_twincat_xml(rel: Path) -> None:
    path = PLC_DIR / rel
    text = path.read_text(encoding="utf-8")
    root = ET.fromstring(text)
    assert root.tag == "TcPlcObject" and root.get("Version") == "1.1.0.1"
    (obj,) = list(root)
    assert obj.tag in ("POU", "DUT", "GVL") and obj.get("Name") == path.stem
    assert re.fullmatch(r"\{[0-9a-f-]{36}\}", obj.get("Id") or "")
    units = [obj, *obj.findall("Method")]
    for unit in units:
        declaration = unit.find("Declaration")
        assert declaration is not None and (declaration.text or "").strip()
        if obj.tag == "POU":
            st = unit.find("Implementation/ST")
            assert st is not None
            # the declaration holds no statements, the implementation no declarations
            assert not re.search(r"^\s*(VAR|END_VAR)\b", st.text or "", re.MULTILINE)
            assert not re.search(r":=.*;\s*$", _strip_vars(declaration.text or ""), re.MULTILINE)
        else:
            assert unit.find("Implementation") is None
    # both are CDATA sections in the file (so the code is stored as written)
    assert text.count("<Declaration><![CDATA[") == len(units)
    if obj.tag == "POU":
        assert text.count("<ST><![CDATA[") == len(units)
    ids = [u.get("Id") for u in units]
    assert len(set(ids)) == len(ids)


def _strip_vars(declaration: str) -> str:
    return re.sub(r"VAR.*?END_VAR", "", declaration, flags=re.DOTALL)


def test_blark_reads_the_generated_files_into_the_sources_code() -> None:
    """blark's TwinCAT project loader (blark.solution) takes the generated files apart into the very declaration
    and implementation texts split from the .st sources, which blark parses."""
    pytest.importorskip("blark")
    from blark.solution import TcSource

    objects = {obj.name: obj for obj in load_objects()}
    for rel in generated():
        source = TcSource.from_filename(PLC_DIR / rel)
        obj = objects[(PLC_DIR / rel).stem]
        assert _text(source.decl.declaration) == obj.main.declaration
        if obj.kind == "POU":
            assert _text(source.decl.implementation) == obj.main.implementation
            methods = {part.name: part for part in source.parts}
            assert sorted(methods) == sorted(m.name for m in obj.methods)
            for method in obj.methods:
                assert _text(methods[method.name].decl.declaration) == method.declaration
                assert _text(methods[method.name].decl.implementation) == method.implementation


def _text(located: object) -> str:
    return str(getattr(located, "value", located) or "")


def test_one_twincat_object_per_source_and_the_split_is_lossless() -> None:
    for obj in load_objects():
        assert obj.source is not None and obj.source.stem == obj.name  # file name = object name, as in XAE
        source = obj.source.read_text(encoding="utf-8")
        parts = [obj.main, *obj.methods]
        for part in parts:
            for chunk in (part.declaration, part.implementation or ""):
                for line in chunk.splitlines():
                    assert line.strip() in source, (obj.name, part.name, line)
    with pytest.raises(SourceError, match="one TYPE per file"):
        split_source(
            "TYPE A :\nSTRUCT\n x : INT;\nEND_STRUCT\nEND_TYPE\nTYPE B :\nSTRUCT\nEND_STRUCT\nEND_TYPE\n", "A.st"
        )
    with pytest.raises(SourceError, match="does not end with END_METHOD"):
        split_source("FUNCTION_BLOCK F\nVAR\nEND_VAR\nEND_FUNCTION_BLOCK\nMETHOD M\nx := 1;\n", "F.st")


def test_the_split_puts_var_blocks_in_the_declaration() -> None:
    obj = split_source(
        "// F: a test\nFUNCTION_BLOCK F\nVAR_INPUT\n    a : INT;\nEND_VAR\n// body\nb := a;\nEND_FUNCTION_BLOCK\n\n"
        "METHOD PRIVATE M : BOOL\n    // what M does\n    VAR\n        i : INT;\n    END_VAR\n"
        "    M := TRUE;\nEND_METHOD\n",
        "F.st",
    )
    assert obj.main.declaration == "// F: a test\nFUNCTION_BLOCK F\nVAR_INPUT\n    a : INT;\nEND_VAR\n"
    assert obj.main.implementation == "// body\nb := a;\n"
    (m,) = obj.methods
    assert m.declaration == "METHOD PRIVATE M : BOOL\n// what M does\nVAR\n    i : INT;\nEND_VAR\n"
    assert m.implementation == "M := TRUE;\n"
    assert "<![CDATA[M := TRUE;\n]]>" in render(obj)


def test_regenerating_changes_nothing() -> None:
    first = generated()
    assert generated() == first  # ids derive from names: stable


# ---------------------------------------------------------------------------------------------- docs
def test_the_docs_name_the_libraries_that_exist() -> None:
    """TF5430 is Tc3_Physics + Tc3_Mc3PlanarMotion, the scope forces need Tc3_XPlanarUtility; there is no
    library called "Tc3_XPlanar"."""
    for path in [ROOT / "docs" / "hardware.md", PLC_DIR / "CONTRACT.md", *st_sources()]:
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"Tc3_XPlanar(?!Utility)", text), path.name
    hardware = (ROOT / "docs" / "hardware.md").read_text(encoding="utf-8")
    for library in ("Tc3_Physics", "Tc3_Mc3PlanarMotion", "Tc3_XPlanarUtility"):
        assert library in hardware, library


def test_the_plc_folder_cites_nothing_users_do_not_have() -> None:
    for path in [PLC_DIR / "CONTRACT.md", *st_sources(), *(PLC_DIR / GENERATED_DIR).rglob("*.Tc*")]:
        text = path.read_text(encoding="utf-8")
        assert "SPEC.md" not in text and "../shared" not in text and "shared/" not in text, path.name


def test_the_commissioning_checklist_is_in_the_hardware_docs() -> None:
    text = (ROOT / "docs" / "hardware.md").read_text(encoding="utf-8")
    section = text[text.index("## Commissioning") :]
    for needle in ("licen", "task", "link", "simulation", "plc/TwinCAT/", "magbot6d doctor", "Tc3_Mc3PlanarMotion"):
        assert needle.lower() in section.lower(), needle
