"""Durable files: bounded reads, atomic writes and an append-only journal.

:func:`read_text` reads a rule file with a bound (:data:`~rdr_advice.limits.MAX_TEXT_CHARS`
bytes), so ``/dev/zero`` or a huge file is a positioned error, not a ``MemoryError``.
:func:`atomic_write_text` writes to a temporary file in the target's folder, flushes and fsyncs
it, then renames it over the target, so a reader (or a crash at any moment) sees either the old
file or the new one, never a partial one; a symbolic link is written through (its target is
replaced, the link stays), and the temporary file is removed on any exception. A kill can
still leave one behind (``.NAME.PID-XXXXXXXX.tmp``): the next write of the same target removes
the ones whose process is gone. A target in a folder that does not exist is a
:class:`FileNotFoundError` naming the target, not the temporary file.

:class:`Journal` appends one JSON object per line and fsyncs each. An append starts on a fresh
line, so a torn line (a kill mid-write) never swallows the next entry; reading skips a torn or
unreadable line with a :class:`JournalWarning`.
"""

from __future__ import annotations

import errno
import json
import os
import re
import tempfile
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

from .errors import RuleError
from .limits import MAX_TEXT_CHARS

__all__ = ["read_text", "atomic_write_text", "atomic_write_bytes", "Journal", "JournalWarning"]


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
    if not folder.is_dir():
        raise FileNotFoundError(errno.ENOENT, f"no folder {str(folder)!r} to write it in",
                                os.fspath(path))
    _remove_stale_temporaries(folder, target.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}-", suffix=".tmp",
                               dir=folder)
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


def _remove_stale_temporaries(folder: Path, name: str) -> None:
    """Remove the temporary files of earlier writes of ``folder/name`` that a kill left behind:
    those whose writing process is gone (an older, pid-less name counts as gone when it is
    over an hour old). A file that vanishes meanwhile, or cannot be removed, is left alone."""
    pattern = re.compile(re.escape(f".{name}.") + r"(?:(\d+)-)?[A-Za-z0-9_]+\.tmp\Z")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        match = pattern.match(entry.name)
        if match is None:
            continue
        try:
            if match.group(1) is not None:
                if _process_alive(int(match.group(1))):
                    continue
            elif entry.stat().st_mtime > time.time() - 3600:
                continue
            os.unlink(entry.path)
        except OSError:
            continue


def _process_alive(pid: int) -> bool:
    """Whether process ``pid`` may still be writing (when in doubt: yes)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # another user's process, or a pid this system cannot ask about
    return True


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` by ``text`` (UTF-8) atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


class JournalWarning(UserWarning):
    """A journal line was skipped on reading (torn by a kill mid-write, or not JSON)."""


class Journal:
    """An append-only JSON-lines log beside a file (``rules.rdr`` -> ``rules.rdr.journal``)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    @classmethod
    def beside(cls, path: str | os.PathLike) -> "Journal":
        return cls(str(path) + ".journal")

    def append(self, entry: dict) -> None:
        """Append ``entry`` as one line and fsync it. When the journal does not end with a line
        break (its last line was torn by a kill), the entry starts on a new line."""
        line = json.dumps(entry, sort_keys=True, default=str) + "\n"
        with open(self.path, "a+b") as handle:
            if handle.seek(0, os.SEEK_END) > 0:
                handle.seek(-1, os.SEEK_END)
                if handle.read(1) != b"\n":
                    line = "\n" + line
            handle.write(line.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())

    def entries(self) -> Iterator[dict]:
        """The journal's entries in order. A line that is not a JSON object (torn by a kill
        mid-write) is skipped with a :class:`JournalWarning` naming its line number."""
        if not self.path.exists():
            return
        with open(self.path, encoding="utf-8", errors="replace") as handle:
            for number, raw in enumerate(handle, start=1):
                raw = raw.strip()
                if not raw:
                    continue
                try:
                    entry = json.loads(raw)
                except json.JSONDecodeError:
                    entry = None
                if not isinstance(entry, dict):
                    warnings.warn(f"{self.path}:{number}: skipped a journal line that is not a "
                                  "JSON object (torn by a kill mid-write?)", JournalWarning,
                                  stacklevel=2)
                    continue
                yield entry
