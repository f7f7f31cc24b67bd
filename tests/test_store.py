"""Durable files (rdr_advice.store): atomic writes and the journal, after kills and torn lines."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from rdr_advice.store import Journal, JournalWarning, atomic_write_text


def dead_pid() -> int:
    """The id of a process that has ended."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_killed_writes_temporary_file_is_removed_by_the_next_write_of_the_same_target(
        tmp_path):
    target = tmp_path / "kb.rdr"
    target.write_text("old")
    stale = tmp_path / f".kb.rdr.{dead_pid()}-abc123_x.tmp"
    stale.write_text("half")
    other = tmp_path / f".other.rdr.{dead_pid()}-abc123_x.tmp"  # another target's: kept
    other.write_text("half")
    live = tmp_path / f".kb.rdr.{os.getpid()}-abc123_x.tmp"  # a writer still running: kept
    live.write_text("half")
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["kb.rdr", other.name,
                                                                  live.name])


def test_an_old_pidless_temporary_file_is_removed_and_a_fresh_one_kept(tmp_path):
    target = tmp_path / "kb.rdr"
    old = tmp_path / ".kb.rdr.k2j4h_9x.tmp"
    old.write_text("half")
    os.utime(old, (0, 0))
    fresh = tmp_path / ".kb.rdr.q8w7e6r5.tmp"
    fresh.write_text("half")
    atomic_write_text(target, "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["kb.rdr", fresh.name])


def test_a_write_into_a_missing_folder_names_the_target_not_a_temporary_file(tmp_path):
    target = tmp_path / "missing" / "x.rdr"
    with pytest.raises(FileNotFoundError) as caught:
        atomic_write_text(target, "text")
    assert caught.value.filename == str(target)
    assert ".tmp" not in str(caught.value)


def test_an_entry_after_a_torn_line_starts_on_a_fresh_line(tmp_path):
    journal = Journal(tmp_path / "kb.rdr.journal")
    journal.append({"op": "add", "rule": "r1"})
    with open(journal.path, "a", encoding="utf-8") as handle:
        handle.write('{"op": "add", "ru')  # a kill mid-write
    journal.append({"op": "add", "rule": "r3"})
    with pytest.warns(JournalWarning, match=r"kb.rdr.journal:2: skipped a journal line"):
        entries = list(journal.entries())
    assert [e["rule"] for e in entries] == ["r1", "r3"]


def test_a_line_that_is_not_an_object_is_skipped_with_a_warning(tmp_path):
    path = tmp_path / "kb.rdr.journal"
    path.write_text(json.dumps({"op": "save"}) + "\n[1, 2]\n\n")
    with pytest.warns(JournalWarning, match=":2: "):
        assert list(Journal(path).entries()) == [{"op": "save"}]
