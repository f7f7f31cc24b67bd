"""rdr_advice.advised.AdvisedStep: the one advised step (lookup -> PPR -> user -> record -> log)."""

import re

import numpy as np
import pytest

import rdr_advice
from agents.factory import build_tabular_agent
from rdr_advice.advice import NoAdvice, RuleAdvice, States, StateTable
from rdr_advice.advised import AdvisedStep
from rdr_advice.agent_names import resolve_agent
from rdr_advice.ppr import PPR, PPRConfig
from rdr_advice.users import (SOURCE_ADVICE, SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE,
                              EpisodeEnd, Response, RuleUser, User, UserProfile)

SCHEMA = rdr_advice.FeatureSchema(features=(rdr_advice.Feature("x", "float", 0.0, 1.0),),
                                  actions=("left", "stay", "right"))
FORWARD = rdr_advice.loads("""
features { x: float in [0.0, 1.0] }
actions { left, stay, right }
rule forward: if x < 0.9 then right
""")


class Scripted(User):
    """Advises ``action`` on the steps listed, and notes what it was shown."""

    def __init__(self, advise_on=(), action=2):
        self.advise_on, self.action = set(advise_on), action
        self.queries, self.ended = [], []
        self.calls = 0

    def advise(self, query, u=None):
        self.queries.append(query)
        given = np.array([self.calls in self.advise_on] * query.states.n)
        self.calls += 1
        if not given.any():
            return Response.silent(query.states.n)
        return Response(given, np.where(given, self.action, -1), np.zeros(query.states.n))

    def episodes_ended(self, ended):
        self.ended.append(ended)


def corridor_step(user, model=None, **kwargs):
    model = model if model is not None else RuleAdvice(1, SCHEMA)
    return AdvisedStep(model, user, PPRConfig(schedule="off"), actions=SCHEMA.actions,
                       rng=np.random.default_rng(0), **kwargs)


def test_a_rule_users_advice_is_executed_counted_kept_and_then_reused():
    trainer = RuleUser(FORWARD, UserProfile(accuracy=1.0, availability=1.0))
    step = corridor_step(trainer, log=True)
    first = step.step({"x": 0.1}, 0)
    assert first.action.tolist() == [2] and first.source.tolist() == [SOURCE_ADVICE]
    assert first.intended.tolist() == [0] and first.given.tolist() == [True]
    assert step.interactions.tolist() == [1]
    assert "rule forward: if x < 0.9 then right" in step.model.kbs[0].dumps()
    second = step.step({"x": 0.5}, 0)  # covered now: PPR "off" always follows the rule
    assert second.source.tolist() == [SOURCE_REUSE] and second.action.tolist() == [2]
    assert second.covered.tolist() == [True] and not second.given.any()
    assert step.interactions.tolist() == [1] and step.reuses.tolist() == [1]
    assert step.log == [{"run": 0, "episode": 0, "step": 0, "state": {"x": 0.1},
                         "intended": "left", "advice": "right", "source": "rule",
                         "rule": {"name": "forward", "condition": "x < 0.9",
                                  "action": "right", "from": "rules:forward"}}]


def test_the_learners_own_action_is_asked_for_only_where_stored_advice_is_not_followed():
    trainer = RuleUser(FORWARD, UserProfile(accuracy=1.0, availability=1.0))
    step = corridor_step(trainer)
    calls = []

    def own():
        calls.append(1)
        return 1, SOURCE_EXPLORE

    assert step.step({"x": 0.1}, own).intended.tolist() == [1]
    assert step.step({"x": 0.2}, own).source.tolist() == [SOURCE_REUSE]
    assert len(calls) == 1


def test_queries_show_the_episode_and_the_step_and_episode_ends_reach_the_user_then_ppr():
    user = Scripted()
    step = AdvisedStep(NoAdvice(1, 3), user, PPRConfig(psi=0.8, decay=0.05),
                       actions=SCHEMA.actions, rng=np.random.default_rng(1))
    for _ in range(3):
        step.step({"x": 0.3}, 1)
    step.end_episode(returns=[-3.0])
    step.step({"x": 0.3}, 1)
    assert [(int(q.episode[0]), int(q.step[0])) for q in user.queries] == [(0, 0), (0, 1),
                                                                            (0, 2), (1, 0)]
    assert [int(q.source[0]) for q in user.queries] == [SOURCE_POLICY] * 4
    (ended,) = user.ended
    assert isinstance(ended, EpisodeEnd)
    assert (ended.runs.tolist(), ended.episodes.tolist(), ended.steps.tolist(),
            ended.rewards.tolist()) == ([0], [0], [3], [-3.0])
    assert step.ppr.psi.tolist() == [0.75]


def test_a_batch_of_runs_is_advised_row_by_row():
    user = Scripted(advise_on={0}, action=0)
    step = AdvisedStep(StateTable(2, 4, 3), user, PPRConfig(schedule="off"),
                       actions=SCHEMA.actions, runs=[7, 9], log=True)
    states = States(2, key=np.array([1, 2]), features={"x": np.array([0.1, 0.2])})
    first = step.step(states, [2, 1], np.zeros((2, 1)))
    assert first.action.tolist() == [0, 0] and step.interactions.tolist() == [1, 1]
    assert [r["run"] for r in step.log] == [7, 9]
    again = step.step(states, np.array([2, 1]), np.zeros((2, 1)))
    assert again.reused.tolist() == [True, True] and again.action.tolist() == [0, 0]


@pytest.mark.parametrize("kwargs, message", [
    (dict(actions=("left", "right")), "2 action names for a model of 3 actions"),
    (dict(actions=SCHEMA.actions, ppr=PPR(None, 2)), "ppr must be a PPRConfig or a PPR of 1 run"),
    (dict(actions=SCHEMA.actions, runs=[0, 1]), "2 run ids for 1 run"),
], ids=["action names", "ppr of other runs", "run ids"])
def test_bad_arguments_are_refused_with_what_was_expected(kwargs, message):
    with pytest.raises(rdr_advice.ConfigError, match=re.escape(message)):
        AdvisedStep(NoAdvice(1, 3), None, **kwargs)


def test_a_rule_model_refuses_a_user_who_advises_single_states():
    with pytest.raises(rdr_advice.ConfigError, match="advises single states"):
        AdvisedStep(RuleAdvice(1, SCHEMA), Scripted(), actions=SCHEMA.actions)


def test_uniforms_of_the_wrong_shape_and_a_missing_rng_are_refused():
    step = AdvisedStep(NoAdvice(1, 3), Scripted(), actions=SCHEMA.actions)
    with pytest.raises(rdr_advice.ConfigError, match=re.escape("rng= (a numpy Generator)")):
        step.step({"x": 0.1}, 0)
    with pytest.raises(rdr_advice.ConfigError, match=re.escape("u must hold 1 uniforms per run")):
        step.step({"x": 0.1}, 0, np.zeros((1, 3)))
    with pytest.raises(rdr_advice.ConfigError, match=re.escape("must be 1 ints in [0, 3)")):
        step.step({"x": 0.1}, 5, np.zeros((1, 1)))


# -- the tabular agent's vectorised step agrees with the component -------------------------
def advised_q_learning(agent, step_budget):
    """TabularAgent.train(steps=...) written with AdvisedStep (informative advice): the same
    uniforms (explore, random action, tie noises, PPR, user), the same Q-learning update."""
    cfg, A, R = agent.config, agent.n_actions, agent.n_runs
    advisor = AdvisedStep(agent.advice_model, agent.user, agent.ppr, actions=agent.schema.actions,
                          runs=agent.runs, log=True)
    q, rows, env = agent.q, np.arange(R), agent.env
    lengths = [[] for _ in range(R)]
    raw, block, t = env.reset(), None, 0
    for g in range(step_budget):
        if block is None or t == block.shape[1]:
            block, t = agent.streams.take_block(), 0
        u = block[:, t]
        t += 1
        explore = u[:, 0] < cfg.epsilon
        choice = u[:, 2:2 + A] * cfg.tie_noise
        choice[explore, (u[explore, 1] * A).astype(np.int64)] += 1e30
        key = agent.discretizer(raw)
        own = (q[rows, key] + choice).argmax(axis=1)
        states = States.from_raw(raw, agent.encoder, key=key)
        action = advisor.step(states, own, u[:, 2 + A:],
                              source=np.where(explore, SOURCE_EXPLORE, SOURCE_POLICY)).action
        raw_next, reward, terminated, truncated = env.step(action)
        target = q[rows, agent.discretizer(raw_next)].max(axis=1) * cfg.gamma
        target[terminated] = 0.0
        target += reward
        q_sa = q[rows, key, action]
        q[rows, key, action] = q_sa + (target - q_sa) * cfg.alpha
        done = terminated | truncated
        if done.any():
            ended = done.nonzero()[0]
            for r in ended:
                lengths[r].append(int(advisor.step_in_episode[r]))
            advisor.end_episode(ended)
            raw_next = env.restart(done)
        raw = raw_next
    return advisor, lengths


@pytest.mark.parametrize("key, ppr", [("rule-half", None), ("pi-r", None), ("npi-o", None),
                                      ("pi-o", PPRConfig(schedule="entry-use")),
                                      ("rule-full", PPRConfig(schedule="entry-step"))])
def test_the_tabular_agents_batched_step_agrees_with_the_advised_step(key, ppr):
    def agent():
        return build_tabular_agent("rdr_advice/MountainCar-v0", resolve_agent(key), seed=3,
                                   runs=[0, 5, 11], ppr=ppr, log_interactions=True)

    batched = agent().train(steps=1500)
    reference = agent()
    advisor, lengths = advised_q_learning(reference, 1500)
    assert np.array_equal(batched.q, reference.q)
    assert batched.interaction_log == advisor.log
    for i in range(3):
        done = int(batched.episodes_done[i])
        assert batched.steps[i, :done].tolist() == lengths[i]
    # the result counts the interactions of finished episodes, the step all of them
    for i, run in enumerate(reference.runs):
        records = [r for r in advisor.log if r["run"] == run]
        assert len(records) == advisor.interactions[i]
        finished = sum(r["episode"] < batched.episodes_done[i] for r in records)
        assert batched.interactions[i].clip(min=0).sum() == finished
    assert advisor.interactions.sum() > 0
