"""``--web [PORT]``: the live web view of ``rdr-advice train --interactive`` and ``rdr-advice
repl`` (see :mod:`rdr_advice.web`).

``--web`` alone (or ``--web 0``) picks a free port; the command prints the URL it serves
(``web view: http://127.0.0.1:PORT/``) before the first prompt. The view binds ``127.0.0.1``
only: ``--web-host HOST`` is refused unless ``--web-expose-trainer`` is given too, since whoever
reaches the page can run every command of the trainer and write the rule file. A port in use,
or one outside 0..65535, is an error (exit 2).

This module is the app layer's glue: it draws a state from its features where the
environment's profile can (mountain car) and wires the view to the human user.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["add_web_arguments", "web_config", "WebOptions", "open_web", "case_frame_source",
           "WEB_OPTIONS"]

#: the web view's flags, as (attribute, option): only with --interactive on ``train``
WEB_OPTIONS = (("web", "--web"), ("web_host", "--web-host"),
               ("web_expose_trainer", "--web-expose-trainer"))


def add_web_arguments(parser) -> None:
    """Add ``--web [PORT]``, ``--web-host HOST`` and ``--web-expose-trainer`` to ``parser`` (a
    parser or an argument group)."""
    parser.add_argument("--web", nargs="?", const="0", default=None, metavar="PORT",
                        help="also serve a live web view of the session on 127.0.0.1:PORT "
                        "(0 or no PORT: a free port; the URL is printed)")
    parser.add_argument("--web-host", metavar="HOST",
                        help="the web view's address (default 127.0.0.1; any other needs "
                        "--web-expose-trainer)")
    parser.add_argument("--web-expose-trainer", action="store_true",
                        help="serve the web view on --web-host although whoever reaches it can "
                        "run every command of the trainer")


def web_config(args: argparse.Namespace):
    """The :class:`~rdr_advice.web.WebConfig` the flags ask for, or ``None`` without
    ``--web``."""
    from ..web import LOOPBACK, WebConfig

    port = getattr(args, "web", None)
    host = getattr(args, "web_host", None)
    expose = bool(getattr(args, "web_expose_trainer", False))
    if port is None:
        if host is not None or expose:
            raise ConfigError("--web-host and --web-expose-trainer apply to the web view; add "
                              "--web [PORT]")
        return None
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(f"--web takes a port number (0: a free port), got {port!r}") from None
    return WebConfig(port=number, host=host if host is not None else LOOPBACK, expose=expose)


@dataclass
class WebOptions:
    """What the view draws and how it pauses training (all optional)."""

    frame_of_case: object = None
    """``case -> frame`` (see :func:`case_frame_source`)."""
    frame_of_query: object = None
    """``query -> frame``: the environment's own render of the agent's state."""
    reward_per_step: float | None = None
    """The environment's constant reward per step, for the learning curve."""
    pause_request: object = None
    """Called when the page asks for a pause (only sets a flag)."""


def open_web(config, session, options: WebOptions | None = None):
    """Start the web view of ``session`` (``config``: a :class:`WebConfig`); returns the
    ``(exchange, server)`` pair, the server listening and its URL printed."""
    from ..web import Exchange, WebServer

    options = options or WebOptions()
    exchange = Exchange(session, frame_of_case=options.frame_of_case,
                        frame_of_query=options.frame_of_query,
                        reward_per_step=options.reward_per_step,
                        pause_request=options.pause_request)
    server = WebServer(exchange, config).start()
    print(f"web view: {server.url} (it ends with the session)", flush=True)
    return exchange, server


def case_frame_source(env_id: str | None):
    """A function ``case -> frame`` for the environments whose profile draws a state from its
    features (mountain car: the position), or ``None``."""
    if env_id is None:
        return None
    from ..profiles import profile_for

    profile = profile_for(env_id)
    return profile.draw if profile.frame is not None else None
