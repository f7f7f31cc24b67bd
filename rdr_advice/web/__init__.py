"""The live web view: a second front end of the trainer's session, beside the terminal.

``rdr-advice train --interactive --web [PORT]`` (and ``rdr-advice repl --web [PORT]``) serve,
on ``127.0.0.1`` only, a page with

* the live frame (a PNG of the agent's current state, for environments that draw one),
* the learning curve (steps of each finished episode, an inline SVG),
* the rules, with how often each concluded for a state the agent visited ("fired") and their
  cornerstone cases,
* the pause state (training, paused and why, the ``show`` text of the current state), and
* a command box: every command of the ``rdr>`` prompt, run by the same
  :class:`~rdr_advice.session.Session` as the terminal, with the same replies (a positioned
  error with its caret), the same atomic saves and the same journal.

The terminal prompt and the page can both be used in one pause: the terminal's prompt loop
(:class:`~rdr_advice.repl.Repl`, given the :class:`Exchange` as its ``inbox``) waits for a typed
line *or* a line posted by the page, and runs either with ``Session.execute`` on its own thread;
a posted line is echoed at the terminal as ``web> LINE`` with its reply, and the page's
transcript shows the terminal's lines too. A ``continue`` from either ends the pause for both.
The web server never touches the session: see :mod:`.exchange` for the threads and what each
may do, and :mod:`.server` for who may connect (loopback only unless ``--web-host HOST
--web-expose-trainer``; ``Host`` and ``Origin`` checked).

Modules
=======
=====================  ========================================================================
:mod:`.exchange`       the queue of posted lines and the published view (thread-safe)
:mod:`.server`         the tornado HTTP server and its routes; :class:`WebConfig`
:mod:`.plot`           the learning curve as SVG
:file:`page.html`      the page (HTML and vanilla JavaScript that polls ``/state.json``)
=====================  ========================================================================

From Python::

    exchange = Exchange(session, frame_of_case=draw)
    with WebServer(exchange, WebConfig(port=0)) as server:
        print(server.url)
        Repl(session, inbox=exchange).run()
"""

from __future__ import annotations

from .exchange import TERMINAL, WEB, Exchange, ExchangeConfig, Posted
from .server import LOOPBACK, WebConfig, WebServer

__all__ = ["Exchange", "ExchangeConfig", "Posted", "WebConfig", "WebServer", "LOOPBACK", "WEB",
           "TERMINAL"]
