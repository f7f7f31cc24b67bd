"""The error hierarchy (rdr_advice.errors): typed errors that callers catch by type."""

from __future__ import annotations

import pytest

import rdr_advice
from rdr_advice.errors import DuplicateRuleName, NothingToRefine, RuleError

VALLEY = """features { position: float in [-1.2, 0.6] }
actions { push_left, push_right }

rule left: if position < -0.5 then push_right
  case { position: -0.7 }
"""


def test_a_duplicate_rule_name_is_a_typed_rule_error_that_names_it():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(DuplicateRuleName, match="a rule named 'left' exists already") as caught:
        kb.refine({"position": -0.9}, "push_left", "position < -0.8", name="left")
    assert caught.value.name == "left"
    assert isinstance(caught.value, RuleError) and isinstance(caught.value, ValueError)


def test_a_rule_that_changes_nothing_is_a_typed_rule_error_with_the_action_and_rule():
    kb = rdr_advice.loads(VALLEY)
    with pytest.raises(NothingToRefine, match="already gets push_right from rule 'left'") as c:
        kb.refine({"position": -0.9}, "push_right", "position < -0.8")
    assert (c.value.action, c.value.rule) == ("push_right", "left")
    with pytest.raises(NothingToRefine, match="from the root"):
        kb.refine({"position": 0.1}, None, "position > 0")


def test_suggestions_for_the_action_a_case_gets_already_are_none():
    kb = rdr_advice.loads(VALLEY)
    assert kb.suggest_conditions({"position": -0.9}, "push_right") == []
