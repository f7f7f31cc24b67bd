"""The compiled view: every executor against a plain reference walk, invalidation after every
change, an immutable tree, and changes that revert exactly."""

import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import cells, compiled, inference
from rdr_advice.advice.states import StateEncoder, States
from rdr_advice.errors import ReadOnlyError, RuleError
from rdr_advice.rdr import Rule

from .kb_examples import VALLEY, state
from .strategies import cases, kb_texts
from .test_properties import reference_classify

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def states_of(kb, rows):
    encoder = StateEncoder(kb.schema)
    raw = np.array([[encoder_value(kb, name, r[name]) for name in kb.schema.names]
                    for r in rows], dtype=np.float64).reshape(len(rows), -1)
    return States.from_raw(raw, encoder)


def encoder_value(kb, name, value):
    feat = kb.schema.feature(name)
    if feat.kind == "enum":
        return feat.values.index(value)
    return float(value)


def positions(kb, rows):
    return [(-1 if (c := reference_classify(kb, r)).rule is None else
             [x.name for x in kb.rules].index(c.rule)) for r in rows]


@SETTINGS
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=40))
def test_every_executor_agrees_with_the_reference_walk(text, rows):
    kb = rdr_advice.loads(text)
    want = [reference_classify(kb, r) for r in rows]
    want_positions = positions(kb, rows)
    view = kb.compiled
    # the loop, then the chain (forced: a property draws fewer rows than CHAIN_AFTER)
    assert [view.walk(r) for r in rows] == want
    assert [view.position(r) for r in rows] == want_positions
    view.compile_chain()
    assert [view.classify(r) for r in rows] == want
    assert [kb.classify(r) for r in rows] == want
    # batches, raw and encoded
    columns = {name: np.array([r[name] for r in rows]) for name in kb.schema.names}
    assert kb.conclude_batch(columns).tolist() == want_positions
    encoded, n = kb.schema.encode_columns(columns)
    assert view.conclude_encoded(encoded, n).tolist() == want_positions
    index = {a: i for i, a in enumerate(kb.schema.actions)}
    assert kb.classify_batch(columns).tolist() == [index.get(c.action, -1) for c in want]
    # the cell table, and the fallbacks without one (one case at a time, and a batch)
    states = states_of(kb, rows)
    actions, where = view.conclude_states(states)
    assert where().tolist() == want_positions
    assert actions.tolist() == [index.get(c.action, -1) for c in want]


@SETTINGS
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=40))
def test_the_fallbacks_beyond_the_cell_limit_agree_with_the_reference(text, rows):
    kb = rdr_advice.loads(text)
    want = positions(kb, rows)
    states = states_of(kb, rows)
    original, indexes = cells.MAX_CELLS, cells._INDEXES
    cells.MAX_CELLS, cells._INDEXES = 0, {}  # every table is too large (fresh indexes)
    try:
        for one_by_one in (0, 10_000):
            view = rdr_advice.loads(text).compiled
            compiled_one_by_one = compiled.ONE_BY_ONE
            compiled.ONE_BY_ONE = one_by_one
            try:
                assert view.conclude_states(states)[1]().tolist() == want
                if view.rules and view.features_read:
                    assert view.cell_table() is None
            finally:
                compiled.ONE_BY_ONE = compiled_one_by_one
    finally:
        cells.MAX_CELLS, cells._INDEXES = original, indexes


@SETTINGS
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=10))
def test_a_tree_too_deep_to_chain_is_walked_with_the_same_answers(text, rows):
    kb = rdr_advice.loads(text)
    original = inference.MAX_CHAIN
    inference.MAX_CHAIN = 0
    try:
        view = kb.compiled
        chained = view.compile_chain()
        assert chained == (not kb.top_rules)
        assert [kb.classify(r) for r in rows] == [reference_classify(kb, r) for r in rows]
    finally:
        inference.MAX_CHAIN = original


def test_the_chain_is_compiled_after_chain_after_walks():
    kb = rdr_advice.loads(VALLEY).copy()  # loading classified the cornerstones: a fresh view
    case = state(-0.7, -0.01)
    for _ in range(kb.chain_after - 1):
        kb.classify(case)
    assert not kb.compiled.chained
    kb.classify(case)
    assert kb.compiled.chained


def test_a_cell_table_beyond_the_limit_is_not_tried_again(monkeypatch):
    kb = rdr_advice.loads(VALLEY)
    made = []
    real = cells.CellIndex.representatives

    def counting(self):
        made.append(self)
        return real(self)

    monkeypatch.setattr(cells, "MAX_CELLS", 0)
    monkeypatch.setattr(cells, "_INDEXES", {})
    monkeypatch.setattr(cells.CellIndex, "representatives", counting)
    for _ in range(5):
        assert kb.compiled.cell_table() is None
    assert len(made) == 1


# -- every change invalidates the compiled view ------------------------------------------------

def _refine(kb):
    return kb.add_rule(state(-0.7, 0.01), "do_nothing", "velocity > 0", name="new",
                       exempt=[r.name for r in kb.rules])


CHANGES = {
    "add_rule": _refine,
    "refine": lambda kb: kb.refine(state(-0.7, 0.01), "do_nothing", "velocity > 0", name="new",
                                   exempt=[r.name for r in kb.rules]),
    "commit": lambda kb: kb.commit(kb.propose(state(-0.7, 0.01), "do_nothing", "velocity > 0",
                                              exempt=[r.name for r in kb.rules])),
    "remove_rule": lambda kb: kb.remove_rule(kb.top_rules[0].name),
    "remove": lambda kb: kb.remove(kb.top_rules[-1].name),
    "add_cornerstone": lambda kb: kb.add_cornerstone(kb.top_rules[0].name, state(0.3, 0.02)),
    "remove_cornerstone": lambda kb: kb.remove_cornerstone(
        next(r.name for r in kb.rules if r.cases), next(r.cases[0] for r in kb.rules if r.cases)),
}


@pytest.mark.parametrize("change", sorted(CHANGES))
def test_every_change_drops_the_compiled_view_and_classify_follows_the_tree(change):
    kb = rdr_advice.loads(VALLEY)
    probes = [state(p, v) for p in (-1.1, -0.7, -0.2, 0.3) for v in (-0.03, 0.0, 0.01, 0.05)]
    for _ in range(kb.chain_after + 1):  # the chain, the batch plan and a table are built
        kb.classify(probes[0])
    kb.classify_batch({n: np.array([p[n] for p in probes]) for n in kb.schema.names})
    old = kb.compiled
    CHANGES[change](kb)
    assert kb.compiled is not old
    assert [kb.classify(p) for p in probes] == [reference_classify(kb, p) for p in probes]
    assert kb.rules == tuple(r for top in kb.top_rules for r in top.walk())


# -- the tree cannot be changed from outside ---------------------------------------------------

@pytest.mark.parametrize("mutate", [
    lambda kb: kb.top_rules.clear(),
    lambda kb: kb.top_rules.append(kb.top_rules[0]),
    lambda kb: kb.rule("left_slope").children.append(kb.top_rules[0]),
    lambda kb: setattr(kb.rule("left_slope"), "action", "push_right"),
    lambda kb: setattr(kb.rule("left_slope"), "cases", []),
    lambda kb: setattr(kb.rule("left_slope"), "children", ()),
    lambda kb: delattr(kb.rule("left_slope"), "condition"),
    lambda kb: kb.rule("left_slope").cases[0].update(position=0.0),
    lambda kb: kb.rule("left_slope").cases.append({}),
    lambda kb: kb.rule("falling").meta.update(by="x"),
    lambda kb: setattr(kb, "top_rules", ()),
], ids=["top clear", "top append", "children append", "set action", "set cases",
        "set children", "del condition", "case update", "cases append", "meta update",
        "set top_rules"])
def test_the_tree_cannot_be_changed_from_outside(mutate):
    kb = rdr_advice.loads(VALLEY)
    before = kb.dumps()
    with pytest.raises((ReadOnlyError, AttributeError, TypeError)):
        mutate(kb)
    assert kb.dumps() == before


def test_a_rule_set_from_outside_raises_the_read_only_error_naming_the_rule():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(ReadOnlyError, match="rule 'left_slope' is immutable"):
        kb.rule("left_slope").action = "push_right"


def test_copies_share_rules_and_stay_independent():
    kb = rdr_advice.loads(VALLEY)
    twin = kb.copy()
    _refine(twin)
    assert kb == rdr_advice.loads(VALLEY)
    assert twin != kb


def test_a_knowledge_base_pickles_after_its_chain_is_built():
    kb = rdr_advice.loads(VALLEY)
    kb.compiled.compile_chain()
    again = pickle.loads(pickle.dumps(kb))
    assert again == kb and again.dumps() == kb.dumps()
    assert again.classify(state(-0.7, -0.01)) == kb.classify(state(-0.7, -0.01))


# -- each change reverts exactly ---------------------------------------------------------------

REVERSIBLE = ["add_rule", "remove_rule", "add_cornerstone", "remove_cornerstone"]


@pytest.mark.parametrize("change", REVERSIBLE)
def test_each_change_reverts_exactly(change):
    kb = rdr_advice.loads(VALLEY)
    before_text, before_top = kb.dumps(), kb.top_rules
    positions_before = [r.case_positions for r in kb.rules]
    made = CHANGES[change](kb)
    assert kb.dumps() != before_text
    made.revert()
    assert kb.dumps() == before_text and kb == rdr_advice.loads(VALLEY)
    assert kb.top_rules == before_top
    assert [r.case_positions for r in kb.rules] == positions_before


@SETTINGS
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=6), st.data())
def test_a_stack_of_random_changes_reverts_to_the_start(text, rows, data):
    kb = rdr_advice.loads(text)
    start = kb.dumps()
    made = []
    for k, row in enumerate(rows):
        action = data.draw(st.sampled_from(["push_left", "do_nothing", "push_right", "none"]))
        try:
            made.append(kb.add_rule(row, action, "true", name=f"n{k}",
                                    exempt=[r.name for r in kb.rules]))
        except RuleError:
            continue
    if kb.rules and data.draw(st.booleans()):
        made.append(kb.remove_rule(data.draw(st.sampled_from([r.name for r in kb.rules]))))
    for change in reversed(made):
        kb.revert(change)
    assert kb.dumps() == start


def test_a_revert_out_of_order_is_refused_and_changes_nothing():
    kb = rdr_advice.loads(VALLEY)
    first = kb.add_rule(state(-0.7, 0.01), "do_nothing", "velocity > 0", name="new",
                        exempt=[r.name for r in kb.rules])
    kb.add_cornerstone("new", state(-0.7, 0.02))
    text = kb.dumps()
    with pytest.raises(RuleError, match="revert those changes first"):
        first.revert()
    assert kb.dumps() == text


def test_a_change_of_another_knowledge_base_is_refused():
    kb, other = rdr_advice.loads(VALLEY), rdr_advice.loads(VALLEY)
    change = _refine(other)
    with pytest.raises(RuleError, match="another knowledge base"):
        kb.revert(change)


def test_rules_are_built_whole_and_check_their_parts():
    with pytest.raises(RuleError, match="exceptions are rules"):
        Rule("r", rdr_advice.loads(VALLEY).rule("falling").condition, None, children=["x"])
