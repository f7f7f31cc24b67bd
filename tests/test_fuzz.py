"""Random and mutated rule texts raise only RuleError, with a position inside the text; texts
that load (extreme numbers, nesting at the limits, random knowledge bases) format to text that
loads to the same knowledge base, formats to itself and classifies as before, in the library and
on the command line."""

import contextlib
import io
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
from rdr_advice import RuleError
from rdr_advice.cli import main
from rdr_advice.limits import MAX_EXCEPT_DEPTH, MAX_NESTING, MAX_TOKEN_CHARS

from .kb_examples import HEADER, VALLEY
from .strategies import cases, kb_texts

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")

TOKENS = ["rule", "if", "then", "and", "or", "not", "(", ")", "{", "}", "case", "except", ":",
          ",", "<", "<=", "==", "position", "velocity", "blocked", "mode", "park", "-0.5", "3",
          "none", "push_left", "features", "actions", "float", "in", "[", "]", "step", "\n", '"x"',
          "meta", "default", "env", "enum", "bool", "true", "#", "é", "\t",
          # extreme input (issue 14): numbers beyond a float, deep nesting, Bidi controls
          "1e400", "-1e400", "9" * 310, "1e-300", "not " * 120, "(" * 120, "\u202e", "\u2066"]


def loads_error(text):
    with pytest.raises(RuleError) as info:
        rdr_advice.loads(text)
    return info.value


def assert_positioned(text):
    try:
        rdr_advice.loads(text)
    except RuleError as err:
        lines = max(1, len(text.splitlines()) + 1)
        assert 1 <= err.line <= lines, (err.line, lines, str(err))
        assert err.column >= 1, str(err)
        assert str(err).startswith(f"<string>:{err.line}:{err.column}: error: ")
        for one in getattr(err, "errors", [err]):
            assert 1 <= one.line <= lines and one.column >= 1, str(one)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_random_text_raises_only_positioned_rule_errors(text):
    assert_positioned(text)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(TOKENS), max_size=40).map(" ".join))
def test_token_soup_raises_only_positioned_rule_errors(text):
    assert_positioned(text)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_valid_files_raise_only_positioned_rule_errors(data):
    text = data.draw(st.one_of(st.just(VALLEY), kb_texts()))
    for _ in range(data.draw(st.integers(1, 4))):
        if not text:
            break
        i = data.draw(st.integers(0, len(text) - 1))
        op = data.draw(st.sampled_from(["delete", "insert", "replace", "swap_token"]))
        if op == "delete":
            j = data.draw(st.integers(i, min(len(text), i + 12)))
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + data.draw(st.sampled_from(TOKENS)) + text[i:]
        elif op == "replace":
            text = text[:i] + data.draw(st.characters(codec="utf-8")) + text[i + 1:]
        else:
            text = text.replace(data.draw(st.sampled_from(TOKENS[:30])),
                                data.draw(st.sampled_from(TOKENS)), 1)
    assert_positioned(text)


# -- extreme numbers, deep nesting and "formatted text reloads" (issue 14) ----------------------
#
# A text either loads, and then its canonical text (``kb.dumps()``, ``rdr-advice fmt``) loads to
# the same knowledge base, formats to itself and classifies every case as the original does; or
# it is refused with a positioned RuleError (never another exception).

FAST = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: spellings of numbers at and past the limits of a 64-bit float and of a token
NUMBER_TEXTS = [
    "1e308", "-1e308", "1.7976931348623157e308", "-1.7976931348623157e308",
    "1.7976931348623159e308",  # rounds to inf: refused
    "5e-324", "-5e-324", "4.9e-324", "2e-324", "1e-400", "-1e-400", "2.2250738585072014e-308",
    "2.225073858507201e-308", "-0.0", "0.0", "-0", "0", "+0", "1E5", "1e16", "0.1",
    "1" + "0" * 308,  # 1e308 as an int: finite
    "2" + "0" * 308, "9" * 309,  # beyond a float: refused
    "0" * 4000 + "7", "0" * 4095 + "1",  # a token of 4,096 characters: the limit
    "0" * 4096 + "1",  # one character more: refused
    "1." + "0" * 300 + "1", "9007199254740993", "-9223372036854775809",
    "123456789012345678901234567890",
]


def number_text(draw):
    return draw(st.one_of(
        st.sampled_from(NUMBER_TEXTS),
        st.floats(allow_nan=False, allow_infinity=False).map(repr),
        st.integers(-(10 ** 30), 10 ** 30).map(str),
    ))


def near(value: float) -> list[float]:
    """``value`` and the floats just beside it."""
    return [value, math.nextafter(value, -math.inf), math.nextafter(value, math.inf)]


@st.composite
def extreme_number_texts(draw):
    """A file whose ranges, steps, constants and meta numbers are near the limits, and the
    numbers of cases at and beside every bound and grid value (drawn with the text)."""
    low, high = sorted([draw(st.floats(-1e308, 1e308)), draw(st.floats(-1e308, 1e308))])
    if draw(st.booleans()):
        low, high = sorted(draw(st.sampled_from([(-1e308, 1e308), (-5e-324, 5e-324),
                                                 (-0.0, 0.0), (0.0, 5e-324), (-1.0, 1.0)])))
    g0 = draw(st.sampled_from([0.0, -1.0, 1e-300, -1e15, 0.1]))
    step = draw(st.sampled_from([0.5, 0.1, 1e-3, 1e-300, 3.0, 1e15, 2.0 ** -40]))
    count = draw(st.integers(1, 40))
    g1 = g0 + count * step
    n0, n1 = sorted([draw(st.integers(-(2 ** 52), 2 ** 52)), draw(st.integers(-(2 ** 52), 2 ** 52))])
    lines = ["features {", f"  x: float in [{low!r}, {high!r}]", f"  g: float in [{g0!r}, {g1!r}]"
             f" step {step!r}", f"  n: int in [{n0}, {n1}]", "  b: bool", "}", "actions { a, c }"]
    at_x = [v for bound in (low, high, 0.0) for v in near(bound)]
    at_g = [g0 + k * step for k in (0, 1, count // 2, count)] + near(g1) + [g0 + 0.5 * step]
    at_n = [n0, n1, (n0 + n1) // 2]
    spelt = {"x": at_x, "g": at_g, "n": at_n}
    for k in range(draw(st.integers(1, 5))):
        feature = draw(st.sampled_from(["x", "g", "n"]))
        if draw(st.booleans()):
            value = number_text(draw)
        else:
            value = repr(draw(st.sampled_from(spelt[feature])))
        op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        if feature != "x" and draw(st.booleans()):
            values = ", ".join([value] + [repr(draw(st.sampled_from(spelt[feature])))
                                          for _ in range(draw(st.integers(0, 2)))])
            condition = f"{feature} in {{{values}}}"
        elif draw(st.booleans()):
            condition = f"{value} {op} {feature}"
        else:
            condition = f"{feature} {op} {value}"
        if draw(st.booleans()):
            condition += " and not b"
        lines.append(f"rule r{k}: if {condition} then {draw(st.sampled_from(['a', 'c', 'none']))}")
        if draw(st.booleans()):
            lines.append(f"  meta {{ m: {number_text(draw)} }}")
    cases = [dict(x=draw(st.sampled_from(at_x)), g=draw(st.sampled_from(at_g)),
                  n=draw(st.sampled_from(at_n)), b=draw(st.booleans())) for _ in range(6)]
    return "\n".join(lines) + "\n", cases


def assert_reloads(kb, cases=()):
    """The canonical text of ``kb`` loads to ``kb``, formats to itself and classifies ``cases``
    (those that are cases of the schema) as ``kb`` does, one at a time and in a batch."""
    once = kb.dumps()
    again = rdr_advice.loads(once)
    assert again == kb
    assert again.dumps() == once
    valid = []
    for case in cases:
        try:
            valid.append(kb.schema.check(case))
        except RuleError:
            continue
    for case in valid:
        assert again.classify(case) == kb.classify(case), case
    if valid:
        columns = {name: np.array([case[name] for case in valid]) for name in kb.schema.names}
        assert (again.classify_batch(columns) == kb.classify_batch(columns)).all()
    return once


def load_or_positioned(text):
    """The knowledge base of ``text``, or ``None`` after checking that its refusal is a
    positioned RuleError."""
    try:
        return rdr_advice.loads(text)
    except RuleError:
        assert_positioned(text)
        return None


@FAST
@given(extreme_number_texts())
def test_numbers_near_the_limits_load_and_reload_or_are_refused_where_they_stand(drawn):
    text, cases = drawn
    kb = load_or_positioned(text)
    if kb is not None:
        assert_reloads(kb, cases)


@pytest.mark.parametrize("spelling", NUMBER_TEXTS, ids=lambda s: s if len(s) < 24 else
                         f"{s[:8]}...{len(s)}-chars")
def test_every_extreme_spelling_loads_and_reloads_or_is_refused_at_the_number(spelling):
    text = HEADER + f"rule r: if position < {spelling} then push_left\n  meta {{ m: {spelling} }}\n"
    kb = load_or_positioned(text)
    beyond = not math.isfinite(float(spelling)) or len(spelling) > MAX_TOKEN_CHARS
    assert (kb is None) == beyond
    if kb is not None:
        assert_reloads(kb, [dict(position=p, velocity=0.0, blocked=False, speed=1.0, mode="park")
                            for p in (-1.2, -0.0, 0.0, 5e-324, 0.6)])
    else:
        err = loads_error(text)
        assert (err.line, err.column) == (HEADER.count("\n") + 1, 23)


# nesting: each wrapper adds one level of not / and / or, except parentheses, which add none
LEAVES = ["blocked", "position < 0.1", "mode == park", "speed in {1.0, 2.0}",
          "-0.2 < position <= 0.1", "velocity >= 0.0", "blocked == false", "true"]


@st.composite
def nested_conditions(draw, levels):
    """A condition of exactly ``levels`` levels of not / and / or (and some parentheses)."""
    text = draw(st.sampled_from(LEAVES))
    done = 0
    while done < levels:
        wrap = draw(st.sampled_from(["not", "and", "or", "paren"]))
        leaf = draw(st.sampled_from(LEAVES))
        if wrap == "paren":
            text = f"({text})"
            continue
        done += 1
        text = {"not": f"not ({text})", "and": f"({text} and {leaf})",
                "or": f"({leaf} or {text})"}[wrap]
    return text


@settings(FAST, max_examples=20)
@given(st.data())
def test_conditions_nested_near_the_limit_load_and_reload_exactly_up_to_it(data):
    levels = data.draw(st.integers(MAX_NESTING - 3, MAX_NESTING + 3), label="levels")
    condition = data.draw(nested_conditions(levels))
    text = HEADER + f"rule deep: if {condition} then push_left\n"
    kb = load_or_positioned(text)
    assert (kb is not None) == (levels <= MAX_NESTING)
    if kb is None:
        assert "nested more than 100 levels deep" in loads_error(text).message
    else:
        assert_reloads(kb, [data.draw(cases()) for _ in range(5)])


@settings(FAST, max_examples=8)
@given(st.data())
def test_except_blocks_nested_near_the_limit_load_and_reload_exactly_up_to_it(data):
    levels = data.draw(st.integers(MAX_EXCEPT_DEPTH - 2, MAX_EXCEPT_DEPTH + 2), label="levels")
    lines = []
    for k in range(levels):
        condition = data.draw(nested_conditions(data.draw(st.integers(0, 3))))
        lines.append("  " * k + f"rule r{k}: if {condition} then "
                     + ("push_left" if k % 2 else "push_right"))
        lines.append("  " * k + "  except {")
    lines[-1:] = []
    text = HEADER + "\n".join(lines) + "\n" + "}" * (levels - 1) + "\n"
    kb = load_or_positioned(text)
    assert (kb is not None) == (levels <= MAX_EXCEPT_DEPTH)
    if kb is None:
        assert "levels deep" in loads_error(text).message
    else:
        assert_reloads(kb, [data.draw(cases()) for _ in range(5)])


@pytest.mark.parametrize("depth", [MAX_NESTING + 1, 1000, 3000])
def test_parentheses_alone_nest_no_level(depth):
    kb = rdr_advice.loads(HEADER + "rule r: if " + "(" * depth + "blocked" + ")" * depth
                          + " then push_left\n")
    assert "rule r: if blocked then push_left" in assert_reloads(kb)


# formatted text reloads, for random valid knowledge bases with cornerstones

@FAST
@given(kb_texts(), st.lists(cases(), min_size=1, max_size=8))
def test_formatted_text_reloads_identically_and_classifies_every_case_as_before(text, drawn):
    kb = rdr_advice.loads(text)
    assert_reloads(kb, drawn)
    for case in drawn[:3]:  # cornerstones: the cases the rules conclude, written and reread
        rule = kb.classify(case).rule
        if rule is not None:
            kb.add_cornerstone(rule, case)
    once = assert_reloads(kb, drawn)
    again = rdr_advice.loads(once)
    assert again.cornerstones() == kb.cornerstones() and again.cornerstone_errors() == []


def run_cli(*argv):
    """``rdr-advice ARGV`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(argv))
    return status, out.getvalue(), err.getvalue()


def assert_cli_refusal(path, status, err):
    assert status == 2, err
    assert re.match(re.escape(str(path)) + r":\d+:\d+: error: ", err), err
    assert "Traceback" not in err


@settings(FAST, max_examples=20)
@given(st.one_of(kb_texts(), extreme_number_texts().map(lambda drawn: drawn[0]),
                 st.integers(MAX_NESTING - 1, MAX_NESTING + 1).flatmap(nested_conditions).map(
                     lambda c: HEADER + f"rule deep: if {c} then push_left\n")))
def test_fmt_and_check_on_the_command_line_agree_with_the_library(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "kb.rdr"
    path.write_text(text, encoding="utf-8")
    try:
        canonical = rdr_advice.loads(text).dumps()
    except RuleError:
        canonical = None
    status, out, err = run_cli("fmt", str(path))
    if canonical is None:
        assert_cli_refusal(path, status, err)
        assert_cli_refusal(path, *run_cli("check", str(path))[::2])
        return
    assert status == 0 and out == canonical, err
    path.write_text(out, encoding="utf-8")
    assert run_cli("fmt", str(path))[:2] == (0, canonical)  # idempotent
    status, out, err = run_cli("check", str(path))
    assert status == 0 and out.startswith(f"{path}: ok: "), err
    assert "Traceback" not in err


def test_the_installed_command_formats_extreme_input_and_refuses_deep_input(tmp_path):
    extreme = tmp_path / "extreme.rdr"
    extreme.write_text(HEADER + "rule r: if position < 1e308 and -5e-324 < velocity then none\n"
                       "  meta { big: " + "9" * 300 + ", tiny: 5e-324, zero: -0.0 }\n")
    result = subprocess.run([CLI, "fmt", str(extreme)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert rdr_advice.loads(result.stdout) == rdr_advice.load(extreme)
    deep = tmp_path / "deep.rdr"
    deep.write_text(HEADER + "rule r: if " + "not " * (MAX_NESTING + 1) + "blocked then none\n")
    result = subprocess.run([CLI, "check", str(deep)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"{deep}:{HEADER.count(chr(10)) + 1}:")
    assert ": error: the condition is nested more than 100 levels deep" in result.stderr
