"""Named features for any gymnasium env (rdr_advice.wrappers, issue 13): gymnasium's CartPole-v1
with a rule file that declares its features, clipping and refusing values out of range, and the
wrapper's invariants over random Box and Discrete spaces."""

import re
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice import ConfigError, RuleError
from rdr_advice.advice import StateEncoder, States
from rdr_advice.cli import main
from rdr_advice.wrappers import NamedFeatures, make_env, schema_of, wrap_for

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cartpole.rdr"
NAMES = ("cart_position", "cart_velocity", "pole_angle", "pole_velocity")

# the reproducer: a pole velocity range that CartPole leaves within a few steps
NARROW = """\
env "CartPole-v1"
features {
  cart_position: float in [-4.8, 4.8]
  cart_velocity: float in [-5.0, 5.0]
  pole_angle: float in [-0.42, 0.42]
  pole_velocity: float in [-0.5, 0.5]
}
actions { push_left, push_right }
rule leaning_right: if pole_angle > 0.0 then push_right
rule leaning_left: if pole_angle <= 0.0 then push_left
"""


def random_walk(env, steps, seed=0):
    """Observations and infos of ``steps`` steps of uniformly random actions."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    seen = [(obs, info)]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        seen.append((obs, info))
        if terminated or truncated:
            obs, info = env.reset()
            seen.append((obs, info))
    return seen


# -- CartPole ---------------------------------------------------------------------------------
def test_a_rule_file_declares_the_features_of_an_env_that_publishes_none(capsys):
    assert main(["check", str(EXAMPLE)]) == 0
    assert capsys.readouterr().out.startswith(f"{EXAMPLE}: ok: knowledge base, 4 rules")
    kb = rdr_advice.load(EXAMPLE)
    assert kb.env == "CartPole-v1" and kb.schema.names == NAMES
    assert kb.schema.actions == ("push_left", "push_right")


def test_the_canonical_text_keeps_the_features_of_such_a_file():
    kb = rdr_advice.load(EXAMPLE)
    text = kb.dumps()
    assert 'env "CartPole-v1"\nfeatures {\n  cart_position: float in [-4.8, 4.8]' in text
    assert rdr_advice.loads(text) == kb


def test_an_env_that_publishes_no_schema_needs_a_features_block():
    with pytest.raises(RuleError, match=re.escape(
            "environment 'CartPole-v1' publishes no FeatureSchema; declare its observation's "
            "features in order with 'features { ... }'")) as err:
        rdr_advice.loads('env "CartPole-v1"\nrule r: if x0 > 0 then a0\n')
    assert (err.value.line, err.value.column) == (1, 1)


def test_cartpole_classifies_hundreds_of_steps_with_velocities_clipped():
    kb = rdr_advice.loads(NARROW)
    env = make_env("CartPole-v1", kb)
    assert schema_of(env) == kb.schema and env.schema == kb.schema
    low = np.array([-4.8, -5.0, -0.42, -0.5])
    for obs, info in random_walk(env, 400):
        assert obs.dtype == np.float64 and ((low <= obs) & (obs <= -low)).all()
        assert info["features"] == env.case(obs) and tuple(info["features"]) == NAMES
        assert kb.classify(env.case(obs)).action in ("push_left", "push_right")
    assert env.clipped > 0  # the pole's velocity left [-0.5, 0.5]: clipped, not an error
    env.close()


def test_cartpole_refuses_a_value_out_of_range_with_the_feature_and_the_value():
    env = make_env("CartPole-v1", rdr_advice.loads(NARROW), out_of_range="error")
    with pytest.raises(RuleError, match=r"observation out of range: value -?0\.\d+ of feature "
                       r"'pole_velocity' is outside its range \[-0\.5, 0\.5\]; widen the range"):
        random_walk(env, 400)
    env.close()


def test_states_for_the_advice_models_come_from_the_wrapped_observation():
    kb = rdr_advice.load(EXAMPLE)
    env = make_env("CartPole-v1", kb)
    encoder = StateEncoder(env.schema)
    rows = np.stack([obs for obs, _ in random_walk(env, 50)])
    states = States.from_raw(rows, encoder)
    singles = [kb.schema.action_index(kb.classify(env.case(row)).action) for row in rows]
    assert kb.compiled.conclude_states(states)[0].tolist() == singles
    env.close()


@pytest.mark.parametrize("text, message", [
    (NARROW.replace("  pole_velocity: float in [-0.5, 0.5]\n", ""),
     "environment 'CartPole-v1': 3 features (cart_position, cart_velocity, pole_angle) declared "
     "for an observation of 4 dimensions"),
    (NARROW.replace("actions { push_left, push_right }", "actions { push_left, stay, push_right }"),
     "environment 'CartPole-v1': 3 actions (push_left, stay, push_right) declared for an action "
     "space of 2"),
], ids=["a feature missing", "an action too many"])
def test_a_file_that_does_not_fit_the_env_is_refused_where_the_env_is_made(text, message):
    # unbound (no env line), the file loads; the env it is then used with refuses it
    kb = rdr_advice.loads(text.replace('env "CartPole-v1"\n', "")
                          .replace("rule leaning_right: if pole_angle > 0.0 then push_right\n"
                                   "rule leaning_left: if pole_angle <= 0.0 then push_left\n", ""))
    with pytest.raises(ConfigError, match=re.escape(message)):
        make_env("CartPole-v1", kb)


@pytest.mark.parametrize("text, where, message", [
    (NARROW.replace("  pole_velocity: float in [-0.5, 0.5]\n", ""), "2:1",
     "3 features declared for 'CartPole-v1', whose observation has 4 values: declare one "
     "feature per value, in observation order"),
    (NARROW.replace("actions { push_left, push_right }", "actions { push_left, stay, push_right }"),
     "8:1", "3 actions declared for 'CartPole-v1', which has 2: declare one name per action"),
], ids=["a feature missing", "an action too many"])
def test_a_file_bound_to_an_env_it_does_not_fit_is_refused_where_it_declares(text, where,
                                                                           message):
    with pytest.raises(RuleError) as caught:
        rdr_advice.loads(text, path="cartpole.rdr")
    assert str(caught.value).startswith(f"cartpole.rdr:{where}: error: {message}")


def test_an_unbounded_dimension_without_a_range_is_an_error_naming_the_feature():
    with pytest.raises(ConfigError, match=re.escape(
            "feature 'cart_velocity' (dimension 1) is unbounded in the observation space")):
        NamedFeatures(gymnasium.make("CartPole-v1"), names=NAMES)


def test_ranges_come_from_the_space_where_finite_and_from_the_user_where_not():
    env = NamedFeatures(gymnasium.make("CartPole-v1"), names=NAMES,
                        ranges={"cart_velocity": (-3, 3), "pole_velocity": (-3.5, 3.5)},
                        actions=("push_left", "push_right"))
    bounds = [(f.low, f.high) for f in env.schema.features]
    space = gymnasium.make("CartPole-v1").observation_space
    assert bounds[0] == (float(space.low[0]), float(space.high[0]))
    assert bounds[1] == (-3.0, 3.0) and bounds[3] == (-3.5, 3.5)
    assert env.observation_space.contains(env.reset(seed=1)[0])


def test_a_range_for_an_unknown_feature_suggests_the_feature():
    with pytest.raises(ConfigError, match=re.escape(
            "range given for unknown feature 'pole_velocty' (features: cart_position, "
            "cart_velocity, pole_angle, pole_velocity); did you mean 'pole_velocity'?")):
        NamedFeatures(gymnasium.make("CartPole-v1"), names=NAMES,
                      ranges={"cart_velocity": (-3, 3), "pole_velocty": (-3, 3)})


def test_wrap_for_leaves_an_env_with_the_files_schema_as_it_is():
    kb = rdr_advice.load(EXAMPLE)
    env = make_env("CartPole-v1", kb)
    assert wrap_for(kb, env) is env
    other = rdr_advice.loads(NARROW)
    with pytest.raises(ConfigError, match="publishes its own schema, which differs"):
        wrap_for(other, env)


# -- invariants -------------------------------------------------------------------------------
class Fixed(gymnasium.Env):
    """An env that shows the observations it is given, one per step."""

    def __init__(self, observation_space, observations):
        self.observation_space = observation_space
        self.action_space = gymnasium.spaces.Discrete(2)
        self.observations = list(observations)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observations[0], {}

    def step(self, action):
        self.t += 1
        return self.observations[self.t], 0.0, False, self.t + 1 >= len(self.observations), {}


finite = st.floats(-1e6, 1e6, allow_nan=False)


@st.composite
def box_and_values(draw):
    dims = draw(st.integers(1, 6))
    lows = [draw(finite) for _ in range(dims)]
    highs = [lo + draw(st.floats(0.0, 1e3)) for lo in lows]
    unbounded = draw(st.lists(st.booleans(), min_size=dims, max_size=dims))
    space_low = np.array([-np.inf if u else lo for u, lo in zip(unbounded, lows)])
    space_high = np.array([np.inf if u else hi for u, hi in zip(unbounded, highs)])
    ranges = {f"f{j}": (lows[j], highs[j]) for j in range(dims) if unbounded[j]}
    values = draw(st.lists(st.lists(st.floats(-1e7, 1e7), min_size=dims, max_size=dims),
                           min_size=2, max_size=5))
    space = gymnasium.spaces.Box(space_low, space_high, dtype=np.float64)
    return space, ranges, [np.array(v) for v in values], np.array(lows), np.array(highs)


@settings(max_examples=60, deadline=None)
@given(box_and_values())
def test_clipping_keeps_every_value_in_its_range_and_the_names_in_order(drawn):
    space, ranges, values, lows, highs = drawn
    names = [f"f{j}" for j in range(len(lows))]
    env = NamedFeatures(Fixed(space, values), names=names, ranges=ranges)
    assert env.schema.names == tuple(names)
    assert [(f.low, f.high) for f in env.schema.features] == list(zip(lows, highs))
    obs, info = env.reset()
    shown = [obs] + [env.step(0)[0] for _ in values[1:]]
    for raw, seen in zip(values, shown):
        assert seen.tolist() == np.clip(raw, lows, highs).tolist()
        assert env.observation_space.contains(seen)
        assert list(env.case(seen)) == names
    assert env.clipped == sum(bool(((v < lows) | (v > highs)).any()) for v in values)


@settings(max_examples=40, deadline=None)
@given(box_and_values())
def test_error_mode_refuses_exactly_the_observations_out_of_range(drawn):
    space, ranges, values, lows, highs = drawn
    names = [f"f{j}" for j in range(len(lows))]
    env = NamedFeatures(Fixed(space, values), names=names, ranges=ranges, out_of_range="error")
    for k, raw in enumerate(values):
        outside = (raw < lows) | (raw > highs)
        if outside.any():
            name = f"f{int(np.flatnonzero(outside)[0])}"
            with pytest.raises(RuleError, match=f"of feature '{name}' is outside its range"):
                env.reset() if k == 0 else env.step(0)
            return
        obs = env.reset()[0] if k == 0 else env.step(0)[0]
        assert obs.tolist() == raw.tolist()


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 50), st.integers(-10, 10), st.data())
def test_a_discrete_observation_is_one_int_feature(n, start, data):
    states = data.draw(st.lists(st.integers(start, start + n - 1), min_size=2, max_size=4))
    env = NamedFeatures(Fixed(gymnasium.spaces.Discrete(n, start=start), states),
                        actions=("left", "right"))
    (feature,) = env.schema.features
    assert (feature.name, feature.kind, feature.low, feature.high) == ("state", "int", start,
                                                                       start + n - 1)
    obs, info = env.reset()
    assert obs.dtype == np.int64 and obs.tolist() == [states[0]]
    assert info["features"] == {"state": states[0]}
    assert env.step(0)[0].tolist() == [states[1]]


def test_int_and_enum_features_of_a_file_are_snapped_onto_their_values():
    schema = rdr_advice.loads("features { n: int in [0, 4]\n mode: enum {a, b, c}\n"
                              " s: float in [0.0, 1.0] step 0.25 }\nactions { l, r }\n").schema
    space = gymnasium.spaces.Box(-10.0, 10.0, shape=(3,), dtype=np.float64)
    env = NamedFeatures(Fixed(space, [np.array([2.4, 1.6, 0.3]), np.array([9.0, -3.0, 0.9])]),
                        schema=schema)
    obs, info = env.reset()
    assert obs.tolist() == [2.0, 2.0, 0.25] and info["features"] == {"n": 2, "mode": "c", "s": 0.25}
    assert env.step(0)[0].tolist() == [4.0, 0.0, 1.0]
    strict = NamedFeatures(Fixed(space, [np.array([2.4, 1.0, 0.25])]), schema=schema,
                           out_of_range="error")
    with pytest.raises(RuleError, match=re.escape("value 2.4 of feature 'n' is not a value of "
                                                  "n: int in [0.0, 4.0]")):
        strict.reset()


@pytest.mark.parametrize("kwargs, message", [
    ({"out_of_range": "wrap"}, "out_of_range must be 'clip' or 'error', got 'wrap'"),
    ({"names": ("a",)}, "1 names (a) for an observation of 4 dimensions"),
    ({"ranges": [(0, 1)]}, "1 ranges for 4 features"),
    ({"ranges": {"x1": (1, 0)}}, "feature 'x1': range [1.0, 0.0] is empty or not finite"),
    ({"ranges": {"x1": "wide"}}, "feature 'x1': a range is (low, high), got 'wide'"),
    ({"actions": ("only",)}, "1 actions (only) declared for an action space of 2"),
], ids=["bad mode", "too few names", "too few ranges", "empty range", "not a pair",
        "too few actions"])
def test_bad_arguments_are_refused_with_what_was_expected(kwargs, message):
    ranges = {"x1": (-3, 3), "x3": (-3, 3)}
    kwargs = {"ranges": ranges, **kwargs}
    with pytest.raises(ConfigError, match=re.escape(message)):
        NamedFeatures(gymnasium.make("CartPole-v1"), **kwargs)


def test_a_space_that_is_not_a_flat_box_or_discrete_is_refused():
    space = gymnasium.spaces.Box(0.0, 1.0, shape=(2, 2))
    with pytest.raises(ConfigError, match="needs a 1-D Box or a Discrete observation.*"
                                          "FlattenObservation"):
        NamedFeatures(Fixed(space, [np.zeros((2, 2))]))


def test_the_docs_own_environment_section_runs(tmp_path):
    import subprocess
    import sys

    root = EXAMPLE.parent.parent
    text = (root / "docs" / "library.md").read_text(encoding="utf-8")
    section = text[text.index("## Your own environment"):]
    blocks = re.findall(r"```py\n(.*?)```", section, re.S)
    assert len(blocks) == 2
    for k, block in enumerate(blocks):
        script = tmp_path / f"own_env_{k}.py"
        script.write_text(block, encoding="utf-8")
        done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                              timeout=120, cwd=root)
        assert done.returncode == 0, done.stderr
        assert ("pole_velocity: float in [-3.5, 3.5]" if k == 0 else "balanced the pole for") \
            in done.stdout
    file_text = re.findall(r"```text\n(.*?)```", section, re.S)[0]
    assert rdr_advice.loads(file_text) == rdr_advice.load(EXAMPLE)  # the file shown is the example
