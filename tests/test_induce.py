"""Rules induced from advice (rdr_advice.induce): properties through the public API, the
reading of interaction logs and the method's simplifications."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice.advice_log import read_interactions
from rdr_advice.induce import InduceConfig, evaluate, induce, review_order
from rdr_advice.testing import states

ROOT = Path(__file__).resolve().parents[1]

SCHEMA = rdr_advice.FeatureSchema(
    features=(
        rdr_advice.Feature("position", "float", -1.2, 0.6),
        rdr_advice.Feature("velocity", "float", -0.07, 0.07),
        rdr_advice.Feature("blocked", "bool"),
        rdr_advice.Feature("speed", "float", 1.0, 5.0, step=0.5),
        rdr_advice.Feature("mode", "enum", values=("cruise", "park", "reverse")),
        rdr_advice.Feature("n", "int", 0, 10),
    ),
    actions=("push_left", "do_nothing", "push_right"),
)
ACTIONS = SCHEMA.actions


def hidden_policy(case: dict) -> str:
    """A policy with structure of every kind: an enum test, a Boolean, thresholds."""
    if case["mode"] == "park":
        return "do_nothing"
    if case["blocked"] and case["speed"] > 2.5:
        return "push_left"
    return "push_right" if case["velocity"] > 0 else "push_left"


@st.composite
def logs(draw, *, structured: bool):
    """(rows, actions, weights): rows drawn from the schema's states, actions from the hidden
    policy (with some noise) or at random, weights positive or None."""
    rows = draw(st.lists(states(SCHEMA), min_size=1, max_size=40))
    if structured:
        actions = [hidden_policy(r) for r in rows]
        flips = draw(st.lists(st.integers(0, len(rows) - 1), max_size=3))
        for i in flips:
            actions[i] = draw(st.sampled_from(ACTIONS))
    else:
        actions = draw(st.lists(st.sampled_from(ACTIONS), min_size=len(rows),
                                max_size=len(rows)))
    weights = draw(st.none() | st.lists(st.floats(0.1, 5.0), min_size=len(rows),
                                        max_size=len(rows)))
    return rows, actions, weights


configs = st.builds(InduceConfig, max_rules=st.integers(1, 6),
                    min_share=st.sampled_from([0.0, 0.01, 0.05, 0.2]),
                    seed=st.integers(0, 3))

PROPERTY = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def direct_fidelity(kb, rows, actions, weights):
    """Fidelity counted row by row, the obvious way."""
    w = [1.0] * len(rows) if weights is None else list(weights)
    agree = covered = covered_agree = 0.0
    for row, action, weight in zip(rows, actions, w):
        given = kb.classify(row).action
        if given is not None:
            covered += weight
            if given == action:
                covered_agree += weight
        if given == action:
            agree += weight
    total = sum(w)
    return agree / total, covered / total, (covered_agree / covered if covered else math.nan)


@PROPERTY
@given(logs(structured=True) | logs(structured=False), configs)
def test_every_induced_rule_has_a_cornerstone_from_the_log_that_it_concludes(log, config):
    rows, actions, weights = log
    result = induce(rows, actions, SCHEMA, weights=weights, config=config)
    pairs = {(json.dumps(r, sort_keys=True), a) for r, a in zip(rows, actions)}
    for rule in result.kb.rules:
        (case,) = rule.cases
        assert rule.condition.holds(case)
        conclusion = result.kb.classify(case)
        assert (conclusion.rule, conclusion.action) == (rule.name, rule.action)
        assert (json.dumps(dict(case), sort_keys=True), rule.action) in pairs  # a real row


@PROPERTY
@given(logs(structured=True) | logs(structured=False), configs)
def test_the_induced_file_reloads_to_itself_and_respects_the_size_options(log, config):
    rows, actions, weights = log
    result = induce(rows, actions, SCHEMA, weights=weights, config=config)
    again = rdr_advice.loads(result.text, schema=SCHEMA)
    assert again == result.kb and again.cornerstone_errors() == [] and again.warnings == []
    assert len(result.kb.rules) <= config.max_rules
    total = sum(weights) if weights is not None else len(rows)
    for stats in result.report.rules:
        assert stats.explained * result.report.weight >= config.min_share * total - 1e-9
        assert stats.explained > 0
    for rule in result.kb.rules:  # thresholds of grid features lie on the grid
        for literal in rule.condition.literals():
            feature = SCHEMA.feature(literal.feature)
            if feature.kind in ("int", "float") and feature.is_discrete:
                assert feature.off_grid(literal.value) == ""


@PROPERTY
@given(logs(structured=True) | logs(structured=False), configs)
def test_the_report_counts_fidelity_and_coverage_as_a_direct_count_does(log, config):
    rows, actions, weights = log
    result = induce(rows, actions, SCHEMA, weights=weights, config=config)
    fidelity, covered, fidelity_covered = direct_fidelity(result.kb, rows, actions, weights)
    report = result.report
    assert report.rows == len(rows)
    assert report.fidelity == pytest.approx(fidelity)
    assert report.covered == pytest.approx(covered)
    if math.isnan(fidelity_covered):
        assert math.isnan(report.fidelity_covered)
    else:
        assert report.fidelity_covered == pytest.approx(fidelity_covered)
    assert report.space.total == rdr_advice.testing.coverage(result.kb).total
    for stats, rule in zip(report.rules, result.kb.rules):
        mine = [i for i, r in enumerate(rows) if result.kb.classify(r).rule == rule.name]
        assert stats.support == len(mine) == rule.meta["support"]
        w = weights or [1.0] * len(rows)
        right = sum(w[i] for i in mine if actions[i] == rule.action)
        assert stats.accuracy == pytest.approx(right / sum(w[i] for i in mine))
        assert rule.meta["accuracy"] == pytest.approx(stats.accuracy, abs=1e-4)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(logs(structured=True), st.integers(0, 2**16))
def test_the_same_log_and_seed_give_the_same_file(log, seed):
    rows, actions, weights = log
    config = InduceConfig(seed=seed)
    first = induce(rows, actions, SCHEMA, weights=weights, config=config).text
    assert induce(list(rows), list(actions), SCHEMA, weights=weights, config=config).text == first


def test_a_velocity_log_becomes_the_two_rules_of_mc_full():
    rng = np.random.default_rng(5)
    schema = rdr_advice.loads("", env="rdr_advice/MountainCar-v0").schema
    rows = [{"position": float(p), "velocity": float(v)}
            for p, v in zip(rng.uniform(-1.2, 0.6, 300), rng.uniform(-0.07, 0.07, 300))]
    rows.append({"position": -0.5, "velocity": 0.0})
    actions = ["push_right" if r["velocity"] > 0 else "push_left" for r in rows]
    result = induce(rows, actions, schema)
    headers = sorted(r.header() for r in result.kb.rules)
    assert headers == ["rule induced_push_left: if velocity <= 0.0 then push_left",
                       "rule induced_push_right: if velocity > 0.0 then push_right"]
    assert result.report.fidelity == 1.0 and result.report.space.total == 1.0
    reference = rdr_advice.load(ROOT / "envs" / "knowledge" / "mc-full.rdr")
    for row in rows:
        assert result.kb.classify(row).action == reference.classify(row).action


def test_enum_boolean_and_grid_tests_come_out_simplified():
    rng = np.random.default_rng(0)
    rows = [{"position": float(rng.uniform(-1.2, 0.6)), "velocity": float(rng.uniform(-0.07, 0.07)),
             "blocked": bool(rng.integers(2)), "speed": float(1.0 + 0.5 * rng.integers(9)),
             "mode": str(rng.choice(["cruise", "park", "reverse"])), "n": int(rng.integers(11))}
            for _ in range(600)]
    result = induce(rows, [hidden_policy(r) for r in rows], SCHEMA,
                    config=InduceConfig(max_rules=6))
    texts = {r.condition.text() for r in result.kb.rules}
    assert "mode == park" in texts
    assert result.report.fidelity == 1.0
    assert any("speed > 2.5" in t or "speed <= 2.5" in t for t in texts), texts
    assert len(result.kb.rules) <= 5


def test_max_rules_keeps_the_rules_that_explain_most():
    rows = [{"x": float(x)} for x in np.linspace(0.0, 1.0, 100)]
    schema = rdr_advice.FeatureSchema((rdr_advice.Feature("x", "float", 0.0, 1.0),), ("a", "b"))
    actions = ["a" if r["x"] < 0.6 else "b" if r["x"] < 0.9 else "a" for r in rows]
    one = induce(rows, actions, schema, config=InduceConfig(max_rules=1))
    assert [r.header() for r in one.kb.rules] == ["rule induced_a: if x <= 0.6 then a"]
    assert one.report.fidelity == pytest.approx(0.6)
    three = induce(rows, actions, schema, config=InduceConfig(max_rules=3, merge=False))
    assert three.report.fidelity == 1.0 and len(three.kb.rules) == 3


def test_rules_explaining_less_than_min_share_are_dropped():
    rows = [{"x": float(x)} for x in np.linspace(0.0, 1.0, 100)]
    schema = rdr_advice.FeatureSchema((rdr_advice.Feature("x", "float", 0.0, 1.0),), ("a", "b"))
    actions = ["b" if r["x"] > 0.97 else "a" for r in rows]  # b explains 3% of the log
    kept = induce(rows, actions, schema, config=InduceConfig(min_share=0.02))
    dropped = induce(rows, actions, schema, config=InduceConfig(min_share=0.05))
    assert {r.action for r in kept.kb.rules} == {"a", "b"}
    assert {r.action for r in dropped.kb.rules} == {"a"}
    assert dropped.report.covered < 1.0


def test_weights_steer_the_rules():
    schema = rdr_advice.FeatureSchema((rdr_advice.Feature("x", "float", 0.0, 1.0),), ("a", "b"))
    rows = [{"x": 0.1}, {"x": 0.2}, {"x": 0.8}]
    light = induce(rows, ["a", "a", "b"], schema, weights=[1.0, 1.0, 0.01],
                   config=InduceConfig(min_share=0.05))
    assert [r.action for r in light.kb.rules] == ["a"]
    heavy = induce(rows, ["a", "a", "b"], schema, weights=[1.0, 1.0, 5.0],
                   config=InduceConfig(min_share=0.05))
    assert {r.action for r in heavy.kb.rules} == {"a", "b"}


def test_review_order_gives_rank_cornerstone_and_meta_and_effective_conditions():
    rows = [{"x": float(x)} for x in np.linspace(0.0, 1.0, 50)]
    schema = rdr_advice.FeatureSchema((rdr_advice.Feature("x", "float", 0.0, 1.0),), ("a", "b"))
    result = induce(rows, ["a" if r["x"] < 0.3 else "b" for r in rows], schema)
    order = review_order(rdr_advice.loads(result.text))
    assert [c.meta["rank"] for c in order] == [1, 2]
    assert [c.action for c in order] == ["b", "a"]  # b explains 70% of the log
    for candidate in order:
        assert candidate.condition.holds(candidate.cornerstone)
        assert candidate.meta["source"] == "induce"
    # a reviewer's own knowledge base takes them through the ordinary checks
    target = rdr_advice.KnowledgeBase.empty(schema, name="induced")
    for c in order:
        target.refine(c.cornerstone, c.action, c.condition, name=c.name, meta=c.meta)
    assert target == result.kb
    nested = rdr_advice.loads("""
features { x: float in [0.0, 1.0] }
actions { a, b }
rule low: if x < 0.5 then a
  case { x: 0.2 }
  except { rule lower: if x < 0.1 then b
    case { x: 0.05 } }
rule any: if x >= 0.0 then b
  case { x: 0.7 }
""")
    texts = {c.name: c.text for c in review_order(nested)}
    assert texts["lower"] == "x < 0.5 and x < 0.1"
    assert texts["any"] == "not (x < 0.5) and x >= 0.0"


def test_evaluate_measures_any_file_against_a_log():
    kb = rdr_advice.load(ROOT / "examples" / "valley.rdr")
    case = dict(position=-0.7, velocity=-0.01, blocked=False, speed=2.0, mode="cruise")
    other = dict(case, mode="park", position=0.0, speed=1.0)
    report = evaluate(kb, [case, case, other], ["push_left", "push_right", "do_nothing"])
    assert (report.rows, report.covered) == (3, pytest.approx(2 / 3))
    assert report.fidelity == pytest.approx(1 / 3)
    assert report.fidelity_covered == pytest.approx(0.5)
    falling = next(r for r in report.rules if r.name == "falling")
    assert (falling.support, falling.accuracy) == (2, 0.5)
    assert "falling" in report.format() and json.dumps(report.to_dict())


@pytest.mark.parametrize("call, error, message", [
    (lambda: induce([{"velocty": 0.0}], ["push_left"], SCHEMA), rdr_advice.RuleError,
     "row 0: unknown feature 'velocty'; did you mean 'velocity'?"),
    (lambda: induce([{"x": 1.0}], ["a", "b"], SCHEMA), rdr_advice.ConfigError,
     "1 rows but 2 actions"),
    (lambda: induce([], [], SCHEMA), rdr_advice.ConfigError, "no rows to learn from"),
    (lambda: induce([ROW], ["push_lef"], SCHEMA), rdr_advice.RuleError,
     "row 0: unknown action 'push_lef'"),
    (lambda: induce([ROW], ["push_left"], SCHEMA, weights=[-1.0]), rdr_advice.ConfigError,
     "weights must be finite and non-negative"),
    (lambda: induce([ROW], ["push_left"], SCHEMA, weights=[0.0]), rdr_advice.ConfigError,
     "no rows to learn from"),
    (lambda: InduceConfig(max_rules=0), rdr_advice.ConfigError, "max_rules must be a positive"),
    (lambda: InduceConfig(min_share=0.7), rdr_advice.ConfigError, "min_share must be a number"),
    (lambda: induce([ROW], ["push_left"], "schema"), rdr_advice.ConfigError,
     "schema must be a FeatureSchema"),
], ids=["unknown feature", "lengths", "no rows", "unknown action", "negative weight",
        "zero weights", "max_rules", "min_share", "schema"])
def test_bad_arguments_are_errors_of_the_library(call, error, message):
    with pytest.raises(error, match=re.escape(message)):
        call()


ROW = {"position": -0.5, "velocity": 0.0, "blocked": False, "speed": 1.0, "mode": "cruise",
       "n": 0}


def test_read_interactions_keeps_state_advice_and_line(tmp_path):
    path = tmp_path / "interactions.jsonl"
    records = [{"run": 0, "state": {"position": -0.5, "velocity": 0.01}, "advice": "push_right"},
               {"run": 1, "state": {"position": -0.4, "velocity": -0.01}, "advice": "push_left"}]
    path.write_text(json.dumps(records[0]) + "\n\n" + json.dumps(records[1]) + "\n")
    schema = rdr_advice.loads("", env="rdr_advice/MountainCar-v0").schema
    log = read_interactions(path, schema)
    assert log.actions == ("push_right", "push_left") and log.lines == (1, 3)
    assert read_interactions(path, schema, runs=[1]).rows == (records[1]["state"],)


def test_the_core_modules_import_no_learner_world_or_torch():
    code = ("import sys, rdr_advice.induce, rdr_advice.advice_log, rdr_advice.commands.induce, "
            "rdr_advice.commands.distil; "
            "print([m for m in ('torch', 'pymunk', 'envs', 'agents') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
    for module in ("induce.py", "advice_log.py"):
        source = (ROOT / "rdr_advice" / module).read_text()
        for name in ("agents", "envs", "torch", "pymunk", "importlib"):
            assert not re.search(rf"(import|from)\s+\.*{name}\b|['\"]{name}[.'\"]", source), \
                (module, name)
