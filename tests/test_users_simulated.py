"""State-based simulated users: the six presets' statistics, coverage, knowledge limits."""

import numpy as np
import pytest

import rdr_advice
from rdr_advice.advice import StateEncoder, States
from rdr_advice.errors import ConfigError
from rdr_advice.users import (PRESETS, SOURCE_POLICY, KnowledgeOracle, Oracle, Query, StateUser,
                              UserProfile, load_knowledge, preset)

SCHEMA = rdr_advice.FeatureSchema(
    features=(rdr_advice.Feature("position", "float", -1.2, 0.6),
              rdr_advice.Feature("velocity", "float", -0.07, 0.07)),
    actions=("push_left", "do_nothing", "push_right"),
)
ENC = StateEncoder(SCHEMA)
N = 20000


class Always(Oracle):
    """Advises one fixed action everywhere."""

    n_actions = 3

    def __init__(self, action):
        self.action = action

    def actions(self, states):
        return np.full(states.n, self.action, dtype=np.int64)


def query(raw, intended=None, covered=None):
    raw = np.asarray(raw, dtype=float).reshape(-1, 2)
    n = raw.shape[0]
    return Query(States.from_raw(raw, ENC),
                 np.zeros(n, dtype=np.int64) if intended is None else intended,
                 np.full(n, SOURCE_POLICY), np.zeros(n, bool) if covered is None else covered,
                 SCHEMA.actions)


def test_the_table_of_users_is_the_papers():
    assert preset("realistic", "informative") == UserProfile(0.94870, 0.47316)
    assert preset("pessimistic", "informative") == UserProfile(0.47435, 0.23658)
    assert preset("realistic", "evaluative") == UserProfile(0.48470, 0.26860)
    assert preset("pessimistic", "evaluative") == UserProfile(0.24235, 0.1343)
    assert preset("optimistic", "evaluative") == UserProfile(1.0, 1.0)
    assert len(PRESETS) == 6


def test_a_misspelt_level_gets_a_suggestion():
    with pytest.raises(ConfigError, match="did you mean 'realistic'"):
        preset("realist")


@pytest.mark.parametrize("level", ["optimistic", "realistic", "pessimistic"])
def test_informative_users_are_as_available_and_accurate_as_their_profile(level):
    profile = preset(level, "informative")
    user = StateUser(Always(2), profile, "informative")
    rng = np.random.default_rng(1)
    response = user.advise(query(np.zeros((N, 2))), rng.random((N, 3)))
    given = response.given
    assert given.mean() == pytest.approx(profile.availability, abs=0.015)
    correct = (response.action[given] == 2).mean()
    assert correct == pytest.approx(profile.accuracy, abs=0.02)
    wrong = response.action[given & (response.action != 2)]
    if wrong.size:  # wrong advice is drawn uniformly among the other actions
        assert set(wrong.tolist()) <= {0, 1}
        assert (wrong == 0).mean() == pytest.approx(0.5, abs=0.05)
    assert (response.action[~given] == -1).all()


@pytest.mark.parametrize("level", ["optimistic", "realistic", "pessimistic"])
def test_evaluative_users_judge_the_action_taken_with_their_accuracy(level):
    profile = preset(level, "evaluative")
    user = StateUser(Always(2), profile, "evaluative")
    rng = np.random.default_rng(2)
    intended = rng.integers(0, 3, N)
    response = user.advise(query(np.zeros((N, 2)), intended=intended), rng.random((N, 3)))
    given = response.given
    assert given.mean() == pytest.approx(profile.availability, abs=0.015)
    truth = np.where(intended == 2, 1.0, -1.0)
    assert set(np.unique(response.evaluation[given])) <= {-1.0, 1.0}
    assert (response.evaluation[given] == truth[given]).mean() == pytest.approx(profile.accuracy,
                                                                                abs=0.02)
    assert (response.evaluation[~given] == 0).all()


def test_users_never_advise_a_covered_state():
    user = StateUser(Always(1), preset("optimistic"), "informative")
    covered = np.array([True, False, True, False])
    response = user.advise(query(np.zeros((4, 2)), covered=covered), np.zeros((4, 3)))
    assert response.given.tolist() == [False, True, False, True]


def test_a_state_based_user_advises_only_inside_its_knowledge():
    half = StateUser(KnowledgeOracle(load_knowledge("half")), preset("optimistic"))
    raw = [[-0.9, 0.01], [-0.9, -0.01], [-0.2, 0.01], [0.3, -0.02]]
    response = half.advise(query(raw), np.zeros((4, 3)))
    assert response.given.tolist() == [True, True, False, False]
    assert response.action.tolist() == [2, 0, -1, -1]


def test_users_need_their_uniforms():
    user = StateUser(Always(1), preset("optimistic"))
    with pytest.raises(ConfigError, match="3 uniforms"):
        user.advise(query([[0.0, 0.0]]), np.zeros((1, 1)))


# -- the [SEN] code's trainer: advising covered states too (silence_covered=False) and reporting
# its true action before the accuracy noise (report_true_action=True); defaults unchanged


def covered_query(covered):
    return query(np.zeros((covered.shape[0], 2)), covered=covered)


def uniforms(seed=0):
    return np.random.default_rng(seed).random((N, 3))


def test_the_default_user_stays_silent_on_covered_states_and_reports_no_true_action():
    user = StateUser(Always(1), UserProfile(1.0, 1.0))
    covered = np.arange(N) % 2 == 0
    response = user.advise(covered_query(covered), uniforms())
    assert np.array_equal(response.given, ~covered)
    assert response.true_action is None and not user.reports_true_action


def test_an_unsilenced_user_advises_covered_states_at_its_availability():
    user = StateUser(Always(1), UserProfile(1.0, 0.5), silence_covered=False)
    covered = np.ones(N, dtype=bool)
    u = uniforms()
    response = user.advise(covered_query(covered), u)
    assert np.array_equal(response.given, u[:, 0] < 0.5)
    assert (response.action[response.given] == 1).all()
    silenced = StateUser(Always(1), UserProfile(1.0, 0.5)).advise(covered_query(covered), u)
    assert not silenced.given.any()


def test_the_true_action_is_the_oracles_before_the_accuracy_noise():
    user = StateUser(Always(2), UserProfile(0.3, 1.0), report_true_action=True)
    u = uniforms(1)
    response = user.advise(covered_query(np.zeros(N, dtype=bool)), u)
    assert user.reports_true_action and response.given.all()
    assert (response.true_action == 2).all()
    wrong = response.action != 2
    assert wrong.mean() == pytest.approx(0.7, abs=0.03)      # the executed one is noisy
    plain = StateUser(Always(2), UserProfile(0.3, 1.0)).advise(covered_query(np.zeros(N, bool)), u)
    assert np.array_equal(plain.action, response.action)      # the same draws, the same advice


def test_for_block_answers_as_advise_with_the_options():
    user = StateUser(Always(0), UserProfile(0.5, 0.5), silence_covered=False,
                     report_true_action=True)
    u = np.random.default_rng(2).random((5, 8, 3))
    answer = user.for_block(u)
    q = covered_query(np.ones(8, dtype=bool))
    for t in range(5):
        one, block = user.advise(q, u[t]), answer(q, t)
        for a, b in zip(one, block):
            if isinstance(a, np.ndarray):
                assert np.array_equal(a, b)


@pytest.mark.parametrize("kwargs, message", [
    ({"silence_covered": 1}, "silence_covered must be True or False"),
    ({"report_true_action": "yes"}, "report_true_action must be True or False"),
], ids=["silence-int", "report-str"])
def test_the_options_are_checked(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        StateUser(Always(0), UserProfile(1.0, 1.0), **kwargs)
    with pytest.raises(ConfigError, match="report_true_action applies to informative advice"):
        StateUser(Always(0), UserProfile(1.0, 1.0), "evaluative", report_true_action=True)
