"""Merging an action's boxes into one rule (``InduceConfig.merge``, ``induce --merge`` /
``--no-merge``): the merged file classifies every state as the boxes do, carries a cornerstone
and provenance per rule, loads, passes ``check`` and reviews at the prompt."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given

import rdr_advice
from rdr_advice.cli import main
from rdr_advice.induce import InduceConfig, induce, review_order
from rdr_advice.regions import Universe, analyse, kb_literals
from rdr_advice.testing import uniform_columns, verify

from .test_induce import PROPERTY, SCHEMA, configs, logs
from .test_induce_silences import CAR, _car_log

with_silences = logs(structured=True).map(
    lambda log: (log[0], [None if i % 3 == 0 else a for i, a in enumerate(log[1])], log[2]))
any_log = logs(structured=True) | logs(structured=False) | with_silences


def merged_and_boxes(rows, actions, weights, config, schema=SCHEMA):
    """The same induction with and without merging."""
    return tuple(induce(rows, actions, schema, weights=weights,
                        config=dataclasses.replace(config, merge=merge))
                 for merge in (True, False))


def concluded(kb, universe):
    """Per action (``None``: no advice) the region where ``kb`` concludes it, exactly."""
    tree = analyse(kb, universe)
    out = {None: tree.root}
    for region in tree.rules.values():
        out[region.action] = universe.union(out.get(region.action, []), region.concludes)
    return out


@PROPERTY
@given(any_log, configs)
def test_the_merged_file_classifies_the_log_and_the_state_space_as_the_boxes_do(log, config):
    rows, actions, weights = log
    merged, boxes = merged_and_boxes(rows, actions, weights, config)
    assert [merged.kb.classify(r).action for r in rows] == [
        boxes.kb.classify(r).action for r in rows]
    columns = uniform_columns(SCHEMA, 2000, np.random.default_rng(0))
    assert (merged.kb.classify_batch(columns) == boxes.kb.classify_batch(columns)).all()
    universe = Universe(SCHEMA, [*kb_literals(merged.kb), *kb_literals(boxes.kb)])
    mine, theirs = concluded(merged.kb, universe), concluded(boxes.kb, universe)
    assert mine.keys() == theirs.keys()
    for action in mine:  # exactly the same regions, not only on the samples
        assert not universe.difference(mine[action], theirs[action])
        assert not universe.difference(theirs[action], mine[action])
    assert merged.report.fidelity == pytest.approx(boxes.report.fidelity)
    assert merged.silent_regions == boxes.silent_regions
    # one rule per action, made of the same boxes
    assert len({r.action for r in merged.kb.rules}) == len(merged.kb.rules)
    assert merged.boxes == boxes.boxes == len(boxes.kb.rules)
    assert sum(r.meta.get("boxes", 1) for r in merged.kb.rules) == merged.boxes


@PROPERTY
@given(any_log, configs)
def test_every_merged_rule_has_a_cornerstone_from_the_log_and_the_file_passes_check(log,
                                                                                      config):
    rows, actions, weights = log
    merged, boxes = merged_and_boxes(rows, actions, weights, config)
    pairs = {(json.dumps(r, sort_keys=True), a) for r, a in zip(rows, actions)}
    for rule in merged.kb.rules:
        (case,) = rule.cases
        assert rule.condition.holds(case)
        assert merged.kb.classify(case).rule == rule.name
        assert (json.dumps(dict(case), sort_keys=True), rule.action) in pairs
    again = rdr_advice.loads(merged.text, schema=SCHEMA)
    assert again == merged.kb and again.cornerstone_errors() == [] and again.warnings == []
    assert verify(again).warnings() == []
    # support and accuracy are the sums over the boxes an action's rule is made of
    total = sum(weights) if weights is not None else len(rows)
    for stats in merged.report.rules:
        mine = [s for s in boxes.report.rules if s.action == stats.action]
        assert stats.support == sum(s.support for s in mine)
        assert stats.explained == pytest.approx(sum(s.explained for s in mine))
        assert stats.explained * total >= config.min_share * total - 1e-9
        rule = merged.kb.rule(stats.name)
        assert rule.meta["support"] == stats.support
        assert rule.meta["accuracy"] == pytest.approx(stats.accuracy, abs=5e-5)


@PROPERTY
@given(any_log, configs)
def test_review_order_rebuilds_the_merged_file_through_the_cornerstone_checks(log, config):
    rows, actions, weights = log
    merged, _ = merged_and_boxes(rows, actions, weights, config)
    order = review_order(rdr_advice.loads(merged.text, schema=SCHEMA))
    assert [c.meta["rank"] for c in order] == list(range(1, len(order) + 1))
    target = rdr_advice.KnowledgeBase.empty(SCHEMA, name="induced")
    for c in order:
        assert c.condition.holds(c.cornerstone)
        proposal = target.propose(c.cornerstone, c.action, c.condition, name=c.name,
                                  meta=c.meta)
        assert not proposal.blocking
        target.refine(c.cornerstone, c.action, c.condition, name=c.name, meta=c.meta)
    assert target == merged.kb


def test_the_cars_log_merges_into_sc_avoids_two_rules_where_it_has_the_same_advice():
    schema, kb, rows, actions = _car_log()
    merged = induce(rows, actions, schema)
    assert [r.header() for r in merged.kb.rules] == [
        "rule induced_turn_left: if right or right_front_close then turn_left",
        "rule induced_turn_right: if not right_front_close and not right and "
        "(left_front_close or left) then turn_right"]
    assert [r.meta["boxes"] for r in merged.kb.rules] == [2, 2] and merged.boxes == 4
    columns = uniform_columns(schema, 5000, np.random.default_rng(1))
    assert (merged.kb.classify_batch(columns) == kb.classify_batch(columns)).all()
    boxes = induce(rows, actions, schema, config=InduceConfig(merge=False))
    assert len(boxes.kb.rules) == 4


def test_an_interval_with_a_hole_becomes_one_rule_with_or_and_each_term_is_maximal():
    rows = [{"x": float(x)} for x in np.linspace(0.0, 1.0, 100)]
    schema = rdr_advice.FeatureSchema((rdr_advice.Feature("x", "float", 0.0, 1.0),), ("a", "b"))
    actions = ["a" if r["x"] < 0.6 else "b" if r["x"] < 0.9 else "a" for r in rows]
    result = induce(rows, actions, schema, config=InduceConfig(max_rules=3))
    assert [r.header() for r in result.kb.rules] == [
        "rule induced_a: if x <= 0.6 or x > 0.9 then a",
        "rule induced_b: if 0.6 < x <= 0.9 then b"]
    assert result.report.fidelity == 1.0 and result.boxes == 3
    wet = rdr_advice.FeatureSchema(
        (rdr_advice.Feature("x", "float", 0.0, 1.0), rdr_advice.Feature("wet", "bool")),
        ("a", "b"))
    rows = [{"x": float(x), "wet": flag} for x in np.linspace(0.0, 1.0, 40)
            for flag in (False, True)]
    # the tree's boxes x > 0.8 and wet / x > 0.8 and not wet / 0.5 < x <= 0.8 and wet: the
    # merged terms are the largest conjunctions inside their union
    actions = ["a" if r["x"] > 0.5 and (r["wet"] or r["x"] > 0.8) else "b" for r in rows]
    result = induce(rows, actions, wet)
    rule = next(r for r in result.kb.rules if r.action == "a")
    assert rule.condition.text() == "(x > 0.5 and wet) or x > 0.8"


def test_merge_must_be_a_bool():
    with pytest.raises(rdr_advice.ConfigError, match="merge must be True or False, got 1"):
        InduceConfig(merge=1)


def test_induce_merges_by_default_and_keeps_the_boxes_with_no_merge(tmp_path, capsys):
    schema, _, rows, actions = _car_log()
    log = tmp_path / "interactions.jsonl"
    log.write_text("".join(json.dumps({"run": 0, "state": r, "advice": a}) + "\n"
                           for r, a in zip(rows, actions) if a is not None))
    quiet = tmp_path / "silences.jsonl"
    quiet.write_text("".join(json.dumps({"run": 0, "state": r, "advice": None,
                                         "kind": "declined"}) + "\n"
                             for r, a in zip(rows, actions) if a is None))
    out = tmp_path / "merged.rdr"
    capsys.readouterr()
    assert main(["induce", str(log), "--env", CAR, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out}: 2 rules merged from 4 boxes of a tree of ")
    assert main(["check", str(out)]) == 0
    assert ": ok: knowledge base 'induced', 2 rules" in capsys.readouterr().out
    assert main(["induce", str(log), "--env", CAR, "--out", str(out), "--merge", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert (len(report["rules"]), report["boxes"], report["merge"]) == (2, 4, True)
    apart = tmp_path / "boxes.rdr"
    assert main(["induce", str(log), "--env", CAR, "--out", str(apart), "--no-merge"]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {apart}: 4 rules from a tree of ")
    assert len(rdr_advice.load(apart).rules) == 4
    assert main(["check", str(apart)]) == 0
