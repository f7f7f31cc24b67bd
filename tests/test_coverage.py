"""Coverage of a knowledge base: exact shares from the conditions, and sampled estimates."""

import itertools
import re
from fractions import Fraction as F

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import ConfigError, KnowledgeBase, Rule, parse_condition
from rdr_advice.conditions import Condition, Not
from rdr_advice.testing import Coverage, coverage

from .strategies import ACTIONS, condition, kb_texts

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

SMALL = """features {
  x: float in [0.0, 2.0]
  b: bool
  n: int in [0, 3]
  s: float in [1.0, 5.0] step 0.5
  mode: enum {red, green, blue}
}
actions { left, right }
rule r1: if x < 0.5 then left
rule r2: if b and n >= 2 then right
  except {
    rule r3: if s in {1.0, 5.0} or mode == blue then none
  }
rule r4: if 0.5 <= x <= 1.5 and mode != red then left
"""

# by hand: x uniform on [0, 2], b 1/2, n 1/4 per value, s 1/9 per value, mode 1/3 per value
SMALL_SHARES = {
    "r1": F(1, 4),
    "r2": F(3, 16) * F(14, 27),
    "r3": F(3, 16) * F(13, 27),
    "r4": F(1, 2) * F(3, 4) * F(2, 3),
}
SMALL_ROOT = 1 - F(1, 4) - F(3, 16) - F(1, 4)


def test_exact_coverage_matches_hand_computed_shares():
    cov = coverage(rdr_advice.loads(SMALL))
    assert cov.method == "exact" and cov.exact and cov.standard_errors is None
    assert dict(cov.per_rule) == pytest.approx({k: float(v) for k, v in SMALL_SHARES.items()})
    assert cov.root == pytest.approx(float(SMALL_ROOT))
    assert cov.per_action["left"] == pytest.approx(0.5)
    assert cov.per_action["right"] == pytest.approx(float(SMALL_SHARES["r2"]))
    assert cov.total == pytest.approx(float(F(1, 2) + SMALL_SHARES["r2"]))
    assert cov.uncovered == pytest.approx(float(SMALL_SHARES["r3"] + SMALL_ROOT))


def test_a_default_action_counts_where_no_rule_fires_and_points_weigh_nothing():
    kb = rdr_advice.loads("""features { x: float in [0.0, 1.0]  k: int in [1, 10] }
actions { go, stop }
default go
rule at_half: if x == 0.5 then stop
rule small_k: if k < 3.5 then stop
rule open_end: if 0.8 < x then none
""")
    cov = coverage(kb)
    assert cov.per_rule["at_half"] == 0.0
    assert cov.per_rule["small_k"] == pytest.approx(0.3)
    assert cov.per_rule["open_end"] == pytest.approx(0.7 * 0.2)
    assert cov.root == pytest.approx(0.7 * 0.8)
    assert dict(cov.per_action) == pytest.approx({"go": 0.56, "stop": 0.3})
    assert cov.total == pytest.approx(0.86) and cov.uncovered == pytest.approx(0.14)


def test_shares_within_a_condition_are_relative_to_it():
    kb = rdr_advice.loads(SMALL)
    cov = coverage(kb, within="b and n >= 2")
    assert cov.within == "b and n >= 2"
    assert cov.per_rule["r1"] == pytest.approx(0.25)
    assert cov.per_rule["r2"] == pytest.approx(0.75 * 14 / 27)
    assert cov.per_rule["r4"] == 0.0
    assert cov.per_action["right"] == pytest.approx(0.75 * 14 / 27)


def test_the_result_is_a_frozen_dataclass_with_read_only_mappings():
    cov = coverage(rdr_advice.loads(SMALL))
    assert isinstance(cov, Coverage)
    with pytest.raises(AttributeError):
        cov.total = 0.0
    with pytest.raises(TypeError):
        cov.per_rule["r1"] = 0.0
    assert set(cov.to_dict()) >= {"method", "total", "uncovered", "per_action", "per_rule", "root"}


def test_sampling_agrees_with_exact_within_four_standard_errors():
    kb = rdr_advice.loads(SMALL)
    exact = coverage(kb)
    sample = coverage(kb, method="sample", samples=40_000, seed=3)
    assert sample.method == "sample" and sample.samples == 40_000 and sample.seed == 3
    errors = sample.standard_errors
    slack = 1 / sample.samples
    assert abs(sample.total - exact.total) <= 4 * errors.total + slack
    for name, share in exact.per_rule.items():
        assert abs(sample.per_rule[name] - share) <= 4 * errors.per_rule[name] + slack, name
    for action, share in exact.per_action.items():
        assert abs(sample.per_action[action] - share) <= 4 * errors.per_action[action] + slack
    assert errors.total == pytest.approx((sample.total * (1 - sample.total) / 40_000) ** 0.5)


def test_sampling_is_deterministic_for_a_seed():
    kb = rdr_advice.loads(SMALL)
    once = coverage(kb, method="sample", samples=2000, seed=11)
    again = coverage(kb, method="sample", samples=2000, seed=11)
    other = coverage(kb, method="sample", samples=2000, seed=12)
    assert once == again
    assert once.per_rule != other.per_rule


class SumAboveOne(Condition):
    """``x + y > 1``: a condition made in code, with no box decomposition."""

    def holds(self, case):
        return case["x"] + case["y"] > 1

    def compile(self):
        return self.holds

    def mask(self, columns, rows):
        return columns["x"] + columns["y"] > 1

    def text(self):
        return "x + y > 1"

    def literals(self):
        return iter(())

    def features(self):
        return frozenset({"x", "y"})


def test_exact_falls_back_to_sampling_where_a_condition_is_not_a_box():
    schema = rdr_advice.loads("features { x: float in [0.0, 1.0]  y: float in [0.0, 1.0] }\n"
                              "actions { up }\n").schema
    kb = KnowledgeBase(schema=schema, rules=[Rule("diagonal", SumAboveOne(), "up")])
    cov = coverage(kb, samples=20_000)
    assert cov.method == "sample"
    assert abs(cov.total - 0.5) <= 4 * cov.standard_errors.total


@pytest.mark.parametrize("kwargs, message", [
    (dict(method="monte-carlo"), "unknown coverage method 'monte-carlo'; expected one of exact, sample"),
    (dict(method="sample", samples=0), "samples must be a positive integer, got 0"),
    (dict(samples=2.5), "samples must be a positive integer, got 2.5"),
    (dict(within="x == 1.0"), "within 'x == 1.0' has zero measure"),
], ids=["unknown-method", "zero-samples", "float-samples", "zero-measure-within"])
def test_bad_arguments_raise_config_error(kwargs, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        coverage(rdr_advice.loads(SMALL), **kwargs)


def test_a_misspelt_within_feature_is_a_rule_error_with_a_suggestion():
    with pytest.raises(rdr_advice.RuleError, match="did you mean 'mode'"):
        coverage(rdr_advice.loads(SMALL), within="mdoe == red")


# -- exact against enumeration, on a schema of discrete features only ------------------------

DISCRETE = """features {
  b: bool
  n: int in [0, 3]
  s: float in [1.0, 3.0] step 0.5
  mode: enum {red, green, blue}
}
actions { left, right, up }
"""

discrete_literals = st.one_of(
    st.sampled_from(["b", "not b", "b == false", "mode == red", "mode != blue",
                     "mode in {green, blue}", "n in {0, 3}", "s in {1.5, 2.0}"]),
    st.builds("n {} {}".format, st.sampled_from(["<", "<=", ">", ">=", "==", "!="]),
              st.sampled_from(["0", "1", "2.5", "3", "-1", "7"])),
    st.builds("s {} {}".format, st.sampled_from(["<", "<=", ">", ">=", "==", "!="]),
              st.sampled_from(["1.0", "1.75", "2.0", "3.0", "0.5"])),
    st.builds("{} < n <= {}".format, st.sampled_from(["0", "1"]), st.sampled_from(["2", "3"])),
)
discrete_conditions = st.recursive(discrete_literals, lambda inner: st.one_of(
    st.builds("{} and {}".format, inner, inner),
    st.builds("({} or {})".format, inner, inner),
    st.builds("not ({})".format, inner)), max_leaves=3)


@st.composite
def discrete_kbs(draw):
    lines, count = [], 0
    for _ in range(draw(st.integers(1, 4))):
        count += 1
        lines.append(f"rule t{count}: if {draw(discrete_conditions)} then "
                     f"{draw(st.sampled_from(['left', 'right', 'up', 'none']))}")
        children = draw(st.integers(0, 2))
        if children:
            lines.append("  except {")
            for _ in range(children):
                count += 1
                lines.append(f"    rule t{count}: if {draw(discrete_conditions)} then "
                             f"{draw(st.sampled_from(['left', 'right', 'up', 'none']))}")
            lines.append("  }")
    default = draw(st.sampled_from(["left", "none"]))
    return DISCRETE + f"default {default}\n" + "\n".join(lines) + "\n"


@SETTINGS
@given(discrete_kbs())
def test_exact_coverage_equals_counting_every_state_of_a_discrete_schema(text):
    kb = rdr_advice.loads(text)
    domains = [f.domain() for f in kb.schema.features]
    every = [dict(zip(kb.schema.names, values)) for values in itertools.product(*domains)]
    by_rule = {r.name: 0 for r in kb.rules}
    by_action = {a: 0 for a in kb.schema.actions}
    for state in every:
        got = kb.classify(state)
        if got.rule is not None:
            by_rule[got.rule] += 1
        if got.action is not None:
            by_action[got.action] += 1
    cov = coverage(kb)
    n = len(every)
    assert dict(cov.per_rule) == pytest.approx({k: v / n for k, v in by_rule.items()}, abs=1e-12)
    assert dict(cov.per_action) == pytest.approx({k: v / n for k, v in by_action.items()},
                                                 abs=1e-12)


# -- properties on random knowledge bases over the example schema -------------------------------

@SETTINGS
@given(kb_texts())
def test_shares_are_consistent(text):
    cov = coverage(rdr_advice.loads(text))
    assert 0.0 <= cov.total <= 1.0
    assert sum(cov.per_action.values()) == pytest.approx(cov.total, abs=1e-12)
    assert cov.total + cov.uncovered == pytest.approx(1.0, abs=1e-12)
    assert sum(cov.per_rule.values()) + cov.root == pytest.approx(1.0, abs=1e-12)
    assert all(0.0 <= share <= 1.0 for share in cov.per_rule.values())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kb_texts())
def test_sampled_total_agrees_with_exact_on_random_kbs(text):
    kb = rdr_advice.loads(text)
    exact = coverage(kb)
    sample = coverage(kb, method="sample", samples=5000, seed=0)
    for action, share in exact.per_action.items():
        assert abs(sample.per_action[action] - share) <= 5 * sample.standard_errors.per_action[action] + 1e-3


def _with_exception(block, parent: str, added):
    """``block`` (rules) with ``added`` as the last exception of rule ``parent``, rebuilt
    (rules are immutable)."""
    return tuple(
        Rule(r.name, r.condition, r.action, cases=r.cases, meta=r.meta,
             children=(*r.children, added) if r.name == parent
             else _with_exception(r.children, parent, added))
        for r in block)


@SETTINGS
@given(kb_texts(), st.data())
def test_adding_an_exception_never_changes_coverage_outside_its_parents_region(text, data):
    kb = rdr_advice.loads(text)
    assume(kb.rules)
    parent = data.draw(st.sampled_from([r.name for r in kb.rules]))
    new_condition = parse_condition(data.draw(condition()), kb.schema)
    action = data.draw(st.sampled_from(ACTIONS))
    added = Rule("added", new_condition, None if action == "none" else action)
    refined = KnowledgeBase(schema=kb.schema, rules=_with_exception(kb.top_rules, parent, added),
                            default=kb.default)
    outside = Not(kb.effective_condition(parent))
    try:
        before = coverage(kb, within=outside)
    except ConfigError:
        assume(False)  # the parent is reached almost everywhere: no outside to compare
    after = coverage(refined, within=outside)
    assert after.per_rule["added"] == 0.0
    assert dict(after.per_action) == pytest.approx(dict(before.per_action), abs=1e-12)
    assert {k: v for k, v in after.per_rule.items() if k != "added"} == pytest.approx(
        dict(before.per_rule), abs=1e-12)
    # and inside the whole space, only the parent's region can change
    whole_before, whole_after = coverage(kb), coverage(refined)
    moved = sum(abs(whole_after.per_action[a] - whole_before.per_action[a])
                for a in kb.schema.actions)
    assert moved <= 2 * _share_of(kb, kb.effective_condition(parent)) + 1e-12


def _share_of(kb, cond):
    """The share of the whole space where ``cond`` holds."""
    probe = KnowledgeBase(schema=kb.schema, rules=[Rule("probe", cond, kb.schema.actions[0])])
    return coverage(probe).total


def test_the_module_docstring_example_runs():
    import doctest

    import rdr_advice.testing

    result = doctest.testmod(rdr_advice.testing)
    assert result.attempted >= 5 and result.failed == 0
