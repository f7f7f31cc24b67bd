"""Batched tabular agents: reproducibility, independence of the batch, persistence, learning."""

import numpy as np
import pytest

from agents.batch_env import make_batch_env
from agents.factory import ClusterConfig, build_tabular_agent
from agents.tabular import PAPER_CONFIGS, QLearningConfig, TabularAgent
from rdr_advice.advice import RuleAdvice, StateEncoder, StateTable
from rdr_advice.agent_names import AgentSpec, resolve_agent
from rdr_advice.errors import ConfigError
from rdr_advice.users import MountainCarOracle, StateUser, preset

MC = "rdr_advice/MountainCar-v0"
CAR = "rdr_advice/SelfDrivingCar-v0"
SMALL_CLUSTERS = ClusterConfig(n_clusters=12, n_init=1, trainer_steps=200)


def agent(name, runs=1, seed=3, env=MC, **kwargs):
    kwargs.setdefault("clusters", SMALL_CLUSTERS)
    return build_tabular_agent(env, resolve_agent(name), seed=seed, runs=runs, **kwargs)


def test_the_papers_parameters_are_the_defaults():
    mc, car = PAPER_CONFIGS[MC], PAPER_CONFIGS[CAR]
    assert (mc.alpha, mc.gamma, mc.epsilon, mc.bins, mc.q_init) == (0.25, 0.9, 0.1, 20, 0.0)
    assert (car.alpha, car.gamma, car.epsilon) == (0.1, 0.999, 0.01)
    assert agent("uql").n_states == 400
    assert agent("uql", env=CAR).n_states == 2**8 * 9


# -- reproducibility and independence of the batch ----------------------------------------
def test_run_7_of_a_batch_of_100_equals_the_same_seed_run_alone():
    batch = agent("uql", runs=100).train(2)
    alone = agent("uql", runs=[7]).train(2)
    assert np.array_equal(batch.steps[7], alone.steps[0])
    assert np.array_equal(batch.rewards[7], alone.rewards[0])
    assert np.array_equal(batch.q[7], alone.q[0])  # finished runs freeze while others go on


@pytest.mark.parametrize("name", ["pi-r", "rule-half", "bpa-r", "broad-half", "pe-r"])
def test_advised_runs_are_independent_of_the_batch(name):
    batch_agent = agent(name, runs=100)
    batch = batch_agent.train(steps=300)
    alone_agent = agent(name, runs=[7])
    alone = alone_agent.train(steps=300)
    assert np.array_equal(batch.q[7], alone.q[0])
    assert batch.episodes_done[7] == alone.episodes_done[0]
    done = alone.episodes_done[0]
    assert np.array_equal(batch.steps[7, :done], alone.steps[0, :done])
    assert np.array_equal(batch.interactions[7, :done], alone.interactions[0, :done])
    probe = np.column_stack([np.linspace(-1.2, 0.6, 50), np.linspace(-0.07, 0.07, 50)])
    for raw in probe:
        big = batch_agent.advice_model.lookup(_states(batch_agent, raw, 100), np.zeros(100, int)
                                              if name == "pe-r" else None)
        one = alone_agent.advice_model.lookup(_states(alone_agent, raw, 1), np.zeros(1, int)
                                              if name == "pe-r" else None)
        assert big.value[7] == one.value[0]


def _states(tab_agent, raw, n):
    from rdr_advice.advice import States

    rows = np.tile(raw, (n, 1))
    return States.from_raw(rows, tab_agent.encoder, key=tab_agent.discretizer(rows))


def test_the_same_seed_gives_the_same_runs_and_another_seed_others():
    first = agent("pi-r", runs=3, seed=5).train(3)
    again = agent("pi-r", runs=3, seed=5).train(3)
    other = agent("pi-r", runs=3, seed=6).train(3)
    assert np.array_equal(first.steps, again.steps) and np.array_equal(first.q, again.q)
    assert not np.array_equal(first.steps, other.steps)


# -- persistence --------------------------------------------------------------------------
def test_a_persistent_agents_user_never_advises_a_covered_state_twice():
    tab = agent("pi-o", runs=3, log_interactions=True)
    result = tab.train(3)
    seen = set()
    enc = StateEncoder(tab.schema)
    for record in result.interaction_log:
        raw = np.array([[record["state"]["position"], record["state"]["velocity"]]])
        key = (record["run"], int(tab.discretizer(raw)[0]))
        assert key not in seen
        seen.add(key)
    assert len(seen) == result.interactions.sum()
    assert enc.dim == 2
    # the non-persistent agent's optimistic user advises every step
    npi = agent("npi-o", runs=2).train(2)
    assert np.array_equal(npi.interactions, npi.steps)


def test_a_persistent_evaluative_user_judges_each_state_action_pair_once():
    tab = agent("pe-o", runs=2, log_interactions=True)
    result = tab.train(2)
    pairs = set()
    for record in result.interaction_log:
        raw = np.array([[record["state"]["position"], record["state"]["velocity"]]])
        pair = (record["run"], int(tab.discretizer(raw)[0]), record["intended"])
        assert pair not in pairs
        pairs.add(pair)
        assert record["advice"] in (1.0, -1.0)


def test_the_rule_agent_needs_two_interactions_with_the_full_knowledge_base():
    result = agent("rule-full", runs=4, log_interactions=True).train(3)
    assert result.interactions.sum(axis=1).tolist() == [2, 2, 2, 2]
    assert {r["source"] for r in result.interaction_log} == {"rule"}
    assert {r["rule"]["name"] for r in result.interaction_log} == {"moving_right", "moving_left"}


def test_no_ppr_always_follows_stored_advice():
    tab = agent("pi-o-noppr", runs=2)
    result = tab.train(2)
    assert tab.ppr.config.schedule == "off"
    assert (result.reuses + result.interactions >= 0.8 * result.steps).all()


# -- learning -----------------------------------------------------------------------------
def random_policy_steps(episodes, runs=4):
    rand = build_tabular_agent(MC, AgentSpec("uql"), seed=9, runs=runs,
                               config=QLearningConfig(epsilon=1.0))
    return rand.train(episodes).steps.mean()


@pytest.mark.parametrize("name", ["npi-r", "pi-r", "pi-r-noppr", "npe-o", "pe-o", "rule-half",
                                  "bpa-r", "broad-half", "state-half"])
def test_each_assisted_kind_learns_faster_than_a_random_policy(name):
    steps = agent(name, runs=4, seed=2).train(8).steps
    assert steps.mean() < 0.8 * random_policy_steps(2)


def test_unassisted_q_learning_beats_a_random_policy_after_40_episodes():
    steps = agent("uql", runs=6, seed=2).train(40).steps
    assert steps[:, -10:].mean() < 0.95 * random_policy_steps(2)
    assert steps[:, -10:].mean() < steps[:, :5].mean()


def test_the_rule_agent_reaches_the_goal_in_fewer_episodes_than_unassisted():
    def first_success(result):
        reached = result.steps < 1000
        return np.where(reached.any(axis=1), reached.argmax(axis=1), result.steps.shape[1])

    rule = first_success(agent("rule-full", runs=6, seed=4).train(15))
    uql = first_success(agent("uql", runs=6, seed=4).train(15))
    assert rule.mean() + 3 <= uql.mean()


# -- step budgets, the car, validation ----------------------------------------------------
def test_a_step_budget_steps_every_run_exactly_that_often():
    result = agent("pi-r", runs=3).train(steps=1500)
    assert result.info["batch_steps"] == 1500
    for i in range(3):
        done = result.episodes_done[i]
        assert (result.steps[i, :done] > 0).all() and (result.steps[i, done:] == -1).all()
        assert result.steps[i, :done].sum() <= 1500


def test_tabular_agents_drive_the_self_driving_car():
    uql = agent("uql", runs=2, env=CAR).train(3)
    assert uql.steps.shape == (2, 3) and (uql.steps > 0).all()
    rule = agent("rule-avoid", runs=2, env=CAR).train(3)
    assert (rule.interactions.sum(axis=1) <= 2).all()


def test_invalid_training_requests_are_refused():
    tab = agent("uql")
    with pytest.raises(ConfigError, match="exactly one of episodes= and steps="):
        tab.train(3, steps=10)
    with pytest.raises(ConfigError, match="episodes must be a positive int"):
        tab.train(0)
    env = make_batch_env(MC, 1, 0)
    user = StateUser(MountainCarOracle(), preset("optimistic"), "evaluative")
    with pytest.raises(ConfigError, match="the user gives evaluative advice"):
        TabularAgent(env, seed=0, user=user)
    with pytest.raises(ConfigError, match="keeps advice that comes with rules"):
        TabularAgent(env, seed=0, advice_model=RuleAdvice(1, env.schema),
                     user=StateUser(MountainCarOracle(), preset("optimistic")))
    with pytest.raises(ConfigError, match="holds 2 runs"):
        TabularAgent(env, seed=0, advice_model=StateTable(2, 400, 3))
    with pytest.raises(ConfigError, match="alpha must be a number in"):
        QLearningConfig(alpha=2.0)
    with pytest.raises(ConfigError, match="not defined for rdr_advice/MountainCar-v0"):
        agent("rule-avoid")


def test_car_runs_are_independent_of_the_batch():
    batch = agent("pi-r", runs=3, env=CAR).train(2)
    alone = agent("pi-r", runs=[2], env=CAR).train(2)
    assert np.array_equal(batch.steps[2], alone.steps[0])
    assert np.array_equal(batch.q[2], alone.q[0])


@pytest.mark.parametrize("clusters, advice", [
    (ClusterConfig(online=True, radius=0.15), "informative"),
    (SMALL_CLUSTERS, "evaluative"),
], ids=["online clusters", "evaluative k-means"])
def test_cluster_variants_train(clusters, advice):
    kind = "broad" if advice == "informative" else "bpa"
    tab = build_tabular_agent(MC, AgentSpec(kind, "half" if kind == "broad" else "optimistic",
                                            advice), seed=1, runs=2, clusters=clusters)
    result = tab.train(3)
    assert (result.steps > 0).all() and result.interactions.sum() > 0


def test_a_person_at_the_terminal_can_stand_in_for_the_simulated_user():
    import io

    from rdr_advice.users import ConsoleUser

    env = make_batch_env(MC, 1, 0, max_episode_steps=30)
    typed = io.StringIO("push_right if velocity >= 0\n" + "\n" * 200)
    person = ConsoleUser(env.schema, input=typed, output=io.StringIO())
    tab = TabularAgent(env, seed=0, config=QLearningConfig(max_episode_steps=30),
                       advice_model=RuleAdvice(1, env.schema), user=person, log_interactions=True)
    result = tab.train(2)
    assert result.interactions.sum() == 1
    assert result.interaction_log[0]["rule"]["condition"] == "velocity >= 0"
    assert [r.name for r in tab.advice_model.kbs[0].rules] == ["advice"]


def test_each_car_has_its_own_stream_for_starts_and_restarts():
    from envs.mountain_car import MountainCarVectorEnv

    seeds = [np.random.SeedSequence(5, spawn_key=(i,)) for i in range(30)]
    batch = MountainCarVectorEnv(30, max_episode_steps=50)
    single = MountainCarVectorEnv(1, max_episode_steps=50)
    batch.reset(options={"seeds": seeds})
    single.reset(options={"seeds": [seeds[12]]})
    rng = np.random.default_rng(0)
    for _ in range(400):
        actions = rng.integers(0, 3, 30)
        _, terminated, truncated = batch.advance(actions)
        _, t1, u1 = single.advance(actions[12:13])
        assert batch.position[12] == single.position[0]
        batch.restart(terminated | truncated)
        single.restart(t1 | u1)
    with pytest.raises(ConfigError, match="one seed per car"):
        batch.reset(options={"seeds": seeds[:3]})


def test_the_fast_path_steps_like_step():
    from envs.mountain_car import MountainCarVectorEnv

    fast, slow = MountainCarVectorEnv(20), MountainCarVectorEnv(20)
    fast.reset(seed=3)
    slow.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(200):
        actions = rng.integers(0, 3, 20)
        reward, terminated, truncated = fast.advance(actions)
        obs, reward2, terminated2, truncated2, _ = slow.step(actions)
        assert np.array_equal(fast.position, slow.position) and np.array_equal(reward, reward2)
        assert np.array_equal(terminated, terminated2) and not terminated.any()


def test_recorded_rewards_are_the_environments_not_the_shaped_ones():
    result = agent("npe-o", runs=2).train(2)
    assert result.interactions.sum() > 0
    assert np.array_equal(result.rewards, -result.steps.astype(float))
    car = agent("pe-o", runs=2, env=CAR).train(2)  # the car's reward varies: summed step by step
    assert np.isfinite(car.rewards).all() and (car.rewards != 0).any()


def test_an_interrupted_training_keeps_the_episodes_that_finished():
    def stop_at(total):
        seen = []

        def progress(n):
            seen.append(n)
            if sum(seen) >= total:
                raise KeyboardInterrupt
        return progress

    agent = build_tabular_agent(MC, resolve_agent("pi-r"), seed=3, runs=2)
    with pytest.raises(KeyboardInterrupt) as stopped:
        agent.train(50, progress=stop_at(3))
    result = stopped.value.result
    assert (result.episodes_done >= 3).all() and result.steps.shape[1] == result.episodes_done.max()
    whole = build_tabular_agent(MC, resolve_agent("pi-r"), seed=3, runs=2).train(3)
    assert np.array_equal(result.steps[:, :3], whole.steps)
    for i, done in enumerate(result.episodes_done):
        assert (result.steps[i, done:] == -1).all() and np.isnan(result.rewards[i, done:]).all()
