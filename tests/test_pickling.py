"""Knowledge bases, advice models and users cross to worker processes (issue 13): each is sent,
after it has built its caches (compiled views, cell tables, chains of closures), to a worker of
a spawn-context process pool, which classifies or advises with it; the answers equal the
parent's."""

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import rdr_advice
from rdr_advice.advice import (BroadAdvice, HandedRule, KMeansAdvice, NoAdvice,
                               OnlineClusterAdvice, RuleAdvice, StateEncoder, States, StateTable)
from rdr_advice.users import (SOURCE_POLICY, KnowledgeOracle, Query, RulesThenStates, RuleUser,
                              SelfDrivingCarOracle, StateUser, UserProfile)

ROOT = Path(__file__).resolve().parent.parent
N_RUNS = 3


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as ex:
        yield ex


@pytest.fixture(scope="module")
def kb():
    return rdr_advice.load(ROOT / "examples" / "cartpole.rdr")


@pytest.fixture(scope="module")
def batches(kb):
    """Ten batches of CartPole-like states (one row per run), random within the ranges."""
    rng = np.random.default_rng(7)
    low = np.array([f.low for f in kb.schema.features])
    high = np.array([f.high for f in kb.schema.features])
    encoder = StateEncoder(kb.schema)
    grid = encoder.discretizer(bins=6)
    out = []
    for _ in range(10):
        raw = low + rng.random((N_RUNS, len(low))) * (high - low)
        out.append(States.from_raw(raw, encoder, key=grid(raw)))
    return out, grid.n_states


# -- what the worker does -----------------------------------------------------------------------
def lookups(model, batches):
    return [tuple(np.asarray(a).tolist() for a in model.lookup(states)) for states in batches]


def classifications(kb, batches):
    single = [[kb.classify(states.case(i)).rule for i in range(states.n)] for states in batches]
    return single, [kb.compiled.conclude_states(states)[0].tolist() for states in batches]


def answers(user, batches, n_actions):
    rng = np.random.default_rng(3)
    out = []
    for states in batches:
        query = Query(states, np.zeros(states.n, dtype=np.int64),
                      np.full(states.n, SOURCE_POLICY), np.zeros(states.n, dtype=bool),
                      tuple(f"a{k}" for k in range(n_actions)))
        response = user.advise(query, rng.random((states.n, user.uniforms_per_step)))
        out.append((response.given.tolist(), response.action.tolist(),
                    {run: rule.condition for run, rule in response.rules.items()}))
    return out


def record_then_lookup(model, batches):
    """Advice recorded in the worker, then looked up there (the caches made again)."""
    states = batches[0]
    model.record(np.arange(states.n), states, np.ones(states.n, dtype=np.int64),
                 rules=[HandedRule("cart_position >= -4.8", "push_right")] * states.n)
    return lookups(model, batches)


def in_worker(pool, function, *args):
    return pool.submit(function, *args).result(timeout=120)


# -- knowledge bases ----------------------------------------------------------------------------
def test_a_knowledge_base_classifies_in_a_worker_as_in_the_parent(pool, kb, batches):
    states, _ = batches
    kb = kb.copy()
    assert kb.compiled.compile_chain()  # the chain of closures ...
    expected = classifications(kb, states)  # ... and the cell table are built
    assert in_worker(pool, classifications, kb, states) == expected
    again = pickle.loads(pickle.dumps(kb))
    assert again == kb and classifications(again, states) == expected


def test_a_compiled_view_pickles_as_its_tree(kb, batches):
    states, _ = batches
    view = kb.compiled
    view.compile_chain()
    twin = pickle.loads(pickle.dumps(view))
    assert twin.names == view.names and twin.actions.tolist() == view.actions.tolist()
    assert [twin.classify(s.case(0)) for s in states] == [view.classify(s.case(0)) for s in states]


# -- advice models ------------------------------------------------------------------------------
def models(kb, n_states):
    return {
        "no advice": NoAdvice(N_RUNS, 2),
        "state table": StateTable(N_RUNS, n_states, 2),
        "rules": RuleAdvice(N_RUNS, kb),
        "rules from an empty base": RuleAdvice(N_RUNS, kb.schema),
        "online clusters": OnlineClusterAdvice(N_RUNS, 2),
        "k-means": KMeansAdvice(N_RUNS, 2, 2),
        "broad": BroadAdvice(RuleAdvice(N_RUNS, kb.schema), OnlineClusterAdvice(N_RUNS, 2)),
    }


@pytest.mark.parametrize("name", ["no advice", "state table", "rules", "rules from an empty base",
                                  "online clusters", "k-means", "broad"])
def test_an_advice_model_looks_up_in_a_worker_as_in_the_parent(pool, kb, batches, name):
    states, n_states = batches
    model = models(kb, n_states)[name]
    if name == "k-means":
        for run in range(N_RUNS):
            model.fit_run(run, np.concatenate([s.vector for s in states]), seed=run)
    runs = np.arange(N_RUNS)
    if name not in ("no advice",):
        rules = ([HandedRule("pole_velocity >= -3.5", "push_left")] * N_RUNS
                 if "rules" in name or name == "broad" else None)
        model.record(runs, states[1], np.zeros(N_RUNS, dtype=np.int64), rules=rules)
    expected = lookups(model, states)  # caches (groups, cell tables, last batch) built
    assert in_worker(pool, lookups, model, states) == expected
    if name in ("rules", "rules from an empty base", "broad"):
        parent = pickle.loads(pickle.dumps(model))
        assert in_worker(pool, record_then_lookup, model, states) == record_then_lookup(parent,
                                                                                        states)


# -- users --------------------------------------------------------------------------------------
def test_users_advise_in_a_worker_as_in_the_parent(pool, kb, batches):
    states, _ = batches
    profile = UserProfile(accuracy=0.8, availability=0.6)
    users = [RuleUser(kb, profile), StateUser(KnowledgeOracle(kb), profile),
             RulesThenStates(RuleUser(kb, profile), StateUser(KnowledgeOracle(kb), profile))]
    for user in users:
        expected = answers(user, states, 2)
        assert in_worker(pool, answers, user, states, 2) == expected, type(user).__name__


def test_an_oracle_of_plain_data_pickles():
    oracle = SelfDrivingCarOracle()
    assert pickle.loads(pickle.dumps(oracle)).__dict__.keys() == oracle.__dict__.keys()
