"""What the trainer is told at a pause about the training since the one before.

:class:`TrainingFeedback` counts what the person's user sees on every step
(:meth:`~TrainingFeedback.step`: whether the agent followed stored advice, which rule concludes
for the state, whether the person advised) and the episode ends the agent reports
(:meth:`~TrainingFeedback.end`, with the environment's steps and reward). At a pause,
:meth:`~TrainingFeedback.report` gives the text: the episodes that ended since the last pause
(steps, reward, interactions, the share of steps that followed stored advice, the rules that
fired and how often), the episode in progress, and the trend of the run so far (from the second
episode a sparkline of the steps of each episode, and from the 20th the mean steps of the last
10 against the 10 before). It reads nothing of the agent but what it is told, and changes
nothing.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from ..wording import counted

__all__ = ["EpisodeSummary", "TrainingFeedback", "sparkline"]

#: how many episodes the table at a pause lists (the latest), and the sparkline shows
TABLE_ROWS = 5
SPARK_EPISODES = 40
#: how many rules a "rules fired" line names (the most frequent), the others counted
RULES_SHOWN = 6
_BARS = "▁▂▃▄▅▆▇█"
_NO_RULE = "no rule"


@dataclass(frozen=True)
class EpisodeSummary:
    """One finished episode as the trainer sees it.

    ``steps`` and ``reward`` are the agent's report (``reward`` ``None`` when the agent did not
    report the episode's end: then ``steps`` are the steps the user saw); ``seen`` the steps the
    user saw, ``followed`` how many of them followed stored advice, ``interactions`` how many
    the person advised; ``rules`` the rules that concluded for the states seen, with their
    counts, most first (``"no rule"`` for states no rule concluded on).
    """

    episode: int
    steps: int
    reward: float | None
    interactions: int
    followed: int
    seen: int
    rules: tuple[tuple[str, int], ...] = ()

    @property
    def followed_share(self) -> float:
        """The share of the steps seen that followed stored advice (0 when none was seen)."""
        return self.followed / self.seen if self.seen else 0.0


@dataclass
class _Counts:
    episode: int | None = None
    seen: int = 0
    followed: int = 0
    interactions: int = 0
    rules: Counter = field(default_factory=Counter)


class TrainingFeedback:
    """The per-episode record of one run (see the module docstring)."""

    def __init__(self) -> None:
        self.episodes: list[EpisodeSummary] = []
        """Every finished episode, in order."""
        self._current = _Counts()
        self._shown = 0  # episodes[:_shown] were reported at an earlier pause
        self._since: _Counts | None = None  # the current episode's counts at the last pause

    # -- counting ------------------------------------------------------------------------
    def step(self, episode: int, *, followed: bool, rule: str | None) -> None:
        """One step the user saw: in ``episode``, whether the agent follows stored advice,
        the rule that concludes for the state (``None``: none)."""
        if self._current.episode is not None and episode != self._current.episode:
            self._close(None, None)  # the agent told no end: the episode ended when a new began
        self._current.episode = episode
        self._current.seen += 1
        self._current.followed += bool(followed)
        self._current.rules[rule if rule is not None else _NO_RULE] += 1

    def interaction(self) -> None:
        """The person advised on the last step counted."""
        self._current.interactions += 1

    def end(self, episode: int, steps: int, reward: float) -> None:
        """The agent reports that ``episode`` ended after ``steps`` with ``reward``."""
        if self._current.episode is None or self._current.episode == episode:
            self._current.episode = episode
            self._close(int(steps), float(reward))

    def _close(self, steps: int | None, reward: float | None) -> None:
        c = self._current
        if c.episode is None:
            return
        self.episodes.append(EpisodeSummary(
            c.episode, steps if steps is not None else c.seen, reward, c.interactions,
            c.followed, c.seen, tuple(sorted(c.rules.items(), key=lambda kv: (-kv[1], kv[0])))))
        self._current = _Counts()
        self._since = None

    # -- reporting -----------------------------------------------------------------------
    def report(self) -> str | None:
        """The text for this pause (``None`` when nothing happened since the last one), and
        from here on the episodes in it count as shown."""
        new = self.episodes[self._shown:]
        current = self._current
        before = self._since
        progressed = current.seen - (before.seen if before is not None else 0)
        if not new and progressed <= 0:
            return None
        lines = []
        if new:
            lines.extend(_episodes_lines(new))
        elif self.episodes:
            lines.append("no episode ended since the last pause")
        else:
            lines.append("no episode has ended yet")
        if current.episode is not None and current.seen:
            lines.append(_current_line(current))
        if len(self.episodes) > 1:
            lines.append(_trend_line(self.episodes))
        self._shown = len(self.episodes)
        self._since = _Counts(current.episode, current.seen)
        return "\n".join(lines)


def _episodes_lines(new: list[EpisodeSummary]) -> list[str]:
    """The totals of the episodes since the last pause, their rules, and the latest as a
    table."""
    n = len(new)
    seen = sum(e.seen for e in new)
    followed = sum(e.followed for e in new)
    interactions = sum(e.interactions for e in new)
    mean_steps = sum(e.steps for e in new) / n
    rewards = [e.reward for e in new if e.reward is not None]
    reward = f", reward {_number(sum(rewards) / len(rewards))}" if len(rewards) == n else ""
    head = (f"since the last pause: {counted(n, 'episode')} ended, "
            + (f"{_number(mean_steps)} steps{reward} on average" if n > 1
               else f"{counted(new[0].steps, 'step')}{reward}")
            + f"; {counted(interactions, 'interaction')}; "
            f"{_percent(followed, seen)} of the steps followed stored advice")
    rules: Counter = Counter()
    for e in new:
        rules.update(dict(e.rules))
    lines = [head, "  rules fired: " + _rules_text(rules, seen)]
    shown = new[-TABLE_ROWS:]
    if n > 1:
        lines.append(f"  {'episode':>7}  {'steps':>6}  {'reward':>9}  {'interactions':>12}  "
                     f"{'followed':>8}  rules fired"
                     + (f"   (the last {len(shown)})" if len(shown) < n else ""))
        for e in shown:
            reward_text = _number(e.reward) if e.reward is not None else "-"
            lines.append(f"  {e.episode:>7}  {e.steps:>6}  {reward_text:>9}  "
                         f"{e.interactions:>12}  {_percent(e.followed, e.seen):>8}  "
                         f"{_rules_text(Counter(dict(e.rules)), e.seen, most=3)}")
    return lines


def _current_line(current: _Counts) -> str:
    return (f"episode {current.episode} so far: {counted(current.seen, 'step')}, "
            f"{counted(current.interactions, 'interaction')}, "
            f"{_percent(current.followed, current.seen)} followed stored advice; rules fired: "
            f"{_rules_text(current.rules, current.seen, most=3)}")


def _trend_line(episodes: list[EpisodeSummary]) -> str:
    """The sparkline of the latest episodes' steps, and the mean of the last 10 against the 10
    before (from 20 episodes on)."""
    latest = episodes[-SPARK_EPISODES:]
    steps = [e.steps for e in latest]
    first, last = latest[0].episode, latest[-1].episode
    where = f"episode {first}" if first == last else f"episodes {first}-{last}"
    text = f"trend: steps by episode {sparkline(steps)} ({where}: {steps[0]} .. {steps[-1]})"
    if len(episodes) >= 20:
        recent = [e.steps for e in episodes[-10:]]
        before = [e.steps for e in episodes[-20:-10]]
        a, b = sum(recent) / 10, sum(before) / 10
        change = f", {(a - b) / b:+.0%}" if b else ""
        text += (f"; mean steps of the last 10 episodes {_number(a)} against {_number(b)} of "
                 f"the 10 before{change}")
    return text


def sparkline(values) -> str:
    """One bar character per value, from ``▁`` (the least) to ``█`` (the most)."""
    values = [float(v) for v in values]
    if not values:
        return ""
    low, high = min(values), max(values)
    if high == low:
        return _BARS[len(_BARS) // 2] * len(values)
    top = len(_BARS) - 1
    return "".join(_BARS[round((v - low) / (high - low) * top)] for v in values)


def _rules_text(rules: Counter, seen: int, most: int = RULES_SHOWN) -> str:
    if not seen:
        return "none"
    ranked = sorted(rules.items(), key=lambda kv: (kv[0] == _NO_RULE, -kv[1], kv[0]))
    shown = [f"{name} {count}" for name, count in ranked[:most]]
    rest = ranked[most:]
    if rest:
        shown.append(f"{counted(len(rest), 'other')} {sum(c for _, c in rest)}")
    return ", ".join(shown)


def _percent(part: int, whole: int) -> str:
    return f"{part / whole:.0%}" if whole else "0%"


def _number(value: float) -> str:
    return f"{value:.1f}"
