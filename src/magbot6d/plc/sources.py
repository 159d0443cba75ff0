"""The PLC program's one source of truth (``plc/*.st``) and the TwinCAT-native files generated from it.

Each ``.st`` file in ``plc/`` holds one TwinCAT object, as the XAE editors separate them:

* a DUT (``TYPE ... END_TYPE``): the whole text is its declaration;
* a GVL (``VAR_GLOBAL ... END_VAR`` blocks, named by the file): the whole text is its declaration;
* a POU (``FUNCTION_BLOCK``, ``PROGRAM`` or ``FUNCTION``): the **declaration** runs from the header to the last
  ``END_VAR`` before the first statement, the **implementation** from there to the closing ``END_...`` keyword
  (which TwinCAT does not store); a FUNCTION_BLOCK's ``METHOD ... END_METHOD`` blocks follow it in the same file,
  each split the same way.

:func:`render` turns a source into the XML TwinCAT stores (``.TcDUT``, ``.TcGVL``, ``.TcPOU``: ``<Declaration>``
and ``<Implementation><ST>`` as CDATA sections, one ``<Method>`` element per method, stable ids derived from the
names so regenerating changes nothing). ``python -m magbot6d.plc`` writes them to ``plc/TwinCAT/``; ``--check``
exits non-zero when they are out of date (the tests run the same check).
"""

from __future__ import annotations

import re
import textwrap
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from magbot6d.files import atomic_write_text
from magbot6d.plc import plc_dir, st_sources

GENERATED_DIR = "TwinCAT"
"""Where the TwinCAT files go, under ``plc/``."""
PRODUCT_VERSION = "3.1.4024.12"
"""The TwinCAT version written into the files (XAE 3.1.4024 and later read them)."""
_NAMESPACE = uuid.UUID("6f1f3c1e-4d0b-5c7e-9a51-6d6167626f74")

_POU_HEADER = re.compile(r"^\s*(FUNCTION_BLOCK|PROGRAM|FUNCTION)\s+(\w+)", re.IGNORECASE)
_TYPE_HEADER = re.compile(r"^\s*TYPE\s+(\w+)", re.IGNORECASE)
_METHOD_HEADER = re.compile(r"^\s*METHOD\s+(?:(?:PRIVATE|PUBLIC|PROTECTED|INTERNAL|FINAL|ABSTRACT)\s+)*(\w+)", re.I)
_VAR_OPEN = re.compile(r"^\s*VAR(_INPUT|_OUTPUT|_IN_OUT|_GLOBAL|_TEMP|_INST|_STAT)?\b", re.IGNORECASE)
_END_VAR = re.compile(r"^\s*END_VAR\b", re.IGNORECASE)


class SourceError(ValueError):
    """A ``.st`` file that does not follow the one-object-per-file layout."""


@dataclass
class Part:
    """A declaration and an implementation (None for DUTs and GVLs)."""

    name: str
    declaration: str
    implementation: str | None = None


@dataclass
class PlcObject:
    """One TwinCAT object from one ``.st`` file."""

    kind: str  # "DUT", "GVL", "POU"
    name: str
    main: Part
    methods: list[Part] = field(default_factory=list)
    source: Path | None = None

    @property
    def extension(self) -> str:
        return {"DUT": ".TcDUT", "GVL": ".TcGVL", "POU": ".TcPOU"}[self.kind]

    @property
    def folder(self) -> str:
        return {"DUT": "DUTs", "GVL": "GVLs", "POU": "POUs"}[self.kind]


def _split_unit(lines: list[str], end_keyword: str, name: str) -> Part:
    """A POU or METHOD (its header first, ``end_keyword`` last or absent) as declaration and implementation."""
    while lines and (not lines[-1].strip() or lines[-1].strip().startswith("//")):
        lines.pop()  # blank lines and comments after the unit (e.g. a comment before the methods)
    if not lines or lines[-1].strip().upper().rstrip(";") != end_keyword:
        raise SourceError(f"{name}: does not end with {end_keyword}")
    lines.pop()
    header, body = lines[0], lines[1:]
    body = textwrap.dedent("\n".join(body)).split("\n") if body else []
    split = 0  # lines of the body that belong to the declaration
    inside = False
    for i, line in enumerate(body):
        text = line.strip()
        if inside:
            if _END_VAR.match(line):
                inside = False
                split = i + 1
            continue
        if _VAR_OPEN.match(line):
            inside = True
            continue
        if not text or text.startswith("//") or text.startswith("{"):
            continue
        break
    if inside:
        raise SourceError(f"{name}: a VAR block without END_VAR")
    declaration = "\n".join([header.strip(), *body[:split]]).rstrip() + "\n"
    implementation = "\n".join(body[split:]).strip("\n")
    implementation = implementation + "\n" if implementation else ""
    return Part(name, declaration, implementation)


def split_source(text: str, file_name: str) -> PlcObject:
    """The TwinCAT object in one ``.st`` source (``file_name`` names a GVL)."""
    lines = text.replace("\r\n", "\n").split("\n")
    first = next((i for i, line in enumerate(lines) if line.strip() and not line.strip().startswith("//")), None)
    if first is None:
        raise SourceError(f"{file_name}: no code")
    leading = lines[:first]  # the file's header comment goes with the declaration
    code = lines[first:]
    match_pou = next((m for m in (_POU_HEADER.match(line) for line in code) if m), None)
    match_type = _TYPE_HEADER.match(code[0])
    if match_type:
        name = match_type.group(1)
        if sum(1 for line in code if _TYPE_HEADER.match(line)) != 1:
            raise SourceError(f"{file_name}: one TYPE per file (TwinCAT keeps one DUT per object)")
        return PlcObject("DUT", name, Part(name, "\n".join(leading + code).strip("\n") + "\n"))
    if match_pou is None:
        if not any(_VAR_OPEN.match(line) for line in code):
            raise SourceError(f"{file_name}: neither a TYPE, a POU nor a GVL")
        name = Path(file_name).stem
        return PlcObject("GVL", name, Part(name, "\n".join(leading + code).strip("\n") + "\n"))
    kind, name = match_pou.group(1).upper(), match_pou.group(2)
    start = next(i for i, line in enumerate(code) if _POU_HEADER.match(line))
    pragmas, code = code[:start], code[start:]
    method_starts = [i for i, line in enumerate(code) if _METHOD_HEADER.match(line)]
    if method_starts and kind != "FUNCTION_BLOCK":
        raise SourceError(f"{file_name}: METHODs belong to a FUNCTION_BLOCK")
    end = method_starts[0] if method_starts else len(code)
    main_lines = code[:end]
    main = _split_unit(list(main_lines), f"END_{kind}", name)
    prefix = "\n".join([*leading, *pragmas]).strip("\n")
    if prefix:
        main.declaration = prefix + "\n" + main.declaration
    methods = []
    for k, begin in enumerate(method_starts):
        stop = method_starts[k + 1] if k + 1 < len(method_starts) else len(code)
        block = code[begin:stop]
        method_name = _METHOD_HEADER.match(block[0]).group(1)  # type: ignore[union-attr]
        methods.append(_split_unit(block, "END_METHOD", method_name))
    return PlcObject("POU", name, main, methods)


def load_objects(plc: str | Path | None = None) -> list[PlcObject]:
    """Every ``.st`` source of ``plc/`` as its TwinCAT object."""
    objects = []
    for path in st_sources(plc):
        obj = split_source(path.read_text(encoding="utf-8"), path.name)
        obj.source = path
        objects.append(obj)
    return objects


def _guid(*names: str) -> str:
    return "{" + str(uuid.uuid5(_NAMESPACE, "/".join(names))) + "}"


def _cdata(text: str) -> str:
    if "]]>" in text:
        raise SourceError("']]>' cannot appear in a CDATA section")
    return f"<![CDATA[{text}]]>"


def render(obj: PlcObject) -> str:
    """The TwinCAT XML of one object (``.TcDUT``, ``.TcGVL`` or ``.TcPOU``)."""
    head = (
        f'<?xml version="1.0" encoding="utf-8"?>\n<TcPlcObject Version="1.1.0.1" ProductVersion="{PRODUCT_VERSION}">\n'
    )
    tail = "</TcPlcObject>\n"
    gid = _guid(obj.kind, obj.name)
    if obj.kind in ("DUT", "GVL"):
        body = (
            f'  <{obj.kind} Name="{obj.name}" Id="{gid}">\n'
            f"    <Declaration>{_cdata(obj.main.declaration)}</Declaration>\n"
            f"  </{obj.kind}>\n"
        )
        return head + body + tail
    lines = [
        f'  <POU Name="{obj.name}" Id="{gid}" SpecialFunc="None">',
        f"    <Declaration>{_cdata(obj.main.declaration)}</Declaration>",
        "    <Implementation>",
        f"      <ST>{_cdata(obj.main.implementation or '')}</ST>",
        "    </Implementation>",
    ]
    for method in obj.methods:
        lines += [
            f'    <Method Name="{method.name}" Id="{_guid(obj.kind, obj.name, method.name)}">',
            f"      <Declaration>{_cdata(method.declaration)}</Declaration>",
            "      <Implementation>",
            f"        <ST>{_cdata(method.implementation or '')}</ST>",
            "      </Implementation>",
            "    </Method>",
        ]
    lines.append("  </POU>")
    return head + "\n".join(lines) + "\n" + tail


def generated(plc: str | Path | None = None) -> dict[Path, str]:
    """Relative path under ``plc/`` -> the content it must have (the files ``python -m magbot6d.plc`` writes)."""
    return {Path(GENERATED_DIR) / obj.folder / f"{obj.name}{obj.extension}": render(obj) for obj in load_objects(plc)}


def stale(plc: str | Path | None = None) -> list[str]:
    """What is out of date under ``plc/TwinCAT/`` (missing, different or left over), in words; [] if nothing."""
    root = plc_dir(plc)
    expected = generated(plc)
    problems = []
    for rel, content in expected.items():
        path = root / rel
        if not path.is_file():
            problems.append(f"{rel} is missing")
        elif path.read_text(encoding="utf-8") != content:
            problems.append(f"{rel} differs from its source")
    folder = root / GENERATED_DIR
    if folder.is_dir():
        for path in sorted(folder.rglob("*")):
            if path.is_file() and path.relative_to(root) not in expected:
                problems.append(f"{path.relative_to(root)} has no source")
    return problems


def write(plc: str | Path | None = None) -> list[Path]:
    """Write the TwinCAT files (and remove generated files without a source); returns the files written."""
    root = plc_dir(plc)
    expected = generated(plc)
    written = []
    for rel, content in expected.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text(encoding="utf-8") != content:
            atomic_write_text(path, content)
            written.append(path)
    folder = root / GENERATED_DIR
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix in (".TcPOU", ".TcDUT", ".TcGVL") and path.relative_to(root) not in expected:
            path.unlink()
    return written
