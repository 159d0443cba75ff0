"""PLC symbols over ADS: looking a contract symbol up, checking it against the contract, and classifying pyads errors.

:func:`resolve_symbol` asks the PLC where a symbol is (index group, offset, size, type), :func:`symbol_problem`
says in words what does not fit ``plc/CONTRACT.md``; :func:`is_no_answer` and :func:`is_symbol_not_found` tell a
lost PLC and an unknown name from other ADS errors. :class:`ImuReading` is the decoded optional IMU symbol. Used by
the backend (:mod:`magbot6d.backends.ads_transport`) and by ``magbot6d doctor`` (:mod:`magbot6d.backends.doctor`).
"""

from __future__ import annotations

from dataclasses import dataclass

try:
    import pyads
    from pyads import constants
    from pyads.structs import SAdsSymbolEntry
except ImportError as _exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"the ADS backend needs pyads ({_exc}); install it with: pip install 'magbot6d[hardware]'"
    ) from None

from magbot6d.backends.ads_config import AdsConfig
from magbot6d.backends.base import FloatArray

ADSLIB_LOG_LEVEL = 2
"""The native AdsLib's log threshold (0 verbose, 1 info, 2 warning, 3 error): its info lines ("Info: connection
closed by remote" after every command, on stderr) say nothing a user acts on; warnings and errors still print."""


def quiet_adslib_info(level: int = ADSLIB_LOG_LEVEL) -> bool:
    """Set the threshold of the AdsLib that pyads bundles on Linux (``Logger::logLevel``, a ``size_t``); returns
    whether it was set (False with Beckhoff's TcAdsDll on Windows, which logs nothing to stderr)."""
    import ctypes

    library = getattr(getattr(pyads, "pyads_ex", None), "_adsDLL", None)
    if library is None:
        return False
    try:
        ctypes.c_size_t.in_dll(library, "_ZN6Logger8logLevelE").value = level
    except (ValueError, AttributeError):  # a build without that symbol
        return False
    return True


quiet_adslib_info()

_TIMEOUT_CODES = {0x745, 0x746, 0x747, 0x748, 0x749, 6, 7, 0x18, 0x19}
"""ADS error codes that mean no answer or no route (client timeout, port not open, target not found ...)."""


@dataclass(frozen=True)
class ImuReading:
    """The newest sample of the optional PLC IMU symbol (``[ads.symbols] imu``), SI."""

    time: float
    """PLC time of the sample, s."""
    tilt: FloatArray
    """(2,) platform alpha, beta, rad, as the IMU reads them (its mounting offset included)."""
    samples: int
    """Running sample count (a reading whose count did not advance is stale)."""


@dataclass(frozen=True)
class ResolvedSymbol:
    """A PLC symbol as the PLC reports it."""

    key: str
    name: str
    index_group: int
    index_offset: int
    size: int
    type_name: str


def ads_error_text(exc: BaseException) -> str:
    """A short text for a pyads error."""
    return str(exc).removeprefix("ADSError: ").strip()


def is_no_answer(exc: BaseException) -> bool:
    """Whether a pyads error means the PLC did not answer (timeout, no route, port closed)."""
    code = getattr(exc, "err_code", None)
    return code in _TIMEOUT_CODES


ADSIGRP_SYM_VERSION = 0xF008
"""ADS index group of the PLC's symbol version (offset 0, 1 byte): +1 with every download of a new program.
An online change does not change it, but increments ``TwinCAT_SystemInfoVarList._AppInfo.OnlineChangeCnt``;
Beckhoff's ADS maintainers recommend watching both and resolving symbols again when either changes."""

ADSERR_SYMBOL_NOT_FOUND = 0x710
"""TwinCAT's ADS error code for an unknown symbol name."""


def is_symbol_not_found(exc: BaseException) -> bool:
    """Whether a pyads error says the PLC has no symbol of that name."""
    return getattr(exc, "err_code", None) == ADSERR_SYMBOL_NOT_FOUND


def resolve_symbol(conn: pyads.Connection, key: str, name: str) -> ResolvedSymbol:
    """Symbol info of ``name`` (ADSIGRP_SYM_INFOBYNAMEEX); raises pyads.ADSError as pyads does."""
    entry = conn.read_write(
        constants.ADSIGRP_SYM_INFOBYNAMEEX, 0, SAdsSymbolEntry, name, constants.PLCTYPE_STRING, return_ctypes=True
    )
    return ResolvedSymbol(key, entry.name, int(entry.iGroup), int(entry.iOffs), int(entry.size), entry.symbol_type)


def symbol_problem(config: AdsConfig, key: str, symbol: ResolvedSymbol) -> str | None:
    """What is wrong with a resolved symbol against the contract, in words (None if nothing)."""
    name, size, type_name = {**config.expected_symbols(), **config.optional_symbols()}[key]
    if symbol.size != size:
        layout = config.layout
        hint = {
            "setpoints": f" (buffer_size = {config.buffer_size} setpoints of {layout.setpoint_size} bytes for "
            f"{config.movers} movers; set [ads] buffer_size to the PLC's GVL_MagBot.cBufferSize)",
            "state_log": f" (log_size = {config.log_size} entries of {layout.state_size} bytes for "
            f"{config.movers} movers; set [ads] log_size to the PLC's GVL_MagBot.cLogSize)",
        }.get(key, "")
        return (
            f"PLC symbol {name} ([ads.symbols] {key}) has {symbol.size} bytes, the contract needs {size}"
            f"{hint}; PLC type {symbol.type_name!r}, expected {type_name!r}"
        )
    if not _same_type(symbol.type_name, type_name):
        return f"PLC symbol {name} ([ads.symbols] {key}) has type {symbol.type_name!r}, expected {type_name!r}"
    return None


def _same_type(actual: str, expected: str) -> bool:
    """Type names equal up to spaces, case and a namespace prefix; arrays compare their element type only
    (the size check already fixes the element count, and TwinCAT may report bounds as written or resolved)."""

    def norm(text: str) -> str:
        return " ".join(text.split()).lower()

    a, e = norm(actual), norm(expected)
    if e.startswith("array"):
        return a.startswith("array") and a.rsplit(" of ", 1)[-1].split(".")[-1] == e.rsplit(" of ", 1)[-1]
    return a == e or a.split(".")[-1] == e
