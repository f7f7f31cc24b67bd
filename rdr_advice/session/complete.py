"""Tab completion of the interactive trainer's command lines.

:func:`completions` reads the words left of the cursor and offers what may come next: command
names for the first word; then, by command, feature names, condition keywords and enum values
(in a rule's condition), actions (after ``then``, and for ``advise``/``suggest``), rule names
(``why``, ``cases``, ``exempt``; the refused rule's conflicting rules first) and ``NAME=`` for
``state``. It reads the session and changes nothing.
"""

from __future__ import annotations

import re
from pathlib import Path

from .commands import ALIASES, COMMAND_HELP

__all__ = ["completions"]

_WORD_AT_END = re.compile(r"[A-Za-z0-9_.\-]*$")


def completions(session, text: str) -> tuple[str, list[str]]:
    """The word being completed at the end of ``text`` and the candidates that extend it (in
    the order offered, without repeats, never the word itself)."""
    match = _WORD_AT_END.search(text)
    word = match.group(0)
    words = text[:match.start()].split()
    pool = _candidates(session, words)
    seen = dict.fromkeys(c for c in pool if c.startswith(word) and c != word)
    return word, list(seen)


def _candidates(session, words: list[str]) -> list[str]:
    """What may stand after ``words`` (the complete words of the line)."""
    if not words:
        return list(COMMAND_HELP)
    schema = session.kb.schema
    command = ALIASES.get(words[0], words[0])
    rule_names = [r.name for r in session.kb.rules]
    first_argument = len(words) == 1
    if command in ("advise", "suggest"):
        return list(schema.actions) if first_argument else []
    if command in ("why", "cases"):
        return rule_names if first_argument else []
    if command == "help":
        return list(COMMAND_HELP) if first_argument else []
    if command == "reject":
        return ["all"] if first_argument else []
    if command == "propose":
        return sorted(p.name for p in Path.cwd().glob("*.rdr")) if first_argument else []
    if command == "coverage":
        return sorted(p.name for p in Path.cwd().glob("*.jsonl")) if first_argument else []
    if command == "exempt":
        return ["all"] + list(dict.fromkeys(session.conflicting_rules() + rule_names))
    if command == "state":
        return [f"{n}=" for n in schema.names]
    if command == "rule":
        return _rule_candidates(schema, words, rule_names)
    return []


def _rule_candidates(schema, words: list[str], rule_names: list[str]) -> list[str]:
    if "exempt" in words[1:]:
        return ["all"] + rule_names
    if "then" in words[1:]:
        return list(schema.actions) + ["none"] if words[-1] == "then" else ["exempt"]
    if len(words) == 1 or (len(words) == 2 and words[1].endswith(":")):
        return ["if"]
    pool = list(schema.names) + ["then", "and", "or", "not", "in", "true", "false"]
    for feature in schema.features:
        if feature.kind == "enum":
            pool.extend(feature.values)
    return pool
