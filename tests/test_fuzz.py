"""Random and mutated rule texts raise only RuleError, with a position inside the text."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import RuleError

from .kb_examples import VALLEY
from .strategies import kb_texts

TOKENS = ["rule", "if", "then", "and", "or", "not", "(", ")", "{", "}", "case", "except", ":",
          ",", "<", "<=", "==", "position", "velocity", "blocked", "mode", "park", "-0.5", "3",
          "none", "push_left", "features", "actions", "float", "in", "[", "]", "step", "\n", '"x"',
          "meta", "default", "env", "enum", "bool", "true", "#", "é", "\t",
          # extreme input (issue 14): numbers beyond a float, deep nesting, Bidi controls
          "1e400", "-1e400", "9" * 310, "1e-300", "not " * 120, "(" * 120, "\u202e", "\u2066"]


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
