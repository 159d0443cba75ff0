"""Parsing Structured Text: blark's parse tree of a source, cached in memory and on disk (blark is slow)."""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path
from typing import Any

try:
    import lark
    from blark import __version__ as blark_version
    from blark.parse import parse_source_code
except ImportError as _exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"the ST interpreter needs blark ({_exc}); install it with: pip install 'magbot6d[plc]'"
    ) from None

from magbot6d.plc.st_errors import StError

_PARSED: dict[str, Any] = {}


def _cache_dir() -> Path:
    base = os.environ.get("MAGBOT6D_ST_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "magbot6d", "st"
    )
    return Path(base)


def parse_st(text: str, name: str = "") -> Any:
    """blark's parse tree (``blark.transform.SourceCode``) of an ST source; raises StError if it does not parse.

    blark's Earley parser needs about 50 ms a line, so trees are cached: in memory, and on disk (pickled, keyed
    by the text and blark's and lark's versions; ``MAGBOT6D_ST_CACHE`` overrides the folder, default
    ~/.cache/magbot6d/st).
    """
    key = hashlib.sha256(f"{blark_version}\0{lark.__version__}\0{text}".encode()).hexdigest()
    if key in _PARSED:
        return _PARSED[key]
    path = _cache_dir() / f"{key}.pickle"
    code = None
    if path.is_file():
        try:
            code = pickle.loads(path.read_bytes())
        except Exception:  # a damaged or foreign cache file: parse again
            code = None
    if code is None:
        result = parse_source_code(text, fn=name or "<source>")
        if result.exception is not None:
            raise StError(f"blark could not parse {name or 'the source'}: {result.exception}")
        code = result.transform()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(code))
            os.replace(tmp, path)
        except OSError:
            pass  # no cache, only slower
    _PARSED[key] = code
    return code
