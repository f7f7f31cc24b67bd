"""Regression tests for bad input that broke a promise of the rule language (issue 14): every
refusal is a positioned ``PATH:LINE:COL: error:`` (exit 2 on the command line, no traceback),
and whatever ``fmt``, ``dumps`` and ``refine`` write loads back to the same knowledge base."""

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import RuleError, RuleSyntaxError
from rdr_advice.cli import main
from rdr_advice.conditions import Comparison, FeatureRef, Membership, Not
from rdr_advice.limits import MAX_EXCEPT_DEPTH, MAX_NESTING, MAX_TEXT_CHARS, MAX_TOKEN_CHARS
from rdr_advice.rdr import KnowledgeBase, Rule

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")

HEADER = """features {
  x: float in [-1.0, 1.0]
  n: int in [0, 10]
  speed: float in [1.0, 5.0] step 0.5
}
actions { a, b }
"""
RULE_LINE = HEADER.count("\n") + 1  # the line of the first rule after HEADER


def loads_error(text):
    with pytest.raises(RuleError) as info:
        rdr_advice.loads(text)
    return info.value


def write(tmp_path, text, name="bad.rdr"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def cli_error(capsys, *argv):
    """Run the command in-process; return its first stderr line, after checking exit 2."""
    assert main(list(argv)) == 2
    return capsys.readouterr().err.splitlines()[0]


# -- 1. numbers that would be written as inf or nan ---------------------------------------------

@pytest.mark.parametrize("rules, column", [
    ("rule r: if x < 1e400 then a\n", 16),
    ("rule r: if x > -1e400 then a\n", 16),
    ("rule r: if 1E999 > x then a\n", 12),
    ("rule r: if x < 0 then a\n  meta { m: 1e400 }\n", None),
    ("rule r: if n < 2" + "0" * 308 + " then a\n", 16),  # 2e308: beyond a float
], ids=["condition", "negative", "left-side", "meta", "309-digit-int"])
def test_numbers_beyond_a_float_are_refused_where_they_stand(rules, column):
    err = loads_error(HEADER + rules)
    assert isinstance(err, RuleSyntaxError)
    assert "is beyond the range of a 64-bit float" in err.message
    if column is None:
        assert (err.line, err.column) == (RULE_LINE + 1, 13)
    else:
        assert (err.line, err.column) == (RULE_LINE, column)


def test_a_step_beyond_a_float_is_refused_at_the_number():
    err = loads_error("features { x: float in [-1.0, 1.0] step 1e400 }\nactions { a }\n")
    assert str(err) == ("<string>:1:41: error: number 1e400 is beyond the range of a 64-bit float "
                        "(about ±1.8e308)")


def test_a_step_with_too_many_grid_values_is_refused_at_the_feature():
    err = loads_error("features { x: float in [-1.0, 1.0] step 1e-300 }\nactions { a }\n"
                      "rule r: if x < 0.5 then a\n")
    assert (err.line, err.column) == (1, 15)
    assert "takes about 2e+300 values, more than the limit of 2**53" in err.message


def test_an_int_range_with_too_many_values_is_refused():
    err = loads_error("features { n: int in [0, 1e300] }\nactions { a }\n")
    assert (err.line, err.column) == (1, 15) and "more than the limit of 2**53" in err.message


def test_leading_zeros_and_small_numbers_load_and_reload_identically():
    kb = rdr_advice.loads(HEADER + "rule r: if n < " + "0" * 4000 + "7 and x > 1e-400 then a\n"
                          "  meta { big: " + "9" * 300 + ", tiny: 5e-324 }\n")
    rule = kb.rule("r")
    assert rule.meta == {"big": int("9" * 300), "tiny": 5e-324}
    assert "n < 7 and x > 0.0" in kb.dumps()
    assert rdr_advice.loads(kb.dumps()) == kb


def test_fmt_write_refuses_a_file_with_an_overflowing_number_and_leaves_it_alone(tmp_path, capsys):
    text = HEADER + "rule r: if x < 1e400 then a\n"
    path = write(tmp_path, text)
    assert cli_error(capsys, "fmt", str(path), "--write") == (
        f"{path}:{RULE_LINE}:16: error: number 1e400 is beyond the range of a 64-bit float "
        "(about ±1.8e308)")
    assert path.read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.rdr"]


@pytest.mark.parametrize("condition", [
    Comparison((FeatureRef("x"), math.inf), ("<",)),
    Comparison((FeatureRef("x"), math.nan), ("<",)),
    Comparison((-math.inf, FeatureRef("x")), ("<",)),
    Comparison((FeatureRef("x"), 10 ** 400), ("<",)),
    Not(Comparison((FeatureRef("x"), math.nan), (">",))),
    Membership("n", (math.nan,)),
], ids=["inf", "nan", "left-inf", "huge-int", "nan-inside-not", "nan-member"])
def test_refine_refuses_a_condition_whose_constant_cannot_be_written(condition):
    kb = rdr_advice.loads(HEADER)
    before = kb.dumps()
    with pytest.raises(RuleError, match="only finite numbers"):
        kb.refine({"x": 0.0, "n": 1, "speed": 1.0}, "a", condition)
    assert kb.dumps() == before


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 10 ** 400])
def test_refine_refuses_meta_numbers_that_cannot_be_written(value):
    kb = rdr_advice.loads(HEADER)
    with pytest.raises(RuleError, match=re.escape("meta value of 'm' is")):
        kb.refine({"x": 0.0, "n": 1, "speed": 1.0}, "a", "x < 0.5", meta={"m": value})
    assert kb.rules == ()


def test_refine_refuses_text_conditions_with_overflowing_numbers_with_a_position():
    kb = rdr_advice.loads(HEADER)
    with pytest.raises(RuleSyntaxError) as info:
        kb.refine({"x": 0.0, "n": 1, "speed": 1.0}, "a", "x < 1e400")
    assert str(info.value).startswith("<condition>:1:5: error: number 1e400 is beyond")


@pytest.mark.parametrize("meta, message", [
    ({"m": math.nan}, "meta 'm' of rule 'r' is nan"),
    ({"m": "left\u202eright"}, "meta 'm' of rule 'r' holds the Bidi control character U+202E"),
], ids=["nan", "bidi"])
def test_dumps_refuses_a_knowledge_base_built_in_code_that_would_not_reload(meta, message):
    loaded = rdr_advice.loads(HEADER + "rule r: if x < 0.5 then a\n")
    rule = loaded.rule("r")
    kb = KnowledgeBase(schema=loaded.schema,
                       rules=[Rule("r", rule.condition, rule.action, meta=meta)])
    with pytest.raises(RuleError, match=re.escape(message)):
        kb.dumps()


def test_dumps_refuses_a_condition_set_in_code_to_nan():
    kb = KnowledgeBase(schema=rdr_advice.loads(HEADER).schema,
                       rules=[Rule("r", Comparison((FeatureRef("x"), math.nan), ("<",)), "a")])
    with pytest.raises(RuleError, match="the condition of rule 'r'"):
        kb.dumps()


finite_floats = st.floats(allow_nan=False, allow_infinity=False)
numbers = st.one_of(finite_floats, st.integers(-(10 ** 300), 10 ** 300))


@st.composite
def extreme_texts(draw):
    """Rule texts whose numbers are drawn from the whole range of floats (and huge ints)."""
    low, high = sorted([draw(finite_floats), draw(finite_floats)])
    grid_low = draw(st.floats(-1e6, 1e6))
    step = draw(st.floats(1e-3, 1e6))
    count = draw(st.integers(1, 50))
    lines = ["features {", f"  x: float in [{low!r}, {high!r}]",
             f"  g: float in [{grid_low!r}, {grid_low + count * step!r}] step {step!r}",
             "  n: int in [-1000000, 1000000]",
             "}", "actions { a, b }"]
    for k in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        feature = draw(st.sampled_from(["x", "g", "n"]))
        value = draw(numbers)
        meta = draw(numbers)
        text = draw(st.text(st.characters(codec="utf-8", exclude_categories=["Cs"],
                                          exclude_characters="\u202a\u202b\u202c\u202d\u202e"
                                                             "\u2066\u2067\u2068\u2069"),
                            max_size=8))
        escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        lines.append(f"rule r{k}: if {feature} {op} {value!r} then a")
        lines.append(f'  meta {{ m: {meta!r}, s: "{escaped}" }}')
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(extreme_texts())
def test_formatted_text_reloads_to_the_same_knowledge_base_at_any_number(text):
    try:
        kb = rdr_advice.loads(text)
    except RuleError as err:  # a drawn text may break a rule (e.g. an empty range); positioned
        assert err.line >= 1 and err.column >= 1, str(err)
        return
    once = kb.dumps()
    again = rdr_advice.loads(once)
    assert again == kb
    assert again.dumps() == once


# -- 2. a non-whole number in an int feature's set -----------------------------------------------

def test_a_non_whole_number_in_an_int_features_set_is_an_error_at_the_number():
    err = loads_error(HEADER + "rule r: if n in {1, 0.9} then a\n")
    assert str(err) == (f"<string>:{RULE_LINE}:21: error: feature 'n' is an int; 0.9 is not a "
                        "whole number (write the integers it may take)")


def test_a_whole_float_in_an_int_features_set_means_the_integer():
    kb = rdr_advice.loads(HEADER + "rule r: if n in {1.0, 3} then a\n")
    assert "n in {1, 3}" in kb.dumps()


# -- 3. no traceback: limits on nesting, size and tokens -----------------------------------------

def nested_rules(levels):
    lines = []
    for k in range(levels):
        lines.append("  " * k + f"rule r{k}: if x < 0.5 then {'ab'[k % 2]}")
        lines.append("  " * k + "  except {")
    lines.append("  " * levels + "}" * levels)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("rules, message", [
    ("rule r: if " + "not " * 1000 + "x < 0 then a\n", "the condition is nested more than"),
    ("rule r: if " + "(x < 0 and " * 500 + "x < 0" + ")" * 500 + " then a\n",
     "the condition is nested more than"),
    ("rule r: if " + "(x < 0 or not " * 200 + "x < 0" + ")" * 200 + " then a\n",
     "the condition is nested more than"),
    (nested_rules(333), "rules are nested more than 100 'except' levels deep"),
    (nested_rules(500), "rules are nested more than 100 'except' levels deep"),
    ("rule r: if n < 1" + "0" * 400 + " then a\n", "is beyond the range of a 64-bit float"),
    ("rule r: if n < 1" + "0" * 5000 + " then a\n", "a number of 5,001 characters is longer"),
    ("rule r" + "x" * 5000 + ": if n < 1 then a\n", "a name of 5,001 characters is longer"),
    ("# " + "c" * 5000 + "\n", "a comment of 5,002 characters is longer"),
], ids=["not-1000", "and-500", "or-not-200", "except-333", "except-500", "int-401-digits",
        "int-5001-digits", "long-name", "long-comment"])
def test_check_refuses_hostile_rules_with_a_positioned_error(tmp_path, capsys, rules, message):
    path = write(tmp_path, HEADER + rules)
    first = cli_error(capsys, "check", str(path))
    assert re.match(re.escape(str(path)) + r":\d+:\d+: error: ", first), first
    assert message in first


def test_nesting_at_the_limits_loads_formats_and_covers(tmp_path, capsys):
    condition = "not " * (MAX_NESTING - 2) + "(x < 0.5 and n > 3 or speed == 1.5)"
    lines = []
    for k in range(MAX_EXCEPT_DEPTH):
        lines.append("  " * k + f"rule r{k}: if {condition} then {'ab'[k % 2]}")
        lines.append("  " * k + "  except {")
    lines[-1:] = []
    text = HEADER + "\n".join(lines) + "\n" + "}" * (MAX_EXCEPT_DEPTH - 1) + "\n"
    path = write(tmp_path, text, "deep.rdr")
    assert main(["check", str(path)]) == 0
    assert main(["coverage", str(path)]) == 0
    assert main(["explain", str(path), "--state", "x=0.0", "--state", "n=5",
                 "--state", "speed=1.5"]) == 0
    assert main(["fmt", str(path), "--write"]) == 0
    capsys.readouterr()
    kb = rdr_advice.load(path)
    assert len(kb.rules) == MAX_EXCEPT_DEPTH and rdr_advice.loads(kb.dumps()) == kb
    # one level more is refused, in both directions
    assert "nested more than" in loads_error(HEADER + "rule r: if not " + condition + " then a\n"
                                             ).message
    with pytest.raises(RuleError, match="levels deep, more than the limit of 100"):
        kb.refine({"x": 0.0, "n": 5, "speed": 1.5}, None, "x < 0.25")


def test_a_condition_nested_too_deeply_in_code_is_refused_by_refine():
    condition = Comparison((FeatureRef("x"), 0.5), ("<",))
    for _ in range(MAX_NESTING + 1):
        condition = Not(condition)
    kb = rdr_advice.loads(HEADER)
    with pytest.raises(RuleError, match="nested more than 100 levels deep"):
        kb.refine({"x": 0.0, "n": 1, "speed": 1.0}, "a", condition)


def test_a_12_mb_quoted_string_is_refused_without_running_out_of_memory(tmp_path, capsys):
    path = write(tmp_path, 'knowledge_base "' + "a" * 12_000_000 + '"\n' + HEADER)
    first = cli_error(capsys, "check", str(path))
    assert first == (f"{path}:1:{MAX_TEXT_CHARS + 1}: error: the file is longer than the limit of "
                     f"{MAX_TEXT_CHARS:,} bytes; split it into smaller rule files")
    err = loads_error('knowledge_base "' + "a" * 100_000 + '"\n' + HEADER)
    assert str(err) == (f"<string>:1:16: error: a quoted string of 100,002 characters is longer "
                        f"than the limit of {MAX_TOKEN_CHARS:,}")


def test_text_longer_than_the_limit_is_refused_at_the_first_character_past_it():
    text = HEADER + "#" + "x" * 80 + "\n" * MAX_TEXT_CHARS
    err = loads_error(text)
    assert err.message.startswith(f"the text is {len(text):,} characters long, more than the "
                                  "limit")
    assert (err.line, err.column) == (MAX_TEXT_CHARS - len(HEADER) - 81 + RULE_LINE, 1)


def test_check_dev_zero_is_a_positioned_error_without_a_traceback():
    result = subprocess.run([CLI, "check", "/dev/zero"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith(f"/dev/zero:1:{MAX_TEXT_CHARS + 1}: error: the file is "
                                    "longer than the limit")
    assert "Traceback" not in result.stderr


def test_a_file_that_is_not_utf8_is_refused_at_the_bad_byte(tmp_path, capsys):
    path = tmp_path / "latin1.rdr"
    path.write_bytes(HEADER.encode() + "rule r: if x < 0 then a # caf\xe9\n".encode("latin-1"))
    first = cli_error(capsys, "check", str(path))
    assert first.startswith(f"{path}:{RULE_LINE}:30: error: the file is not UTF-8 text")


# -- 4. batch and single-case classification agree ----------------------------------------------

def test_classify_batch_refuses_a_fraction_for_an_int_feature_as_classify_does():
    kb = rdr_advice.loads(HEADER + "rule r: if n > 4 then b\n")
    with pytest.raises(RuleError, match=re.escape("feature 'n' is an int, got 5.5")):
        kb.classify({"x": 0.0, "n": 5.5, "speed": 1.0})
    with pytest.raises(RuleError, match=re.escape("column 'n' is an int feature, got 5.5 in row 1")):
        kb.classify_batch({"n": np.array([5.0, 5.5])})
    assert kb.classify_batch({"n": np.array([5.0, 3.0])}).tolist() == [1, -1]


@pytest.mark.parametrize("op", ["<", "<=", ">", ">=", "==", "!="])
@pytest.mark.parametrize("value", [0.1, -0.3, 0.7])
def test_holds_classify_and_classify_batch_agree_on_float32_values_at_a_bound(op, value):
    kb = rdr_advice.loads(HEADER + f"rule r: if x {op} {value!r} then a\n"
                                   f"rule s: if n in {{3}} then b\n")
    x = np.float32(value)
    case = {"x": x, "n": np.int64(3), "speed": 1.0}
    holds = kb.rule("r").condition.holds(case)
    assert holds == (kb.classify(case).rule == "r")
    assert kb.rule("s").condition.holds(case) is True
    batch = kb.conclude_batch({"x": np.array([x], dtype=np.float32), "n": np.array([3])})
    assert (batch[0] == 0) == holds


# -- 5. reports: off-grid values, API errors, missing files, pipes, Bidi, symlinks ---------------

@pytest.mark.parametrize("condition, column", [
    ("speed in {1.5, 1.2}", 27), ("speed == 1.2", 21), ("1.2 != speed", 12),
])
def test_a_stepped_features_off_grid_value_is_a_warning_at_the_value(condition, column):
    kb = rdr_advice.loads(HEADER + f"rule r: if {condition} then a\n")
    assert [str(w) for w in kb.warnings] == [
        f"<string>:{RULE_LINE}:{column}: warning: 1.2 is not a value of feature 'speed' (its "
        "values are 1.0 + k * 0.5); speed never equals it"]


def test_errors_of_the_python_api_have_no_fake_position():
    kb = rdr_advice.loads(HEADER)
    with pytest.raises(RuleError) as info:
        kb.refine({"x": 0.0, "n": 1, "speed": 1.0}, "a", "x > 0.5")
    assert str(info.value) == ("error: condition 'x > 0.5' is false for the case; a new rule's "
                               "condition must hold for the case it is made for")
    with pytest.raises(RuleError) as info:
        rdr_advice.loads(123)
    assert str(info.value) == "<string>: error: rule text must be a str, got int"
    with pytest.raises(RuleError) as info:
        rdr_advice.loads(HEADER + "rule r: if x < 0 then c\n", path="mine.rdr")
    assert str(info.value).startswith(f"mine.rdr:{RULE_LINE}:23: error: unknown action 'c'")


def test_a_closed_pipe_ends_coverage_quietly():
    rules = "".join(f"rule r{k}: if x < {k / 1000} then a\n" for k in range(300))
    path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"pipe-{os.getpid()}.rdr")
    with open(path, "w") as handle:
        handle.write(HEADER + rules)
    try:
        process = subprocess.Popen([CLI, "coverage", path], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE)
        process.stdout.close()  # the reader is gone before anything is written
        stderr = process.stderr.read().decode()
        assert process.wait(timeout=60) == 141
        assert stderr == ""
    finally:
        os.unlink(path)


BIDI = "\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069"


@pytest.mark.parametrize("char", list(BIDI), ids=[f"U+{ord(c):04X}" for c in BIDI])
@pytest.mark.parametrize("where", ["comment", "string"])
def test_bidi_control_characters_are_refused_where_they_stand(char, where):
    if where == "comment":
        text = HEADER + f"# admin{char} only\nrule r: if x < 0 then a\n"
        line, column = RULE_LINE, 8
    else:
        text = f'knowledge_base "ab{char}c"\n' + HEADER
        line, column = 1, 19
    err = loads_error(text)
    assert isinstance(err, RuleSyntaxError) and (err.line, err.column) == (line, column)
    assert err.message.startswith(f"Bidi control character U+{ord(char):04X} is not allowed")


def test_fmt_write_keeps_a_symbolic_link_and_rewrites_its_target(tmp_path):
    target = write(tmp_path, HEADER + "rule r: if x<0.5   then a\n", "target.rdr")
    link = tmp_path / "link.rdr"
    link.symlink_to("target.rdr")
    assert main(["fmt", str(link), "--write"]) == 0
    assert link.is_symlink() and os.readlink(link) == "target.rdr"
    assert "rule r: if x < 0.5 then a" in target.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.rdr", "target.rdr"]


def test_a_failed_atomic_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    from rdr_advice import store

    path = write(tmp_path, HEADER, "kb.rdr")

    def refuse(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store.os, "replace", refuse)
    with pytest.raises(OSError):
        store.atomic_write_text(path, "new text")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kb.rdr"]
    assert path.read_text() == HEADER


# -- 6. check shows everything in one pass, and says what is wrong directly --------------------

OFF_GRID = (f"warning: 1.2 is not a value of feature 'speed' (its values are 1.0 + k * 0.5); "
            "speed never equals it")


def test_check_prints_the_warnings_after_the_errors_when_a_file_has_both(tmp_path, capsys):
    path = write(tmp_path, HEADER + "rule r1: if speed in {1.2} then a\n"
                                    "rule r2: if velocty > 0 then b\n")
    assert main(["check", str(path)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"{path}:{RULE_LINE + 1}:13: error: unknown feature 'velocty'",
        "rule r2: if velocty > 0 then b",
        " " * 12 + "^",
        f"{path}:{RULE_LINE}:23: {OFF_GRID}",
        "rule r1: if speed in {1.2} then a",
        " " * 22 + "^",
    ]


def test_the_error_of_a_file_with_warnings_carries_them_in_source_order():
    err = loads_error(HEADER + "rule r1: if speed == 1.2 then a\nrule r2: if x > 3 then b\n"
                               "rule r3: if n < 2 then c\n")
    assert [(w.line, w.column) for w in err.warnings] == [(RULE_LINE, 22), (RULE_LINE + 1, 17)]
    assert err.warnings[0].caret() == "rule r1: if speed == 1.2 then a\n" + " " * 21 + "^"
    assert rdr_advice.RuleError("no text").warnings == ()


def test_check_draws_a_caret_under_every_warning_of_a_file_that_loads(tmp_path, capsys):
    path = write(tmp_path, HEADER + "rule r1: if speed in {1.2} then a\n")
    assert main(["check", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        f"{path}:{RULE_LINE}:6: warning: rule 'r1' is unreachable: its condition "
        "'speed in {1.2}' holds for no state",
        "rule r1: if speed in {1.2} then a",
        " " * 5 + "^",
        f"{path}:{RULE_LINE}:23: {OFF_GRID}",
        "rule r1: if speed in {1.2} then a",
        " " * 22 + "^",
    ]
    assert captured.out.endswith("2 warnings\n")


@pytest.mark.parametrize("rules, message", [
    ("rule r1: if x < 0.5 then a\nrule r2: if x > 0 then b\n  case { x: -0.5, n: 1, speed: 1.0 }\n",
     "cornerstone case of rule 'r2' does not satisfy its condition 'x > 0.0' (x = -0.5)"),
    ("rule r2: if x > 0 and speed >= 2 then b\n  case { x: 0.5, n: 1, speed: 1.0 }\n",
     "cornerstone case of rule 'r2' does not satisfy its condition 'x > 0.0 and speed >= 2.0' "
     "(x = 0.5, speed = 1.0)"),
    ("rule p: if n > 3 then a\n  except {\n    rule r2: if x > 0 then b\n"
     "      case { x: 0.5, n: 1, speed: 1.0 }\n  }\n",
     "cornerstone case of rule 'r2' does not satisfy the condition 'n > 3' of its parent rule 'p' "
     "(n = 1)"),
    ("rule r1: if x < 0.5 then a\nrule r2: if x > 0 then b\n  case { x: 0.25, n: 1, speed: 1.0 }\n",
     "cornerstone case of rule 'r2' gets a from rule 'r1', not b"),
    ("rule r2: if x > 0 then b\n  case { x: 0.25, n: 1, speed: 1.0 }\n  except {\n"
     "    rule r3: if n < 5 then none\n  }\n",
     "cornerstone case of rule 'r2' gets none from rule 'r3', not b"),
], ids=["own-condition", "own-condition-two-features", "parent-condition", "taken-by-sibling",
        "taken-by-exception"])
def test_a_cornerstone_that_fails_its_rules_condition_is_reported_directly(rules, message):
    err = loads_error(HEADER + rules)
    assert err.message == message
    assert err.source_line.lstrip().startswith("case {")


def test_classify_with_a_misspelt_key_names_the_unknown_key_with_a_suggestion():
    kb = rdr_advice.loads(HEADER.replace("x:", "position:")
                          + "rule r: if position > 0 then a\n")
    case = {"positon": 0.5, "n": 1, "speed": 1.0}
    with pytest.raises(RuleError, match=re.escape(
            "case is missing feature 'position', which rule conditions read; case has unknown "
            "feature 'positon'; did you mean 'position'?")) as info:
        kb.classify(case)
    assert info.value.suggestion == "position"
    with pytest.raises(RuleError, match=re.escape(
            "unknown feature 'positon'; did you mean 'position'?")):
        kb.schema.check(case)
    with pytest.raises(RuleError, match=re.escape(
            "columns are missing feature 'position'; columns have unknown feature 'positon'; "
            "did you mean 'position'?")):
        kb.classify_batch({"positon": np.array([0.5])})
    with pytest.raises(RuleError) as info:  # no unknown key: the message stays as it was
        kb.classify({"n": 1})
    assert info.value.message == "case is missing feature 'position', which rule conditions read"
