"""The web view's HTTP server (tornado), in a thread of its own.

Routes
======
==================  ===========================================================================
``GET /``           the page (:file:`page.html`: plain HTML and a little JavaScript that polls
                    ``/state.json``; no build step)
``GET /state.json`` the published view (:meth:`Exchange.snapshot`); ``?since=N`` gives only the
                    transcript entries after serial ``N``
``GET /frame.png``  the latest frame (404 while there is none)
``GET /curve.svg``  the learning curve
``POST /command``   ``{"line": "..."}`` (``application/json``): the line runs through the
                    session at the open pause, as if typed at the terminal; the answer is the
                    transcript entry (``text`` holds the reply, with the caret of a
                    positioned error; ``error`` says whether it was refused)
``POST /pause``     ask training to pause at its next step
==================  ===========================================================================

Who may connect
===============
The server binds ``127.0.0.1`` unless :attr:`WebConfig.expose` is set: any other address (a
LAN address, ``0.0.0.0``, ``localhost`` that may resolve elsewhere) is refused with a
:class:`~rdr_advice.errors.ConfigError`, because whoever reaches the page can run every command
of the trainer and write the rule file. On loopback it also refuses requests whose ``Host``
header is not this server's (a DNS-rebinding page), and a ``POST`` whose ``Origin`` is another
site's or whose body is not JSON (a cross-site form); there is no authentication beyond that.

Threads: the server's event loop runs in a daemon thread; a ``POST /command`` waits for the
pause thread in the loop's executor, so polling goes on meanwhile (see :mod:`.exchange`).
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from dataclasses import dataclass
from importlib import resources

import tornado.httpserver
import tornado.netutil
import tornado.web

from ..errors import ConfigError
from .exchange import Exchange

__all__ = ["WebConfig", "WebServer", "LOOPBACK"]

LOOPBACK = "127.0.0.1"
MAX_LINE = 10_000
#: how long stopping the server waits for the replies of commands still being answered
DRAIN_SECONDS = 3.0


@dataclass(frozen=True)
class WebConfig:
    """Where the web view listens."""

    port: int = 0
    """The TCP port (``0``: a free one, chosen by the system; the URL says which)."""
    host: str = LOOPBACK
    """The address to bind; anything but ``127.0.0.1`` needs :attr:`expose`."""
    expose: bool = False
    """Serve on a ``host`` other than ``127.0.0.1``, knowing that whoever reaches it can run
    every command of the trainer (``--web-expose-trainer``)."""

    def __post_init__(self) -> None:
        if isinstance(self.port, bool) or not isinstance(self.port, int) \
                or not 0 <= self.port <= 65535:
            raise ConfigError(f"the web view's port must be an integer in 0..65535 (0: a free "
                              f"port), got {self.port!r}")
        if not isinstance(self.host, str) or not self.host:
            raise ConfigError(f"the web view's host must be an address, got {self.host!r}")
        if self.host != LOOPBACK and not self.expose:
            raise ConfigError(f"the web view serves on {LOOPBACK} only, not {self.host!r}: "
                              "whoever reaches the page can run every command of the trainer "
                              "and write the rule file; add --web-expose-trainer to serve on "
                              f"{self.host!r} anyway")


class WebServer:
    """The HTTP server of one :class:`Exchange` (see the module docstring).

    The socket is bound by the constructor (so a port in use is an error at once, and
    :attr:`url` is known); :meth:`start` serves it from a daemon thread, :meth:`stop` ends it.
    Usable as a context manager.
    """

    def __init__(self, exchange: Exchange, config: WebConfig | None = None) -> None:
        if not isinstance(exchange, Exchange):
            raise ConfigError(f"a WebServer needs an Exchange, got {type(exchange).__name__}")
        self.exchange = exchange
        self.config = config or WebConfig()
        family = socket.AF_INET6 if ":" in self.config.host else socket.AF_INET
        try:
            self._sockets = tornado.netutil.bind_sockets(self.config.port, self.config.host,
                                                         family=family)
        except OSError as err:
            raise ConfigError(f"the web view cannot listen on {self.config.host} port "
                              f"{self.config.port}: {err.strerror or err}; choose another port "
                              "(0 picks a free one)") from None
        self.port = int(self._sockets[0].getsockname()[1])
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._app: tornado.web.Application | None = None
        self._ready = threading.Event()

    @property
    def url(self) -> str:
        """The page's address, e.g. ``http://127.0.0.1:8765/``."""
        host = self.config.host
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/"

    def start(self) -> "WebServer":
        """Serve from a daemon thread (returns once the server is listening)."""
        if self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._serve, name="rdr-advice-web", daemon=True)
        self._thread.start()
        self._ready.wait(10)
        return self

    def stop(self) -> None:
        """Stop serving and close the socket."""
        loop, thread = self._loop, self._thread
        if loop is not None and thread is not None and thread.is_alive():
            # the reply to the command that ended the session (`quit` typed on the page) is
            # still to be written: stopping the loop at once would drop it
            asyncio.run_coroutine_threadsafe(self._drain_then_stop(), loop)
            thread.join(DRAIN_SECONDS + 5)
        for sock in self._sockets:
            sock.close()
        self._thread = None

    def __enter__(self) -> "WebServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    async def _drain_then_stop(self) -> None:
        """Stop the loop once no command's reply is being written (at most
        :data:`DRAIN_SECONDS`)."""
        deadline = time.monotonic() + DRAIN_SECONDS
        while self._app is not None and self._app.settings["commands_in_flight"][0] > 0 \
                and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        asyncio.get_running_loop().stop()

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        app = self._app = make_app(self.exchange, self.config, self.port)
        server = tornado.httpserver.HTTPServer(app)
        server.add_sockets(self._sockets)
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            server.stop()
            loop.close()


def make_app(exchange: Exchange, config: WebConfig, port: int) -> tornado.web.Application:
    """The tornado application of the routes in the module docstring."""
    allowed = None
    if config.host == LOOPBACK:
        allowed = {f"{LOOPBACK}:{port}", f"localhost:{port}"}
    # commands_in_flight: POST /command requests not yet answered (read and written on the
    # server's loop only), so that stop() lets their replies out first
    settings = {"exchange": exchange, "allowed_hosts": allowed, "commands_in_flight": [0]}
    return tornado.web.Application([
        (r"/", PageHandler), (r"/state\.json", StateHandler), (r"/frame\.png", FrameHandler),
        (r"/curve\.svg", CurveHandler), (r"/command", CommandHandler), (r"/pause", PauseHandler),
    ], **settings)


class _Handler(tornado.web.RequestHandler):
    """Checks ``Host`` and, for a POST, ``Origin`` and the JSON body (module docstring)."""

    @property
    def exchange(self) -> Exchange:
        return self.settings["exchange"]

    def prepare(self) -> None:
        allowed = self.settings["allowed_hosts"]
        host = self.request.headers.get("Host", "")
        if allowed is not None and host not in allowed:
            raise tornado.web.HTTPError(403, reason="unexpected Host header")
        if self.request.method == "POST":
            origin = self.request.headers.get("Origin")
            if origin is not None and origin != f"{self.request.protocol}://{host}":
                raise tornado.web.HTTPError(403, reason="cross-origin request")
            kind = self.request.headers.get("Content-Type", "").split(";")[0].strip()
            if kind != "application/json":
                raise tornado.web.HTTPError(415, reason="send application/json")

    def set_default_headers(self) -> None:
        self.set_header("Cache-Control", "no-store")
        self.set_header("X-Content-Type-Options", "nosniff")
        self.set_header("X-Frame-Options", "DENY")

    def write_json(self, data) -> None:
        self.set_header("Content-Type", "application/json; charset=utf-8")
        self.write(json.dumps(data))


class PageHandler(_Handler):
    def get(self) -> None:
        page = resources.files(__package__).joinpath("page.html").read_text(encoding="utf-8")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.write(page)


class StateHandler(_Handler):
    def get(self) -> None:
        try:
            since = int(self.get_query_argument("since", "0"))
        except ValueError:
            raise tornado.web.HTTPError(400, reason="since must be an integer") from None
        self.write_json(self.exchange.snapshot(since=since))


class FrameHandler(_Handler):
    def get(self) -> None:
        data = self.exchange.frame_png()
        if data is None:
            raise tornado.web.HTTPError(404, reason="no frame")
        self.set_header("Content-Type", "image/png")
        self.write(data)


class CurveHandler(_Handler):
    def get(self) -> None:
        self.set_header("Content-Type", "image/svg+xml")
        self.write(self.exchange.curve_svg())


class CommandHandler(_Handler):
    async def post(self) -> None:
        try:
            body = json.loads(self.request.body or b"{}")
        except ValueError:
            raise tornado.web.HTTPError(400, reason="the body is not JSON") from None
        line = body.get("line") if isinstance(body, dict) else None
        if not isinstance(line, str):
            raise tornado.web.HTTPError(400, reason='send {"line": "COMMAND"}')
        if len(line) > MAX_LINE:
            raise tornado.web.HTTPError(413, reason=f"a command line has at most {MAX_LINE} "
                                                    "characters")
        loop = asyncio.get_running_loop()
        in_flight = self.settings["commands_in_flight"]
        in_flight[0] += 1
        try:
            entry = await loop.run_in_executor(None, self.exchange.post, line)
            self.write_json(entry)
            await self.flush()
        finally:
            in_flight[0] -= 1


class PauseHandler(_Handler):
    def post(self) -> None:
        self.write_json({"text": self.exchange.request_pause()})
