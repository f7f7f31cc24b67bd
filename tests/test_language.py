"""The rule language: every construct parses and means what the reference says; every error
has its position."""

import re

import numpy as np
import pytest

import rdr_advice
from rdr_advice import RuleError, RuleSyntaxError

from .kb_examples import HEADER, VALLEY, state


def kb_with(rules: str):
    return rdr_advice.loads(HEADER + rules)


def test_the_issue_example_loads_and_classifies_as_documented():
    kb = rdr_advice.loads(VALLEY)
    assert kb.name == "valley"
    assert [f.name for f in kb.schema.features] == ["position", "velocity", "blocked", "speed", "mode"]
    assert kb.schema.actions == ("push_left", "do_nothing", "push_right")
    got = kb.classify(state(position=-0.7, velocity=-0.01))
    assert (got.action, got.rule, got.path) == ("push_left", "falling", ("left_slope", "falling"))
    got = kb.classify(state(position=-0.7, velocity=0.01))
    assert (got.action, got.rule, got.path) == ("push_right", "climbing", ("left_slope", "climbing"))
    assert kb.classify(state(position=0.3, velocity=0.02)).rule == "moving_right"


def test_last_concluding_rule_stands_when_no_exception_holds():
    kb = kb_with("rule a: if position < 0 then push_left\n  except { rule b: if blocked then none }\n")
    got = kb.classify(state(position=-0.5, blocked=False))
    assert (got.action, got.rule, got.path) == ("push_left", "a", ("a",))
    got = kb.classify(state(position=-0.5, blocked=True))
    assert (got.action, got.rule, got.path) == (None, "b", ("a", "b"))


def test_first_sibling_that_holds_concludes_and_later_siblings_are_not_tried():
    kb = kb_with("rule a: if velocity > 0 then push_right\nrule b: if velocity > -1 then push_left\n")
    assert kb.classify(state(velocity=0.01)).path == ("a",)
    assert kb.classify(state(velocity=-0.01)).path == ("b",)


def test_stop_rule_gives_no_advice_and_default_applies_at_root():
    kb = kb_with("default do_nothing\nrule stop: if blocked then none\n")
    assert kb.classify(state(blocked=True)) == rdr_advice.Conclusion(None, "stop", ("stop",))
    assert kb.classify(state(blocked=False)) == rdr_advice.Conclusion("do_nothing", None, ())


@pytest.mark.parametrize("condition, true_case, false_case", [
    ("position < 0", state(position=-0.1), state(position=0.0)),
    ("position <= 0", state(position=0.0), state(position=0.1)),
    ("position > 0", state(position=0.1), state(position=0.0)),
    ("position >= 0", state(position=0.0), state(position=-0.1)),
    ("position == 0.5", state(position=0.5), state(position=0.4)),
    ("position != 0.5", state(position=0.4), state(position=0.5)),
    ("-0.2 < position < 0.1", state(position=0.0), state(position=0.1)),
    ("0.1 > position", state(position=0.0), state(position=0.2)),
    ("blocked", state(blocked=True), state(blocked=False)),
    ("not blocked", state(blocked=False), state(blocked=True)),
    ("blocked == false", state(blocked=False), state(blocked=True)),
    ("mode == park", state(mode="park"), state(mode="cruise")),
    ("mode != park", state(mode="cruise"), state(mode="park")),
    ("mode in {park}", state(mode="park"), state(mode="cruise")),
    ("speed in {1.0, 1.5}", state(speed=1.5), state(speed=2.0)),
    ("true", state(), None),
    ("false", None, state()),
    ("blocked or position > 0 and velocity > 0", state(blocked=True), state(position=0.1)),
    ("(blocked or position > 0) and velocity > 0", state(position=0.1, velocity=0.01),
     state(blocked=True)),
    ("not blocked and not mode == park", state(), state(mode="park")),
    ("not (blocked or mode == park)", state(), state(blocked=True)),
])
def test_each_condition_construct_means_what_the_reference_says(condition, true_case, false_case):
    kb = kb_with(f"rule r: if {condition} then push_right\n")
    if true_case is not None:
        assert kb.classify(true_case).action == "push_right"
    if false_case is not None:
        assert kb.classify(false_case).action is None
    assert rdr_advice.loads(kb.dumps()) == kb


def test_precedence_is_not_then_and_then_or():
    kb = kb_with("rule r: if not blocked and position > 0 or mode == park then push_left\n")
    cond = kb.rule("r").condition
    assert isinstance(cond, rdr_advice.conditions.Or)
    assert isinstance(cond.operands[0], rdr_advice.conditions.And)
    assert isinstance(cond.operands[0].operands[0], rdr_advice.conditions.Not)


def test_env_bound_file_takes_the_envs_features():
    pytest.importorskip("envs.mountain_car")
    kb = rdr_advice.loads('env "rdr_advice/MountainCar-v0"\n'
                          "rule moving_right: if velocity > 0 then push_right\n"
                          "rule moving_left: if velocity <= 0 then push_left\n")
    assert kb.env == "rdr_advice/MountainCar-v0"
    assert kb.schema.names == ("position", "velocity")
    assert kb.classify({"position": -0.5, "velocity": -0.01}).action == "push_left"
    assert rdr_advice.loads(kb.dumps()) == kb


def test_schema_argument_supplies_features_for_a_bare_rule_file():
    schema = rdr_advice.loads(HEADER).schema
    kb = rdr_advice.loads("rule r: if blocked then do_nothing\n", schema=schema)
    assert kb.classify(state(blocked=True)).action == "do_nothing"


def test_provenance_is_kept_through_load_and_save(tmp_path):
    text = HEADER + ('rule r: if blocked then do_nothing\n'
                     '  meta { by: "alice", at: "2026-12-13T07:00:00Z", episode: 3 }\n')
    kb = rdr_advice.loads(text)
    assert kb.rule("r").meta == {"by": "alice", "at": "2026-12-13T07:00:00Z", "episode": 3}
    path = tmp_path / "kb.rdr"
    kb.save(path)
    assert rdr_advice.load(path).rule("r").meta == kb.rule("r").meta


def test_format_is_canonical_and_idempotent():
    kb = rdr_advice.loads(VALLEY)
    once = kb.dumps()
    assert rdr_advice.loads(once) == kb
    assert rdr_advice.loads(once).dumps() == once
    assert "rule parked: if mode in {park} or (speed <= 1.5 and -0.2 < position < 0.1) then none" in once


def test_constant_outside_range_is_a_warning_not_an_error():
    kb = kb_with("rule never: if 5.0 < speed < 5.0 then push_left\n")
    kb2 = kb_with("rule far: if position > 3 then push_left\n")
    assert kb.rules and not kb.warnings  # 5.0 is within speed's range
    assert len(kb2.warnings) == 1
    assert re.search(r"<string>:\d+:\d+: warning: 3.0 is outside the range", str(kb2.warnings[0]))


def error_of(text, **kw):
    with pytest.raises(RuleError) as info:
        rdr_advice.loads(text, **kw)
    return info.value


def line_col(err):
    return err.line, err.column


@pytest.mark.parametrize("rules, message, where", [
    ("rule r: if velocty > 0 then push_right\n", "unknown feature 'velocty'; did you mean 'velocity'?", (9, 12)),
    ("rule r: if velocity > 0 then push_rigth\n", "unknown action 'push_rigth'", (9, 30)),
    ("rule r: if blocked > 1 then push_left\n", "feature 'blocked' is a bool, compared with the number 1", (9, 22)),
    ("rule r: if position then push_left\n", "feature 'position' is a float, not a bool", (9, 12)),
    ("rule r: if mode == parked then push_left\n", "'parked' is not a value of enum feature 'mode'", (9, 20)),
    ("rule r: if mode < park then push_left\n", "can only be compared with == or !=", (9, 19)),
    ("rule r: if position < velocity then push_left\n", "cannot compare two features", (9, 12)),
    ("rule r: if 1 < 2 then push_left\n", "names no feature", (9, 12)),
    ("rule r: if position in {1.0} then push_left\n", "needs a discrete feature", (9, 12)),
    ("rule r: if blocked then push_left\nrule r: if blocked then push_right\n", "duplicate rule name 'r'", (10, 6)),
    ("rule r: if blocked then push_left\n  case { position: 9.0, velocity: 0, blocked: true, speed: 1.0, mode: park }\n",
     "value 9.0 of feature 'position' is outside its range", (10, 20)),
    ("rule r: if blocked then push_left\n  case { position: 0.0, velocity: 0, blocked: 1, speed: 1.0, mode: park }\n",
     "feature 'blocked' is a bool, got 1", (10, 47)),
    ("rule r: if blocked then push_left\n  case { position: 0.0, velocity: 0, blocked: true, speed: 1.2, mode: park }\n",
     "not on its step grid", (10, 60)),
    ("rule r: if blocked then push_left\n  case { position: 0.0, blocked: true, speed: 1.0, mode: park }\n",
     "case is missing feature(s) velocity", (10, 3)),
])
def test_semantic_errors_name_the_problem_at_its_position(rules, message, where):
    err = error_of(HEADER + rules)
    assert message in err.message
    assert line_col(err) == where
    assert str(err).startswith(f"<string>:{where[0]}:{where[1]}: error: ")


def test_duplicate_feature_and_action_are_errors_with_positions():
    err = error_of("features { a: bool\n a: bool }\nactions { x, x }\n")
    assert isinstance(err, rdr_advice.RuleErrors)
    messages = [(e.line, e.message) for e in err.errors]
    assert (2, "duplicate feature 'a' (first at line 1)") in messages
    assert (3, "duplicate action 'x'") in messages


def test_every_error_of_a_file_is_reported():
    err = error_of(HEADER + "rule a: if velocty > 0 then push_right\nrule b: if blocked then lft\n")
    assert [e.line for e in err.errors] == [9, 10]


def test_syntax_error_has_line_column_and_expected_tokens():
    err = error_of(HEADER + "rule r: if velocity > then push_right\n")
    assert isinstance(err, RuleSyntaxError)
    assert (err.line, err.column) == (9, 23)
    assert "unexpected 'then'" in err.message and "a number" in err.message
    assert err.caret().splitlines()[1] == " " * 22 + "^"


def test_unexpected_end_of_file_points_past_the_text():
    err = error_of(HEADER + "rule r: if velocity > 0 then")
    assert err.line == 9 and err.column >= 29


def test_cornerstone_that_no_longer_gets_its_action_names_both_rules():
    err = error_of(HEADER + "rule a: if position < 0 then push_left\n"
                   "  case { position: -0.5, velocity: 0.0, blocked: true, speed: 1.0, mode: park }\n"
                   "  except { rule b: if blocked then push_right }\n")
    assert "cornerstone case of rule 'a' gets push_right from rule 'b', not push_left" in err.message
    assert err.line == 10


def test_file_without_features_or_env_is_an_error():
    err = error_of("rule r: if x then y\n")
    assert "no features" in err.message


def test_file_bound_to_another_env_than_asked_is_an_error():
    pytest.importorskip("envs.mountain_car")
    err = error_of('env "rdr_advice/MountainCar-v0"\n', env="rdr_advice/SelfDrivingCar-v0")
    assert "bound to env" in err.message


def test_unknown_env_gets_a_suggestion():
    err = error_of('env "rdr_advice/MountainCar-v9"\n')
    assert "unknown environment" in err.message and err.line == 1


def test_case_with_missing_or_mistyped_feature_raises_naming_it():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(RuleError, match="missing feature 'position'"):
        kb.classify({"velocity": 0.0})
    bad = state(velocity=0.01)  # moving_right reads blocked for this case
    bad["blocked"] = 0.5
    with pytest.raises(RuleError, match="feature 'blocked' is a bool"):
        kb.classify(bad)
    bad = state()
    bad["position"] = True
    with pytest.raises(RuleError, match="feature 'position' is a float"):
        kb.classify(bad)
    with pytest.raises(RuleError, match="feature 'mode' is an enum"):
        kb.classify(state(mode=3))
    # numpy scalars and ints are accepted for floats
    assert kb.classify(state(position=np.float64(-0.7), velocity=0)).rule == "climbing"
    with pytest.raises(RuleError, match="outside its range"):
        kb.schema.check(state(position=2.0))


def test_load_reports_the_path(tmp_path):
    path = tmp_path / "bad.rdr"
    path.write_text(HEADER + "rule r: if velocty > 0 then push_right\n")
    with pytest.raises(RuleError) as info:
        rdr_advice.load(path)
    assert str(info.value).startswith(f"{path}:9:12: error: unknown feature")


def test_parse_condition_reports_columns_inside_the_condition():
    schema = rdr_advice.loads(HEADER).schema
    with pytest.raises(RuleError) as info:
        rdr_advice.parse_condition("blocked and velocty > 0", schema)
    assert (info.value.line, info.value.column) == (1, 13)


def test_fmt_keeps_comments_above_rules_and_at_the_top():
    text = ("# file note\n" + HEADER + "\n# why a exists\nrule a: if blocked then push_left  # eol\n"
            "  except {\n    # inner\n    rule b: if mode == park then none\n  }\n")
    kb = rdr_advice.loads(text)
    out = kb.dumps()
    assert out.startswith("# file note\n")
    assert "# why a exists\n# eol\nrule a: if blocked then push_left\n" in out
    assert "    # inner\n    rule b: if mode == park then none\n" in out
    assert rdr_advice.loads(out).dumps() == out
    assert rdr_advice.loads(out) == rdr_advice.loads(text.replace("# why a exists", ""))


def test_the_command_start_symbol_reuses_the_rule_productions_without_reserving_its_words():
    from rdr_advice.language import parse_command_tree

    tree = parse_command_tree("rule r: if x < 0.5 and not b then a exempt all")
    assert tree.children[0].data == "rule_cmd"
    assert [t.data for t in tree.children[0].children[2].iter_subtrees_topdown()][:1] == [
        "and_expr"]
    kb = rdr_advice.loads("features {\n  show: bool\n  state: float in [0, 1]\n}\n"
                          "actions { save, exempt }\nrule all: if show then exempt\n")
    assert [r.name for r in kb.rules] == ["all"]
