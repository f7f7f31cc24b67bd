"""The interactive trainer's terminal front end (prompt_toolkit).

:class:`Repl` reads command lines at the prompt ``rdr> `` and hands each to a
:class:`~rdr_advice.session.Session`; it prints the reply and returns when a command ends the
pause (``continue``, ``advise``, ``quit``). It adds to the session only what a terminal needs:

* tab completion of commands, feature names, condition keywords, actions and rule names
  (:meth:`Session.completions`), readline-style (Tab completes, a second Tab lists);
* history (a file, kept across sessions, or in memory), searchable with Ctrl-R;
* Ctrl-C: the first at the prompt says how to leave, a second in a row quits (when the pause
  itself came from a Ctrl-C during training, that one counts as the first); Ctrl-D on an empty
  line quits. Quitting never drops a change: the session saved every accepted change already.

Errors in a command are shown by the session's reply (the line, a caret under the column, the
message) and the prompt comes back.

When standard input is not a terminal (a pipe, a script), a plain line reader takes the place of
prompt_toolkit, with the same prompt and commands.

With an ``inbox`` (the web view's :class:`~rdr_advice.web.Exchange`), the prompt also takes the
lines posted by a second front end during the pause: it waits for whichever comes first, a typed
line or a posted one, runs either with ``Session.execute`` on this thread (so the session is
never used from two threads), echoes a posted line as ``web> LINE`` with its reply, and tells the
inbox every reply (``answered``); what was being typed when a posted line came stays in the
prompt. The inbox is told when the pause opens and closes (``opened``, ``closed``). This module is the only one of ``rdr_advice``
that imports prompt_toolkit; the commands import it lazily.
"""

from __future__ import annotations

import asyncio
import os
import queue
import sys
import threading
from pathlib import Path
from typing import TextIO

from prompt_toolkit import PromptSession
from prompt_toolkit.completion import Completer, Completion
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from prompt_toolkit.shortcuts import CompleteStyle

from .session import QUIT, Outcome, Reply, Session

__all__ = ["Repl", "SessionCompleter", "PROMPT", "default_history_path"]

PROMPT = "rdr> "


def default_history_path() -> Path:
    """``$RDR_ADVICE_HISTORY``, else ``$XDG_STATE_HOME/rdr-advice/history`` (default
    ``~/.local/state/rdr-advice/history``)."""
    explicit = os.environ.get("RDR_ADVICE_HISTORY")
    if explicit:
        return Path(explicit)
    state = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local",
                                                              "state")
    return Path(state) / "rdr-advice" / "history"


class SessionCompleter(Completer):
    """prompt_toolkit completions from :meth:`Session.completions`."""

    def __init__(self, session: Session) -> None:
        self.session = session

    def get_completions(self, document, complete_event):
        word, candidates = self.session.completions(document.text_before_cursor)
        for candidate in candidates:
            # a whole word gets a space after it, as readline does; ``NAME=`` waits for a value
            text = candidate if candidate.endswith("=") else candidate + " "
            yield Completion(text, start_position=-len(word), display=candidate)


class Repl:
    """The prompt loop for one session (see the module docstring).

    ``input``/``output`` are prompt_toolkit's (tests pass ``create_pipe_input()`` and
    ``DummyOutput()``); ``stream`` receives the replies (default ``sys.stdout``). ``history`` is
    a file path, a prompt_toolkit :class:`History`, or ``None`` for an in-memory one. ``plain``
    forces (``True``) or forbids (``False``) the plain line reader; by default it is used when no
    ``input`` is given and standard input is not a terminal. ``plain_input`` is the text stream
    the plain reader reads (default ``sys.stdin``). ``inbox`` (optional): a second front end's
    posted lines (see the module docstring): an object with ``opened()``, ``closed()``,
    ``take(timeout)`` (a posted item with ``line`` and ``source``, or ``None``) and
    ``answered(line, reply, posted)``.
    """

    def __init__(self, session: Session, *, input=None, output=None,
                 stream: TextIO | None = None, history: str | os.PathLike | History | None = None,
                 plain: bool | None = None, plain_input: TextIO | None = None,
                 inbox=None) -> None:
        self.session = session
        self.inbox = inbox
        self._typed_ahead = ""  # what was being typed when a posted line ended the prompt
        self._plain_lines: queue.Queue | None = None  # the plain reader's lines, with an inbox
        self.stream = stream
        if plain is None:
            plain = input is None and not _is_tty(sys.stdin)
        self.plain = bool(plain)
        self.plain_input = plain_input
        self._prompt: PromptSession | None = None
        if not self.plain:
            if history is None:
                hist: History = InMemoryHistory()
            elif isinstance(history, History):
                hist = history
            else:
                path = Path(history)
                path.parent.mkdir(parents=True, exist_ok=True)
                hist = FileHistory(str(path))
            self._prompt = PromptSession(
                message=PROMPT, completer=SessionCompleter(session), history=hist,
                complete_style=CompleteStyle.READLINE_LIKE, complete_while_typing=False,
                enable_history_search=False, input=input, output=output)

    def write(self, text: str) -> None:
        """Show ``text`` (a reply, a banner) on the reply stream."""
        stream = self.stream if self.stream is not None else sys.stdout
        stream.write(text if text.endswith("\n") else text + "\n")
        stream.flush()

    def run(self, *, banner: str | None = None, interrupted: bool = False) -> Outcome:
        """Read and run commands until one ends the pause; return its :class:`Outcome`.

        ``banner`` is shown first. ``interrupted`` says the pause came from a Ctrl-C (then one
        more Ctrl-C at the prompt quits). End of input and a second Ctrl-C in a row give
        ``Outcome(QUIT)``.
        """
        if banner:
            self.write(banner)
        if self.inbox is None:
            return self._run(interrupted)
        self.inbox.opened()
        try:
            return self._run(interrupted)
        finally:
            self.inbox.closed()

    def _run(self, interrupted: bool) -> Outcome:
        interrupts = 1 if interrupted else 0
        while True:
            try:
                line = self._read()
            except KeyboardInterrupt:
                interrupts += 1
                if interrupts >= 2:
                    self.write("^C\n" + self.session.closing_summary())
                    return Outcome(QUIT)
                self.write("^C (press Ctrl-C again, or type quit, to end the session; every "
                           "accepted change is saved)")
                continue
            except EOFError:
                self.write(self.session.closing_summary())
                return Outcome(QUIT)
            interrupts = 0
            posted = None
            if not isinstance(line, str):  # a line posted by the inbox's front end
                posted, line = line, line.line
                self.write(f"{posted.source}> {line}")
            try:
                reply = self.session.execute(line)
            except Exception as err:  # a bug must not end the session: changes are saved
                reply = Reply(f"internal error: {type(err).__name__}: {err} (the session goes "
                              "on; every accepted change is saved)", error=True)
            if reply.text:
                self.write(reply.text)
            if self.inbox is not None:
                self.inbox.answered(line, reply, posted)
            if reply.outcome is not None:
                return reply.outcome

    def _read(self):
        if self.inbox is not None:
            return self._read_either()
        if self._prompt is not None:
            return self._prompt.prompt()
        stream = self.stream if self.stream is not None else sys.stdout
        stream.write(PROMPT)
        stream.flush()
        source = self.plain_input if self.plain_input is not None else sys.stdin
        line = source.readline()
        if not line:
            raise EOFError
        if not _is_tty(source):
            stream.write(line if line.endswith("\n") else line + "\n")  # echo, for transcripts
        return line.rstrip("\n")

    # -- with an inbox: a typed line or a posted one, whichever comes first ------------------
    def _read_either(self):
        """The next typed line (a ``str``) or posted item, whichever comes first."""
        if self._prompt is not None:
            return asyncio.run(self._prompt_or_posted())
        stream = self.stream if self.stream is not None else sys.stdout
        stream.write(PROMPT)
        stream.flush()
        source = self.plain_input if self.plain_input is not None else sys.stdin
        if self._plain_lines is None:
            self._plain_lines = queue.Queue()
            threading.Thread(target=_read_lines, args=(source, self._plain_lines),
                             name="rdr-advice-stdin", daemon=True).start()
        while True:
            posted = self.inbox.take(0.05)
            if posted is not None:
                stream.write("\n")
                return posted
            try:
                line = self._plain_lines.get_nowait()
            except queue.Empty:
                continue
            if line is None:
                self._plain_lines.put(None)  # every later read ends too
                raise EOFError
            if not _is_tty(source):
                stream.write(line if line.endswith("\n") else line + "\n")
            return line.rstrip("\n")

    async def _prompt_or_posted(self):
        """prompt_toolkit's prompt, ended early (keeping what was typed) by a posted line."""
        posted = self.inbox.take(0)
        if posted is not None:
            return posted
        default, self._typed_ahead = self._typed_ahead, ""
        typed = asyncio.ensure_future(self._prompt.prompt_async(default=default))
        while not typed.done():
            await asyncio.wait({typed}, timeout=0.05)
            if typed.done():
                break
            posted = self.inbox.take(0)
            if posted is not None:  # end the prompt (cancelled: it restores the terminal)
                self._typed_ahead = self._prompt.default_buffer.text
                typed.cancel()
                try:
                    await typed
                except asyncio.CancelledError:
                    pass
                return posted
        return typed.result()


def _read_lines(source, lines: queue.Queue) -> None:
    """Put each line of ``source`` on ``lines``, then ``None`` at its end (a daemon thread)."""
    try:
        for line in iter(source.readline, ""):
            lines.put(line)
    except (OSError, ValueError):
        pass
    lines.put(None)


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
