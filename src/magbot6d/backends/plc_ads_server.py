"""The ADS side of the emulated PLC: its process image and symbol table, TwinCAT's answers to ADS requests, and
the AMS/TCP server on :class:`pyads.testserver.AdsTestServer` that serves them.

Two things of the stock pyads 3.6.0 test server are replaced, because they are not what a PLC does:

* ``AdsClientConnection.run`` reads one ``recv(4096)`` per request, so any request above about 4 kB is cut and
  its remainder parsed as garbage; here the connection reassembles AMS/TCP frames by their length header.
* ``AdvancedHandler`` raises ``KeyError`` inside the server thread for an unknown symbol (the client only sees a
  timeout, and the connection thread dies) and lets a write replace a variable's whole value whatever its size;
  here the handler answers with TwinCAT's error codes (0x710 symbol not found, 0x705 invalid size, ...) and
  serves symbols as ranges of one process image, addressed by index group 0x4040 and byte offset, as TwinCAT
  does (so writing ``k`` setpoints at ``offset + slot * 304`` works as on the real PLC).
"""

from __future__ import annotations

import contextlib
import itertools
import select
import socket
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pyads import constants
from pyads.testserver import AdsTestServer, AmsPacket, AmsResponseData
from pyads.testserver.handler import AbstractHandler
from pyads.testserver.testserver import AdsClientConnection

INDEX_GROUP_PLC_MEMORY = 0x4040
"""TwinCAT 3 PLC memory area (what ADSIGRP_SYM_INFOBYNAMEEX reports for PLC variables)."""

ADSERR_NOERR = 0
ADSERR_DEVICE_SRVNOTSUPP = 0x701
ADSERR_DEVICE_INVALIDGRP = 0x702
ADSERR_DEVICE_INVALIDOFFSET = 0x703
ADSERR_DEVICE_INVALIDSIZE = 0x705
ADSERR_DEVICE_SYMBOLNOTFOUND = 0x710
ADSERR_DEVICE_NOTIFYHNDINVALID = 0x714

ADSIGRP_SYM_VERSION = 0xF008
"""The PLC's symbol version (1 byte), +1 with every download of a program (:meth:`PlcEmulator.download`)."""


@dataclass
class PlcSymbol:
    """One variable of the emulated PLC: a byte range of the process image."""

    name: str
    offset: int
    size: int
    ads_type: int
    type_name: str

    def info_entry(self) -> bytes:
        """ADSIGRP_SYM_INFOBYNAMEEX answer in TwinCAT's layout (strings NUL-terminated)."""
        name, type_name, comment = self.name.encode(), self.type_name.encode(), b""
        body = name + b"\0" + type_name + b"\0" + comment + b"\0"
        length = 30 + len(body)
        return (
            struct.pack(
                "<IIIIIIHHH",
                length,
                INDEX_GROUP_PLC_MEMORY,
                self.offset,
                self.size,
                self.ads_type,
                8,
                len(name),
                len(type_name),
                len(comment),
            )
            + body
        )


class PlcMemory:
    """The process image and its symbol table; every access holds :attr:`lock`."""

    def __init__(self) -> None:
        self.image = bytearray()
        self.symbols: dict[str, PlcSymbol] = {}
        self.lock = threading.RLock()
        self.handles: dict[int, PlcSymbol] = {}
        self._next_handle = itertools.count(0x1000)
        self.writes: list[tuple[float, str, int]] = []
        """(time, symbol, size) of every write through ADS, newest last (bounded to the last 10000)."""
        self.symbol_version = 1
        """What ADSIGRP_SYM_VERSION reports."""

    def relocate(self, shift: int, keep: tuple[str, ...] = ()) -> None:
        """Move every variable but those named in ``keep`` ``shift`` bytes up, with its value (what an online change
        may do to the program's memory layout). An access at a variable's old offset now reaches another one."""
        image = bytearray(len(self.image) + shift)
        for symbol in self.symbols.values():
            data = self.image[symbol.offset : symbol.offset + symbol.size]
            if symbol.name.lower() not in keep:
                symbol.offset += shift
            image[symbol.offset : symbol.offset + symbol.size] = data
        self.image[:] = image

    def add(self, name: str, size: int, ads_type: int, type_name: str) -> PlcSymbol:
        offset = (len(self.image) + 7) // 8 * 8
        self.image.extend(bytes(offset + size - len(self.image)))
        symbol = PlcSymbol(name, offset, size, ads_type, type_name)
        self.symbols[name.lower()] = symbol  # TwinCAT symbol names are case-insensitive
        return symbol

    def find(self, name: str) -> PlcSymbol | None:
        return self.symbols.get(name.strip("\0").strip().lower())

    def symbol_at(self, offset: int) -> PlcSymbol | None:
        for symbol in self.symbols.values():
            if symbol.offset <= offset < symbol.offset + symbol.size:
                return symbol
        return None

    def handle_for(self, symbol: PlcSymbol) -> int:
        handle = next(self._next_handle)
        self.handles[handle] = symbol
        return handle

    def view(self, symbol: PlcSymbol) -> memoryview:
        return memoryview(self.image)[symbol.offset : symbol.offset + symbol.size]

    def check_range(self, index_group: int, offset: int, size: int) -> int:
        """ADS error code for an access to (index_group, offset, size); 0 if it lies inside one symbol."""
        if index_group != INDEX_GROUP_PLC_MEMORY:
            return ADSERR_DEVICE_INVALIDGRP
        symbol = self.symbol_at(offset)
        if symbol is None:
            return ADSERR_DEVICE_INVALIDOFFSET
        if offset + size > symbol.offset + symbol.size:
            return ADSERR_DEVICE_INVALIDSIZE
        return ADSERR_NOERR

    def record_write(self, offset: int, size: int) -> None:
        symbol = self.symbol_at(offset)
        self.writes.append((time.monotonic(), symbol.name if symbol else "?", size))
        if len(self.writes) > 10000:
            del self.writes[:5000]


class EmulatedPlcHandler(AbstractHandler):
    """ADS requests served from a :class:`PlcMemory`, with TwinCAT's error codes; can be muted."""

    def __init__(self, memory: PlcMemory) -> None:
        self.memory = memory
        self.muted = False
        self.requests = 0
        self.before_read: Callable[[], None] | None = None
        """Called before each read request is answered (a PLC stepped by its client's reads, tests only)."""

    def handle_request(self, request: AmsPacket) -> AmsResponseData | None:
        if self.muted:
            return None
        self.requests += 1
        header = request.ams_header
        command = struct.unpack("<H", header.command_id)[0]
        if self.before_read is not None and command in (constants.ADSCOMMAND_READ, constants.ADSCOMMAND_READWRITE):
            self.before_read()
        state = struct.pack("<H", struct.unpack("<H", header.state_flags)[0] | 0x0001)
        with self.memory.lock:
            payload = self._dispatch(command, header.data)
        return AmsResponseData(state, b"\0\0\0\0", payload)

    def _dispatch(self, command: int, data: bytes) -> bytes:
        if command == constants.ADSCOMMAND_READDEVICEINFO:
            return struct.pack("<IBBH", 0, 3, 1, 4026) + b"magbot6d-emu".ljust(16, b"\0")
        if command == constants.ADSCOMMAND_READSTATE:
            return struct.pack("<IHH", 0, constants.ADSSTATE_RUN, 0)
        if command == constants.ADSCOMMAND_WRITECTRL:
            return struct.pack("<I", 0)
        if command == constants.ADSCOMMAND_READ:
            group, offset, size = struct.unpack_from("<III", data)
            err, value = self._read(group, offset, size)
            return struct.pack("<II", err, len(value)) + value
        if command == constants.ADSCOMMAND_WRITE:
            group, offset, size = struct.unpack_from("<III", data)
            return struct.pack("<I", self._write(group, offset, bytes(data[12 : 12 + size])))
        if command == constants.ADSCOMMAND_READWRITE:
            group, offset, read_size, write_size = struct.unpack_from("<IIII", data)
            err, value = self._read_write(group, offset, read_size, bytes(data[16 : 16 + write_size]))
            return struct.pack("<II", err, len(value)) + value
        return struct.pack("<I", ADSERR_DEVICE_SRVNOTSUPP)

    def _read(self, group: int, offset: int, size: int) -> tuple[int, bytes]:
        m = self.memory
        if group == ADSIGRP_SYM_VERSION:
            return (0, bytes([m.symbol_version & 0xFF])) if size == 1 else (ADSERR_DEVICE_INVALIDSIZE, b"")
        if group == constants.ADSIGRP_SYM_VALBYHND:
            symbol = m.handles.get(offset)
            if symbol is None:
                return ADSERR_DEVICE_NOTIFYHNDINVALID, b""
            if size > symbol.size:
                return ADSERR_DEVICE_INVALIDSIZE, b""
            group, offset = INDEX_GROUP_PLC_MEMORY, symbol.offset
        err = m.check_range(group, offset, size)
        if err:
            return err, b""
        return 0, bytes(m.image[offset : offset + size])

    def _write(self, group: int, offset: int, value: bytes) -> int:
        m = self.memory
        if group == constants.ADSIGRP_SYM_RELEASEHND:
            handle = struct.unpack("<I", value[:4])[0] if len(value) >= 4 else -1
            return 0 if m.handles.pop(handle, None) is not None else ADSERR_DEVICE_NOTIFYHNDINVALID
        if group == constants.ADSIGRP_SYM_VALBYHND:
            symbol = m.handles.get(offset)
            if symbol is None:
                return ADSERR_DEVICE_NOTIFYHNDINVALID
            if len(value) > symbol.size:
                return ADSERR_DEVICE_INVALIDSIZE
            group, offset = INDEX_GROUP_PLC_MEMORY, symbol.offset
        err = m.check_range(group, offset, len(value))
        if err:
            return err
        m.image[offset : offset + len(value)] = value
        m.record_write(offset, len(value))
        return 0

    def _read_write(self, group: int, offset: int, read_size: int, value: bytes) -> tuple[int, bytes]:
        m = self.memory
        if group in (constants.ADSIGRP_SYM_HNDBYNAME, constants.ADSIGRP_SYM_INFOBYNAMEEX):
            symbol = m.find(value.decode("windows-1252", "replace"))
            if symbol is None:
                return ADSERR_DEVICE_SYMBOLNOTFOUND, b""
            if group == constants.ADSIGRP_SYM_HNDBYNAME:
                return 0, struct.pack("<I", m.handle_for(symbol))
            return 0, symbol.info_entry()[:read_size]
        if group == constants.ADSIGRP_SUMUP_READ:
            requests = [struct.unpack_from("<III", value, 12 * i) for i in range(offset)]
            errors, blobs = [], []
            for g, o, n in requests:
                err, blob = self._read(g, o, n)
                errors.append(err)
                blobs.append(blob if not err else bytes(n))
            return 0, struct.pack(f"<{len(errors)}I", *errors) + b"".join(blobs)
        if group == constants.ADSIGRP_SUMUP_WRITE:
            requests = [struct.unpack_from("<III", value, 12 * i) for i in range(offset)]
            position = 12 * offset
            errors = []
            for g, o, n in requests:
                errors.append(self._write(g, o, value[position : position + n]))
                position += n
            return 0, struct.pack(f"<{len(errors)}I", *errors)
        return ADSERR_DEVICE_SRVNOTSUPP, b""


class _FramedConnection(AdsClientConnection):
    """One client connection that reassembles AMS/TCP frames by their length (any request size)."""

    def run(self) -> None:
        self._run = True
        buffer = bytearray()
        while self._run and self.server._run:
            try:
                ready, _, _ = select.select([self.client], [], [], 0.05)
                if not ready:
                    continue
                chunk = self.client.recv(1 << 16)
            except (OSError, ValueError):
                break
            if not chunk:
                break
            buffer += chunk
            while len(buffer) >= 6:
                length = struct.unpack_from("<I", buffer, 2)[0]
                if len(buffer) < 6 + length:
                    break
                frame = bytes(buffer[: 6 + length])
                del buffer[: 6 + length]
                if len(frame) < 38:
                    continue
                request = self.construct_request(frame)
                response = self.handler.handle_request(request)
                if isinstance(response, AmsResponseData):
                    try:
                        self.client.sendall(self.construct_response(response, request))
                    except OSError:
                        self._run = False
                        break
        self._run = False
        with contextlib.suppress(OSError):
            self.client.close()


class _FramedServer(AdsTestServer):
    """AdsTestServer whose client connections are :class:`_FramedConnection` and keep no request history."""

    def start(self) -> None:
        # Listen before the thread runs: the stock server listens inside run(), so a client that connects right
        # after start() can be refused.
        self.server.listen(5)
        super().start()

    def run(self) -> None:
        self._run = True
        while self._run:
            try:
                ready, _, _ = select.select([self.server], [], [], 0.05)
            except (OSError, ValueError):
                break
            if not ready:
                continue
            try:
                client, address = self.server.accept()
            except OSError:
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            connection = _FramedConnection(handler=self.handler, client=client, address=address, server=self)
            connection.daemon = True
            connection.start()
            self.clients.append(connection)

    clients: list[AdsClientConnection]

    def stop(self) -> None:
        self._run = False
        for client in list(self.clients):
            client._run = False
        for client in list(self.clients):
            client.join(timeout=1.0)
        self.clients = []
        self.server.close()
