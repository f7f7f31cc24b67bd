"""An experiment's output folder: one experiment, one process at a time.

A folder (``--out``) holds one experiment, described by its manifest ``experiment.json``
(experiment, environment, configuration, episodes, seed, greedy period and, for a grid file,
the fingerprint of its environment, PPR and shared rule file): a later run into the folder must
have the same settings, or it is refused (:func:`check_manifest`); a manifest that is
not a JSON object is refused as damaged.

While an experiment runs, its process holds an exclusive lock on the folder's lock file
``.lock`` (``fcntl.flock``, taken without waiting, the holder's process id written in the file):
a second process into the same folder is refused at once with ``OUT: error: the experiment
folder is in use by process PID`` instead of training the same runs again and mixing its
results with the first's. The kernel drops the lock when its process ends, even when it is
killed, so a killed experiment never leaves its folder locked; the file itself stays (removing
a lock file while another process waits on it would let two processes hold "the" lock). The
lock is re-entrant within a process (:func:`hold` inside :func:`hold` of the same folder is a
no-op), so :func:`~rdr_advice.experiments.reproduce` can hold it across training and writing
the outputs. On a platform without ``fcntl`` (Windows) no lock is taken.
"""

from __future__ import annotations

import errno
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import PathError
from ..store import atomic_write_text

__all__ = ["LOCK_NAME", "MANIFEST_NAME", "hold", "check_manifest"]

#: the lock file in an experiment folder
LOCK_NAME = ".lock"
#: the manifest of an experiment folder
MANIFEST_NAME = "experiment.json"
#: the fields of a manifest that must agree for a run to resume a folder (``grid``: a grid
#: file's fingerprint of its environment, PPR and shared rule file; ``None`` for the paper's)
_RESUMABLE = ("experiment", "config", "episodes", "seed", "greedy_every", "grid")

#: folders this process holds (real path -> depth of nested holds)
_held: dict[str, int] = {}


@contextmanager
def hold(out: str | os.PathLike) -> Iterator[Path]:
    """Create ``out`` if needed and hold its lock until the block ends.

    Raises :class:`~rdr_advice.errors.PathError` naming the folder and the holder's process id
    when another process holds it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = os.path.realpath(out)
    if key in _held:
        _held[key] += 1
        try:
            yield out
        finally:
            _held[key] -= 1
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock on this platform: no lock
        yield out
        return
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise PathError(out, f"the experiment folder is in use by {_holder(fd)}; wait "
                                "for it to finish, or choose another --out") from None
            raise PathError(out, f"cannot lock the experiment folder ({err.strerror or err})"
                            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        _held[key] = 1
        try:
            yield out
        finally:
            del _held[key]
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def _holder(fd: int) -> str:
    """``process PID`` from a held lock file (``another process`` before its holder wrote)."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return f"process {text}" if text.isdigit() else "another process"


def check_manifest(out: Path, manifest: dict) -> None:
    """An output folder holds one experiment: refuse to mix settings that change results, then
    write ``manifest`` (atomically) as the folder's ``experiment.json``."""
    path = Path(out) / MANIFEST_NAME
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:  # bad JSON or UTF-8
            old = None
        if not isinstance(old, dict):
            raise PathError(path, "damaged manifest (not a JSON object); remove it or choose "
                            "another --out")
        old.setdefault("config", "ours")  # folders written before configurations: the old default
        old.setdefault("greedy_every", None)
        old.setdefault("grid", None)
        for field_name in _RESUMABLE:
            if old.get(field_name) != manifest[field_name]:
                raise PathError(
                    out, f"holds experiment {old.get('experiment')!r} with {field_name} = "
                    f"{old.get(field_name)!r}, not {manifest[field_name]!r}; resume with the same "
                    "settings or choose another --out")
    atomic_write_text(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
