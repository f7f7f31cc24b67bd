"""Feature schemas: the named state features and the actions that rules, environments and advice
models share.

A :class:`FeatureSchema` is an ordered tuple of :class:`Feature` plus the action names in
action-index order. A *case* (a state) is a ``dict`` from feature name to value:

========  =========================================  ============================
kind      declared in a rule file                    value in a case
========  =========================================  ============================
bool      ``blocked: bool``                          ``True`` / ``False``
float     ``x: float in [-1.2, 0.6]`` (``step s``)   a number within the range
int       ``n: int in [0, 10]``                      an integer within the range
enum      ``mode: enum {cruise, park}``              one of the value names
========  =========================================  ============================

A float with a ``step`` takes only the values ``low + k * step`` (it is discrete); its values
are checked to lie on that grid within ``1e-9 * step``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError, RuleError, did_you_mean, suggestion
from .limits import MAX_GRID_VALUES

__all__ = ["Feature", "FeatureSchema", "FEATURE_KINDS"]

FEATURE_KINDS = ("bool", "float", "int", "enum")


@dataclass(frozen=True)
class Feature:
    """One named state feature.

    ``kind`` is one of ``bool``, ``float``, ``int``, ``enum``. ``low``/``high`` bound numeric
    features (inclusive); ``step`` makes a float discrete; ``values`` names an enum's values in
    declaration order (their index is the enum's code in batches).
    """

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    step: float | None = None
    values: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in FEATURE_KINDS:
            raise ConfigError(f"feature {self.name!r}: unknown kind {self.kind!r}; expected one "
                              f"of {', '.join(FEATURE_KINDS)}")
        if self.kind in ("float", "int"):
            if self.low is None or self.high is None:
                raise ConfigError(f"feature {self.name!r}: a {self.kind} needs a range [low, high]")
            if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low > self.high:
                raise ConfigError(f"feature {self.name!r}: range [{self.low}, {self.high}] is "
                                  "empty or not finite")
            if self.step is not None and not (self.step > 0 and math.isfinite(self.step)):
                raise ConfigError(f"feature {self.name!r}: step must be positive and finite, got "
                                  f"{self.step}")
            if self.is_discrete:
                span = (self.high - self.low) / (self.step or 1.0)
                if span >= MAX_GRID_VALUES:
                    raise ConfigError(
                        f"feature {self.name!r}: {self.describe()} takes about {span + 1:.3g} "
                        f"values, more than the limit of 2**53 ({MAX_GRID_VALUES:,}); use a "
                        "larger step, a narrower range, or a continuous float")
        if self.kind == "enum":
            if not self.values:
                raise ConfigError(f"feature {self.name!r}: an enum needs at least one value")
            if len(set(self.values)) != len(self.values):
                raise ConfigError(f"feature {self.name!r}: enum values repeat")

    # -- domain -------------------------------------------------------------------------
    @property
    def is_discrete(self) -> bool:
        """Whether the feature takes finitely many values (bool, enum, int, stepped float)."""
        return self.kind != "float" or self.step is not None

    def domain(self) -> tuple:
        """The feature's values, for a discrete feature (raises ``ConfigError`` otherwise)."""
        if self.kind == "bool":
            return (False, True)
        if self.kind == "enum":
            return self.values
        if self.kind == "int":
            return tuple(range(int(math.ceil(self.low)), int(math.floor(self.high)) + 1))
        if self.step is not None:
            count = int(math.floor((self.high - self.low) / self.step + 1e-9)) + 1
            return tuple(round(self.low + k * self.step, 12) for k in range(count))
        raise ConfigError(f"feature {self.name!r} is a continuous float; it has no finite domain")

    def describe(self) -> str:
        """The feature's declaration in the rule language (``name: kind ...``)."""
        if self.kind == "bool":
            return f"{self.name}: bool"
        if self.kind == "enum":
            return f"{self.name}: enum {{{', '.join(self.values)}}}"
        text = f"{self.name}: {self.kind} in [{_num(self.low)}, {_num(self.high)}]"
        if self.step is not None:
            text += f" step {_num(self.step)}"
        return text

    # -- values -------------------------------------------------------------------------
    def off_grid(self, number) -> str:
        """Why the number ``number`` is not a value of an int or stepped float (ignoring its
        range), e.g. ``"not a whole number"``; ``""`` when it is one, or the feature has no
        grid."""
        if self.kind == "int":
            return "" if float(number).is_integer() else "not a whole number"
        if self.kind == "float" and self.step is not None:
            k = (float(number) - self.low) / self.step
            if abs(k - round(k)) > 1e-6:
                return f"its values are {_num(self.low)} + k * {_num(self.step)}"
        return ""

    def check_value(self, value, *, strict_range: bool = True):
        """Return ``value`` normalised (bool, float, int or enum name) or raise ``RuleError``.

        With ``strict_range`` a number outside ``[low, high]`` (or off a step's grid) is an
        error; without it, only the type is checked.
        """
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise RuleError(f"feature {self.name!r} is a bool, got {value!r}")
        if self.kind == "enum":
            if isinstance(value, str) and value in self.values:
                return value
            if isinstance(value, str):
                hint, extra = suggestion(value, self.values)
                raise RuleError(f"{value!r} is not a value of enum feature {self.name!r} "
                                f"(values: {', '.join(self.values)}){extra}")
            raise RuleError(f"feature {self.name!r} is an enum, got {value!r}")
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise RuleError(f"feature {self.name!r} is {_article(self.kind)} {self.kind}, got {value!r}")
        try:
            number = float(value)
        except OverflowError:  # an int beyond a float's range
            number = math.inf
        if not math.isfinite(number):
            raise RuleError(f"feature {self.name!r}: value {value!r} is not finite")
        if self.kind == "int":
            if number != math.floor(number):
                raise RuleError(f"feature {self.name!r} is an int, got {value!r}")
        if strict_range:
            if number < self.low or number > self.high:
                raise RuleError(f"value {_num(number)} of feature {self.name!r} is outside its "
                                f"range [{_num(self.low)}, {_num(self.high)}]")
            if self.step is not None:
                if self.off_grid(number):
                    raise RuleError(f"value {_num(number)} of feature {self.name!r} is not on its "
                                    f"step grid ({_num(self.low)} + k * {_num(self.step)})")
        return int(number) if self.kind == "int" else number

    def to_dict(self) -> dict:
        out: dict = {"name": self.name, "kind": self.kind}
        if self.kind in ("float", "int"):
            out.update(low=self.low, high=self.high)
            if self.step is not None:
                out["step"] = self.step
        if self.kind == "enum":
            out["values"] = list(self.values)
        return out


@dataclass(frozen=True)
class FeatureSchema:
    """The features of a state and the actions, in action-index order.

    ``schema.check(case)`` validates a whole case; ``schema.feature(name)`` looks one feature
    up (with a did-you-mean suggestion on a misspelling); ``schema.action_index(name)`` maps an
    action name to its index.
    """

    features: tuple[Feature, ...]
    actions: tuple[str, ...]
    _by_name: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", tuple(self.features))
        object.__setattr__(self, "actions", tuple(self.actions))
        names = [f.name for f in self.features]
        if len(set(names)) != len(names):
            raise ConfigError(f"duplicate feature names in {names}")
        if not self.actions:
            raise ConfigError("a schema needs at least one action")
        if len(set(self.actions)) != len(self.actions):
            raise ConfigError(f"duplicate action names in {list(self.actions)}")
        if "none" in self.actions:
            raise ConfigError("'none' is reserved for 'no advice' and cannot be an action name")
        object.__setattr__(self, "_by_name", {f.name: f for f in self.features})

    @property
    def names(self) -> tuple[str, ...]:
        """Feature names in declaration order."""
        return tuple(f.name for f in self.features)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def feature(self, name: str) -> Feature:
        """The feature called ``name``; ``RuleError`` with a suggestion when there is none."""
        try:
            return self._by_name[name]
        except KeyError:
            hint, extra = suggestion(name, self._by_name)
            raise RuleError(f"unknown feature {name!r}{extra}", suggestion=hint) from None

    def action_index(self, action: str) -> int:
        """The index of ``action``; ``RuleError`` with a suggestion when it is unknown."""
        try:
            return self.actions.index(action)
        except ValueError:
            hint, extra = suggestion(action, self.actions)
            raise RuleError(f"unknown action {action!r} (actions: {', '.join(self.actions)})"
                            f"{extra}", suggestion=hint) from None

    def check(self, case: Mapping, *, strict_range: bool = True) -> dict:
        """Validate a whole case and return it normalised, in feature order.

        Every feature must be present with a value of its type (and, with ``strict_range``,
        within its range or enum); unknown keys are errors too.
        """
        if not isinstance(case, Mapping):
            raise RuleError(f"a case is a mapping of feature names to values, got {type(case).__name__}")
        for key in case:
            if key not in self._by_name:
                self.feature(key)  # raises with a suggestion
        out = {}
        for feat in self.features:
            if feat.name not in case:
                raise RuleError(f"case is missing feature {feat.name!r}")
            out[feat.name] = feat.check_value(case[feat.name], strict_range=strict_range)
        return out

    def missing_feature(self, case: Mapping, name: str, why: str = "", *,
                        what: str = "case") -> RuleError:
        """The error for a ``case`` (``what="columns"``: a batch's columns) that lacks the
        feature ``name``: it says so (and ``why`` the feature is needed), then names the first
        key of ``case`` that is no feature, with the feature it may be a misspelling of
        (``case is missing feature 'position'; case has unknown feature 'positon'; did you mean
        'position'?``). Made only once a lookup has failed: the fast paths pay nothing for it."""
        plural = what != "case"
        message = f"{what} {'are' if plural else 'is'} missing feature {name!r}"
        if why:
            message += f", {why}"
        unknown = next((k for k in case if k not in self._by_name), None)
        hint = None
        if unknown is not None:
            absent = [f for f in self._by_name if f not in case]
            hint = did_you_mean(str(unknown), absent) or did_you_mean(str(unknown), self._by_name)
            message += f"; {what} {'have' if plural else 'has'} unknown feature {unknown!r}"
            if hint:
                message += f"; did you mean {hint!r}?"
        return RuleError(message, suggestion=hint)

    def encode_columns(self, columns: Mapping[str, Iterable], names: Iterable[str] | None = None
                       ) -> tuple[dict[str, np.ndarray], int]:
        """Turn ``columns`` (name -> array) into float64 arrays (enums as value codes, bools as
        0/1) for the features in ``names`` (default: all). Returns the arrays and the row count.

        Raises :class:`RuleError` for a column of the wrong type, as ``classify`` does for one
        case: a bool column that is not of dtype bool, a value not of its enum, a number that is
        not a whole number for an int feature. Ranges are not checked.
        """
        wanted = list(self.names if names is None else names)
        encoded: dict[str, np.ndarray] = {}
        rows = None
        for name in wanted:
            feat = self.feature(name)
            if name not in columns:
                raise self.missing_feature(columns, name, what="columns")
            raw = np.asarray(columns[name])
            if raw.ndim != 1:
                raise RuleError(f"column {name!r} must be one-dimensional, got shape {raw.shape}")
            if feat.kind == "enum":
                codes = np.full(raw.shape, -1.0)
                for code, value in enumerate(feat.values):
                    codes[raw == value] = code
                if raw.size and (codes < 0).any():
                    bad = raw[codes < 0][0]
                    raise RuleError(f"column {name!r} holds {bad!r}, not a value of its enum")
                arr = codes
            elif feat.kind == "bool":
                if raw.dtype != np.bool_:
                    raise RuleError(f"column {name!r} is a bool feature, got dtype {raw.dtype}")
                arr = raw.astype(np.float64)
            else:
                if raw.dtype.kind not in "iuf":
                    raise RuleError(f"column {name!r} is a {feat.kind} feature, got dtype {raw.dtype}")
                arr = raw.astype(np.float64, copy=False)
                if feat.kind == "int" and raw.dtype.kind == "f":
                    whole = np.isfinite(arr) & (arr == np.floor(arr))
                    if not whole.all():
                        row = int(np.flatnonzero(~whole)[0])
                        raise RuleError(f"column {name!r} is an int feature, got "
                                        f"{raw[row].item()!r} in row {row}")
            if rows is None:
                rows = arr.shape[0]
            elif arr.shape[0] != rows:
                raise RuleError(f"column {name!r} has {arr.shape[0]} rows, others have {rows}")
            encoded[name] = arr
        if rows is None:
            first = next(iter(columns.values()), ())
            rows = len(np.asarray(first))
        return encoded, rows

    def describe(self) -> str:
        """The schema as a rule-language ``features { }`` and ``actions { }`` block."""
        body = "\n".join(f"  {f.describe()}" for f in self.features)
        return f"features {{\n{body}\n}}\nactions {{ {', '.join(self.actions)} }}"

    def to_dict(self) -> dict:
        return {"features": [f.to_dict() for f in self.features], "actions": list(self.actions)}

    @classmethod
    def from_dict(cls, data: Mapping) -> "FeatureSchema":
        feats = []
        for item in data["features"]:
            feats.append(Feature(name=item["name"], kind=item["kind"], low=item.get("low"),
                                 high=item.get("high"), step=item.get("step"),
                                 values=tuple(item.get("values", ()))))
        return cls(features=tuple(feats), actions=tuple(data["actions"]))


def _num(x: float) -> str:
    """A number as the rule language writes it (shortest round-trip form, no trailing ``.0``
    dropped for floats)."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e16:
        return f"{x:.1f}"
    return repr(float(x)) if isinstance(x, float) else str(x)


def _article(kind: str) -> str:
    return "an" if kind[0] in "aeiou" else "a"
