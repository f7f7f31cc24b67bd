"""How rdr-advice words counts in what it prints: ``1 rule``, ``2 rules``, never ``1 rules`` or
``rule(s)``.

:func:`counted` is the one place that chooses between a noun's singular and plural; every
message, report line and caption that shows a count goes through it. It imports nothing from
the library, so any module (the errors included) may use it.
"""

from __future__ import annotations

__all__ = ["counted", "plural"]

#: plurals that adding ``s`` does not make
_IRREGULAR = {"child": "children", "index": "indices"}


def plural(noun: str) -> str:
    """The plural of ``noun`` (its last word is pluralised: ``cornerstone case`` ->
    ``cornerstone cases``; ``entry`` -> ``entries``; ``match`` -> ``matches``)."""
    head, _, last = noun.rpartition(" ")
    if last in _IRREGULAR:
        many = _IRREGULAR[last]
    elif last.endswith(("s", "x", "ch", "sh")):
        many = last + "es"
    elif last.endswith("y") and last[-2:-1] not in ("a", "e", "i", "o", "u", ""):
        many = last[:-1] + "ies"
    else:
        many = last + "s"
    return f"{head} {many}" if head else many


def counted(count: int, noun: str, many: str | None = None) -> str:
    """``count`` and ``noun``, the noun in the plural unless ``count`` is 1.

    ``many`` is the plural when :func:`plural` would get it wrong.

    >>> counted(1, "run"), counted(3, "cornerstone case"), counted(0, "entry")
    ('1 run', '3 cornerstone cases', '0 entries')
    """
    word = noun if count == 1 else (many if many is not None else plural(noun))
    return f"{count} {word}"
