"""Broad advice: rules first, a clustering model where no rule concludes.

:class:`BroadAdvice` combines a :class:`~rdr_advice.advice.rules.RuleAdvice` and a cluster model
(:class:`~rdr_advice.advice.clusters.KMeansAdvice` or
:class:`~rdr_advice.advice.clusters.OnlineClusterAdvice`) of the same runs:

* ``lookup``: where a rule concludes an action, the rule answers; elsewhere the state's cluster
  does;
* ``record``: advice that comes with a rule refines the rules; advice for a single state goes
  into the cluster model. A person can mix both, and a state-based simulated user feeds the
  clusters.

Entry ids: the cluster model's ids ``[0, clusters.n_entries)`` as they are, a rule's id shifted
by ``clusters.n_entries``. :meth:`rule_covers` tells where the rules alone answer (a rule-based
user is silent only there: a cluster's guess does not stop it from handing over a rule).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .base import INFORMATIVE, ZERO, AdviceModel, Lookup, count_true, select
from .clusters import _ClusterAdvice
from .rules import RuleAdvice

__all__ = ["BroadAdvice"]


class BroadAdvice(AdviceModel):
    """Rules, then clusters (see the module docstring)."""

    def __init__(self, rules: RuleAdvice, clusters: _ClusterAdvice) -> None:
        if not isinstance(rules, RuleAdvice):
            raise ConfigError(f"BroadAdvice needs a RuleAdvice, got {type(rules).__name__}")
        if not isinstance(clusters, _ClusterAdvice):
            raise ConfigError(f"BroadAdvice needs a cluster model, got {type(clusters).__name__}")
        if rules.n_runs != clusters.n_runs or rules.n_actions != clusters.n_actions:
            raise ConfigError("the rule and cluster models of a BroadAdvice must have the same "
                              "runs and actions")
        if clusters.advice_type != INFORMATIVE:
            raise ConfigError("broad advice is informative (rules conclude actions)")
        self.rules = rules
        self.clusters = clusters
        self.n_runs = rules.n_runs
        self.n_actions = rules.n_actions
        self.advice_type = INFORMATIVE
        self._ruled: tuple | None = None  # the last batch, the rules' version, where they answer
        self._offset = np.array(clusters.n_entries, dtype=np.int64)  # rule entries come after

    @property
    def n_entries(self) -> int:
        return self.clusters.n_entries + self.rules.n_entries

    def lookup(self, states, actions=None):
        self._check_batch(states)
        by_rule = self.rules.lookup(states)
        ruled = by_rule.entry >= ZERO
        self._ruled = (states, self.rules.version, ruled)  # for rule_covers of this batch
        shifted = by_rule.entry + self._offset
        if count_true(ruled) == ruled.shape[0]:
            return Lookup(by_rule.value, shifted)
        by_cluster = self.clusters.lookup(states)
        return Lookup(select(ruled, by_rule.value, by_cluster.value),
                      select(ruled, shifted, by_cluster.entry))

    def rule_covers(self, states) -> np.ndarray:
        """``(n,)`` bool: where a rule (not a cluster) answers (the array of the last
        :meth:`lookup` of the same batch while the rules stand: do not change it)."""
        last = self._ruled
        if last is not None and last[0] is states and last[1] == self.rules.version:
            return last[2]
        return self.rules.lookup(states).entry >= ZERO

    def record(self, runs, states, advice, *, actions=None, rules=None):
        self._check_batch(states)
        runs = np.asarray(runs, dtype=np.int64)
        advice = np.asarray(advice, dtype=np.int64)
        m = runs.shape[0]
        with_rule = ([] if rules is None
                     else [j for j in range(m) if rules[j] is not None])
        if not with_rule:  # single states only (a state-based user): all to the clusters
            return self.clusters.record(runs, states, advice)
        if len(with_rule) == m:  # rules only
            return self._rule_entries(self.rules.record(runs, states, advice, rules=rules))
        entries = np.full(m, -1, dtype=np.int64)
        picked = np.asarray(with_rule, dtype=np.int64)
        entries[picked] = self._rule_entries(self.rules.record(
            runs[picked], states, advice[picked], rules=[rules[j] for j in with_rule]))
        single = np.ones(m, dtype=bool)
        single[picked] = False
        single = single.nonzero()[0]
        entries[single] = self.clusters.record(runs[single], states, advice[single])
        return entries

    def _rule_entries(self, got: np.ndarray) -> np.ndarray:
        """The rule model's entry ids as this model's (after the clusters'; -1 stays)."""
        return np.where(got >= 0, got + self._offset, -1)

    def describe_entry(self, run, entry):
        if entry >= self.clusters.n_entries:
            return self.rules.describe_entry(run, entry - self.clusters.n_entries)
        return self.clusters.describe_entry(run, entry)
