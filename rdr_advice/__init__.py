"""rdr-advice: interactive reinforcement learning with kept and generalised advice.

The knowledge system: advice is kept as Ripple-Down Rules over named state features, written in
a small rule language. This package imports neither torch nor pymunk.

>>> import rdr_advice
>>> kb = rdr_advice.loads('''
... features { velocity: float in [-0.07, 0.07] }
... actions { push_left, do_nothing, push_right }
... rule moving_right: if velocity > 0 then push_right
... ''')
>>> kb.classify({"velocity": 0.01}).action
'push_right'
"""

from __future__ import annotations

import os

from .conditions import Condition
from .errors import (
    ConfigError,
    Conflict,
    CornerstoneConflict,
    RdrAdviceError,
    RuleError,
    RuleSyntaxError,
)
from .language import RuleErrors, RuleWarning, parse, parse_condition
from .rdr import Conclusion, Difference, KnowledgeBase, Proposal, Rule, Suggestion
from .schema import Feature, FeatureSchema

__version__ = "0.1.0"

__all__ = [
    "load",
    "loads",
    "KnowledgeBase",
    "Rule",
    "Conclusion",
    "Difference",
    "Suggestion",
    "Proposal",
    "Condition",
    "parse_condition",
    "Feature",
    "FeatureSchema",
    "RdrAdviceError",
    "ConfigError",
    "RuleError",
    "RuleErrors",
    "RuleSyntaxError",
    "RuleWarning",
    "CornerstoneConflict",
    "Conflict",
]


def loads(text: str, *, env: str | None = None, schema: FeatureSchema | None = None,
          path: str | None = None) -> KnowledgeBase:
    """Parse rule-language ``text`` into a :class:`KnowledgeBase`.

    ``env`` (a gymnasium id such as ``"rdr_advice/MountainCar-v0"``) or ``schema`` supply the
    features and actions when the text does not declare them. ``path`` names the text in error
    messages (default ``<string>``). Raises :class:`RuleError` (``PATH:LINE:COL: error: ...``).
    Never executes code from the text.
    """
    return parse(text, path=path, env=env, schema=schema)


def load(path: str | os.PathLike, *, env: str | None = None,
         schema: FeatureSchema | None = None) -> KnowledgeBase:
    """Read and parse the rule file at ``path`` (see :func:`loads`).

    At most :data:`~rdr_advice.limits.MAX_TEXT_CHARS` bytes are read; a longer file, or one
    that is not UTF-8, is a :class:`RuleError` at the first byte past the limit or the first
    byte that does not decode. A file that cannot be opened raises :class:`OSError`.
    """
    from .store import read_text

    name = os.fspath(path)
    return parse(read_text(name), path=name, env=env, schema=schema)
