"""Rule-based persistent advice: a Ripple-Down Rules knowledge base per run, refined by advice.

Each run holds its own :class:`~rdr_advice.KnowledgeBase` (a copy of the one given, often
``KnowledgeBase.empty(schema)``). ``lookup`` classifies the states (``states.features``): the
concluding rule's action is the stored advice and the rule is the entry (a stop rule, or the
root with no default, gives none). ``record`` turns each piece of advice with a
:class:`~rdr_advice.advice.HandedRule` into :meth:`KnowledgeBase.refine` on the advised state:
the new rule goes where RDR puts it and takes the state as its cornerstone.

Conflicts: when the new rule would change the conclusion of stored cornerstone cases,
``on_conflict="exempt"`` (default) accepts the change for them (the newest advice wins: the
trainer has seen those cases before and now says otherwise), ``"refuse"`` drops the advice and
keeps the knowledge base as it was. Advice for a state that the knowledge base already concludes
with the advised action changes nothing.

Entry ids are stable per run: the root is entry 0, every rule gets the next id when it is
created (the rules of the initial knowledge base in depth-first order), so probabilistic policy
reuse can keep a rate per rule. Lookups go through cell tables
(:mod:`rdr_advice.advice.cells`): each run's knowledge base is tabulated over the cells of the
constants all runs' rules compare with, so a lookup for every run costs one cut of the states
and one table lookup, however the runs' trees differ (a run's table is rebuilt when its rules
change). Knowledge bases whose conditions are not comparisons with constants are classified
instead by structure: runs whose trees have the same structure are classified together in one
batch.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np

from ..errors import ConfigError, CornerstoneConflict
from ..checks import positive_int
from .base import INFORMATIVE, AdviceModel, HandedRule, Lookup, check_advice_type
from ..compiled import ONE_BY_ONE
from ..cells import (cell_index, condition_constants, join_constants, kb_constants,
                     with_constants)

__all__ = ["RuleAdvice", "rule_region"]



def rule_region(kb, rule_name: str):
    """The condition under which rule ``rule_name`` concludes in ``kb``: its effective
    condition (the conditions on its path and the negations of the earlier siblings it is reached
    past) and the negations of its own exceptions. A rule handed over with this condition
    concludes, in any other knowledge base, exactly where it concluded in ``kb``."""
    from ..conditions import Not, conjunction

    rule = kb.rule(rule_name)
    parts = [kb.effective_condition(rule_name)]
    parts.extend(Not(child.condition) for child in rule.children)
    return conjunction(parts)


def _signature(block) -> tuple:
    return tuple((r.condition.text(), r.action, _signature(r.children)) for r in block)


class RuleAdvice(AdviceModel):
    """``n_runs`` knowledge bases refined by advice that comes with rules (module docstring).

    ``kb`` is the initial knowledge base of every run (copied), or a :class:`FeatureSchema` for
    an empty one. Only informative advice: a rule concludes an action.
    """

    def __init__(self, n_runs: int, kb, *, advice_type: str = INFORMATIVE,
                 on_conflict: str = "exempt") -> None:
        from ..rdr import KnowledgeBase
        from ..schema import FeatureSchema

        self.n_runs = positive_int("n_runs", n_runs)
        if check_advice_type(advice_type) != INFORMATIVE:
            raise ConfigError("rule-based advice models keep informative advice only (a rule "
                              "concludes an action); use a state table or clusters for "
                              "evaluative advice")
        self.advice_type = INFORMATIVE
        if isinstance(kb, FeatureSchema):
            kb = KnowledgeBase.empty(kb)
        if not isinstance(kb, KnowledgeBase):
            raise ConfigError(f"RuleAdvice needs a KnowledgeBase or a FeatureSchema, got "
                              f"{type(kb).__name__}")
        if on_conflict not in ("exempt", "refuse"):
            raise ConfigError(f"on_conflict must be 'exempt' or 'refuse', got {on_conflict!r}")
        self.on_conflict = on_conflict
        self.schema = kb.schema
        self.n_actions = len(kb.schema.actions)
        self.kbs = [kb.copy() for _ in range(self.n_runs)]
        self._root_action = (kb.schema.action_index(kb.default) if kb.default is not None else -1)
        self._action_index = {a: i for i, a in enumerate(kb.schema.actions)}
        self._action_index[None] = -1
        self._serials: list[dict[str, int]] = []
        for one in self.kbs:
            self._serials.append({r.name: k + 1 for k, r in enumerate(one.rules)})
        self._next = np.array([len(s) + 1 for s in self._serials], dtype=np.int64)
        self._groups: list | None = None
        # cell tables: per run the constants of its rules, whether its table is stale, and the
        # tables (the shared cell index, flat per-run values and entries); see the docstring
        self._constants = [kb_constants(one) for one in self.kbs]
        self._union: Mapping[str, frozenset[float]] | None = None  # of all runs' constants
        self._stale = set(range(self.n_runs))
        self._tables: tuple | None = None
        self._refused: Mapping | None = None  # the union of constants that cannot be tabulated
        self._version = 0
        self._parsed: dict = {}  # condition text of handed rules -> its Condition
        self._by_signature: dict = {}  # (tree signature, root action) -> cell positions, actions
        self.conflicts_exempted = 0
        """How many cornerstone cases changed conclusion because of exempted conflicts."""
        self.refused = 0
        """How many pieces of advice were dropped under ``on_conflict="refuse"``."""

    def __getstate__(self) -> dict:
        # the groups hold the knowledge bases' compiled views (closures): made again on use
        state = dict(self.__dict__)
        state["_groups"] = None
        return state

    @property
    def n_entries(self) -> int:
        return int(self._next.max())

    # -- classification ------------------------------------------------------------------
    def _build_groups(self) -> list:
        by_signature: dict[tuple, list[int]] = {}
        for run, kb in enumerate(self.kbs):
            by_signature.setdefault(_signature(kb.top_rules), []).append(run)
        groups = []
        for runs in by_signature.values():
            tree = self.kbs[runs[0]].compiled  # runs of one structure share its batches
            serials = np.zeros((len(runs), len(tree.names) + 1), dtype=np.int64)
            for row, run in enumerate(runs):
                names = [r.name for r in self.kbs[run].rules]  # same structure, own names
                serials[row, :-1] = [self._serials[run][n] for n in names]
            rows = None if len(runs) == self.n_runs else np.asarray(runs, dtype=np.intp)
            groups.append((rows, tree, serials))
        return groups

    @property
    def version(self) -> int:
        """A count of the changes of the runs' rules (a new value after every change)."""
        return self._version

    def lookup(self, states, actions=None):
        self._check_batch(states)
        tables = self._cell_tables()
        if tables is not None:
            index, values, entries, rowbase = tables
            flat = index.cells(states) + rowbase
            return Lookup(values[flat], entries[flat])  # fancy indexing: faster than take
        if self.n_runs <= ONE_BY_ONE:
            return self._lookup_one_by_one(states)
        return self._lookup_by_structure(states)

    def _lookup_one_by_one(self, states) -> Lookup:
        # a few runs: each run's case through its knowledge base's single-case executor (the
        # compiled chain), far cheaper than a batch's masks over one or two rows
        root = self._root_action
        value = [root] * self.n_runs
        entry = [0 if root >= 0 else -1] * self.n_runs
        action_index = self._action_index
        for run, kb in enumerate(self.kbs):
            concluded = kb.compiled.classify(states.case(run))
            if concluded.rule is not None:
                act = action_index[concluded.action]
                value[run] = act
                entry[run] = self._serials[run][concluded.rule] if act >= 0 else -1
        return Lookup(np.array(value, dtype=np.int64), np.array(entry, dtype=np.int64))

    def _changed(self, run: int | None, added=None) -> None:
        """Run ``run``'s rules changed (``None``: every run's, or the root's default);
        ``added``: the change only added a rule with this condition (its constants join the
        run's)."""
        runs = range(self.n_runs) if run is None else (run,)
        for r in runs:
            if added is not None and self._constants[r] is not None:
                self._constants[r] = with_constants(self._constants[r], added)
                if self._union is not None and self._constants[r] is not None:
                    self._union = join_constants(self._union, condition_constants(added))
                else:
                    self._union = None
            else:
                self._constants[r] = kb_constants(self.kbs[r])
                self._union = None  # constants may have gone: the union is worked out again
            self._stale.add(r)
        self._groups = None
        self._version += 1

    def _cell_tables(self):
        """The cell tables, brought up to date (``None`` when a knowledge base cannot be
        tabulated: its conditions are not comparisons with constants, or too many cells)."""
        if not self._stale:
            return self._tables
        if any(c is None for c in self._constants):
            return None
        if self._union is None:
            self._union = functools.reduce(join_constants, self._constants, {})
        if self._union is self._refused:
            # tried for these constants already (more than MAX_CELLS cells, say): not again
            # until a change brings new constants
            return None
        index = cell_index(self.schema, self._union)
        if self._tables is None or self._tables[0] is not index:
            if index.n_cells * self.n_runs > (1 << 22):
                self._refused = self._union
                return None
            size = index.n_cells
            values = np.full(self.n_runs * size, self._root_action, dtype=np.int64)
            entries = np.full(self.n_runs * size, -1, dtype=np.int64)
            rowbase = np.arange(self.n_runs, dtype=np.int64) * size
            self._tables = (index, values, entries, rowbase)
            self._stale = set(range(self.n_runs))
        index, values, entries, _ = self._tables
        size = index.n_cells
        by_signature = self._by_signature
        if by_signature.get("index") is not index:
            by_signature.clear()
            by_signature["index"] = index
        index_of = {a: i for i, a in enumerate(self.schema.actions)}
        root = self._root_action
        root_entry = 0 if root >= 0 else -1
        for run in sorted(self._stale):
            kb = self.kbs[run]
            # runs that learnt the same rules (the same conditions, actions and tree) share a
            # table of positions and actions: tabulate each structure once
            key = (_signature(kb.top_rules), root)
            shared = by_signature.get(key)
            if shared is None:
                position = kb.compiled.table(index)
                if position is None:
                    self._tables = None
                    self._refused = self._union
                    return None
                actions = np.asarray([index_of[r.action] if r.action is not None else -1
                                      for r in kb.rules] + [root], dtype=np.int64)
                shared = by_signature[key] = (position, actions.take(position))
            position, act = shared
            # per rule position its entry in this run (its serial; -1 for a stop rule), and
            # last the root's, which position -1 picks
            serial = self._serials[run]
            own = np.asarray([serial[r.name] if r.action is not None else -1 for r in kb.rules]
                             + [root_entry], dtype=np.int64)
            values[run * size:(run + 1) * size] = act
            entries[run * size:(run + 1) * size] = own.take(position)
        self._stale = set()
        return self._tables

    def _lookup_by_structure(self, states) -> Lookup:
        if self._groups is None:
            self._groups = self._build_groups()
        value = np.full(self.n_runs, self._root_action, dtype=np.int64)
        entry = np.full(self.n_runs, 0 if self._root_action >= 0 else -1, dtype=np.int64)
        for rows, tree, serials in self._groups:
            if not tree.names:
                continue
            features = states.features
            if rows is None:
                cols = {k: features[k] for k in tree.features_read}
            else:
                cols = {k: np.asarray(features[k])[rows] for k in tree.features_read}
            position = tree.conclude_batch(cols)
            n = position.shape[0]
            fired = position >= 0
            act = np.where(fired, tree.actions[position], self._root_action)
            ser = np.where(fired, serials[np.arange(n), position], 0)
            ent = np.where(act >= 0, ser, -1)
            if rows is None:
                value, entry = act, ent
            else:
                value[rows] = act
                entry[rows] = ent
        return Lookup(value, entry)

    def set_knowledge(self, run: int, kb) -> None:
        """Make run ``run`` hold a copy of ``kb`` (e.g. after a person edited the rules).

        Rules keep their entry ids by name, so probabilistic policy reuse keeps its per-rule
        rates; rules new to the run get fresh ids. ``kb`` must share this model's schema.
        """
        if not 0 <= int(run) < self.n_runs:
            raise ConfigError(f"run {run} is outside 0..{self.n_runs - 1}")
        if kb.schema != self.schema:
            raise ConfigError("the knowledge base's schema differs from this model's")
        run = int(run)
        fresh = kb.copy()
        serials = self._serials[run]
        for rule in fresh.rules:
            if rule.name not in serials:
                serials[rule.name] = int(self._next[run])
                self._next[run] += 1
        self.kbs[run] = fresh
        self._root_action = (fresh.schema.action_index(fresh.default)
                             if fresh.default is not None else -1)
        self._changed(None)  # the root's default is shared by every run's table

    # -- refinement ----------------------------------------------------------------------
    def record(self, runs, states, advice, *, actions=None, rules=None):
        self._check_batch(states)
        runs = np.asarray(runs, dtype=np.int64)
        advice = np.asarray(advice, dtype=np.int64)
        entries = np.full(runs.shape[0], -1, dtype=np.int64)
        for j, run in enumerate(runs):
            handed = rules[j] if rules is not None else None
            if handed is None:
                raise ConfigError("a rule-based advice model keeps advice that comes with a rule; "
                                  "advice for a single state needs a state table or clusters "
                                  "(the broad model takes both)")
            entries[j] = self.refine_run(int(run), states.case(int(run)), int(advice[j]), handed)
        return entries

    def refine_run(self, run: int, case: dict, action: int, handed: HandedRule) -> int:
        """Refine run ``run``'s knowledge base with one piece of advice; returns its entry id
        (``-1`` when the advice was refused)."""
        if not isinstance(handed, HandedRule):
            raise ConfigError(f"advice rules are HandedRule objects, got {type(handed).__name__}")
        if not 0 <= action < self.n_actions:
            raise ConfigError(f"advised action {action} is outside [0, {self.n_actions})")
        name_of_action = self.schema.actions[action]
        if handed.action != name_of_action:
            raise ConfigError(f"the handed rule concludes {handed.action!r} but the advice is "
                              f"{name_of_action!r}")
        kb = self.kbs[run]
        current = kb.classify(case)
        if current.action == name_of_action:
            return self._serials[run][current.rule] if current.rule is not None else 0
        name = self._fresh_name(kb, handed.name)
        meta = {"source": handed.source} if handed.source else None
        condition = self._parsed.get(handed.condition)
        if condition is None:  # the same handed rules reach many runs: parse each text once
            from ..language import parse_condition

            condition = self._parsed[handed.condition] = parse_condition(handed.condition,
                                                                         self.schema)
        try:
            rule = kb.refine(case, name_of_action, condition, name=name, meta=meta)
        except CornerstoneConflict as err:
            if self.on_conflict == "refuse":
                self.refused += 1
                return -1
            owners = {c.owner for c in err.conflicts}
            rule = kb.refine(case, name_of_action, condition, name=name, meta=meta,
                             exempt=owners)
            self.conflicts_exempted += len(err.conflicts)
        serial = int(self._next[run])
        self._serials[run][rule.name] = serial
        self._next[run] += 1
        self._changed(run, added=condition)
        return serial

    @staticmethod
    def _fresh_name(kb, wanted: str | None) -> str:
        from ..language import is_identifier

        base = wanted if wanted and is_identifier(wanted) else "advice"
        taken = {r.name for r in kb.rules}
        if base not in taken:
            return base
        k = 2
        while f"{base}_{k}" in taken:
            k += 1
        return f"{base}_{k}"

    def describe_entry(self, run, entry):
        if entry == 0:
            return "the root (default)"
        for name, serial in self._serials[run].items():
            if serial == entry:
                return f"rule {name}"
        return f"entry {entry}"
