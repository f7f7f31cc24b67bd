"""Knowledge silences: the simulated trainer's "no advice here" (asked, and its knowledge needs
none), told apart from unavailability, logged beside the interactions without counting as
interactions, read back, and learnt by ``induce`` as the class ``none``."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given

import rdr_advice
from agents.factory import build_tabular_agent
from rdr_advice.advice import StateEncoder, States
from rdr_advice.advice_log import read_interactions
from rdr_advice.agent_names import resolve_agent
from rdr_advice.cli import main
from rdr_advice.induce import induce
from rdr_advice.users import (SOURCE_POLICY, KnowledgeOracle, Query, StateUser, UserProfile,
                              load_knowledge)

from .test_induce import PROPERTY, SCHEMA, configs, direct_fidelity, logs

MC = "rdr_advice/MountainCar-v0"
CAR = "rdr_advice/SelfDrivingCar-v0"
MC_SCHEMA = rdr_advice.loads("", env=MC).schema


def half_query(raw, covered):
    raw = np.asarray(raw, dtype=float)
    n = raw.shape[0]
    return Query(States.from_raw(raw, StateEncoder(MC_SCHEMA)), np.zeros(n, dtype=np.int64),
                 np.full(n, SOURCE_POLICY), np.asarray(covered), MC_SCHEMA.actions)


# -- the user ----------------------------------------------------------------------------

def test_a_user_declines_only_where_it_was_asked_and_knows_no_advice():
    # rows: inside the half user's knowledge, outside it, outside it but covered, outside it
    # but unavailable (u[:, 0] = 0.9 > availability 0.5)
    user = StateUser(KnowledgeOracle(load_knowledge("half")), UserProfile(1.0, 0.5))
    raw = [[-0.9, 0.01], [-0.2, 0.01], [-0.2, 0.01], [-0.2, 0.01]]
    u = np.zeros((4, 3))
    u[3, 0] = 0.9
    response = user.advise(half_query(raw, [False, False, True, False]), u)
    assert response.given.tolist() == [True, False, False, False]
    assert response.declined.tolist() == [False, True, False, False]


def test_declining_changes_no_answer_and_a_complete_oracle_never_declines():
    from .test_users_simulated import Always

    user = StateUser(KnowledgeOracle(load_knowledge("half")), UserProfile(0.7, 0.6))
    rng = np.random.default_rng(3)
    raw = np.column_stack([rng.uniform(-1.2, 0.6, 500), rng.uniform(-0.07, 0.07, 500)])
    u = rng.random((500, 3))
    response = user.advise(half_query(raw, rng.random(500) < 0.3), u)
    assert not (response.given & response.declined).any() and response.declined.any()
    assert user.for_block(u[None])(half_query(raw, np.zeros(500, bool)), 0).declined is not None
    everywhere = StateUser(Always(1), UserProfile(1.0, 1.0))
    assert not everywhere.advise(half_query(raw, np.zeros(500, bool)), u).declined.any()

    class Complete(Always):
        complete = True

    complete = StateUser(Complete(1), UserProfile(1.0, 1.0))
    assert complete.advise(half_query(raw, np.zeros(500, bool)), u).declined is None


# -- training ----------------------------------------------------------------------------

def _train(log: bool, name="state-avoid", env=CAR, episodes=12):
    agent = build_tabular_agent(env, resolve_agent(name), seed=4, runs=2, log_interactions=log)
    try:
        return agent.train(episodes)
    finally:
        agent.env.close()


@pytest.fixture(scope="module")
def logged():
    return _train(True)


def test_recording_silences_changes_no_training_result(logged):
    quiet = _train(False)
    for field in ("steps", "rewards", "interactions", "reuses", "q"):
        assert np.array_equal(getattr(logged, field), getattr(quiet, field), equal_nan=True)
    assert quiet.silence_log is None and logged.silence_log


def test_silences_are_not_interactions_and_the_count_of_interactions_is_unchanged(logged):
    assert len(logged.interaction_log) == int(logged.interactions.sum())
    assert all(r["advice"] is not None and "kind" not in r for r in logged.interaction_log)
    assert all(r["advice"] is None and r["kind"] == "declined" for r in logged.silence_log)


def test_a_silence_is_a_state_the_trainers_knowledge_has_no_advice_for_once_per_run_and_cell(
        logged):
    kb = load_knowledge("avoid", CAR)
    agent = build_tabular_agent(CAR, resolve_agent("state-avoid"), seed=4, runs=2)
    cells = set()
    for record in logged.silence_log:
        assert kb.classify(record["state"]).action is None
        cell = int(agent.discretizer(np.array([[record["state"][f] for f in
                                                 agent.schema.names]], dtype=float))[0])
        assert (record["run"], cell) not in cells
        cells.add((record["run"], cell))
    agent.env.close()


def test_a_trainer_whose_knowledge_covers_everything_has_no_silences():
    result = _train(True, "state-full", MC, episodes=2)
    assert result.silence_log == [] and result.interaction_log


# -- reading -----------------------------------------------------------------------------

def _jsonl(path: Path, records) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


ADVICE = {"run": 0, "state": {"position": -0.5, "velocity": 0.01}, "advice": "push_right"}
SILENCE = {"run": 1, "state": {"position": -0.2, "velocity": 0.01}, "advice": None,
           "kind": "declined"}


def test_read_interactions_reads_silences_from_their_file_and_from_a_merged_log(tmp_path):
    log = _jsonl(tmp_path / "interactions.jsonl", [ADVICE])
    silences = _jsonl(tmp_path / "silences.jsonl", [SILENCE, {**SILENCE, "run": 0}])
    read = read_interactions(log, MC_SCHEMA, silences=silences)
    assert len(read) == 1 and read.silences == (SILENCE["state"],) * 2
    assert read.silence_lines == (1, 2)
    with pytest.raises(rdr_advice.RuleError, match="no interactions of run"):
        read_interactions(log, MC_SCHEMA, silences=silences, runs=[1])
    assert len(read_interactions(log, MC_SCHEMA, silences=silences, runs=[0]).silences) == 1
    merged = read_interactions(_jsonl(tmp_path / "merged.jsonl", [SILENCE, ADVICE]), MC_SCHEMA)
    assert (len(merged), merged.silences, merged.silence_lines) == (1, (SILENCE["state"],), (1,))
    rows, actions = merged.training_rows()
    assert actions == ["push_right", None] and rows[1] == SILENCE["state"]
    assert merged.training_rows(silences=False) == ([ADVICE["state"]], ["push_right"])
    assert read_interactions(log, MC_SCHEMA).silences == ()  # an old log reads as before


@pytest.mark.parametrize("record, message, column", [
    ({**SILENCE, "kind": "advice"}, "expected a knowledge silence", 1),
    ({**SILENCE, "advice": "push_left"}, "a knowledge silence gives no advice", None),
    ({"run": 1, "advice": None, "kind": "declined"}, "the silence has no 'state'", 1),
    ({**SILENCE, "state": {"position": -0.2, "velocty": 0.0}}, "unknown feature 'velocty'",
     None),
], ids=["not a silence", "with advice", "no state", "misspelt feature"])
def test_a_bad_silence_is_an_error_at_its_place(tmp_path, record, message, column):
    log = _jsonl(tmp_path / "interactions.jsonl", [ADVICE])
    silences = _jsonl(tmp_path / "silences.jsonl", [SILENCE, record])
    with pytest.raises(rdr_advice.RuleError, match=re.escape(message)) as caught:
        read_interactions(log, MC_SCHEMA, silences=silences)
    assert (caught.value.path, caught.value.line) == (str(silences), 2)
    if column is not None:
        assert caught.value.column == column


# -- induce --------------------------------------------------------------------------------

def _car_log():
    """Advice of SC-AVOID on every state with an obstacle close, silences on open road."""
    schema = rdr_advice.loads("", env=CAR).schema
    kb = load_knowledge("avoid", CAR)
    rows, actions = [], []
    for bits in range(256):
        for speed in (1.0, 3.0):
            case = {f.name: bool(bits >> i & 1) for i, f in enumerate(schema.features[:8])}
            case["speed"] = speed
            rows.append(case)
            actions.append(kb.classify(case).action)
    return schema, kb, rows, actions


def test_silences_make_the_induced_file_silent_where_the_trainer_was():
    schema, kb, rows, actions = _car_log()
    result = induce(rows, actions, schema)
    assert all(result.kb.classify(r).action == a for r, a in zip(rows, actions))
    assert result.report.silences == actions.count(None) and result.report.silent == 1.0
    assert result.report.fidelity == 1.0
    assert result.report.space.total == rdr_advice.testing.coverage(kb).total
    (region,) = result.silent_regions
    assert region.action is None and region.accuracy == 1.0
    assert region.condition == ("not left_front_close and not right_front_close and not left "
                                "and not right")
    assert all(rule.action is not None for rule in result.kb.rules)
    advice = [(r, a) for r, a in zip(rows, actions) if a is not None]
    alone = induce([r for r, _ in advice], [a for _, a in advice], schema)
    assert alone.report.space.total == 1.0  # without them a rule stretches over open road
    assert alone.silent_regions == ()


def test_a_silence_counts_as_agreement_where_the_file_gives_no_advice_in_the_report():
    schema, _, rows, actions = _car_log()
    empty = rdr_advice.loads("", env=CAR)
    report = rdr_advice.induce.evaluate(empty, rows, actions)
    quiet = actions.count(None)
    assert report.fidelity == pytest.approx(quiet / len(rows)) and report.covered == 0.0
    assert math.isnan(report.fidelity_covered) and report.silent == 1.0
    assert "silent on 100.0% of the " in report.format()
    assert report.to_dict()["silences"] == quiet


@PROPERTY
@given(logs(structured=True) | logs(structured=False), configs)
def test_with_silences_every_rule_advises_and_the_report_counts_as_a_direct_count(log, config):
    rows, actions, weights = log
    actions = [None if i % 3 == 0 else a for i, a in enumerate(actions)]
    result = induce(rows, actions, SCHEMA, weights=weights, config=config)
    again = rdr_advice.loads(result.text, schema=SCHEMA)
    assert again == result.kb and again.cornerstone_errors() == []
    assert len(result.kb.rules) <= config.max_rules
    for rule in result.kb.rules:
        (case,) = rule.cases
        assert rule.action is not None and result.kb.classify(case).rule == rule.name
    fidelity, covered, _ = direct_fidelity(result.kb, rows, actions, weights)
    assert result.report.fidelity == pytest.approx(fidelity)
    assert result.report.covered == pytest.approx(covered)
    w = weights or [1.0] * len(rows)
    quiet = [i for i, a in enumerate(actions) if a is None]
    kept = sum(w[i] for i in quiet if result.kb.classify(rows[i]).action is None)
    assert result.report.silent == pytest.approx(kept / sum(w[i] for i in quiet))


# -- the commands, at a tiny budget ---------------------------------------------------------

@pytest.fixture(scope="module")
def car_training(tmp_path_factory):
    folder = tmp_path_factory.mktemp("car")
    assert main(["train", "--env", CAR, "--agent", "state-avoid", "--episodes", "8", "--seed",
                 "2", "--runs", "1", "--out", str(folder), "--no-progress"]) == 0
    return folder


def test_train_writes_the_silences_beside_the_interactions(car_training, capsys):
    interactions = (car_training / "interactions.jsonl").read_text().splitlines()
    silences = (car_training / "silences.jsonl").read_text().splitlines()
    assert interactions and silences
    assert all(json.loads(line)["kind"] == "declined" for line in silences)
    episodes = (car_training / "episodes.csv").read_text().splitlines()[1:]
    assert sum(int(row.split(",")[4]) for row in episodes) == len(interactions)


def test_induce_uses_the_silences_beside_the_log_unless_told_to_ignore_them(car_training,
                                                                            capsys):
    capsys.readouterr()
    log = str(car_training / "interactions.jsonl")
    out = str(car_training / "induced.rdr")
    assert main(["induce", log, "--env", CAR, "--out", out, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    n = len((car_training / "silences.jsonl").read_text().splitlines())
    assert report["silences"] == n and report["silent"] == 1.0
    assert report["silences_file"] == str(car_training / "silences.jsonl")
    assert report["rows"] == report["interactions"] + n
    assert main(["induce", log, "--env", CAR, "--out", out, "--ignore-silences"]) == 0
    printed = capsys.readouterr().out
    assert "silence" not in printed
    assert main(["induce", log, "--env", CAR, "--out", out, "--silences",
                 str(car_training / "silences.jsonl")]) == 0
    assert "silent where the trainer was" in capsys.readouterr().out
    assert main(["check", out]) == 0


def test_induce_with_a_missing_silences_file_is_an_error_at_the_file(car_training, capsys):
    capsys.readouterr()
    missing = str(car_training / "nope.jsonl")
    assert main(["induce", str(car_training / "interactions.jsonl"), "--env", CAR, "--out",
                 str(car_training / "x.rdr"), "--silences", missing]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{missing}: error: no such silences file") and "Traceback" not in err
