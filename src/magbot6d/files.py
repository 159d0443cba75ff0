"""Atomic file writes: a file is either the old one or the whole new one, never a truncated mix.

Every writer of the package goes through :func:`atomic_write` (text: :func:`atomic_write_text`; JSON:
:func:`write_json` and :func:`json_text`, the one strict JSON encoder of magbot6d; figures: :func:`save_figure`): it
writes a temporary file in the target's folder and renames it over the target (``os.replace`` is atomic on POSIX
and Windows), so a failure mid-write (a full disk, Ctrl-C) leaves the user's file as it was. A target that is a
symbolic link is written through (the link stays, its target file changes), and a replaced file keeps its mode and,
where the user may set it, its owner; a new file gets the usual mode (0666 less the umask).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any, TextIO

from magbot6d.errors import ConfigError


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path beside ``target``; renamed onto ``target`` when the block ends without error."""
    target = Path(os.path.realpath(target))  # through a symbolic link: edit the file it names, keep the link
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp" + target.suffix, dir=target.parent)
    except OSError as exc:  # name the file the user asked for, not the temporary one beside it
        raise OSError(exc.errno, exc.strerror, str(target)) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _copy_mode_and_owner(target, tmp)
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _copy_mode_and_owner(target: Path, tmp: Path) -> None:
    """Give ``tmp`` the mode (and owner) of ``target`` if it exists, else 0666 less the umask (mkstemp: 0600)."""
    try:
        info = target.stat()
    except FileNotFoundError:
        os.chmod(tmp, 0o666 & ~_umask())
        return
    os.chmod(tmp, info.st_mode & 0o7777)
    if hasattr(os, "chown"):
        with contextlib.suppress(PermissionError):  # only root may give a file away; then it stays ours
            os.chown(tmp, info.st_uid, info.st_gid)


def atomic_write(target: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(handle)`` on a temporary binary file and rename it onto ``target``; returns ``target``."""
    target = Path(target)
    with atomic_path(target) as tmp, tmp.open("wb") as handle:
        write(handle)
        handle.flush()
        os.fsync(handle.fileno())
    return target


def atomic_write_text(target: str | Path, text: str, *, newline: str | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically; ``newline=""`` writes line endings as given."""

    def write(handle: IO[bytes]) -> None:
        wrapper = io.TextIOWrapper(handle, encoding="utf-8", newline=newline, write_through=True)
        wrapper.write(text)
        wrapper.flush()
        wrapper.detach()  # leave the binary handle open for atomic_write's fsync

    return atomic_write(target, write)


def atomic_write_text_stream(target: str | Path, write: Callable[[TextIO], None]) -> Path:
    """Call ``write(handle)`` on a temporary UTF-8 text file (``newline=""``, for csv) renamed onto ``target``."""

    def write_bytes(handle: IO[bytes]) -> None:
        wrapper = io.TextIOWrapper(handle, encoding="utf-8", newline="", write_through=True)
        write(wrapper)
        wrapper.flush()
        wrapper.detach()

    return atomic_write(target, write_bytes)


def json_text(value: Any, *, indent: int | None = None, default: Callable[[Any], Any] | None = None) -> str:
    """``value`` as strict JSON (no NaN or Infinity: a figure that cannot be computed must be ``null`` with a
    stated reason, or an error, before it gets here; a NaN raises ValueError, a bug)."""
    return json.dumps(value, allow_nan=False, indent=indent, ensure_ascii=False, default=default)


def write_json(target: str | Path, value: Any) -> Path:
    """Write ``value`` as indented strict JSON (:func:`json_text`) to ``target`` atomically."""
    return atomic_write_text(target, json_text(value, indent=2) + "\n")


def save_figure(figure: Any, target: str | Path, **savefig: Any) -> Path:
    """``figure.savefig`` onto ``target`` atomically (the format follows ``target``'s suffix)."""
    target = Path(target)
    fmt = savefig.pop("format", None) or target.suffix.lstrip(".") or None
    with atomic_path(target) as tmp:
        figure.savefig(tmp, format=fmt, **savefig)
    return target


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of a file the user gave; a directory, an unreadable or a binary file raise ConfigError."""
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a directory; give a file")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {path} is not UTF-8 text (byte {exc.start}: {exc.reason}); give a text file saved as UTF-8"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None


# ---------------------------------------------------------------------------------------------- output folders
# Nothing a user has is overwritten: an output folder or file that already holds something is never reused; the
# command writes to the next free name beside it (``runs/x`` -> ``runs/x-2``) and says so. A folder is made only
# when the first file is written into it, and one that a failed command left without a file is removed again.
_claimed: list[tuple[Path, bool]] = []
_notes: list[str] = []


def _is_free(path: Path) -> bool:
    if path.is_symlink() and not path.exists():
        return False  # a dangling link: writing through it would create a file somewhere else
    if not path.exists():
        return True
    return path.is_dir() and not any(path.iterdir())


def _next_free(path: Path) -> Path:
    for k in range(2, 10_000):
        candidate = path.with_name(f"{path.stem}-{k}{path.suffix}")
        if _is_free(candidate) and not candidate.exists():
            return candidate
    raise ConfigError(f"{path}: no free name beside it (tried {path.stem}-2 ... -9999); clean up old runs")


def claim_out_dir(path: str | Path, option: str = "--out") -> Path:
    """The folder a command writes into: ``path`` if it is absent or an empty folder, else the next free
    ``path-N`` (noted for the user: nothing is overwritten). Not created here (see :func:`atomic_path`); a folder
    left without a file by a failed command is removed by :func:`discard_unused_out_dirs`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path} is a file, not a folder; give a folder (it is created if missing)")
    chosen = path if _is_free(path) else _next_free(path)
    if chosen != path:
        _notes.append(f"{option} {path} holds files already; writing to {chosen} instead (nothing is overwritten)")
    _claimed.append((chosen, chosen.exists()))
    return chosen


def claim_out_file(path: str | Path, option: str = "--out") -> Path:
    """The file a command writes: ``path`` if nothing is there, else the next free ``stem-N.suffix`` (noted)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a directory; give a file name")
    if not path.exists() and not path.is_symlink():
        return path
    chosen = _next_free(path)
    _notes.append(f"{option} {path} exists; writing to {chosen} instead (nothing is overwritten)")
    return chosen


def take_notes() -> list[str]:
    """The notes :func:`claim_out_dir` and :func:`claim_out_file` made since the last call (then forgotten)."""
    notes = list(_notes)
    _notes.clear()
    return notes


def discard_unused_out_dirs() -> list[Path]:
    """Remove the claimed output folders that this process created and that hold no file (only empty folders);
    returns them. The CLI calls it when a command fails."""
    removed: list[Path] = []
    while _claimed:
        path, existed = _claimed.pop()
        if existed or not path.is_dir():
            continue
        if any(p.is_file() or p.is_symlink() for p in path.rglob("*")):
            continue
        for sub in sorted((p for p in path.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
            sub.rmdir()
        path.rmdir()
        removed.append(path)
    return removed


def forget_out_dirs() -> None:
    """Forget the claimed folders (a command finished and keeps them)."""
    _claimed.clear()
