"""Reading a training's interaction log (``interactions.jsonl``) and its knowledge silences
(``silences.jsonl``) as rows for :mod:`.induce`.

``rdr-advice train --out DIR`` writes one JSON object per line and interaction (see
:meth:`agents.tabular.TrainingResult.write_jsonl`)::

    {"advice": "push_left", "episode": 0, "intended": "push_right", "run": 0,
     "source": "state", "state": {"position": -0.486, "velocity": 0.0}, "step": 0}

:func:`read_interactions` keeps ``state`` (a case of the schema) and ``advice`` (an action
name) of each line, with the line's number. Bad input is a :class:`~rdr_advice.RuleError` at
its place (``PATH:LINE:COL: error: ...``): a line that is not JSON (at the column the JSON
parser names), not UTF-8 or longer than :data:`MAX_LINE_BYTES`, a record without ``state`` or
``advice``, an unknown or missing feature or a value of the wrong type (at the feature's key,
with a suggestion for a misspelt name), an unknown action (at the value), evaluative advice (a
number: there is no action to learn); a log without any interaction is an error at the file
(``PATH: error: ...``). Ranges are not checked (values from an environment may lie a float32
rounding outside their feature's range). Blank lines are skipped.

States for coverage: :func:`read_states` keeps only the ``state`` of every record, of a state
log (``states.jsonl`` of ``train --out DIR --log-states N``, records ``"kind": "visited"``), an
interaction log (informative or evaluative) or a silences file alike, with the same positioned
errors, for ``rdr-advice coverage FILE --within LOG`` and the REPL's ``coverage LOG``.

Knowledge silences: ``train --out DIR`` also writes ``silences.jsonl``, the states where the
simulated trainer was there and asked and gave no advice because its knowledge needs none (the
first such state per run and Q-table cell; see ``TrainingResult.silence_log``)::

    {"advice": null, "episode": 0, "intended": "turn_left", "kind": "declined", "run": 0,
     "state": {"front": false, ...}, "step": 0}

They are not interactions: ``interactions.jsonl`` holds interactions only (its line count is
the number of interactions), and a silence is evidence that a state needs *no advice*, which
unavailability or a covered state is not. ``read_interactions(path, schema,
silences=SILENCES)`` reads them into :attr:`AdviceLog.silences` (a record of either file with
``"kind": "declined"`` is a silence, so a merged log reads the same); in the silences file every
record must be one (``"kind": "declined"``, ``"advice"`` null or absent).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import RuleError
from .schema import FeatureSchema
from .wording import counted

__all__ = ["AdviceLog", "read_interactions", "StateLog", "read_states", "MAX_LINE_BYTES",
           "SILENCE_KIND", "VISITED_KIND"]

#: the ``kind`` of a knowledge silence's record
SILENCE_KIND = "declined"

#: the ``kind`` of a state log's record (``train --log-states N`` writes ``states.jsonl``)
VISITED_KIND = "visited"

#: the longest line of a log that is read (a record is a few hundred bytes)
MAX_LINE_BYTES = 1 << 20


@dataclass(frozen=True)
class AdviceLog:
    """The rows of an interaction log: ``rows`` (cases), ``actions`` (advised action names)
    and ``lines`` (the 1-based line of each row), from the file ``path``; ``silences``: the
    cases of the knowledge silences read with it (``silence_lines`` their lines, in the
    silences file or in ``path``). ``len()`` counts the interactions only."""

    path: str
    rows: tuple[dict, ...]
    actions: tuple[str, ...]
    lines: tuple[int, ...]
    silences: tuple[dict, ...] = ()
    silence_lines: tuple[int, ...] = ()

    def __len__(self) -> int:
        return len(self.rows)

    def training_rows(self, *, silences: bool = True) -> tuple[list[dict], list[str | None]]:
        """``(rows, actions)`` for :func:`rdr_advice.induce.induce`: the interactions, then
        (``silences=True``) the silences with the action ``None`` (no advice)."""
        rows, actions = list(self.rows), list(self.actions)
        if silences:
            rows += self.silences
            actions += [None] * len(self.silences)
        return rows, actions


def read_interactions(path: str | os.PathLike, schema: FeatureSchema, *,
                      runs: Iterable[int] | None = None,
                      silences: str | os.PathLike | None = None) -> AdviceLog:
    """The informative advice logged in ``path`` (see the module docstring), over ``schema``.

    ``runs`` keeps only the records of those runs (``None``: all). ``silences``: a
    ``silences.jsonl`` whose knowledge silences are read too (``None``: only those in
    ``path``, if any). Raises :class:`RuleError` at the place of bad input and
    :class:`OSError` when a file cannot be read.
    """
    name = os.fspath(path)
    wanted = None if runs is None else {int(r) for r in runs}
    rows, actions, lines, quiet, quiet_lines = [], [], [], [], []
    for number, record, text in _records(name, wanted):
        if record.get("kind") == SILENCE_KIND:
            quiet.append(_silence(record, text, schema, name, number))
            quiet_lines.append(number)
            continue
        case, action = _row(record, text, schema, name, number)
        rows.append(case)
        actions.append(action)
        lines.append(number)
    if silences is not None:
        other = os.fspath(silences)
        for number, record, text in _records(other, wanted):
            if record.get("kind") != SILENCE_KIND:
                raise RuleError(f"expected a knowledge silence (\"kind\": \"{SILENCE_KIND}\"), "
                                f"got kind {record.get('kind')!r}; is this the silences.jsonl "
                                "of rdr-advice train --out?", path=other, line=number, column=1,
                                source_line=text.rstrip("\r\n"))
            quiet.append(_silence(record, text, schema, other, number))
            quiet_lines.append(number)
    if not rows:
        which = _of_runs(wanted)
        raise RuleError(f"no interactions{which} in the log: nothing to learn rules from (train "
                        "with an assisted agent and --out, and keep the interaction log)",
                        path=name)
    return AdviceLog(name, tuple(rows), tuple(actions), tuple(lines), tuple(quiet),
                     tuple(quiet_lines))


@dataclass(frozen=True)
class StateLog:
    """The states of a log (``states.jsonl``, ``interactions.jsonl`` or ``silences.jsonl`` of
    ``train --out``): ``rows`` (cases, in file order) and ``lines`` (the 1-based line of
    each), from ``path``; ``visited``, ``asked`` and ``declined`` count the records of each
    kind (a state log's visited states, interactions, knowledge silences)."""

    path: str
    rows: tuple[dict, ...]
    lines: tuple[int, ...]
    visited: int = 0
    asked: int = 0
    declined: int = 0

    def __len__(self) -> int:
        return len(self.rows)

    def describe(self) -> str:
        """What the states are: ``412 visited states`` (a state log), ``37 states the user was
        asked about`` (an interaction log), or the counts of a mixed log."""
        parts = []
        if self.visited:
            parts.append(counted(self.visited, "visited state"))
        if self.asked:
            parts.append(f"{counted(self.asked, 'state')} the user was asked about")
        if self.declined:
            parts.append(f"{counted(self.declined, 'state')} where the user declined to advise")
        return ", ".join(parts)


def read_states(path: str | os.PathLike, schema: FeatureSchema, *,
                runs: Iterable[int] | None = None) -> StateLog:
    """The states of every record of the log at ``path``, over ``schema``: a state log's
    (``"kind": "visited"``), an interaction's (its advice is not read, so evaluative logs
    serve too) and a knowledge silence's. ``runs`` keeps only those runs' records.

    Errors are :class:`RuleError` at their place, as for :func:`read_interactions` (a line that
    is not a JSON object, a record without ``state``, an unknown or missing feature, a value of
    the wrong type); a log without any state is an error at the file. :class:`OSError` when the
    file cannot be read.
    """
    name = os.fspath(path)
    wanted = None if runs is None else {int(r) for r in runs}
    rows, lines = [], []
    kinds = {VISITED_KIND: 0, SILENCE_KIND: 0, None: 0}
    for number, record, text in _records(name, wanted):
        error = _error(text, name, number)
        if "state" not in record:
            raise error("the record has no 'state' (expected the records that train --out "
                        "writes to states.jsonl or interactions.jsonl)", 1)
        rows.append(_state(record["state"], text, schema, error))
        lines.append(number)
        kind = record.get("kind")
        kinds[kind if kind in kinds else None] += 1
    if not rows:
        which = _of_runs(wanted)
        raise RuleError(f"no states{which} in the log: nothing to measure coverage over (train "
                        "with --out DIR --log-states N writes DIR/states.jsonl)", path=name)
    return StateLog(name, tuple(rows), tuple(lines), visited=kinds[VISITED_KIND],
                    asked=kinds[None], declined=kinds[SILENCE_KIND])


def _records(name: str, wanted: set | None):
    """``(line number, record, text)`` of each non-blank line of the run(s) ``wanted``."""
    with open(name, "rb") as handle:
        for number, raw in enumerate(_lines(handle, name), start=1):
            text = _decode(raw, name, number)
            if not text.strip():
                continue
            record = _record(text, name, number)
            if wanted is not None and record.get("run") not in wanted:
                continue
            yield number, record, text


def _lines(handle, name: str):
    number = 0
    while True:
        raw = handle.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        number += 1
        if len(raw) > MAX_LINE_BYTES and not raw.endswith(b"\n"):
            raise RuleError(f"line longer than the limit of {MAX_LINE_BYTES:,} bytes; is this "
                            "an interaction log?", path=name, line=number,
                            column=MAX_LINE_BYTES + 1)
        yield raw


def _decode(raw: bytes, name: str, number: int) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        column = len(raw[:err.start].decode("utf-8", errors="replace")) + 1
        raise RuleError(f"the line is not UTF-8 text ({err.reason} at byte {err.start})",
                        path=name, line=number, column=column) from None


def _record(text: str, name: str, number: int) -> dict:
    line = text.rstrip("\r\n")
    try:
        record = json.loads(line)
    except json.JSONDecodeError as err:
        raise RuleError(f"not a JSON object: {err.msg}", path=name, line=number,
                        column=err.pos + 1, source_line=line) from None
    except RecursionError:
        raise RuleError("not a JSON object: nested too deeply", path=name, line=number,
                        column=1) from None
    if not isinstance(record, dict):
        raise RuleError(f"expected a JSON object (one interaction), got {type(record).__name__}",
                        path=name, line=number, column=1, source_line=text.rstrip("\r\n"))
    return record


def _column(text: str, key: str, after: int = 0) -> int:
    """The 1-based column of ``"key"`` in the line (1 when it is not found as such)."""
    at = text.find(json.dumps(key), after)
    return at + 1 if at >= 0 else 1


def _error(text: str, name: str, number: int):
    line = text.rstrip("\r\n")

    def error(message: str, column: int, suggestion: str | None = None) -> RuleError:
        return RuleError(message, path=name, line=number, column=column, source_line=line,
                         suggestion=suggestion)

    return error


def _silence(record: dict, text: str, schema: FeatureSchema, name: str, number: int) -> dict:
    """The case of a knowledge silence's record."""
    error = _error(text, name, number)
    if "state" not in record:
        raise error("the silence has no 'state' (expected the records that train --out "
                    "writes to silences.jsonl)", 1)
    if record.get("advice") is not None:
        raise error(f"a knowledge silence gives no advice ('advice' null), got "
                    f"{record['advice']!r}", _column(text, "advice"))
    return _state(record["state"], text, schema, error)


def _state(state, text: str, schema: FeatureSchema, error) -> dict:
    """The record's ``state`` checked as a case of ``schema``."""
    state_at = _column(text, "state")
    if not isinstance(state, dict):
        raise error(f"'state' must be an object of feature values, got "
                    f"{type(state).__name__}", state_at)
    for key in state:
        if key not in schema:
            try:
                schema.feature(key)
            except RuleError as err:
                raise error(err.message, _column(text, key, state_at), err.suggestion) from None
    try:
        return schema.check(state, strict_range=False)
    except RuleError as err:
        missing = [f for f in schema.names if f not in state]
        where = state_at if missing else next(
            (_column(text, f, state_at) for f in schema.names if f"{f!r}" in err.message),
            state_at)
        raise error(err.message, where, err.suggestion) from None


def _row(record: dict, text: str, schema: FeatureSchema, name: str, number: int):
    error = _error(text, name, number)
    for key in ("state", "advice"):
        if key not in record:
            raise error(f"the interaction has no {key!r} (expected the records that train "
                        "--out writes to interactions.jsonl)", 1)
    state, advice = record["state"], record["advice"]
    if not isinstance(state, dict):
        raise error(f"'state' must be an object of feature values, got "
                    f"{type(state).__name__}", _column(text, "state"))
    if isinstance(advice, (int, float)) and not isinstance(advice, bool):
        raise error("this is evaluative advice (a judgement, not an action); rules can be "
                    "induced from informative advice only", _column(text, "advice"))
    if not isinstance(advice, str):
        raise error(f"'advice' must be an action name, got {advice!r}", _column(text, "advice"))
    case = _state(state, text, schema, error)
    if advice not in schema.actions:
        try:
            schema.action_index(advice)
        except RuleError as err:
            at = text.find(json.dumps(advice), _column(text, "advice"))
            raise error(err.message, at + 1 if at >= 0 else 1, err.suggestion) from None
    return case, advice


def _of_runs(wanted) -> str:
    """`` of run 2`` / `` of runs 0, 3`` for the runs a reader kept (``""``: every run)."""
    if wanted is None:
        return ""
    runs = sorted(wanted)
    return f" of {'run' if len(runs) == 1 else 'runs'} {', '.join(map(str, runs))}"
