"""A person at the interactive trainer's REPL as the agent's user.

:class:`HumanUser` implements :class:`~rdr_advice.users.base.User`, so it stands in for a
simulated user without any change to the agents. On most steps it says nothing (a silent
:class:`Response`); at a *pause* it opens the REPL (:mod:`rdr_advice.repl`) on a
:class:`~rdr_advice.session.Session` whose current case is the agent's state, and shows

* the state's features, the agent's intended action and how it was chosen (greedy policy,
  exploration, or stored advice: the rule and its path, or the cluster),
* what the rules advise and the difference list against the concluding rule's cornerstone,
* what happened since the last pause (the episodes that ended: steps, reward, interactions, the
  share of steps that followed stored advice, the rules that fired; the episode in progress; the
  trend of the run: :mod:`rdr_advice.session.feedback`), told by the agent's
  :meth:`~rdr_advice.users.base.User.episodes_ended` and counted on every step,
* for an environment with a frame source, the path of a PNG of the rendered state (the image
  environment always; the others with ``pause_frames``), and after a collision a strip of the
  last frames before it (a small ring of frames is kept only when collision pauses and frames
  are both on). The ``frame`` command writes the current state's frame at any pause.

A pause at an uncovered state counts as the episode's "first uncovered" pause only when the
rules still leave the state uncovered after it: a rule written at the pause before the first
step that covers that state leaves the episode's first-uncovered pause to come.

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

import hashlib
import json
import signal
from collections import deque
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..advice.base import INFORMATIVE, HandedRule
from ..errors import ConfigError
from ..frames import png_bytes, strip, write_png
from ..session import ADVISE, CONTINUE, QUIT, PauseInfo, Session
from ..session.feedback import TrainingFeedback
from ..visited import VisitedStates
from .base import (SOURCE_ADVICE, SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE, EpisodeEnd, Query,
                   Response, User)

__all__ = [
    "PauseConfig",
    "HumanUser",
    "TrainingStopped",
    "FeatureCollision",
    "EarlyEpisodeEnd",
    "sync_rule_model",
    "case_frame_name",
    "write_png",
    "png_bytes",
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

    ends_episode = False
    """The collision is seen at the state it happened in."""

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

    ends_episode = True
    """The collision ended the episode before the state it is seen at."""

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
    ``history``). ``frame``: returns an ``(h, w, 3)`` uint8 frame of the environment's current
    state (or ``None``), called with the step's query, and with ``None`` at an episode's end (the
    final state, for collision strips); saved as a PNG under ``frames_dir`` (default
    ``FILE.frames``) at each pause when ``pause_frames``, and by the ``frame`` command.
    ``case_frame`` (optional) draws a state from its features (raising ``ConfigError`` with the
    reason when the world cannot), for ``frame`` on a state that is not the paused one (a
    proposal's cornerstone). ``q_values`` (optional) returns the agent's Q-values for a query's
    state (say what the greedy policy saw). ``strip_length``: how many frames a collision strip
    shows. ``collision``: a detector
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
                 stream=None, handle_sigint: bool = True, pause_frames: bool = True,
                 case_frame: Callable[[Mapping], np.ndarray] | None = None,
                 q_values: Callable[[Query], np.ndarray | None] | None = None,
                 strip_length: int = 6) -> None:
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
        self.pause_frames = bool(pause_frames)
        self.case_frame = case_frame
        self.q_values = q_values
        self.strip_length = int(strip_length)
        self.feedback = TrainingFeedback()  # what the next pause says of the episodes before it
        # recent frames (episode, step, thumbnail) for collision strips: only when asked for
        self._ring = (deque(maxlen=int(strip_length) + 1)  # + the state after a crash
                      if frame is not None and self.pause_frames and self.pauses.on_collision
                      else None)
        self._paused_case: dict | None = None
        self._paused_query: Query | None = None
        session.frame_writer = self._write_frame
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
        if self._ring is not None:
            image = self.frame(query)
            if image is not None:
                self._ring.append((episode, step, np.array(image, copy=True)))
        collided = False
        if self.pauses.on_collision and self.collision is not None:
            case = query.states.case(0)
            collided = bool(self.collision(case, episode, step))
            if collided and reason is None:
                reason = REASON_COLLISION
                if getattr(self.collision, "ends_episode", False):
                    reason += f" (episode {episode - 1} ended before its step limit)"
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
            response = Response.silent(1)
        else:
            response = self._pause(query, reason, episode, step,
                                   case if case is not None else query.states.case(0), collided)
        self._count(query, episode, case, response)
        return response

    def episodes_ended(self, ended: EpisodeEnd) -> None:
        """The agent's note of an episode's end: its steps and reward for the next pause's
        summary, and (for collision strips) the final frame where the environment still shows
        it."""
        for k in range(len(ended.runs)):
            self.feedback.end(int(ended.episodes[k]), int(ended.steps[k]),
                              float(ended.rewards[k]))
        if self._ring is not None and len(ended.runs):
            image = self.frame(None)
            if image is not None:
                self._ring.append((int(ended.episodes[0]), None, np.array(image, copy=True)))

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
    def _pause(self, query: Query, reason: str, episode: int, step: int, case: dict,
               collided: bool = False) -> Response:
        interrupted = self._interrupt
        self._interrupt = False
        self._requested = False
        self._countdown = None
        self.pauses_taken += 1
        uncovered = not self._covered(case, query)
        if uncovered and reason == REASON_START:
            reason += "; no rule covers this state"
        names = query.action_names
        intended = int(query.intended[0])
        feedback = self.feedback.report()
        info = PauseInfo(reason=reason, episode=episode, step=step, intended=names[intended],
                         how=self._how(query, case),
                         frame=self._save_frame(query, episode, step) if self.pause_frames
                         else None,
                         feedback=feedback,
                         strip=self._save_strip(episode, step) if collided else None)
        session = self.session
        self._paused_query = query
        self._paused_case = session.set_case(case, info)
        changes_before = session.accepted
        banner = session.execute("show").text
        if feedback:
            banner = feedback + "\n" + banner
        self._restore_sigint()
        try:
            outcome = self.repl.run(banner=banner, interrupted=interrupted)
        finally:
            self._install_sigint()
            self._paused_case = self._paused_query = None
        # the episode had its pause at an uncovered state, unless the pause covered it (a rule
        # for the state before the first step): then its first uncovered state still pauses
        if uncovered and not self._covered(case, query):
            self._paused_episode = episode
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
            return self._greedy_how(query)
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

    def _greedy_how(self, query: Query) -> str:
        """How the greedy policy chose, from the agent's Q-values where they are known."""
        q = self.q_values(query) if self.q_values is not None else None
        if q is None:
            return "greedy policy, its best Q-value"
        q = np.asarray(q, dtype=np.float64).ravel()
        names = query.action_names
        if not q.any():
            return ("untrained here: every Q-value is 0, so the action is a random tie-break")
        intended = int(query.intended[0])
        best = float(q.max())
        others = ", ".join(f"{names[a]} {q[a]:.4g}" for a in range(len(q)) if a != intended)
        tied = int((q == best).sum())
        if tied > 1:
            return (f"greedy policy: {tied} actions tie at the best Q-value {best:.4g}, one "
                    f"picked at random ({others})")
        return f"greedy policy, its best Q-value {best:.4g} ({others})"

    def _count(self, query: Query, episode: int, case: dict | None, response: Response) -> None:
        """This step for the next pause's summary: followed stored advice or not, the rule
        that concludes for the state, an interaction."""
        case = case if case is not None else query.states.case(0)
        given = bool(response.given[0])
        followed = (not given and query.source is not None
                    and int(query.source[0]) == SOURCE_REUSE)
        self.feedback.step(episode, followed=followed, rule=self.session.kb.classify(case).rule)
        if given:
            self.feedback.interaction()

    def _frames_folder(self) -> Path:
        folder = self.frames_dir if self.frames_dir is not None else \
            Path(str(self.session.path) + ".frames")
        folder.mkdir(parents=True, exist_ok=True)
        return folder

    def _save_strip(self, episode: int, step: int) -> str | None:
        """A strip of the frames before the collision that paused at ``(episode, step)``
        (those of the episode it ended, or of this one up to this state), or ``None``."""
        if not self._ring:
            return None
        ended = getattr(self.collision, "ends_episode", False)
        wanted = episode - 1 if ended else episode
        tiles = [tile for e, _, tile in self._ring if e == wanted][-self.strip_length:]
        if not tiles:
            return None
        path = self._frames_folder() / f"episode{episode:04d}-step{step:05d}-collision.png"
        write_png(path, strip(tiles))
        return str(path)

    def _write_frame(self, case: dict) -> str:
        """The ``frame`` command: the PNG of the current case -- the environment's frame when
        it is the state training paused at, else the world's drawing of the state from its
        features (``case_frame``); a ``ConfigError`` says why there is none."""
        if self._paused_case is not None and case is self._paused_case:
            pause = self.session.pause
            if pause is not None and pause.frame:
                return pause.frame
            image = self.frame(self._paused_query) if self.frame is not None else None
            if image is None:
                raise ConfigError("this environment draws no frames (it renders no rgb_array)")
            pause_at = (int(self._paused_query.episode[0]) if self._paused_query.episode
                        is not None else 0, int(self._paused_query.step[0])
                        if self._paused_query.step is not None else self.steps_seen)
            path = self._frames_folder() / f"episode{pause_at[0]:04d}-step{pause_at[1]:05d}.png"
        else:
            if self.case_frame is None:
                raise ConfigError("this state is not the one training paused at, and no drawing "
                                  "of a state from its features is known here")
            image = self.case_frame(case)
            path = self._frames_folder() / case_frame_name(case)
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


def case_frame_name(case: Mapping) -> str:
    """The file name of the frame drawn for a state from its features: ``state-HASH.png``,
    the hash of the features' values (the same state, the same file)."""
    text = json.dumps({k: (v.item() if hasattr(v, "item") else v) for k, v in case.items()},
                      sort_keys=True, default=str)
    return f"state-{hashlib.sha256(text.encode('utf-8')).hexdigest()[:10]}.png"


def sync_rule_model(model, kb, run: int = 0) -> None:
    """Make run ``run`` of a rule model (a :class:`~rdr_advice.advice.RuleAdvice`, or the rules
    of a broad model) hold a copy of ``kb`` (see ``RuleAdvice.set_knowledge``)."""
    model.set_knowledge(run, kb)
