"""Batches of states as the advice models, users and PPR see them.

Every component of the interactive loop works on a *batch* of ``n`` states, one row per
independent run (``n = 1`` for ordinary use). A state has up to three views, and each model
reads only the one it needs:

``features``
    a mapping from feature name to a one-dimensional column (bools as ``bool`` arrays, numbers
    as floats, enum values as their names): what rules read (:meth:`KnowledgeBase.classify_batch`)
    and what a person is shown. ``states.case(i)`` is row ``i`` as a plain ``dict``.
``vector``
    an ``(n, d)`` float array: what the clustering models read. For schema states it is the
    features scaled to ``[0, 1]`` by their declared ranges (see :class:`StateEncoder`); for an
    image it can be any embedding (a flattened grayscale image, a network's features).
``key``
    an ``(n,)`` int array of discrete state ids: what the state tables read. A tabular agent
    computes it once per step with its :class:`GridDiscretizer` and hands it over; a table
    computes it from ``raw`` itself when it is missing.

A :class:`States` built with :meth:`States.from_raw` holds the raw observations (feature values
in schema order, bools as 0/1, enums as codes) and derives ``features`` and ``vector`` on first
use only, so a step that needs neither pays nothing for them.
"""

from __future__ import annotations

from collections.abc import Mapping
import numpy as np

from ..checks import is_int
from ..errors import ConfigError
from ..schema import FeatureSchema

try:  # numpy's C function without its Python dispatch wrapper (called on every step)
    from numpy._core._multiarray_umath import ravel_multi_index
except ImportError:  # pragma: no cover - other numpy layouts
    ravel_multi_index = np.ravel_multi_index

__all__ = ["States", "StateEncoder", "GridDiscretizer"]


class StateEncoder:
    """Converts raw observation rows of a :class:`FeatureSchema` into the views of :class:`States`.

    A *raw* row holds the features in schema order as numbers: a bool as 0/1, an enum as the
    index of its value, a number as itself. ``normalize`` scales each feature to ``[0, 1]``:
    numbers by ``(x - low) / (high - low)``, bools as 0/1, enums as ``code / (len(values) - 1)``
    (a feature whose range is a single point maps to 0).
    """

    def __init__(self, schema: FeatureSchema) -> None:
        if not isinstance(schema, FeatureSchema):
            raise ConfigError(f"a StateEncoder needs a FeatureSchema, got {type(schema).__name__}")
        self.schema = schema
        low, span = [], []
        for feat in schema.features:
            if feat.kind in ("float", "int"):
                low.append(float(feat.low))
                span.append(float(feat.high - feat.low))
            elif feat.kind == "bool":
                low.append(0.0)
                span.append(1.0)
            else:
                low.append(0.0)
                span.append(float(max(len(feat.values) - 1, 0)))
        self.low = np.asarray(low)
        span_arr = np.asarray(span)
        with np.errstate(over="ignore"):  # a span too narrow to invert (subnormal)
            inverse = 1.0 / np.where(span_arr > 0, span_arr, 1.0)
        # a feature whose range is empty or too narrow to scale counts as constant
        self._inv_span = np.where((span_arr > 0) & np.isfinite(inverse), inverse, 0.0)
        self._enum_values = {
            j: np.asarray(feat.values, dtype=object)
            for j, feat in enumerate(schema.features) if feat.kind == "enum"
        }
        self._tiled: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def dim(self) -> int:
        """Number of features (columns of a raw row and of the normalised vector)."""
        return len(self.schema.features)

    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """``(n, d)`` raw rows -> ``(n, d)`` floats in ``[0, 1]`` (see the class docstring)."""
        raw = np.asarray(raw, dtype=np.float64)
        tiled = self._tiled.get(raw.shape)
        if tiled is None:  # the constants tiled to the rows' shape: no broadcasting per call
            if len(self._tiled) > 8:
                self._tiled.clear()
            rows = raw.shape[0] if raw.ndim == 2 else 1
            tiled = self._tiled[raw.shape] = (
                np.tile(self.low, (rows, 1)).reshape(raw.shape),
                np.tile(self._inv_span, (rows, 1)).reshape(raw.shape))
        out = raw - tiled[0]
        out *= tiled[1]
        return out

    def columns(self, raw: np.ndarray) -> dict[str, np.ndarray]:
        """``(n, d)`` raw rows -> feature columns, the input of ``classify_batch``."""
        raw = np.asarray(raw)
        out: dict[str, np.ndarray] = {}
        for j, feat in enumerate(self.schema.features):
            col = raw[:, j]
            if feat.kind == "bool":
                out[feat.name] = col > 0.5
            elif feat.kind == "enum":
                out[feat.name] = self._enum_values[j][col.astype(np.intp)]
            else:
                out[feat.name] = col.astype(np.float64, copy=False)
        return out

    def case(self, raw_row: np.ndarray) -> dict:
        """One raw row -> a case ``dict`` with Python values (bool, float, int, enum name)."""
        out = {}
        for j, feat in enumerate(self.schema.features):
            value = raw_row[j]
            if feat.kind == "bool":
                out[feat.name] = bool(value > 0.5)
            elif feat.kind == "enum":
                out[feat.name] = str(self._enum_values[j][int(value)])
            elif feat.kind == "int":
                out[feat.name] = int(round(float(value)))
            else:
                out[feat.name] = float(value)
        return out

    def raw_from_columns(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """Feature columns (as in ``info["features"]``) -> ``(n, d)`` raw rows."""
        encoded, rows = self.schema.encode_columns(columns)
        return np.stack([encoded[name] for name in self.schema.names], axis=1).reshape(rows, -1)

    def discretizer(self, bins: int | Mapping[str, int] = 20) -> "GridDiscretizer":
        """A :class:`GridDiscretizer` over this schema (``bins`` for each continuous feature)."""
        return GridDiscretizer(self.schema, bins)


class GridDiscretizer:
    """Maps raw rows to discrete state ids on a uniform grid (the tabular agents' states).

    A continuous float gets ``bins`` uniform bins over its declared ``[low, high]`` (a value at
    ``high`` falls in the last bin, values outside the range are clipped into the edge bins).
    Every discrete feature keeps its own values: a bool 2, an enum one per value, an int or a
    stepped float one per value of its grid. The id is the mixed-radix number of the per-feature
    indices, the first feature most significant, so ``n_states`` is the product of the sizes
    (mountain car with 20 bins: 20 x 20 = 400; the self-driving car: 2^8 x 9 = 2,304).

    ``bins`` is one int for every continuous feature or a mapping from feature name to int.
    """

    def __init__(self, schema: FeatureSchema, bins: int | Mapping[str, int] = 20) -> None:
        sizes, low, scale = [], [], []
        for feat in schema.features:
            if feat.kind == "float" and feat.step is None:
                count = bins.get(feat.name, 20) if isinstance(bins, Mapping) else bins
                if not is_int(count) or count < 1:
                    raise ConfigError(f"bins for feature {feat.name!r} must be a positive int, "
                                      f"got {count!r}")
                span = float(feat.high - feat.low)
                sizes.append(int(count))
                low.append(float(feat.low))
                scale.append(count / span if span > 0 else 0.0)
            elif feat.kind == "float":
                count = len(feat.domain())
                sizes.append(count)
                low.append(float(feat.low) - 0.5 * feat.step)  # round to the nearest grid value
                scale.append(1.0 / feat.step)
            elif feat.kind == "int":
                count = len(feat.domain())
                sizes.append(count)
                low.append(float(np.ceil(feat.low)) - 0.5)
                scale.append(1.0)
            elif feat.kind == "bool":
                sizes.append(2)
                low.append(-0.5)
                scale.append(1.0)
            else:
                sizes.append(len(feat.values))
                low.append(-0.5)
                scale.append(1.0)
        self.schema = schema
        self.sizes = tuple(sizes)
        self._low = np.asarray(low)
        self._scale = np.asarray(scale)
        self._top = np.asarray(sizes, dtype=np.int64) - 1
        radix = np.ones(len(sizes), dtype=np.int64)
        for j in range(len(sizes) - 2, -1, -1):
            radix[j] = radix[j + 1] * sizes[j + 1]
        self._radix = radix
        self._scratch: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.n_states = int(np.prod(sizes, dtype=np.int64)) if sizes else 1

    def indices(self, raw: np.ndarray) -> np.ndarray:
        """``(n, d)`` raw rows -> ``(n, d)`` per-feature bin indices (a fresh array)."""
        return self._indices(np.asarray(raw, dtype=np.float64)).copy()

    def _indices(self, raw: np.ndarray) -> np.ndarray:
        """``(n, d)`` bin indices in a scratch buffer (valid until the next call)."""
        return self._compute(raw)[0]

    def _compute(self, raw: np.ndarray, clip: bool = True):
        # Scratch buffers per batch shape, with the per-feature constants tiled to the shape
        # of the rows: every operation is one call on same-shaped contiguous arrays (no
        # broadcasting, no allocation) with the values of the row-wise one. Also kept: the
        # columns of the indices (views) and the radix as 0-d arrays, for __call__.
        shape = raw.shape
        buffers = self._scratch.get(shape)
        if buffers is None:
            if len(self._scratch) > 8:
                self._scratch.clear()
            rows = shape[0] if len(shape) == 2 else 1
            idx = np.empty(shape, dtype=np.int64)
            columns = tuple(idx[:, j] for j in range(shape[1])) if len(shape) == 2 else ()
            buffers = self._scratch[shape] = (
                idx, np.empty(shape), np.tile(self._low, (rows, 1)).reshape(shape),
                np.tile(self._scale, (rows, 1)).reshape(shape),
                np.tile(self._top, (rows, 1)).reshape(shape), np.zeros(shape, dtype=np.int64),
                columns, tuple(np.array(r, dtype=np.int64) for r in self._radix))
        idx, scaled, low, scale, top, zero = buffers[:6]
        np.subtract(raw, low, out=scaled)
        np.multiply(scaled, scale, out=scaled)
        idx[...] = scaled  # truncation toward zero; negative values are clipped below
        if clip:
            np.minimum(idx, top, out=idx)  # minimum then maximum: np.clip without its overhead
            np.maximum(idx, zero, out=idx)
        return buffers

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        """``(n, d)`` raw rows -> ``(n,)`` state ids in ``[0, n_states)``."""
        raw = np.asarray(raw, dtype=np.float64)
        if raw.ndim == 2 and raw.shape[1] == len(self.sizes) >= 1:
            # the truncated bin of every feature, then clipped and combined in one call:
            # ravel_multi_index's "clip" is the minimum-then-maximum of _compute
            buffers = self._compute(raw, clip=False)
            return ravel_multi_index(buffers[6], self.sizes, mode="clip")
        return self._compute(raw)[0] @ self._radix

    def centers(self) -> np.ndarray:
        """``(n_states, d)`` raw rows at the centre of every cell, in id order."""
        grids = []
        for j, size in enumerate(self.sizes):
            grids.append(self._low[j] + (np.arange(size) + 0.5) / self._scale[j]
                         if self._scale[j] > 0 else np.full(size, self._low[j]))
        mesh = np.meshgrid(*grids, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)


class States:
    """A batch of ``n`` states, one row per run (see the module docstring for the views).

    Build it from raw observation rows with :meth:`from_raw`, or directly from any of the views
    (``features=``, ``vector=``, ``key=``) for states that have no schema (an image embedding).
    Reading a view that was neither given nor derivable raises :class:`ConfigError`.
    """

    __slots__ = ("n", "_features", "_vector", "key", "raw", "encoder")

    def __init__(self, n: int, *, features: Mapping[str, np.ndarray] | None = None,
                 vector: np.ndarray | None = None, key: np.ndarray | None = None,
                 raw: np.ndarray | None = None, encoder: StateEncoder | None = None) -> None:
        self.n = int(n)
        self._features = features
        self._vector = vector
        self.key = key
        self.raw = raw
        self.encoder = encoder

    @classmethod
    def from_raw(cls, raw: np.ndarray, encoder: StateEncoder, *,
                 key: np.ndarray | None = None) -> "States":
        """States whose ``features`` and ``vector`` are derived from raw rows on first use."""
        return cls(raw.shape[0], raw=raw, encoder=encoder, key=key)

    @property
    def features(self) -> Mapping[str, np.ndarray]:
        """Feature columns (name -> ``(n,)`` array)."""
        if self._features is None:
            if self.raw is None or self.encoder is None:
                raise ConfigError("these states carry no features (build them with "
                                  "States.from_raw or pass features=)")
            self._features = self.encoder.columns(self.raw)
        return self._features

    @property
    def vector(self) -> np.ndarray:
        """``(n, d)`` numeric vectors (normalised features, or the embedding given)."""
        if self._vector is None:
            if self.raw is None or self.encoder is None:
                raise ConfigError("these states carry no vector (build them with "
                                  "States.from_raw or pass vector=)")
            self._vector = self.encoder.normalize(self.raw)
        return self._vector

    def case(self, i: int) -> dict:
        """Row ``i`` as a case ``dict`` of Python values (for ``kb.classify`` and ``kb.refine``)."""
        if self.raw is not None and self.encoder is not None:
            return self.encoder.case(self.raw[i])
        out = {}
        for name, col in self.features.items():
            value = col[i]
            out[name] = value.item() if hasattr(value, "item") else value
        return out

    def take(self, rows: np.ndarray) -> "States":
        """The sub-batch of the given rows (views already computed are sliced, not recomputed)."""
        rows = np.asarray(rows, dtype=np.intp)
        return States(
            rows.shape[0],
            features=None if self._features is None else
            {k: np.asarray(v)[rows] for k, v in self._features.items()},
            vector=None if self._vector is None else self._vector[rows],
            key=None if self.key is None else self.key[rows],
            raw=None if self.raw is None else self.raw[rows],
            encoder=self.encoder,
        )
