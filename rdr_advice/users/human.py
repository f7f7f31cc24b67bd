"""A person at the interactive trainer's REPL as the agent's user.

:class:`HumanUser` implements :class:`~rdr_advice.users.base.User`, so it stands in for a
simulated user without any change to the agents. On most steps it says nothing (a silent
:class:`Response`); at a *pause* it opens the REPL (:mod:`rdr_advice.repl`) on a
:class:`~rdr_advice.session.Session` whose current case is the agent's state, and shows

* the state's features, the agent's intended action and how it was chosen (greedy policy,
  exploration, or stored advice: the rule and its path, or the cluster),
* what the rules advise and the difference list against the concluding rule's cornerstone,
* for an environment with a frame source (the image environment), the path of a PNG of the
  rendered state.

Pauses (:class:`PauseConfig`): before the first step; by default at the first state of each
episode that no rule covers; optionally every ``N`` steps, every ``N`` episodes, on a collision,
at every uncovered state, or never; and at once on Ctrl-C (SIGINT while training: the pause
comes at the agent's next step; a second Ctrl-C before it stops training). ``continue N`` pauses
again after ``N`` steps.

What the person does reaches the agent like any user's advice:

* ``advise ACTION``: the response advises ``ACTION`` for this state, with no rule (an agent's
  broad model keeps it in its clusters; a rule-only model cannot keep single-state advice, so the
  session refuses ``advise`` for it; an agent whose model keeps no rules -- a state table,
  clusters, the robot's DQN -- takes only this, and the session refuses ``rule``);
* rules: every accepted change (a rule, an undo) is saved to the rule file at once by the session
  and mirrored into the agent's rule model (:func:`sync_rule_model`); when the pause ends and the
  rules now conclude an action for this state, the response advises it, handing over the
  concluding rule (an interaction, executed on this step);
* ``quit`` (or Ctrl-C twice at the prompt, or end of input): :class:`TrainingStopped` is raised
  out of :meth:`HumanUser.advise`; every accepted change is already in the rule file.

A person advises one run: the batch must have one row. Informative advice only.
"""

from __future__ import annotations

import signal
import struct
import sys
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..advice.base import INFORMATIVE, HandedRule
from ..errors import ConfigError
from ..session import ADVISE, CONTINUE, QUIT, PauseInfo, Session
from ..visited import VisitedStates
from .base import SOURCE_ADVICE, SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE, Query, Response, User

__all__ = [
    "PauseConfig",
    "HumanUser",
    "TrainingStopped",
    "FeatureCollision",
    "EarlyEpisodeEnd",
    "sync_rule_model",
    "write_png",
]

#: pause reasons, as shown at the prompt
REASON_START = "before the first step"
REASON_INTERRUPT = "Ctrl-C"
REASON_UNCOVERED = "no rule covers this state"
REASON_FIRST_UNCOVERED = "first state of the episode that no rule covers"
REASON_COLLISION = "collision"
REASON_REQUESTED = "asked for on the web page"


class TrainingStopped(KeyboardInterrupt):
    """The person quit the trainer; raised out of :meth:`HumanUser.advise`.

    It derives from ``KeyboardInterrupt`` so that whatever stops on Ctrl-C stops on it too
    (``rdr-advice train --interactive`` catches it and reports where training stopped). Every
    accepted change is in the rule file already. ``episode`` and ``step`` say where it stopped.
    """

    def __init__(self, episode: int | None = None, step: int | None = None) -> None:
        super().__init__("the trainer quit")
        self.episode = episode
        self.step = step


@dataclass(frozen=True)
class PauseConfig:
    """When training pauses for the person (Ctrl-C always pauses)."""

    start: bool = True
    """Pause before the first step."""
    first_uncovered: bool = True
    """Pause at the first state of each episode that no rule covers."""
    every_uncovered: bool = False
    """Pause at every state that no rule covers."""
    every_steps: int = 0
    """Pause every this many steps (0: off)."""
    every_episodes: int = 0
    """Pause at the start of every this-many-th episode (0: off)."""
    on_collision: bool = False
    """Pause after a collision (needs a collision detector: see :class:`HumanUser`)."""

    def __post_init__(self) -> None:
        for name in ("every_steps", "every_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"pause {name} must be a non-negative int, got {value!r}")

    @classmethod
    def never(cls) -> "PauseConfig":
        """No pauses but Ctrl-C."""
        return cls(start=False, first_uncovered=False)


class FeatureCollision:
    """A collision is a true value of a bool feature (the domestic robot's ``touch``)."""

    def __init__(self, feature: str) -> None:
        self.feature = feature

    def __call__(self, case: Mapping, episode: int, step: int) -> bool:
        return bool(case.get(self.feature, False))

    @classmethod
    def for_schema(cls, schema) -> "FeatureCollision | None":
        """The detector for the first bool feature named ``touch``, ``collided``, ``collision``
        or ``crash``, or ``None`` when the schema has none."""
        for name in ("touch", "collided", "collision", "crash"):
            if name in schema.names and schema.feature(name).kind == "bool":
                return cls(name)
        return None


class EarlyEpisodeEnd:
    """A collision is an episode that ended before its step limit, for environments whose
    episodes end only on a collision or at the limit (the self-driving car). It fires at the
    first state of the next episode."""

    def __init__(self, max_episode_steps: int) -> None:
        self.limit = int(max_episode_steps)
        self._episode = None
        self._last_step = -1

    def __call__(self, case: Mapping, episode: int, step: int) -> bool:
        hit = (self._episode is not None and episode != self._episode
               and self._last_step + 1 < self.limit)
        self._episode, self._last_step = episode, step
        return hit


class HumanUser(User):
    """A person at the REPL (see the module docstring).

    ``session``: the :class:`Session` on the rule file (its ``training`` is set). ``model``:
    the agent's advice model: a :class:`~rdr_advice.advice.RuleAdvice` or a
    :class:`~rdr_advice.advice.BroadAdvice` is kept in step with the session's rules; any model
    says which stored advice the agent follows; a model without rules makes this a user of
    single-state advice (``gives_rules`` false). ``None`` hands over only the rule concluding
    at the end of each pause. ``pauses``: a :class:`PauseConfig`. ``repl``: the
    :class:`~rdr_advice.repl.Repl` to run at pauses (default: one on the terminal, with
    ``history``). ``frame``: returns an ``(h, w, 3)`` uint8 frame for a query (or ``None``),
    saved as a PNG under ``frames_dir`` at each pause. ``collision``: a detector
    ``(case, episode, step) -> bool`` (default: :meth:`FeatureCollision.for_schema`).
    ``stream`` receives the notes printed while training (default ``sys.stdout``).
    ``visited`` (also the session's) keeps a bounded, strided sample of the states the agent
    visits this run (:class:`~rdr_advice.visited.VisitedStates`), for the REPL's ``coverage``.
    """

    advice_type = INFORMATIVE
    uniforms_per_step = 0
    gives_rules = True

    def __init__(self, session: Session, *, model=None, pauses: PauseConfig | None = None,
                 repl=None, history=None, frame: Callable[[Query], np.ndarray | None] | None = None,
                 frames_dir: str | Path | None = None,
                 collision: Callable[[Mapping, int, int], bool] | None = None,
                 stream=None, handle_sigint: bool = True) -> None:
        if not isinstance(session, Session):
            raise ConfigError(f"a HumanUser needs a Session, got {type(session).__name__}")
        self.session = session
        session.training = True
        self.model = model
        self.rule_model = _rule_model(model)
        if model is not None and self.rule_model is None:
            self.gives_rules = False  # the agent keeps single-state advice only
            session.no_rules = (f"this agent keeps single-state advice only "
                                f"({type(model).__name__}): advise ACTION here; rules are for "
                                "the rule and broad agents")
        if self.rule_model is not None and self.rule_model is model:
            session.no_one_off = ("this agent keeps advice as rules only (--agent rule): give a "
                                  "rule for this state, or train --agent broad to mix rules and "
                                  "single-state advice")
        self.pauses = pauses if pauses is not None else PauseConfig()
        if not isinstance(self.pauses, PauseConfig):
            raise ConfigError(f"pauses must be a PauseConfig, got {type(self.pauses).__name__}")
        if repl is None:
            from ..repl import Repl

            repl = Repl(session, history=history)
        self.repl = repl
        self.frame = frame
        self.frames_dir = Path(frames_dir) if frames_dir is not None else None
        self.collision = (collision if collision is not None
                          else FeatureCollision.for_schema(session.kb.schema))
        self.stream = stream
        self.handle_sigint = bool(handle_sigint)
        self.pauses_taken = 0
        self.steps_seen = 0
        self._first = True
        self._countdown: int | None = None
        self._paused_episode: int | None = None
        self._interrupt = False
        self._old_handler = None
        self._stopped = False
        self._requested = False
        self.watchers: list[Callable[[Query, int, int], None]] = []
        """Called with ``(query, episode, step)`` on every step, before a pause is decided (the
        web view counts rules and draws live frames; on the training thread)."""
        session.on_change = self._on_change
        self.visited = session.visited = VisitedStates()  # for the `coverage` command

    # -- the User interface --------------------------------------------------------------
    def advise(self, query: Query, u: np.ndarray | None = None) -> Response:
        """Stay silent, or pause and let the person act (see the module docstring)."""
        if query.states.n != 1:
            raise ConfigError(f"a person advises one run at a time; the batch has "
                              f"{query.states.n} rows")
        if self._stopped:
            raise TrainingStopped()
        if self._first:
            self._sync()
            self._install_sigint()
        episode = int(query.episode[0]) if query.episode is not None else 0
        step = int(query.step[0]) if query.step is not None else self.steps_seen
        if self.visited.due():  # a bounded, strided sample of the states the agent visits
            self.visited.keep(query.states.case(0))
        for watch in self.watchers:
            watch(query, episode, step)
        case = None
        reason = None
        if self._interrupt:
            reason = REASON_INTERRUPT
        elif self._requested:
            reason = REASON_REQUESTED
        elif self._first and self.pauses.start:
            reason = REASON_START
        elif self._countdown is not None and self._countdown <= 0:
            reason = "the steps given to continue are done"
        elif self.pauses.every_steps and self.steps_seen % self.pauses.every_steps == 0:
            reason = f"every {self.pauses.every_steps} steps"
        elif (self.pauses.every_episodes and step == 0
              and episode % self.pauses.every_episodes == 0):
            reason = f"start of episode {episode}"
        if self.pauses.on_collision and self.collision is not None:
            case = query.states.case(0)
            if self.collision(case, episode, step) and reason is None:
                reason = REASON_COLLISION
        if reason is None and (self.pauses.every_uncovered or (
                self.pauses.first_uncovered and self._paused_episode != episode)):
            case = case if case is not None else query.states.case(0)
            if not self._covered(case, query):
                reason = (REASON_UNCOVERED if self.pauses.every_uncovered
                          else REASON_FIRST_UNCOVERED)
        self._first = False
        self.steps_seen += 1
        if self._countdown is not None:
            self._countdown -= 1
        if reason is None:
            return Response.silent(1)
        return self._pause(query, reason, episode, step,
                           case if case is not None else query.states.case(0))

    def start(self) -> None:
        """Take over Ctrl-C now (it pauses training from here on; otherwise this happens at
        the first step)."""
        self._install_sigint()

    def request_pause(self) -> None:
        """Pause at the next step (safe from another thread: it only sets a flag that
        :meth:`advise` reads; the web view's Pause button)."""
        self._requested = True

    def close(self) -> None:
        """Give SIGINT back to the handler it had before training (call when training ends)."""
        if self._old_handler is not None:
            try:
                signal.signal(signal.SIGINT, self._old_handler)
            except ValueError:
                pass
            self._old_handler = None

    # -- pauses --------------------------------------------------------------------------
    def _pause(self, query: Query, reason: str, episode: int, step: int, case: dict) -> Response:
        interrupted = self._interrupt
        self._interrupt = False
        self._requested = False
        self._countdown = None
        self.pauses_taken += 1
        if not self._covered(case, query):  # the episode had its pause at an uncovered state
            self._paused_episode = episode
        names = query.action_names
        intended = int(query.intended[0])
        info = PauseInfo(reason=reason, episode=episode, step=step, intended=names[intended],
                         how=self._how(query, case), frame=self._save_frame(query, episode, step))
        session = self.session
        session.set_case(case, info)
        changes_before = session.accepted
        banner = session.execute("show").text
        self._restore_sigint()
        try:
            outcome = self.repl.run(banner=banner, interrupted=interrupted)
        finally:
            self._install_sigint()
        if outcome.kind == QUIT:
            self._stopped = True
            self.close()
            raise TrainingStopped(episode, step)
        if outcome.kind == CONTINUE and outcome.steps is not None:
            self._countdown = outcome.steps - 1  # this step is the first of them
        if outcome.kind == ADVISE:
            index = session.kb.schema.action_index(outcome.action)
            return Response(np.ones(1, dtype=bool), np.array([index], dtype=np.int64),
                            np.zeros(1))
        if session.accepted != changes_before:
            return self._rule_response(case, names)
        return Response.silent(1)

    def _rule_response(self, case: dict, names) -> Response:
        """Advice for this step from the rules as the pause left them (or silence)."""
        kb = self.session.kb
        conclusion = kb.classify(case)
        if conclusion.action is None or conclusion.rule is None:
            return Response.silent(1)
        rule = kb.rule(conclusion.rule)
        handed = HandedRule(condition=rule.condition.text(), action=rule.action, name=rule.name,
                            source="person")
        index = list(names).index(conclusion.action)
        return Response(np.ones(1, dtype=bool), np.array([index], dtype=np.int64), np.zeros(1),
                        {0: handed})

    def _covered(self, case: dict, query: Query) -> bool:
        """Whether the rules answer for ``case`` (for an agent without rules: whether its
        advice model does, ``query.covered``)."""
        if self.model is not None and self.rule_model is None:
            return bool(query.covered[0])
        kb = self.session.kb
        conclusion = kb.classify(case)
        return conclusion.rule is not None or kb.default is not None

    def _how(self, query: Query, case: dict) -> str:
        source = int(query.source[0]) if query.source is not None else -1
        if source == SOURCE_EXPLORE:
            return "exploration, a random action (epsilon-greedy)"
        if source == SOURCE_POLICY:
            return "greedy policy, its best Q-value"
        if source == SOURCE_ADVICE:
            return "advice"
        if source != SOURCE_REUSE:
            return "unknown"
        label = None
        if self.model is not None:
            entry = int(self.model.lookup(query.states).entry[0])
            if entry >= 0:
                label = self.model.describe_entry(0, entry)
        conclusion = self.session.kb.classify(case)
        if label is None or label.startswith("rule") or label.startswith("the root"):
            if conclusion.rule is not None:
                return (f"stored advice followed (PPR): rule {conclusion.rule}, path "
                        f"{' > '.join(conclusion.path)}")
            return f"stored advice followed (PPR){': ' + label if label else ''}"
        return f"stored advice followed (PPR): {label}"

    def _save_frame(self, query: Query, episode: int, step: int) -> str | None:
        if self.frame is None:
            return None
        image = self.frame(query)
        if image is None:
            return None
        folder = self.frames_dir if self.frames_dir is not None else \
            Path(str(self.session.path) + ".frames")
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"episode{episode:04d}-step{step:05d}.png"
        write_png(path, np.asarray(image))
        return str(path)

    # -- keeping the agent in step ---------------------------------------------------------
    def _on_change(self, session: Session) -> None:
        self._sync()

    def _sync(self) -> None:
        if self.rule_model is not None:
            sync_rule_model(self.rule_model, self.session.kb)

    # -- Ctrl-C ----------------------------------------------------------------------------
    def _on_sigint(self, signum, frame) -> None:
        if self._interrupt:  # a second Ctrl-C before the pause came: stop now
            self._stopped = True
            raise TrainingStopped()
        self._interrupt = True
        self._say("^C: pausing at the next step (Ctrl-C again stops training; every accepted "
                  "change is saved)")

    def _install_sigint(self) -> None:
        if not self.handle_sigint:
            return
        try:
            previous = signal.signal(signal.SIGINT, self._on_sigint)
        except ValueError:  # not the main thread: no Ctrl-C pauses
            return
        if self._old_handler is None:
            self._old_handler = previous

    def _restore_sigint(self) -> None:
        if self._old_handler is not None:
            try:
                signal.signal(signal.SIGINT, self._old_handler)
            except ValueError:
                pass

    def _say(self, text: str) -> None:
        stream = self.stream if self.stream is not None else sys.stdout
        stream.write(text + "\n")
        stream.flush()


def _rule_model(model):
    """The :class:`RuleAdvice` inside ``model`` (itself, or a broad model's rules), or None."""
    from ..advice import BroadAdvice, RuleAdvice

    if model is None:
        return None
    if isinstance(model, RuleAdvice):
        return model
    if isinstance(model, BroadAdvice):
        return model.rules
    return None


def sync_rule_model(model, kb, run: int = 0) -> None:
    """Make run ``run`` of a rule model (a :class:`~rdr_advice.advice.RuleAdvice`, or the rules
    of a broad model) hold a copy of ``kb`` (see ``RuleAdvice.set_knowledge``)."""
    model.set_knowledge(run, kb)


def write_png(path: str | Path, frame: np.ndarray) -> None:
    """Write an ``(h, w, 3)`` (or ``(h, w)`` grey) ``uint8`` frame as an 8-bit PNG."""
    frame = np.asarray(frame)
    if frame.ndim == 2:
        frame = np.repeat(frame[:, :, None], 3, axis=2)
    if frame.ndim != 3 or frame.shape[2] not in (3, 4):
        raise ConfigError(f"a frame is an (h, w, 3) array, got shape {frame.shape}")
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    frame = np.ascontiguousarray(frame[:, :, :3])
    height, width = frame.shape[:2]
    raw = b"".join(b"\x00" + frame[row].tobytes() for row in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n"
           + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    Path(path).write_bytes(png)
