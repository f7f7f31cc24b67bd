"""Named features for any gymnasium environment.

Rules speak of named features with ranges (a :class:`~rdr_advice.schema.FeatureSchema`); most
environments give a bare ``Box`` or ``Discrete`` observation. :class:`NamedFeatures` names the
observation's dimensions and publishes the schema, so that rule files, advice models and users
work with any such environment:

.. code-block:: python

    env = NamedFeatures(gymnasium.make("CartPole-v1"),
                        names=("cart_position", "cart_velocity", "pole_angle", "pole_velocity"),
                        ranges={"cart_velocity": (-3.0, 3.0), "pole_velocity": (-3.5, 3.5)},
                        actions=("push_left", "push_right"))
    obs, info = env.reset(seed=0)
    env.schema            # the FeatureSchema
    env.case(obs)         # {"cart_position": 0.01, ...}: what kb.classify reads
    info["features"]      # the same dict, on every reset and step

Observation
    The observation stays a vector: a 1-D ``float64`` array (``int64`` for a ``Discrete``
    space) with one entry per feature, in schema order -- the *raw row* that
    :class:`~rdr_advice.advice.StateEncoder` and :meth:`States.from_raw
    <rdr_advice.advice.States.from_raw>` read, so a learner keeps its arrays and the advice
    pieces get their views from the same row. ``case(obs)`` and ``info["features"]`` give the
    feature dict that ``kb.classify`` and a person read. ``observation_space`` is a ``Box``
    with the schema's ranges, which the observations then always respect.

Ranges
    A dimension's range is the observation space's bound where that is finite, and the user's
    (``ranges``) where it is not or where the user narrows it. A dimension with an infinite bound
    and no range given is a :class:`~rdr_advice.errors.ConfigError` naming the feature.

Values out of range
    ``out_of_range="clip"`` (the default) clips every value into its feature's range (ints,
    bools, enums and stepped floats also onto their grid) and counts the steps it had to clip in
    ``wrapper.clipped``; ``out_of_range="error"`` refuses the step with a
    :class:`~rdr_advice.errors.RuleError` naming the feature, the value and the range. A value
    that is not a number (NaN) is refused in both modes.

A rule file for an environment that publishes no schema declares the features in observation
order after its ``env`` line (``env "CartPole-v1"`` then ``features { ... }`` and
``actions { ... }``); :func:`wrap_for` and :func:`make_env` wrap the environment for it, checking
that the features match the observation's dimensions. :func:`schema_of` finds the schema of an
env, wrapped or not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import gymnasium
import numpy as np

from .errors import ConfigError, RuleError, suggestion
from .schema import Feature, FeatureSchema, _num

__all__ = ["NamedFeatures", "OUT_OF_RANGE", "schema_of", "wrap_for", "make_env"]

OUT_OF_RANGE = ("clip", "error")


class NamedFeatures(gymnasium.ObservationWrapper):
    """Give ``env``'s ``Box`` (1-D) or ``Discrete`` observation named features (module
    docstring).

    Either ``schema`` (a :class:`FeatureSchema`, e.g. a rule file's ``kb.schema``: one feature
    per dimension in observation order, its actions those of the action space) or ``names`` (one
    per dimension; default ``x0, x1, ...``; a ``Discrete`` observation has one, default
    ``state``) with ``ranges`` (``{name: (low, high)}``, or one ``(low, high)`` or ``None`` per
    dimension) and ``actions`` (names of a ``Discrete`` action space; default ``a0, a1, ...``).
    ``out_of_range`` is ``"clip"`` or ``"error"``.
    """

    def __init__(self, env: gymnasium.Env, names: Sequence[str] | None = None,
                 ranges: Mapping[str, Sequence[float]] | Sequence | None = None, *,
                 actions: Sequence[str] | None = None, schema: FeatureSchema | None = None,
                 out_of_range: str = "clip") -> None:
        super().__init__(env)
        if out_of_range not in OUT_OF_RANGE:
            raise ConfigError(f"out_of_range must be 'clip' or 'error', got {out_of_range!r}")
        self.out_of_range = out_of_range
        space = env.observation_space
        self._discrete = isinstance(space, gymnasium.spaces.Discrete)
        if self._discrete:
            start = int(space.start)
            low, high = np.array([start], dtype=np.float64), np.array([start + int(space.n) - 1.0])
        elif isinstance(space, gymnasium.spaces.Box):
            if len(space.shape) != 1:
                raise ConfigError(f"NamedFeatures needs a 1-D Box or a Discrete observation, got "
                                  f"{space}; flatten it first (gymnasium.wrappers."
                                  "FlattenObservation)")
            low, high = space.low.astype(np.float64), space.high.astype(np.float64)
        else:
            raise ConfigError(f"NamedFeatures needs a 1-D Box or a Discrete observation, got "
                              f"{space}")
        dims = low.shape[0]
        if schema is not None:
            if names is not None or ranges is not None or actions is not None:
                raise ConfigError("give either schema= or names=/ranges=/actions=, not both")
            if not isinstance(schema, FeatureSchema):
                raise ConfigError(f"schema must be a FeatureSchema, got {type(schema).__name__}")
            if len(schema.features) != dims:
                raise ConfigError(
                    f"{len(schema.features)} features ({', '.join(schema.names)}) declared for an "
                    f"observation of {dims} dimension{'s' if dims != 1 else ''} ({space}); declare "
                    "one feature per dimension, in observation order")
        else:
            schema = _schema_from_space(low, high, space, names, ranges,
                                        _action_names(env.action_space, actions))
        _check_actions(env.action_space, schema)
        self.schema: FeatureSchema = schema
        """The observation's features and the actions (what rule files and advice models read)."""
        self.clipped = 0
        """How many observations had a value clipped into range (``out_of_range="clip"``)."""
        self._low, self._high, self._step, self._round = _bounds(schema)
        self._grid = bool(self._round.any()) or bool(np.isfinite(self._step).any())
        from .advice.states import StateEncoder  # the advice package imports nothing heavy

        self._encoder = StateEncoder(schema)
        dtype = np.int64 if self._discrete else np.float64
        self.observation_space = gymnasium.spaces.Box(self._low.astype(dtype),
                                                      self._high.astype(dtype), dtype=dtype)

    # -- observations ------------------------------------------------------------------------
    def observation(self, observation) -> np.ndarray:
        """The observation as a raw row in schema order, within the schema's ranges (clipped, or
        a :class:`RuleError` under ``out_of_range="error"``)."""
        row = np.asarray(observation, dtype=np.float64).reshape(-1)
        if row.shape[0] != self._low.shape[0]:
            raise RuleError(f"observation has {row.shape[0]} values, the schema "
                            f"{self._low.shape[0]} features ({', '.join(self.schema.names)})")
        low, high = self._low, self._high
        outside = (row < low) | (row > high)
        if np.isnan(row).any():
            j = int(np.flatnonzero(np.isnan(row))[0])
            raise RuleError(f"value nan of feature {self.schema.features[j].name!r} is not a "
                            "number; the environment gave an observation NamedFeatures cannot "
                            "clip")
        if outside.any():
            if self.out_of_range == "error":
                j = int(np.flatnonzero(outside)[0])
                feat = self.schema.features[j]
                raise RuleError(
                    f"observation out of range: value {_num(float(row[j]))} of feature "
                    f"{feat.name!r} is outside its range [{_num(float(low[j]))}, "
                    f"{_num(float(high[j]))}]; widen the range (the rule file's features block, "
                    "or ranges=) or wrap with out_of_range='clip'")
            row = np.clip(row, low, high)
            self.clipped += 1
        if self._grid:
            row = self._onto_grid(row)
        return row.astype(np.int64) if self._discrete else row

    def _onto_grid(self, row: np.ndarray) -> np.ndarray:
        steps = np.where(np.isfinite(self._step), self._step, 1.0)
        snapped = self._low + np.round((row - self._low) / steps) * steps
        on = self._round | np.isfinite(self._step)
        if self.out_of_range == "error":
            off = on & (np.abs(snapped - row) > 1e-6 * steps)
            if off.any():
                j = int(np.flatnonzero(off)[0])
                feat = self.schema.features[j]
                raise RuleError(f"observation off grid: value {_num(float(row[j]))} of feature "
                                f"{feat.name!r} is not a value of {feat.describe()}")
        return np.where(on, np.minimum(snapped, self._high), row)

    def case(self, observation) -> dict:
        """The feature dict of one observation of this wrapper (what ``kb.classify`` reads)."""
        return self._encoder.case(np.asarray(observation).reshape(-1))

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return obs, self._with_features(obs, info)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, self._with_features(obs, info)

    def _with_features(self, obs, info: dict) -> dict:
        info = dict(info)
        info["features"] = self.case(obs)
        return info


def _action_names(space, actions: Sequence[str] | None) -> tuple[str, ...]:
    if actions is not None:
        return tuple(actions)
    if not isinstance(space, gymnasium.spaces.Discrete):
        raise ConfigError(f"advice needs a Discrete action space, got {space}")
    return tuple(f"a{k}" for k in range(int(space.n)))


def _check_actions(space, schema: FeatureSchema) -> None:
    if not isinstance(space, gymnasium.spaces.Discrete):
        raise ConfigError(f"advice needs a Discrete action space, got {space}")
    if int(space.start) != 0:
        raise ConfigError(f"advice needs a Discrete action space starting at 0, got {space}")
    if len(schema.actions) != int(space.n):
        raise ConfigError(f"{len(schema.actions)} actions ({', '.join(schema.actions)}) declared "
                          f"for an action space of {int(space.n)} ({space}); name each action, "
                          "in action-index order")


def _schema_from_space(low, high, space, names, ranges, actions) -> FeatureSchema:
    dims = low.shape[0]
    discrete = isinstance(space, gymnasium.spaces.Discrete)
    if names is None:
        names = ("state",) if discrete and dims == 1 else tuple(f"x{j}" for j in range(dims))
    names = tuple(names)
    if len(names) != dims:
        raise ConfigError(f"{len(names)} names ({', '.join(map(str, names))}) for an observation "
                          f"of {dims} dimension{'s' if dims != 1 else ''} ({space}); give one "
                          "name per dimension, in observation order")
    given = _ranges_by_name(names, ranges)
    kind = "int" if discrete or np.issubdtype(getattr(space, "dtype", np.float64), np.integer) else "float"
    features = []
    for j, name in enumerate(names):
        lo, hi = float(low[j]), float(high[j])
        if name in given:
            user_lo, user_hi = given[name]
            lo = user_lo if not math.isfinite(lo) else max(lo, user_lo)
            hi = user_hi if not math.isfinite(hi) else min(hi, user_hi)
            if lo > hi:
                raise ConfigError(f"feature {name!r}: range {list(given[name])} does not meet the "
                                  f"observation space's [{_num(float(low[j]))}, "
                                  f"{_num(float(high[j]))}]")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"feature {name!r} (dimension {j}) is unbounded in the observation "
                              f"space ([{lo}, {hi}]); give its range, e.g. ranges={{{name!r}: "
                              "(low, high)}")
        features.append(Feature(str(name), kind, lo, hi))
    return FeatureSchema(features=tuple(features), actions=actions)


def _ranges_by_name(names: tuple, ranges) -> dict[str, tuple[float, float]]:
    if ranges is None:
        return {}
    if isinstance(ranges, Mapping):
        unknown = [k for k in ranges if k not in names]
        if unknown:
            hint, extra = suggestion(str(unknown[0]), [str(n) for n in names])
            raise ConfigError(f"range given for unknown feature {unknown[0]!r} (features: "
                              f"{', '.join(names)}){extra}")
        items = dict(ranges)
    else:
        ranges = list(ranges)
        if len(ranges) != len(names):
            raise ConfigError(f"{len(ranges)} ranges for {len(names)} features; give one "
                              "(low, high) or None per feature, or a dict by name")
        items = {n: r for n, r in zip(names, ranges) if r is not None}
    out = {}
    for name, pair in items.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ConfigError(f"feature {name!r}: a range is (low, high), got {pair!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ConfigError(f"feature {name!r}: range [{lo}, {hi}] is empty or not finite")
        out[name] = (lo, hi)
    return out


def _bounds(schema: FeatureSchema):
    """Per feature the raw row's low and high (bools 0/1, enums their codes), step (``inf``:
    none) and whether values are whole numbers."""
    low, high, step, whole = [], [], [], []
    for feat in schema.features:
        if feat.kind in ("float", "int"):
            low.append(float(feat.low))
            high.append(float(feat.high))
        else:
            low.append(0.0)
            high.append(1.0 if feat.kind == "bool" else float(len(feat.values) - 1))
        step.append(float(feat.step) if feat.step is not None else math.inf)
        whole.append(feat.kind != "float")
    return np.array(low), np.array(high), np.array(step), np.array(whole)


def schema_of(env) -> FeatureSchema | None:
    """The schema an environment publishes: a wrapper's ``schema`` (:class:`NamedFeatures`),
    else ``env.unwrapped.schema``; ``None`` when it publishes none."""
    try:
        schema = env.get_wrapper_attr("schema")
    except AttributeError:
        schema = getattr(getattr(env, "unwrapped", env), "schema", None)
    return schema if isinstance(schema, FeatureSchema) else None


def wrap_for(kb_or_schema, env: gymnasium.Env, *, out_of_range: str = "clip") -> gymnasium.Env:
    """``env`` ready for a rule file: as it is when it publishes a schema (which must equal the
    file's), else wrapped in :class:`NamedFeatures` with the file's features (a
    :class:`ConfigError` when they do not match the observation's dimensions or the actions the
    action space's). ``kb_or_schema`` is a :class:`~rdr_advice.rdr.KnowledgeBase` or a
    :class:`FeatureSchema`."""
    schema = getattr(kb_or_schema, "schema", kb_or_schema)
    if not isinstance(schema, FeatureSchema):
        raise ConfigError(f"wrap_for needs a KnowledgeBase or a FeatureSchema, got "
                          f"{type(kb_or_schema).__name__}")
    own = schema_of(env)
    if own is not None:
        if own != schema:
            raise ConfigError(f"the environment publishes its own schema, which differs from the "
                              f"rule file's; it expects:\n{own.describe()}")
        return env
    name = _env_name(env)
    try:
        return NamedFeatures(env, schema=schema, out_of_range=out_of_range)
    except ConfigError as err:
        raise ConfigError(f"{name}: {err}") from None


def make_env(env_id: str, schema=None, *, out_of_range: str = "clip", **kwargs) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` with named features: wrapped by :func:`wrap_for`
    for ``schema`` (a :class:`FeatureSchema` or a knowledge base, e.g. a rule file's); without
    one, the env must publish its own (a :class:`ConfigError` otherwise)."""
    from .environments import published_schema

    published_schema(env_id)  # registers the project's envs; an unknown id is a RuleError
    env = gymnasium.make(env_id, **kwargs)
    if schema is None:
        if schema_of(env) is None:
            env.close()
            raise ConfigError(f"environment {env_id!r} publishes no FeatureSchema; give its "
                              "features (a rule file with env and features, or NamedFeatures)")
        return env
    try:
        return wrap_for(schema, env, out_of_range=out_of_range)
    except ConfigError:
        env.close()
        raise


def _env_name(env) -> str:
    spec = getattr(env, "spec", None)
    return f"environment {spec.id!r}" if spec is not None else f"environment {type(env.unwrapped).__name__}"
