"""A review of proposed rules at the prompt (``propose FILE``).

The rules of a rule file (typically one written by ``rdr-advice induce`` or ``distil``) are put
before the trainer one at a time, in :func:`rdr_advice.induce.review_order` (by ``meta.rank``,
then file order), each with its cornerstone case. While a rule is under review, the session's
current case is that cornerstone, so ``show``, ``why``, ``suggest``, ``rule`` and ``exempt``
work on it as on any state: ``accept`` puts the proposed rule through the ordinary cornerstone
checks, a ``rule ...`` typed instead is the trainer's edited version, ``reject`` skips it. A
proposal whose cornerstone the knowledge base already gives the proposed action is skipped
without a question (it would refine nothing). When the last proposal is done, or at
``reject all``, the case and pause the session had before ``propose`` come back.

A :class:`Review` holds only the review's bookkeeping; the session acts on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..rdr import KnowledgeBase

__all__ = ["Review", "PROVENANCE_KEY"]

#: the ``meta`` key of an accepted proposal that names the file it was proposed in
PROVENANCE_KEY = "proposed_from"


@dataclass
class Review:
    """The proposals of ``source`` (:class:`rdr_advice.induce.InducedRule`, in review order)
    and how far the review is: ``index`` is the proposal under review (``len(candidates)``
    when done). ``saved_case`` and ``saved_pause`` are the session's case and pause before the
    review, given back at its end. ``accepted``, ``edited``, ``rejected`` and ``skipped`` name
    what became of each proposal (``skipped``: already advised, with the rule that advises)."""

    source: str
    candidates: list
    saved_case: dict | None = None
    saved_pause: object = None
    index: int = 0
    accepted: list[str] = field(default_factory=list)
    edited: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)

    @property
    def current(self):
        """The proposal under review, or ``None`` when the review is done."""
        return self.candidates[self.index] if self.index < len(self.candidates) else None

    def skip_advised(self, kb: KnowledgeBase) -> None:
        """Move past the proposals whose cornerstone ``kb`` already gives their action."""
        while self.current is not None:
            conclusion = kb.classify(self.current.cornerstone)
            if conclusion.action != self.current.action:
                return
            by = f"rule {conclusion.rule}" if conclusion.rule else "the root's default"
            self.skipped.append(f"{self.current.name} (its case gets "
                                f"{self.current.action or 'none'} from {by})")
            self.index += 1

    def settle(self, outcome: str, name: str) -> None:
        """Record ``outcome`` (``"accepted"``, ``"edited"`` or ``"rejected"``) for the proposal
        under review (``name``: the rule that was added, or the proposal's) and move on."""
        getattr(self, outcome).append(name)
        self.index += 1

    def reject_rest(self) -> None:
        """Reject the proposal under review and every one after it."""
        while self.current is not None:
            self.settle("rejected", self.current.name)

    def proposal_meta(self, candidate) -> dict:
        """The provenance an accepted proposal keeps: its file's ``meta`` (less ``rank``, an
        order within that file only) and the file it came from."""
        meta = {k: v for k, v in candidate.meta.items() if k != "rank"}
        meta[PROVENANCE_KEY] = self.source
        return meta
