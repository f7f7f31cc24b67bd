"""The meeting point of the web page and the session: a queue of posted command lines and a
published view of the training, safe to use from two threads.

Threads
=======
Two threads meet here, and only here:

* the **pause thread** -- the one that trains the agent and, at a pause, runs the prompt loop
  (:class:`~rdr_advice.repl.Repl`). It alone touches the :class:`~rdr_advice.session.Session`,
  its knowledge base, the agent and the environment. It calls :meth:`Exchange.opened` and
  :meth:`Exchange.closed` around each pause, :meth:`Exchange.take` to receive posted lines,
  :meth:`Exchange.answered` after running any line (typed or posted), and
  :meth:`Exchange.watch` on every training step;
* the **server thread** -- the web server's event loop (:mod:`rdr_advice.web.server`). It only
  calls :meth:`Exchange.post` (a line typed on the page), :meth:`Exchange.snapshot`,
  :meth:`Exchange.frame_png`, :meth:`Exchange.curve_svg` and :meth:`Exchange.request_pause`.

The server thread never runs a command: it puts the line on a queue and waits for the pause
thread to run it with ``Session.execute``, exactly as a typed line, and to hand back the reply.
So every command of the page gets the terminal's answer, its saves and its journal entry, and
the session needs no lock of its own. Everything the page shows is computed on the pause
thread and *published* (plain strings, numbers and PNG bytes, replaced whole) under one lock
(:attr:`Exchange._lock`), which the server thread takes only to copy them.

A line posted while no pause is open is refused at once (training is running: ask for a pause
first). A line posted during a pause that ends before the line is taken (the terminal typed
``continue`` first) is answered when the pause closes: "the pause ended before this command
was taken"; no line waits across pauses, so a line never runs on a state it was not typed for.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..session import Reply, Session
from ..session import render

__all__ = ["Exchange", "ExchangeConfig", "Posted", "WEB", "TERMINAL"]

#: the sources of a command line, as the transcript names them
WEB, TERMINAL = "web", "terminal"

#: how a posted line is refused while training runs
NOT_PAUSED = ("error: training is running; commands are taken at a pause: press Pause "
              "(or Ctrl-C in the terminal) to pause at the next step")
#: how a posted line is answered when its pause ended before the pause thread took it
PAUSE_ENDED = "error: the pause ended before this command was taken; type it again at the next pause"


_NOT_DRAWN = object()


@dataclass(frozen=True)
class ExchangeConfig:
    """What the exchange keeps and how often it publishes while training runs."""

    transcript: int = 200
    """How many command lines (with their replies) the page's transcript keeps."""
    live_every_s: float = 0.5
    """Seconds between two live frames (and views of the rules) while training runs."""
    answer_timeout_s: float = 60.0
    """How long a posted line waits for the pause thread before it is answered with an error."""

    def __post_init__(self) -> None:
        if isinstance(self.transcript, bool) or not isinstance(self.transcript, int) \
                or self.transcript < 1:
            raise ConfigError(f"transcript must be a positive int, got {self.transcript!r}")
        for name in ("live_every_s", "answer_timeout_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not value > 0 or not math.isfinite(value):
                raise ConfigError(f"{name} must be a positive number of seconds, got {value!r}")


@dataclass
class Posted:
    """A line typed on the page, waiting for the pause thread (see the module docstring).
    ``reply`` is set, then ``done``, when it has been run (or refused)."""

    line: str
    source: str = WEB
    reply: dict | None = None
    done: threading.Event = field(default_factory=threading.Event)

    def answer(self, reply: dict) -> None:
        """Hand ``reply`` (a transcript entry) to the waiting server thread."""
        self.reply = reply
        self.done.set()


class Exchange:
    """The queue of posted lines and the published view (see the module docstring).

    ``session``: the session both front ends drive. ``frame_of_case`` (optional) draws an
    ``(h, w, 3)`` uint8 frame of a case (a feature mapping); ``frame_of_query`` (optional, when
    training) one of the agent's current state from its :class:`~rdr_advice.users.base.Query`
    (the environment's own render); the query's is preferred when both are given.
    ``reward_per_step`` is the environment's reward on every step when it is constant (mountain
    car: -1), so the learning curve can show rewards; ``None`` shows steps only.
    ``pause_request`` (optional) is called (on the server thread) when the page asks to pause;
    it must only set a flag that the pause thread reads.
    """

    def __init__(self, session: Session, *, config: ExchangeConfig | None = None,
                 frame_of_case: Callable[[Mapping], np.ndarray | None] | None = None,
                 frame_of_query: Callable[[object], np.ndarray | None] | None = None,
                 reward_per_step: float | None = None,
                 pause_request: Callable[[], None] | None = None) -> None:
        if not isinstance(session, Session):
            raise ConfigError(f"an Exchange needs a Session, got {type(session).__name__}")
        self.session = session
        self.config = config or ExchangeConfig()
        self.frame_of_case = frame_of_case
        self.frame_of_query = frame_of_query
        self.reward_per_step = reward_per_step
        self.pause_request = pause_request
        self._lock = threading.Lock()
        self._queue: queue.Queue[Posted] = queue.Queue()
        # -- pause thread only ---------------------------------------------------------
        self._fired: Counter[str] = Counter()
        self._steps_seen = 0
        self._episode: int | None = None
        self._last_step = -1
        self._last_query = None
        self._last_live = 0.0
        self._drawn_case = _NOT_DRAWN  # the case the frame shows (at a pause, when editing)
        # -- published (under _lock) ---------------------------------------------------
        self._paused = False
        self._version = 0
        self._transcript: deque[dict] = deque(maxlen=self.config.transcript)
        self._serial = 0
        self._view: dict = {}
        self._frame: bytes | None = None
        self._episodes: list[tuple[int, int]] = []  # (episode, steps) of finished episodes
        self._draw_frame(None)
        self.publish()

    # -- the pause thread --------------------------------------------------------------
    def opened(self) -> None:
        """A pause begins (the pause thread is at the prompt): posted lines are taken now."""
        self._drawn_case = _NOT_DRAWN
        self._draw_frame(None)
        with self._lock:
            self._paused = True
        self.publish()

    def closed(self) -> None:
        """The pause ended: lines still queued are answered with an error (see the module
        docstring) and new ones are refused until the next pause."""
        with self._lock:
            self._paused = False
            left = []
            while True:
                try:
                    left.append(self._queue.get_nowait())
                except queue.Empty:
                    break
        for posted in left:
            posted.answer(self._entry(posted.line, WEB, PAUSE_ENDED, True))
        self.publish()

    def take(self, timeout: float | None = None) -> Posted | None:
        """The next posted line, waiting up to ``timeout`` seconds (``None``: forever), or
        ``None`` when none came."""
        try:
            return self._queue.get(timeout=timeout) if timeout != 0 else self._queue.get_nowait()
        except queue.Empty:
            return None

    def answered(self, line: str, reply: Reply, posted: Posted | None = None) -> None:
        """``line`` (typed at the terminal, or ``posted`` from the page) was run and gave
        ``reply``: record it in the transcript, hand it to the page, publish the new view."""
        entry = self._entry(line, TERMINAL if posted is None else posted.source, reply.text,
                            reply.error)
        if posted is not None:
            posted.answer(entry)
        self._draw_frame(None)  # the command may have changed the current case
        self.publish()

    def watch(self, query, episode: int, step: int) -> None:
        """One training step (called by the human user on every step, before it decides to
        pause): counts the rule that concludes the state, the episodes' lengths, and now and
        then publishes a live frame."""
        self._last_query = query
        if self._episode is not None and episode != self._episode:
            with self._lock:
                self._episodes.append((self._episode, self._last_step + 1))
        self._episode, self._last_step = episode, step
        self._steps_seen += 1
        conclusion = self.session.kb.classify(query.states.case(0))
        if conclusion.rule is not None:
            self._fired[conclusion.rule] += 1
        now = time.monotonic()
        if now - self._last_live >= self.config.live_every_s:
            self._last_live = now
            self._draw_frame(query)
            self.publish()

    def publish(self) -> None:
        """Compute the view of the session (pause, current state, rules with counts) and
        publish it for the page."""
        session = self.session
        kb = session.kb
        rules = []
        for rule in kb.rules:
            depth, parent = 0, kb.parent_of(rule.name)
            while parent is not None:
                depth += 1
                parent = kb.parent_of(parent.name)
            rules.append({"name": rule.name, "depth": depth,
                          "text": f"if {rule.condition.text()} then {rule.action or 'none'}",
                          "fired": self._fired.get(rule.name, 0),
                          "cases": len(rule.cases)})
        pause = session.pause
        case = session.case
        show = None
        if case is not None:  # the text the terminal shows for ``show``
            show = render.show_text(kb, case, pause, training=session.training)
        view = {
            "show": show,
            "rules_file": str(session.path),
            "training": session.training,
            "steps_seen": self._steps_seen,
            "episode": self._episode,
            "step": self._last_step if self._episode is not None else None,
            "rules": rules,
            "default": kb.default,
            "pause": None if pause is None else {
                "reason": pause.reason, "episode": pause.episode, "step": pause.step,
                "intended": pause.intended, "how": pause.how},
            "case": None if case is None else {k: _plain(v) for k, v in case.items()},
            "review": session.review is not None,
            "reward_per_step": self.reward_per_step,
        }
        with self._lock:
            view["paused"] = self._paused
            self._version += 1
            view["version"] = self._version
            self._view = view

    # -- the server thread -------------------------------------------------------------
    def post(self, line: str, *, timeout: float | None = None) -> dict:
        """Run ``line`` through the session at the open pause (server thread): waits for the
        pause thread and returns the transcript entry (``line``, ``text``, ``error``,
        ``source``, ``serial``). Refused at once while no pause is open."""
        if not isinstance(line, str):
            return self._entry(str(line), WEB, "error: a command is a line of text", True)
        if "\n" in line or "\r" in line:
            return self._entry(line, WEB, "error: one command line at a time (no line breaks)",
                               True)
        posted = Posted(line)
        with self._lock:
            if not self._paused:
                refused = True
            else:
                refused = False
                self._queue.put(posted)
        if refused:
            return self._entry(line, WEB, NOT_PAUSED, True)
        wait = self.config.answer_timeout_s if timeout is None else timeout
        if not posted.done.wait(wait):
            return {"line": line, "source": WEB, "error": True, "serial": None,
                    "text": f"error: no answer from the trainer within {wait:g} s (it may be "
                            "busy; the command may still run at this pause)"}
        return posted.reply

    def request_pause(self) -> str:
        """Ask training to pause at its next step (server thread); the answer to show."""
        with self._lock:
            paused = self._paused
        if paused:
            return "training is paused already"
        if self.pause_request is None:
            return "error: nothing to pause here (no training)"
        self.pause_request()
        return "training pauses at the next step"

    def snapshot(self, *, since: int = 0) -> dict:
        """A copy of the published view, with the transcript entries after serial ``since``
        and the learning curve's episodes."""
        with self._lock:
            view = dict(self._view)
            view["transcript"] = [e for e in self._transcript if e["serial"] > since]
            view["episodes"] = [{"episode": e, "steps": n} for e, n in self._episodes]
            view["has_frame"] = self._frame is not None
        return view

    def frame_png(self) -> bytes | None:
        """The latest frame as PNG bytes, or ``None`` when there is none."""
        with self._lock:
            return self._frame

    def curve_svg(self) -> str:
        """The learning curve (steps, and rewards when known, per finished episode) as an
        inline SVG."""
        from .plot import curve_svg

        with self._lock:
            episodes = list(self._episodes)
        return curve_svg(episodes, self.reward_per_step)

    # -- helpers -----------------------------------------------------------------------
    def _entry(self, line: str, source: str, text: str, error: bool) -> dict:
        with self._lock:
            self._serial += 1
            entry = {"serial": self._serial, "source": source, "line": line, "text": text,
                     "error": bool(error)}
            self._transcript.append(entry)
        return entry

    def _draw_frame(self, query) -> None:
        """Draw and publish a frame: while training runs (``query`` given), of the agent's
        state; at a pause or when editing (``query`` ``None``), of the current case (the
        environment's own render of the paused state where no case can be drawn). The last
        frame stays when none can be drawn."""
        image = None
        if query is not None:
            if self.frame_of_query is not None:
                image = self.frame_of_query(query)
            if image is None and self.frame_of_case is not None:
                image = self.frame_of_case(query.states.case(0))
        else:
            case = self.session.case
            if case is self._drawn_case:
                return
            self._drawn_case = case
            if self.frame_of_case is not None and case is not None:
                image = self.frame_of_case(case)
            elif self.frame_of_query is not None and self._last_query is not None:
                image = self.frame_of_query(self._last_query)
        if image is None:
            return
        from ..frames import png_bytes

        data = png_bytes(image)
        with self._lock:
            self._frame = data


def _plain(value):
    """A feature value as JSON has it (numpy scalars as Python numbers)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
