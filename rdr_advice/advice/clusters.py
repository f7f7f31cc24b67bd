"""Cluster-based broad-persistent advice (BPA): advice kept per cluster of states.

A clustering model groups states by their numeric ``states.vector``; advice given for one state
is stored for its whole cluster and reused in every state of that cluster (the generalisation of
[SEN]). New advice for a cluster replaces the old one. Two clusterings:

:class:`KMeansAdvice`
    k-means, as in the paper: fitted once per run on a sample of the trainer's states
    (scikit-learn's ``KMeans``, imported on first fit). Every state belongs to its nearest
    centre, so once a cluster holds advice, all of its states are covered.
:class:`OnlineClusterAdvice`
    an online scheme that needs no fitting (sequential "leader" clustering): advice for a state
    within ``radius`` of an existing centre joins that cluster and moves its centre to the
    running mean of the states advised in it; a state farther from every centre founds a new
    cluster (at most ``max_clusters``; past that it joins the nearest). A state is covered only
    within ``radius`` of a centre, so the clusters grow with the advice. Distances are
    Euclidean on ``states.vector`` (features scaled to ``[0, 1]`` for schema states).

Entry ids are cluster indices (informative) or ``cluster * n_actions + action`` (evaluative).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError
from ..extras import require
from ..checks import positive_int
from .base import (EVALUATIVE, INFORMATIVE, AdviceModel, Lookup, _check_actions,
                   check_advice_type, count_true)

__all__ = ["KMeansAdvice", "OnlineClusterAdvice"]


class _ClusterAdvice(AdviceModel):
    """Cluster -> advice storage shared by both clusterings (subclasses assign clusters)."""

    def __init__(self, n_runs: int, n_clusters: int, n_actions: int, advice_type: str) -> None:
        self.n_runs = positive_int("n_runs", n_runs)
        self.n_clusters = positive_int("n_clusters", n_clusters)
        self.n_actions = positive_int("n_actions", n_actions)
        self.advice_type = check_advice_type(advice_type)
        width = self.n_clusters if self.advice_type == INFORMATIVE else self.n_clusters * self.n_actions
        self._width = width
        self._rowbase = np.arange(self.n_runs, dtype=np.int64) * width
        if self.advice_type == INFORMATIVE:
            self._advice = np.full(self.n_runs * width, -1, dtype=np.int64)
            # per run and cluster the entry that answers there: the cluster where it holds
            # advice, else -1 (one take per lookup instead of a comparison and a where)
            self._entry_of = np.full(self.n_runs * width, -1, dtype=np.int64)
        else:
            self._advice = np.full(self.n_runs * width, np.nan)
        self._last: tuple | None = None  # the last batch assigned and its clusters
        self._none = np.full(self.n_runs, -1, dtype=np.int64)
        # a clustering whose ``inside`` is one array true for every run (all k-means fitted)
        self._everywhere: np.ndarray | None = None
        self._everywhere_true = False

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_last"] = None  # a cache of the last batch, not part of the model
        return state

    def _assign_states(self, states) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_assign` of ``states.vector``, kept for the last batch (an agent looks up a
        batch and then records advice for it; a :class:`States` is not changed after it is
        made, and a change of the clusters forgets the batch)."""
        last = self._last
        if last is not None and last[0] is states:
            return last[1]
        found = self._assign(states.vector)
        self._last = (states, found)
        return found

    @property
    def n_entries(self) -> int:
        return self._width

    @property
    def advice(self) -> np.ndarray:
        """``(n_runs, n_clusters)`` actions (``-1`` none) or ``(n_runs, n_clusters, n_actions)``
        evaluations (``nan`` none); a copy."""
        shape = ((self.n_runs, self.n_clusters) if self.advice_type == INFORMATIVE
                 else (self.n_runs, self.n_clusters, self.n_actions))
        return self._advice.reshape(shape).copy()

    def _assign(self, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(n, d)`` -> per-row cluster index and whether the row lies in that cluster."""
        raise NotImplementedError

    def lookup(self, states, actions=None):
        self._check_batch(states)
        cluster, inside = self._assign_states(states)
        if self.advice_type == INFORMATIVE:
            flat = self._rowbase + cluster
            value = self._advice[flat]  # 1-D fancy indexing: faster than take
            entry = self._entry_of[flat]
            if not (inside is self._everywhere and self._everywhere_true):
                value = np.where(inside, value, -1)
                entry = np.where(inside, entry, -1)
            return Lookup(value, entry)
        cells = cluster * self.n_actions + self._need_actions(actions)
        value = self._advice[self._rowbase + cells]
        found = inside & (value == value)
        return Lookup(np.where(found, value, 0.0), np.where(found, cells, -1))

    def _store(self, runs: np.ndarray, clusters: np.ndarray, advice, actions) -> np.ndarray:
        if self.advice_type == INFORMATIVE:
            advice = np.asarray(advice, dtype=np.int64)
            _check_actions(advice, self.n_actions)
            flat = runs * self._width + clusters
            self._advice[flat] = advice
            self._entry_of[flat] = clusters
            return clusters
        cells = clusters * self.n_actions + self._need_actions(actions)
        self._advice[runs * self._width + cells] = np.asarray(advice, dtype=np.float64)
        return cells

    def describe_entry(self, run, entry):
        if self.advice_type == EVALUATIVE:
            return f"cluster {entry // self.n_actions}, action {entry % self.n_actions}"
        return f"cluster {entry}"


class KMeansAdvice(_ClusterAdvice):
    """k-means clusters fitted per run on the trainer's states, with cluster -> advice.

    Call :meth:`fit` (all runs) or :meth:`fit_run` (one run) before recording advice; an
    unfitted run covers nothing. ``n_init`` is k-means' number of restarts ([SEN] used 10).
    """

    def __init__(self, n_runs: int, n_clusters: int, n_actions: int,
                 advice_type: str = INFORMATIVE, *, n_init: int = 10) -> None:
        super().__init__(n_runs, n_clusters, n_actions, advice_type)
        self.n_init = positive_int("n_init", n_init)
        self._centers: np.ndarray | None = None
        self._by_coordinate: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._fitted = np.zeros(self.n_runs, dtype=bool)

    @property
    def centers(self) -> np.ndarray | None:
        """``(n_runs, n_clusters, d)`` centres (``None`` before any fit); a copy."""
        return None if self._centers is None else self._centers.copy()

    def fit_run(self, run: int, vectors: np.ndarray, seed: int) -> None:
        """Fit run ``run``'s k-means on ``vectors`` ``(m, d)`` with ``random_state=seed``.

        Raises :class:`ConfigError` when there are fewer distinct states than clusters.
        """
        KMeans = require("sklearn.cluster", extra="clusters",  # heavy: on first use
                         purpose="clustering states").KMeans

        vectors = np.asarray(vectors, dtype=np.float64)
        if vectors.ndim != 2:
            raise ConfigError(f"k-means needs (m, d) state vectors, got shape {vectors.shape}")
        distinct = np.unique(vectors, axis=0).shape[0]
        if distinct < self.n_clusters:
            raise ConfigError(f"k-means with {self.n_clusters} clusters needs at least as many "
                              f"distinct states; got {distinct}")
        if not 0 <= run < self.n_runs:
            raise ConfigError(f"run {run} is outside [0, {self.n_runs})")
        km = KMeans(n_clusters=self.n_clusters, n_init=self.n_init,
                    random_state=int(seed) % (2**32)).fit(vectors)
        if self._centers is None:
            self._centers = np.zeros((self.n_runs, self.n_clusters, vectors.shape[1]))
        elif self._centers.shape[2] != vectors.shape[1]:
            raise ConfigError(f"state vectors have {vectors.shape[1]} columns, earlier fits "
                              f"{self._centers.shape[2]}")
        self._centers[run] = km.cluster_centers_
        self._fitted[run] = True
        self._last = None
        self._by_coordinate = None
        self._everywhere, self._everywhere_true = self._fitted, bool(self._fitted.all())

    def fit(self, vectors: Sequence[np.ndarray], seeds: Sequence[int]) -> None:
        """Fit every run: ``vectors[i]`` and ``seeds[i]`` are run ``i``'s sample and seed."""
        if len(vectors) != self.n_runs or len(seeds) != self.n_runs:
            raise ConfigError(f"fit needs one sample and one seed per run ({self.n_runs})")
        for run in range(self.n_runs):
            self.fit_run(run, vectors[run], seeds[run])

    def _assign(self, vectors):
        if self._centers is None:
            n = vectors.shape[0]
            return np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)
        if self._centers.shape[2] <= 2 and vectors.shape[0] == self.n_runs:
            # the squared distances of einsum("nkd,nkd->nk") for d <= 2 with the centres laid
            # out per coordinate, (d, n, k): the same products and the same one addition
            # (rounded the same) in three calls on contiguous arrays
            by_coordinate, diff, d2 = self._coordinates()
            np.subtract(vectors.T[:, :, None], by_coordinate, out=diff)
            np.multiply(diff, diff, out=diff)
            if diff.shape[0] == 1:
                return diff[0].argmin(axis=1), self._fitted
            np.add(diff[0], diff[1], out=d2)
            return d2.argmin(axis=1), self._fitted
        diff = vectors[:, None, :] - self._centers
        cluster = np.einsum("nkd,nkd->nk", diff, diff).argmin(axis=1)
        return cluster, self._fitted

    def _coordinates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The centres as one contiguous ``(d, n_runs, n_clusters)`` array, and scratch arrays
        of that shape and of ``(n_runs, n_clusters)`` for :meth:`_assign`."""
        if self._by_coordinate is None:
            centres = np.ascontiguousarray(self._centers.transpose(2, 0, 1))
            self._by_coordinate = (centres, np.empty_like(centres),
                                   np.empty(centres.shape[1:]))
        return self._by_coordinate

    def record(self, runs, states, advice, *, actions=None, rules=None):
        self._check_batch(states)
        runs = np.asarray(runs, dtype=np.int64)
        if runs.size and count_true(self._fitted.take(runs)) != runs.size:
            raise ConfigError("KMeansAdvice: fit the clusters of a run (fit/fit_run) before "
                              "recording advice for it, or use OnlineClusterAdvice")
        cluster, _ = self._assign_states(states)
        return self._store(runs, cluster[runs], advice, actions)


class OnlineClusterAdvice(_ClusterAdvice):
    """Online leader clustering of the advised states (see the module docstring).

    ``radius`` is the coverage radius in vector units (``[0, 1]``-scaled features for schema
    states); ``max_clusters`` caps the clusters of one run.
    """

    def __init__(self, n_runs: int, n_actions: int, advice_type: str = INFORMATIVE, *,
                 radius: float = 0.1, max_clusters: int = 64) -> None:
        super().__init__(n_runs, max_clusters, n_actions, advice_type)
        if not (isinstance(radius, (int, float)) and radius > 0 and np.isfinite(radius)):
            raise ConfigError(f"radius must be a positive number, got {radius!r}")
        self.radius = float(radius)
        self._r2 = self.radius ** 2
        self._centers: np.ndarray | None = None  # (R, K, d), +inf where unused
        self._counts = np.zeros((self.n_runs, self.n_clusters), dtype=np.int64)
        self._used = np.zeros(self.n_runs, dtype=np.int64)

    @property
    def cluster_counts(self) -> np.ndarray:
        """``(n_runs,)`` number of clusters each run has founded; a copy."""
        return self._used.copy()

    @property
    def centers(self) -> np.ndarray | None:
        """``(n_runs, max_clusters, d)`` centres (``inf`` rows are unused); a copy."""
        return None if self._centers is None else self._centers.copy()

    def _distances(self, vectors):
        if self._centers is None:
            self._centers = np.full((self.n_runs, self.n_clusters, vectors.shape[1]), np.inf)
        diff = vectors[:, None, :] - self._centers
        with np.errstate(invalid="ignore"):
            d2 = np.einsum("nkd,nkd->nk", diff, diff)
        return np.nan_to_num(d2, nan=np.inf)

    def _assign(self, vectors):
        d2 = self._distances(vectors)
        cluster = d2.argmin(axis=1)
        inside = d2[np.arange(d2.shape[0]), cluster] <= self._r2
        return cluster, inside

    def record(self, runs, states, advice, *, actions=None, rules=None):
        self._check_batch(states)
        runs = np.asarray(runs, dtype=np.int64)
        vectors = states.vector
        d2 = self._distances(vectors)
        self._last = None  # the centres move
        clusters = np.empty(runs.shape[0], dtype=np.int64)
        for j, run in enumerate(runs):  # one advised state at a time: clusters move
            v = vectors[run]
            row = d2[run]
            nearest = int(row.argmin())
            if row[nearest] > self._r2 and self._used[run] < self.n_clusters:
                nearest = int(self._used[run])
                self._used[run] += 1
                self._centers[run, nearest] = v
                self._counts[run, nearest] = 1
            else:
                self._counts[run, nearest] += 1
                self._centers[run, nearest] += (v - self._centers[run, nearest]) / self._counts[run, nearest]
            clusters[j] = nearest
        return self._store(runs, clusters, advice, actions)
