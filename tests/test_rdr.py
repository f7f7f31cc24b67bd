"""RDR inference, knowledge acquisition (refine), difference lists and suggestions."""

import numpy as np
import pytest

import rdr_advice
from rdr_advice import CornerstoneConflict, RuleError

from .kb_examples import HEADER, VALLEY, state


def test_refine_adds_the_rule_where_rdr_puts_it_and_stores_the_cornerstone():
    kb = rdr_advice.loads(VALLEY)
    case = state(position=-0.7, velocity=-0.01, blocked=True)
    rule = kb.refine(case, "do_nothing", "blocked", name="stuck")
    assert kb.parent_of("stuck").name == "falling"  # falling concluded the case
    assert rule.cases == (kb.schema.check(case),)
    assert kb.classify(case).action == "do_nothing"
    assert kb.classify(case).path == ("left_slope", "falling", "stuck")


def test_refine_at_the_root_appends_a_top_level_rule():
    kb = rdr_advice.loads(VALLEY)
    rule = kb.refine(state(position=0.3, velocity=-0.02), "push_left", "velocity < 0", name="back")
    assert kb.parent_of("back") is None and kb.top_rules[-1] is rule


def test_refine_refuses_a_condition_false_for_the_case_and_changes_nothing():
    kb = rdr_advice.loads(VALLEY)
    before = kb.dumps()
    with pytest.raises(RuleError, match="is false for the case"):
        kb.refine(state(position=0.3, velocity=-0.02), "push_left", "velocity > 0")
    assert kb.dumps() == before


def test_conflicting_cornerstone_is_listed_and_the_rule_refused_until_excluded_or_exempted():
    kb = rdr_advice.loads(VALLEY)
    # left_slope's cornerstone (velocity 0.01, climbing) and a new case for climbing
    kb.refine(state(position=-0.7, velocity=0.02, mode="park"), "do_nothing", "mode == park",
              name="parked_on_slope")
    before = kb.dumps()
    case = state(position=-0.8, velocity=0.02, speed=2.0)
    with pytest.raises(CornerstoneConflict) as info:
        kb.refine(case, "push_left", "position < -0.6", name="too_far")
    (conflict,) = info.value.conflicts
    assert (conflict.owner, conflict.before, conflict.after, conflict.moved_to) == (
        "left_slope", "push_right", "push_left", "too_far")
    assert kb.dumps() == before
    # excluded by a condition that is false for the cornerstone (position -0.7)
    kb.refine(case, "push_left", "position < -0.75", name="too_far")
    assert kb.classify(case).action == "push_left"
    assert not kb.cornerstone_errors()


def test_exempted_cornerstone_moves_to_the_new_rule():
    kb = rdr_advice.loads(VALLEY)
    cornerstone = dict(kb.rule("left_slope").cases[0])
    case = state(position=-0.8, velocity=0.02, speed=2.0)
    rule = kb.refine(case, "push_left", "position < -0.6", name="too_far", exempt=["left_slope"])
    assert cornerstone in rule.cases and kb.rule("left_slope").cases == ()
    assert not kb.cornerstone_errors()


def test_refine_for_a_case_that_already_gets_the_action_is_refused():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(RuleError, match="already gets push_left from rule 'falling'"):
        kb.refine(state(position=-0.7, velocity=-0.01), "push_left", "true")


def test_refine_validates_names_and_actions():
    kb = rdr_advice.loads(VALLEY)
    case = state(position=0.3, velocity=-0.02)
    with pytest.raises(RuleError, match="exists already"):
        kb.refine(case, "push_left", "true", name="falling")
    with pytest.raises(RuleError, match="not a valid rule name"):
        kb.refine(case, "push_left", "true", name="not")
    with pytest.raises(RuleError, match="did you mean 'push_left'"):
        kb.refine(case, "push_lft", "true")
    with pytest.raises(RuleError, match="no rule named"):
        kb.refine(case, "push_left", "true", exempt=["nope"])


def test_refine_keeps_provenance_and_auto_names():
    kb = rdr_advice.loads(VALLEY)
    rule = kb.refine(state(position=0.3, velocity=-0.02), "push_left", "velocity < 0",
                     meta={"by": "sim", "episode": 2})
    assert rule.name.startswith("rule_") and rule.meta == {"by": "sim", "episode": 2}
    again = rdr_advice.loads(kb.dumps())
    assert again == kb and again.rule(rule.name).meta == {"by": "sim", "episode": 2}


def test_remove_undoes_a_refinement():
    kb = rdr_advice.loads(VALLEY)
    before = rdr_advice.loads(VALLEY)
    rule = kb.refine(state(position=0.3, velocity=-0.02), "push_left", "velocity < 0")
    kb.remove(rule.name)
    assert kb == before


def test_difference_lists_the_cornerstone_of_the_nearest_rule_with_one():
    kb = rdr_advice.loads(VALLEY)
    (diff,) = kb.difference(state(position=-0.6, velocity=-0.01, speed=2.0))
    assert diff.rule == "left_slope"
    assert {d.feature for d in diff.differing} == {"position", "velocity"}
    assert kb.difference(state(position=0.3, velocity=0.01)) == []


def test_suggestions_hold_for_the_case_and_the_best_excludes_the_conflicts():
    kb = rdr_advice.loads(VALLEY)
    case = state(position=-0.8, velocity=0.02, speed=2.0)
    suggestions = kb.suggest_conditions(case, "push_left")
    assert 0 < len(suggestions) <= 20
    assert all(s.condition.holds(kb.schema.check(case)) for s in suggestions)
    best = suggestions[0]
    assert best.excludes == ("left_slope",) and best.remaining == 0
    kb.refine(case, "push_left", best.condition, name="from_suggestion")
    assert kb.classify(case).action == "push_left"


def test_effective_condition_includes_negated_earlier_siblings():
    kb = rdr_advice.loads(VALLEY)
    assert kb.effective_condition("falling").text() == (
        "position < -0.53 and not (velocity >= 0.0) and velocity < 0.0")
    assert kb.effective_condition("moving_right").text() == (
        "not (position < -0.53) and velocity > 0.0 and not blocked")


def test_classify_batch_matches_classify_on_the_example():
    kb = rdr_advice.loads(VALLEY)
    rng = np.random.default_rng(0)
    n = 500
    cols = {
        "position": rng.uniform(-1.2, 0.6, n),
        "velocity": rng.uniform(-0.07, 0.07, n),
        "blocked": rng.random(n) < 0.5,
        "speed": 1.0 + 0.5 * rng.integers(0, 9, n),
        "mode": rng.choice(np.array(["cruise", "park"]), n),
    }
    got = kb.classify_batch(cols)
    for i in range(n):
        case = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in cols.items()}
        action = kb.classify(case).action
        assert got[i] == (kb.schema.actions.index(action) if action else -1)


def test_classify_batch_rejects_bad_columns():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(RuleError, match="missing feature 'position'"):
        kb.classify_batch({"velocity": np.zeros(3)})
    with pytest.raises(RuleError, match="not a value of its enum"):
        kb.classify_batch({"position": np.zeros(1), "velocity": np.zeros(1), "blocked": np.zeros(1, bool),
                           "speed": np.ones(1), "mode": np.array(["fly"])})


def test_empty_kb_and_copy_are_independent():
    schema = rdr_advice.loads(HEADER).schema
    kb = rdr_advice.KnowledgeBase.empty(schema)
    assert kb.classify(state()).action is None
    other = kb.copy()
    other.refine(state(), "push_left", "true")
    assert len(kb.rules) == 0 and len(other.rules) == 1


def test_save_is_atomic_and_loads_back(tmp_path):
    kb = rdr_advice.loads(VALLEY)
    path = tmp_path / "valley.rdr"
    kb.save(path)
    assert rdr_advice.load(path) == kb
    assert [p.name for p in tmp_path.iterdir()] == ["valley.rdr"]  # no temporary left behind


def test_a_tree_too_deep_to_chain_classifies_like_a_shallow_one():
    # 600 top-level rules: deeper than rdr_advice.inference.MAX_CHAIN, so classify walks it
    # with a loop; the answers are those of the plain reading of the rules
    from rdr_advice.inference import MAX_CHAIN

    count = MAX_CHAIN + 200
    rules = "\n".join(f"rule r{i}: if position > {0.5 - i / 1000:.3f} and velocity < 0.05 "
                      f"then {'push_left' if i % 2 else 'push_right'}" for i in range(count))
    kb = rdr_advice.loads(HEADER + rules + "\n")
    case = state(position=0.5 - (count - 1) / 1000 + 0.0001, velocity=0.0)
    assert kb.classify(case).rule == f"r{count - 1}"
    assert kb.classify(state(position=-1.0, velocity=0.0)) == rdr_advice.Conclusion(None, None, ())
    with pytest.raises(rdr_advice.RuleError, match="velocity"):
        kb.classify({"position": 0.6})
