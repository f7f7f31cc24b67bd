"""Coverage where the agent goes (issue 15): coverage_of over given states, the bounded sample
of visited states, the state log of `train --log-states N`, and `coverage FILE --within LOG`."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice.advice_log import read_states
from rdr_advice.cli import main
from rdr_advice.errors import ConfigError, RuleError
from rdr_advice.testing import coverage_of
from rdr_advice.visited import VisitedStates

from .kb_examples import VALLEY
from .strategies import cases, kb_texts

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")
MC = "rdr_advice/MountainCar-v0"
MC_HALF = os.path.join(os.path.dirname(__file__), os.pardir, "envs", "knowledge", "mc-half.rdr")

# -- coverage_of -------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=40))
def test_shares_over_states_sum_to_one_and_equal_a_direct_count_with_classify(text, states):
    kb = rdr_advice.loads(text)
    cov = coverage_of(kb, states)
    assert cov.method == "states" and cov.samples == len(states)
    assert sum(cov.per_action.values()) + cov.uncovered == pytest.approx(1.0)
    assert sum(cov.per_rule.values()) + cov.root == pytest.approx(1.0)
    assert cov.total == pytest.approx(1.0 - cov.uncovered)
    conclusions = [kb.classify(s) for s in states]
    for rule in kb.rules:
        count = sum(c.rule == rule.name for c in conclusions)
        assert cov.per_rule[rule.name] == pytest.approx(count / len(states))
    for action in kb.schema.actions:
        count = sum(c.action == action for c in conclusions)
        assert cov.per_action[action] == pytest.approx(count / len(states))
    assert cov.root == pytest.approx(sum(c.rule is None for c in conclusions) / len(states))
    assert cov.uncovered == pytest.approx(sum(c.action is None for c in conclusions) / len(states))


@settings(max_examples=30, deadline=None)
@given(kb_texts(), st.lists(st.tuples(cases(), st.integers(0, 4)), min_size=1, max_size=20)
       .filter(lambda pairs: any(w for _, w in pairs)))
def test_whole_weights_count_as_that_many_copies_of_a_state(text, pairs):
    kb = rdr_advice.loads(text)
    weighted = coverage_of(kb, [s for s, _ in pairs], weights=[w for _, w in pairs])
    copied = coverage_of(kb, [s for s, w in pairs for _ in range(w)])
    for name, share in copied.per_rule.items():
        assert weighted.per_rule[name] == pytest.approx(share)
    assert weighted.uncovered == pytest.approx(copied.uncovered)


def test_columns_and_cases_give_the_same_shares():
    kb = rdr_advice.loads(VALLEY)
    states = [dict(position=p, velocity=v, blocked=b, speed=2.0, mode=m)
              for p in (-1.0, -0.6, 0.0, 0.4) for v in (-0.02, 0.0, 0.03)
              for b in (False, True) for m in ("cruise", "park")]
    columns = {name: np.array([s[name] for s in states]) for name in kb.schema.names}
    assert coverage_of(kb, columns) == coverage_of(kb, states)


@pytest.mark.parametrize("states, weights, error, message", [
    ([], None, ConfigError, "no states to measure coverage over"),
    ([{"position": 0.0}], None, RuleError, "state 0 lacks feature 'velocity', which rule "
                                           "conditions read"),
    (["position=0"], None, ConfigError, "state 0 is not a mapping of feature values, got str"),
    ("position", None, ConfigError, "states are cases (mappings of feature values) or columns"),
    ([{"position": 0.0, "velocity": 0.0}], [1.0, 2.0], ConfigError,
     "weights must hold one number per state (1), got shape (2,)"),
    ([{"position": 0.0, "velocity": 0.0}], [0.0], ConfigError,
     "weights must be finite, non-negative and not all zero"),
], ids=["no states", "missing feature", "not a mapping", "a string", "weights shape",
        "zero weights"])
def test_bad_states_or_weights_are_refused_with_what_was_got(states, weights, error, message):
    kb = rdr_advice.load(MC_HALF)
    with pytest.raises(error, match=re.escape(message)):
        coverage_of(kb, states, weights=weights)


# -- the bounded, strided sample of visited states ---------------------------------------------


@given(st.integers(2, 40), st.integers(0, 500))
def test_the_visited_sample_keeps_every_stride_th_visit_and_never_more_than_its_limit(limit, n):
    visited = VisitedStates(limit)
    for t in range(n):
        if visited.due():
            visited.keep({"t": t})
    kept = [s["t"] for s in visited.states]
    assert len(kept) <= limit and visited.seen == n
    assert kept == list(range(0, n, visited.stride))
    if n > limit:
        assert len(kept) > limit // 2


def test_keep_without_a_due_visit_is_refused():
    visited = VisitedStates(4)
    with pytest.raises(ConfigError, match=re.escape("keep() follows a due() that returned True")):
        visited.keep({"t": 0})
    assert visited.due() and visited.describe() == "0 of the 1 state visited so far (every state)"


# -- reading logs ----------------------------------------------------------------------------


def write(tmp_path, text, name="log.jsonl"):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


GOOD = '{"run": 0, "state": {"position": -0.5, "velocity": 0.01}, "kind": "visited"}\n'


@pytest.mark.parametrize("text, where, message", [
    ('{"run": 0, "state": {"position": -0.5, "velocty": 0.0}}\n', ":1:40:",
     "unknown feature 'velocty'; did you mean 'velocity'?"),
    (GOOD + '{"run": 0, "state": {"position": -0.5}\n', ":2:39:",
     "not a JSON object: Expecting ',' delimiter"),
    (GOOD + '[1, 2]\n', ":2:1:", "expected a JSON object (one interaction), got list"),
    ('{"run": 0, "advice": "push_left"}\n', ":1:1:", "the record has no 'state'"),
    ('{"run": 0, "state": {"position": "left", "velocity": 0.0}}\n', ":1:22:",
     "feature 'position' is a float"),
    ('{"state": {"position": -0.5}}\n', ":1:2:", "case is missing feature 'velocity'"),
    (b'{"state": {"position": -0.5, "velocity": 0.0, "\xff": 1}}\n', ":1:", "not UTF-8 text"),
    ("\n\n", ":", "no states in the log: nothing to measure coverage over"),
], ids=["misspelt feature", "not JSON", "not an object", "no state", "wrong type",
        "missing feature", "not UTF-8", "empty"])
def test_a_bad_log_is_an_error_at_its_place(tmp_path, text, where, message):
    path = write(tmp_path, text)
    kb = rdr_advice.load(MC_HALF)
    with pytest.raises(RuleError) as caught:
        read_states(path, kb.schema)
    shown = str(caught.value)
    assert shown.startswith(f"{path}{where}") and " error: " in shown
    assert message in shown


def test_every_kind_of_log_record_gives_its_state(tmp_path):
    path = write(tmp_path, GOOD
                 + '{"run": 1, "state": {"position": 0.1, "velocity": 0.0}, "advice": 1.0}\n'
                 + '{"run": 1, "state": {"position": 0.2, "velocity": 0.0}, "advice": null, '
                   '"kind": "declined"}\n')
    kb = rdr_advice.load(MC_HALF)
    log = read_states(path, kb.schema)
    assert [s["position"] for s in log.rows] == [-0.5, 0.1, 0.2] and log.lines == (1, 2, 3)
    assert (log.visited, log.asked, log.declined) == (1, 1, 1)
    assert log.describe() == ("1 visited state, 1 state the user was asked about, 1 state "
                              "where the user declined to advise")
    assert len(read_states(path, kb.schema, runs=[1])) == 2


# -- the state log of training and `coverage --within` ------------------------------------------


def train(out, *extra, episodes=2):
    assert main(["train", "--env", MC, "--agent", "rule-half", "--episodes", str(episodes),
                 "--seed", "3", "--out", str(out), "--no-progress", *extra]) == 0


def test_the_state_log_changes_no_training_result_and_holds_every_nth_visited_state(tmp_path,
                                                                                     capsys):
    train(tmp_path / "plain")
    train(tmp_path / "logged", "--log-states", "7")
    for name in ("episodes.csv", "interactions.jsonl", "silences.jsonl"):
        assert (tmp_path / "plain" / name).read_bytes() == (tmp_path / "logged" / name).read_bytes()
    assert not (tmp_path / "plain" / "states.jsonl").exists()
    records = [json.loads(line) for line in
               (tmp_path / "logged" / "states.jsonl").read_text().splitlines()]
    lengths = [int(row.split(",")[2]) for row in
               (tmp_path / "logged" / "episodes.csv").read_text().splitlines()[1:]]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    steps = [int(starts[r["episode"]]) + r["step"] for r in records]
    assert steps == list(range(0, sum(lengths), 7))
    assert {r["kind"] for r in records} == {"visited"}
    assert json.loads((tmp_path / "logged" / "config.json").read_text())["log_states"] == 7


def test_coverage_within_a_state_log_end_to_end(tmp_path, capsys):
    out = tmp_path / "out"
    train(out, "--log-states", "10")
    capsys.readouterr()
    log = out / "states.jsonl"
    assert main(["coverage", MC_HALF, "--within", str(log), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    kb = rdr_advice.load(MC_HALF)
    states = [json.loads(line)["state"] for line in log.read_text().splitlines()]
    expected = coverage_of(kb, states)
    assert data["method"] == "states" and data["states"] == data["visited"] == len(states)
    assert data["per_rule"] == dict(expected.per_rule) and data["total"] == expected.total
    assert data["log"] == str(log) and data["unreached"] == []
    assert main(["coverage", MC_HALF, "--within", str(log)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == (f"{MC_HALF}: coverage over {len(states)} visited states in {log} of "
                        "knowledge base 'mc-half': 3 rules, 2 features, 3 actions")
    assert "uncovered (no advice)  " in "\n".join(lines)
    assert main(["coverage", MC_HALF, "--within", str(out / "interactions.jsonl")]) == 0
    assert "states the user was asked about in" in capsys.readouterr().out


def test_coverage_within_a_bad_log_exits_2_with_the_place_and_no_traceback(tmp_path):
    path = write(tmp_path, GOOD + '{"run": 0, "state": {"position": -0.5, "velocty": 0.0}}\n')
    done = subprocess.run([CLI, "coverage", MC_HALF, "--within", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith(f"{path}:2:40: error: unknown feature 'velocty'; did you "
                                  "mean 'velocity'?")
    assert "Traceback" not in done.stderr and done.stdout == ""


@pytest.mark.parametrize("args, message", [
    (["train", "--env", MC, "--agent", "uql", "--episodes", "1", "--log-states", "5"],
     "--log-states N writes DIR/states.jsonl: it needs --out DIR"),
    (["train", "--env", MC, "--agent", "uql", "--episodes", "1", "--log-states", "0",
      "--out", "x"], "--log-states must be a positive integer, got 0"),
    (["coverage", MC_HALF, "--within", "log.jsonl", "--samples", "10"],
     "--within LOG measures the log's states; --samples draws uniform states instead"),
    (["coverage", MC_HALF, "--runs", "1"], "--runs selects the records of a log"),
], ids=["log-states without out", "log-states zero", "within and samples", "runs alone"])
def test_bad_options_exit_2_with_the_fix(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert message in capsys.readouterr().err
