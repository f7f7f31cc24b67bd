"""The paper's claims judged on a summary (rdr_advice.experiments.claims)."""

import numpy as np
import pytest

from rdr_advice.errors import ConfigError
from rdr_advice.experiments import experiment, summarise
from rdr_advice.experiments.claims import (CLAIMS, NOT_REPRODUCED, PARTLY, REPRODUCED, VERDICTS,
                                           About, AtLeast, Beats, Threshold, evaluate_claims,
                                           schedules_of, sensitivity_claims)
from rdr_advice.experiments.records import RunRecord


def agent(runs=3, **metrics):
    """A summary agent: each metric given as (mean, lo, hi) or a number (longest_episode)."""
    out = {"runs": runs}
    for name, value in metrics.items():
        out[name] = value if not isinstance(value, tuple) else {
            "mean": value[0], "ci95": [value[1], value[2]]}
    return out


def judge(spec, **agents):
    claims = evaluate_claims({"experiment": "x", "agents": agents}, table={"x": (spec,)})
    return claims[0] if claims else None


FEWER = Beats("A ends with fewer steps than B", "[NCA] Fig. 6", "final_steps", "lower",
              (("a", "b"),))


@pytest.mark.parametrize("a, b, verdict", [
    ((200, 190, 210), (300, 290, 310), REPRODUCED),       # better, intervals apart
    ((200, 150, 250), (230, 210, 260), PARTLY),           # better, intervals overlap
    ((300, 290, 310), (200, 190, 210), NOT_REPRODUCED),   # worse
    ((250, 240, 260), (250, 240, 260), NOT_REPRODUCED),   # equal is not better
], ids=["apart", "overlap", "worse", "equal"])
def test_a_comparison_is_judged_by_its_means_and_intervals(a, b, verdict):
    claim = judge(FEWER, a=agent(final_steps=a), b=agent(final_steps=b))
    assert claim.verdict == verdict
    assert claim.claim == "A ends with fewer steps than B" and claim.paper == "[NCA] Fig. 6"
    assert claim.ours.startswith("final steps per episode: a ")


def test_one_run_shows_no_interval_so_a_comparison_is_at_most_partly():
    claim = judge(FEWER, a=agent(runs=1, final_steps=(200, 200, 200)),
                  b=agent(final_steps=(300, 290, 310)))
    assert claim.verdict == PARTLY
    assert "a 200 (1 run: no interval) vs b 300 [290, 310]" in claim.ours


def test_a_factor_scales_the_other_agent():
    tenth = Beats("A needs at most a tenth of B's interactions", "[NCA] Table 6",
                  "total_interactions", "lower", (("a", "b"),), factor=0.1)
    b = agent(total_interactions=(250, 240, 260))
    assert judge(tenth, a=agent(total_interactions=(2, 1, 3)), b=b).verdict == REPRODUCED
    assert judge(tenth, a=agent(total_interactions=(20, 10, 30)), b=b).verdict == PARTLY
    assert judge(tenth, a=agent(total_interactions=(30, 28, 32)), b=b).verdict == NOT_REPRODUCED
    assert "(x0.1: 25.0)" in judge(tenth, a=agent(total_interactions=(2, 1, 3)), b=b).ours


def test_several_pairs_combine_into_one_verdict():
    spec = Beats("persistent needs fewer", "[NCA] Table 5", "total_interactions", "lower",
                 (("p1", "n1"), ("p2", "n2"), ("p3", "n3")))
    good, bad = (1, 0, 2), (100, 90, 110)
    all_good = dict(p1=agent(total_interactions=good), n1=agent(total_interactions=bad),
                    p2=agent(total_interactions=good), n2=agent(total_interactions=bad))
    assert judge(spec, **all_good).verdict == REPRODUCED      # p3/n3 not run: judged on two
    assert "p1 " in judge(spec, **all_good).ours and "p3" not in judge(spec, **all_good).ours
    mixed = {**all_good, "p2": agent(total_interactions=bad), "n2": agent(total_interactions=good)}
    assert judge(spec, **mixed).verdict == PARTLY
    none = {k: agent(total_interactions=bad if k.startswith("p") else good) for k in all_good}
    assert judge(spec, **none).verdict == NOT_REPRODUCED


@pytest.mark.parametrize("a, verdict", [
    ((500, 450, 550), REPRODUCED),          # better
    ((400, 350, 450), REPRODUCED),          # equal
    ((380, 340, 420), PARTLY),              # worse, intervals overlap
    ((100, 80, 120), NOT_REPRODUCED),       # worse, apart
])
def test_at_least_as_good(a, verdict):
    spec = AtLeast("A ends with at least B's reward", "[SEN]", "final_reward", "higher", "a", "b")
    assert judge(spec, a=agent(final_reward=a), b=agent(final_reward=(400, 350, 450))).verdict \
        == verdict


def test_a_bound_on_named_agents():
    spec = Threshold("persistent agents interact on fewer than 1% of steps", "seed",
                     "run_interaction_rate", ("pi-*", "rule-*"), "<", 0.01)
    low, high = (0.004, 0.003, 0.005), (0.2, 0.1, 0.3)
    claim = judge(spec, **{"pi-r": agent(run_interaction_rate=low),
                           "rule-half": agent(run_interaction_rate=low),
                           "npi-r": agent(run_interaction_rate=high)})  # npi-r is not named
    assert claim.verdict == REPRODUCED
    assert claim.ours == ("share of steps with an interaction: 2 of 2 meet < 1.00% (means): "
                          "pi-r 0.40%, rule-half 0.40%")
    some = judge(spec, **{"pi-r": agent(run_interaction_rate=low),
                          "rule-half": agent(run_interaction_rate=high)})
    assert some.verdict == PARTLY and "1 of 2 do not: rule-half 20.00%" in some.ours
    assert judge(spec, **{"pi-r": agent(run_interaction_rate=high)}).verdict == NOT_REPRODUCED
    assert judge(spec, uql=agent(run_interaction_rate=high)) is None     # nobody named was run


def test_a_bound_on_a_number_without_interval():
    spec = Threshold("never reaches the 3,000-step limit", "seed", "longest_episode",
                     ("state-avoid", "rule-avoid"), "<", 3000)
    claim = judge(spec, **{"state-avoid": agent(longest_episode=2999),
                           "rule-avoid": agent(longest_episode=3000)})
    assert claim.verdict == PARTLY and "rule-avoid 3,000" in claim.ours


@pytest.mark.parametrize("steps, verdict", [(50_000, REPRODUCED), (68_000, REPRODUCED),
                                            (80_000, PARTLY), (30_000, PARTLY),
                                            (20_000, NOT_REPRODUCED)])
def test_an_anchor_is_reproduced_within_25_percent_and_partly_within_50(steps, verdict):
    spec = About("pi-o takes about 55,000 steps per run", "[NCA] Table 5", "total_steps",
                 "pi-o", 55_000)
    claim = judge(spec, **{"pi-o": agent(total_steps=(steps, steps - 1, steps + 1))})
    assert claim.verdict == verdict
    assert "from 55,000" in claim.ours


def test_claims_whose_agents_were_not_run_are_left_out():
    summary = {"experiment": "mountain-car",
               "agents": {"uql": agent(final_steps=(300, 290, 310), run_steps=(350, 340, 360)),
                          "pi-r": agent(final_steps=(200, 190, 210), run_steps=(250, 240, 260),
                                        run_interaction_rate=(0.001, 0.0, 0.002))}}
    claims = evaluate_claims(summary)
    assert [c.claim for c in claims] == [
        "PI-R (with PPR) ends with fewer steps than UQL",
        "PI-R uses fewer steps per episode than UQL over the whole run",
        "every persistent agent interacts on fewer than 1% of its steps"]
    assert {c.verdict for c in claims} == {REPRODUCED}
    assert evaluate_claims({"experiment": "no-claims-here", "agents": summary["agents"]}) == []


def test_schedule_templates_give_one_claim_per_schedule():
    keys = ["uql", "pi-r-noppr", "pi-r@constant", "pi-o@constant", "pi-r@entry-step",
            "pe-o@entry-step"]
    assert schedules_of(keys) == ("constant", "entry-step")
    agents = {k: agent(final_steps=(200, 190, 210), total_steps=(55_000, 54_000, 56_000))
              for k in keys}
    agents["uql"] = agent(final_steps=(300, 290, 310))
    agents["pe-o@entry-step"] = agent(total_steps=(50_000, 49_000, 51_000))
    claims = evaluate_claims({"experiment": "ppr-study", "agents": agents})
    texts = [c.claim for c in claims]
    assert texts[:2] == ["pi-r@constant ends with fewer steps than uql",
                         "pi-r@entry-step ends with fewer steps than uql"]
    assert "pi-o@constant takes about 55,000 steps per run (within 25%; 50%: partly)" in texts
    assert not any("pi-o@entry-step" in t or "pe-o@constant" in t for t in texts)  # not run
    pe = [c for c in claims if c.claim.startswith("pe-o@entry-step")][0]
    assert pe.verdict == PARTLY and "-32% from 73,000" in pe.ours
    assert evaluate_claims({"experiment": "ppr-study", "agents": {"uql": agents["uql"]}}) == []


@pytest.mark.parametrize("make, message", [
    (lambda: Beats("c", "p", "final_stepz", "lower", (("a", "b"),)), "unknown claim metric"),
    (lambda: Beats("c", "p", "final_steps", "fewer", (("a", "b"),)), "better must be"),
    (lambda: Beats("c", "p", "final_steps", "lower", ()), "pairs must be"),
    (lambda: Beats("c", "p", "final_steps", "lower", (("a", "b"),), factor=0), "factor"),
    (lambda: Threshold("c", "p", "final_steps", ("a",), "=<", 1), "op must be one of"),
    (lambda: About("c", "p", "total_steps", "a", 100, close=0.6, near=0.5), "close <= near"),
], ids=["metric", "better", "pairs", "factor", "op", "tolerances"])
def test_bad_claim_specs_are_clear_errors(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_every_table_claim_names_a_paper_and_every_verdict_is_one_of_three():
    assert VERDICTS == ("reproduced", "partly", "not reproduced")
    for specs in CLAIMS.values():
        for spec in specs:
            assert spec.paper.startswith(("[NCA]", "[SEN]", "seed"))
            assert "paper-facts" not in spec.paper and "shared/" not in spec.paper


def test_claims_are_computed_from_the_records_by_summarise():
    rng = np.random.default_rng(1)
    episodes = 40

    def runs(key, level, interactions):
        return [RunRecord.from_arrays(key, r, r, np.full(episodes, 300),
                                      rng.normal(level, 5, episodes),
                                      np.full(episodes, interactions)) for r in range(4)]

    records = {"dqn": runs("dqn", -50, 0), "npi-r": runs("npi-r", 100, 20),
               "bpa-r": runs("bpa-r", 110, 1)}
    summary = summarise(experiment("robot"), records, runs=4, episodes=episodes, seed=0)
    verdicts = {c["claim"]: c["verdict"] for c in summary["claims"]}
    assert verdicts["BPA-R collects more reward per episode than the DQN over the run"] == REPRODUCED
    assert verdicts["NPI-R collects more reward per episode than the DQN over the run"] == REPRODUCED
    assert "BPA-R converges earlier than NPI-R" in " ".join(verdicts)
    assert set(summary["claims"][0]) == {"claim", "paper", "ours", "verdict"}
    # the seed claims two things of the robot; fewer interactions is no paper's claim
    assert len(summary["claims"]) == 3
    assert not any("interactions" in c for c in verdicts)


def test_every_robot_and_car_claim_quotes_the_sentence_it_comes_from():
    for name in ("robot", "self-driving-car"):
        for spec in CLAIMS[name]:
            assert '"' in spec.paper, spec.claim   # a quoted sentence
            assert "Fig" in spec.paper or "Table" in spec.paper, spec.claim


def test_a_sensitivity_reading_judges_the_same_claims_with_its_agents_in_place():
    fewer = Beats("pi-r ends with fewer steps than uql", "[NCA] Fig. 6", "final_steps", "lower",
                  (("pi-r", "uql"),))
    agents = {"uql": agent(final_steps=(275, 268, 282)),
              "pi-r": agent(final_steps=(274, 260, 290)),
              "pi-r@constant": agent(final_steps=(214, 194, 234))}
    summary = {"experiment": "x", "agents": agents}
    table = {"x": (fewer,)}
    (plain,) = evaluate_claims(summary, table=table)
    (constant,) = sensitivity_claims(summary, "constant", table=table)
    assert plain.verdict == PARTLY and "pi-r 274" in plain.ours
    assert constant.claim == plain.claim
    assert constant.verdict == REPRODUCED and "pi-r 214" in constant.ours
    assert sensitivity_claims(summary, "linear", table=table) == []
