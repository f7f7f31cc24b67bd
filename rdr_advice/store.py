"""Durable files: bounded reads, atomic writes and an append-only journal.

:func:`read_text` reads a rule file with a bound (:data:`~rdr_advice.limits.MAX_TEXT_CHARS`
bytes), so ``/dev/zero`` or a huge file is a positioned error, not a ``MemoryError``.
:func:`atomic_write_text` writes to a temporary file in the target's folder, flushes and fsyncs
it, then renames it over the target, so a reader (or a crash at any moment) sees either the old
file or the new one, never a partial one; a symbolic link is written through (its target is
replaced, the link stays), and the temporary file is removed on any exception (only a kill
leaves one behind). :class:`Journal` appends one JSON object per line and
fsyncs each; a torn last line (a kill mid-write) is skipped when the journal is read.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import RuleError
from .limits import MAX_TEXT_CHARS

__all__ = ["read_text", "atomic_write_text", "atomic_write_bytes", "Journal"]


def read_text(path: str | os.PathLike, *, limit: int = MAX_TEXT_CHARS) -> str:
    """The UTF-8 text of the file at ``path``, reading at most ``limit`` bytes.

    Raises :class:`RuleError` at the first byte past ``limit`` (line and column counted in the
    bytes read), or at the first byte that is not UTF-8; :class:`OSError` when the file cannot
    be opened or read.
    """
    name = os.fspath(path)
    with open(name, "rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        line, column = _byte_position(data, limit)
        raise RuleError(f"the file is longer than the limit of {limit:,} bytes; split it into "
                        "smaller rule files", path=name, line=line, column=column)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line, column = _byte_position(data, err.start)
        raise RuleError(f"the file is not UTF-8 text ({err.reason} at byte {err.start})",
                        path=name, line=line, column=column) from None


def _byte_position(data: bytes, offset: int) -> tuple[int, int]:
    """1-based line and column (in characters of the valid text before it) of byte ``offset``."""
    start = data.rfind(b"\n", 0, offset) + 1
    column = len(data[start:offset].decode("utf-8", errors="replace")) + 1
    return data.count(b"\n", 0, offset) + 1, column


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` by ``data`` atomically (temporary file, fsync, rename).

    When ``path`` is a symbolic link, the file it points to is replaced and the link is kept.
    """
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        if target.exists():
            os.chmod(tmp, target.stat().st_mode & 0o7777)
        else:  # mkstemp makes 0600 files; a new file gets the usual permissions
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` by ``text`` (UTF-8) atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


class Journal:
    """An append-only JSON-lines log beside a file (``rules.rdr`` -> ``rules.rdr.journal``)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    @classmethod
    def beside(cls, path: str | os.PathLike) -> "Journal":
        return cls(str(path) + ".journal")

    def append(self, entry: dict) -> None:
        line = json.dumps(entry, sort_keys=True, default=str) + "\n"
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write(line)
            handle.flush()
            os.fsync(handle.fileno())

    def entries(self) -> Iterator[dict]:
        """The journal's entries in order; a torn (unparsable) last line is skipped."""
        if not self.path.exists():
            return
        with open(self.path, encoding="utf-8") as handle:
            for raw in handle:
                raw = raw.strip()
                if not raw:
                    continue
                try:
                    yield json.loads(raw)
                except json.JSONDecodeError:
                    continue
