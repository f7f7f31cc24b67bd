"""Invariants of the rule knowledge base, checked with hypothesis."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import CornerstoneConflict, RuleError

from .strategies import ACTIONS, cases, condition, kb_texts, numbers, speeds, velocities

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(kb_texts())
def test_format_round_trip_gives_an_equal_kb_and_is_idempotent(text):
    kb = rdr_advice.loads(text)
    once = kb.dumps()
    again = rdr_advice.loads(once)
    assert again == kb
    assert again.dumps() == once


@SETTINGS
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=25))
def test_classify_batch_equals_classify_row_by_row(text, rows):
    kb = rdr_advice.loads(text)
    columns = {name: np.array([r[name] for r in rows]) for name in kb.schema.names}
    got = kb.classify_batch(columns)
    want = [kb.schema.actions.index(a) if (a := kb.classify(r).action) else -1 for r in rows]
    assert got.tolist() == want


def reference_classify(kb, case):
    """SCRDR inference written plainly from the rules' public ``condition.holds``."""
    result, block = rdr_advice.Conclusion(kb.default, None, ()), kb.top_rules
    while block:
        for rule in block:
            if rule.condition.holds(case):
                result = rdr_advice.Conclusion(rule.action, rule.name, result.path + (rule.name,))
                block = rule.children
                break
        else:
            break
    return result


def beside(values):
    """A rule constant, or the float just below or just above it (where strict and non-strict
    bounds differ)."""
    return st.tuples(values, st.sampled_from([-math.inf, 0.0, math.inf])).map(
        lambda t: t[0] if t[1] == 0.0 else math.nextafter(t[0], t[1]))


@st.composite
def cases_at_the_edges(draw):
    return dict(position=draw(beside(numbers)), velocity=draw(beside(velocities)),
                blocked=draw(st.booleans()), speed=draw(beside(speeds)),
                mode=draw(st.sampled_from(["cruise", "park"])))


@SETTINGS
@given(kb_texts(), st.lists(cases_at_the_edges(), min_size=1, max_size=25))
def test_classify_equals_the_plain_reading_of_the_rules_at_their_constants(text, rows):
    kb = rdr_advice.loads(text)
    for row in rows:
        assert kb.classify(row) == reference_classify(kb, row)


@SETTINGS
@given(kb_texts(), st.lists(st.tuples(cases(), st.sampled_from(ACTIONS), condition(2)),
                            min_size=1, max_size=6), st.booleans())
def test_refine_invariants_hold_after_every_accepted_change(text, changes, exempt_all):
    kb = rdr_advice.loads(text)
    for case, action, cond in changes:
        before_text = kb.dumps()
        stored = [(owner, dict(c), kb.classify(c).action) for owner, c in kb.cornerstones()]
        exempt = [r.name for r in kb.rules] if exempt_all else []
        try:
            rule = kb.refine(case, action, cond, exempt=exempt)
        except CornerstoneConflict as err:
            assert err.conflicts and all(c.owner not in exempt for c in err.conflicts)
            assert kb.dumps() == before_text
            continue
        except RuleError:
            assert kb.dumps() == before_text  # a refused change leaves the kb as it was
            continue
        wanted = None if action == "none" else action
        checked = kb.schema.check(case)
        assert kb.classify(checked).action == wanted
        assert rule.condition.holds(checked)
        for owner, stored_case, old_action in stored:
            if owner not in exempt:
                assert kb.classify(stored_case).action == old_action
        assert not kb.cornerstone_errors()
        assert rdr_advice.loads(kb.dumps()) == kb


@settings(SETTINGS, max_examples=120)
@given(kb_texts(), st.lists(st.tuples(cases(), st.sampled_from(ACTIONS), condition(1)),
                            min_size=1, max_size=14))
def test_proposed_conflicts_are_the_cornerstones_a_trial_change_moves(text, changes):
    kb = rdr_advice.loads(text)
    for case, action, cond in changes:
        try:
            proposal = kb.propose(case, action, cond)
        except RuleError:
            continue
        trial = kb.copy()
        trial.refine(case, action, cond, exempt=[r.name for r in kb.rules])
        moved = []
        for owner, stored in kb.cornerstones():
            before, after = kb.classify(stored), trial.classify(stored)
            if before.action != after.action:
                moved.append((owner, stored, before.action, after.action, after.rule))
        assert [(c.owner, c.case, c.before, c.after, c.moved_to) for c in proposal.conflicts] == moved
        if not proposal.blocking:
            kb.commit(proposal)
