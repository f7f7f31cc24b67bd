"""The live web view (rdr_advice.web): the exchange between the page and the prompt loop, the
server's address policy, the --web flags, and the page in a real headless browser.

The browser test drives Debian's chromium (``apt-get install chromium``; scripts/setup-venv.sh
installs it when run as root) with playwright; it is skipped, saying why, only when no chromium
is on the machine. With ``RDR_ADVICE_SCREENSHOT=PATH`` it also saves a screenshot of the page
there (docs/images/web-view.png is made so: see docs/repl.md).
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from rdr_advice import load
from rdr_advice.cli import main
from rdr_advice.errors import ConfigError
from rdr_advice.repl import Repl
from rdr_advice.session import PauseInfo, Session
from rdr_advice.web import Exchange, ExchangeConfig, WebConfig, WebServer
from rdr_advice.web.exchange import NOT_PAUSED, PAUSE_ENDED
from rdr_advice.web.plot import curve_svg

COMMAND = str(Path(sys.executable).with_name("rdr-advice"))
MOUNTAIN_CAR = "rdr_advice/MountainCar-v0"
VALLEY = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
}
actions { push_left, do_nothing, push_right }
"""
URL = re.compile(r"web view: (http://127\.0\.0\.1:(\d+)/)")


def session_at(tmp_path, **case) -> Session:
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY)
    session = Session.open(path)
    session.set_case(case or {"position": -0.5, "velocity": 0.0}, PauseInfo(reason="given"))
    return session


def red_frame(case):
    import numpy as np

    frame = np.zeros((4, 6, 3), dtype=np.uint8)
    frame[:, :, 0] = 255
    return frame


def get(url: str, host: str | None = None):
    request = urllib.request.Request(url, headers={"Host": host} if host else {})
    with urllib.request.urlopen(request, timeout=10) as answer:
        return answer.status, answer.headers.get("Content-Type"), answer.read()


def post(url: str, data: dict, **headers):
    request = urllib.request.Request(url, data=json.dumps(data).encode(), method="POST",
                                     headers={"Content-Type": "application/json", **headers})
    with urllib.request.urlopen(request, timeout=30) as answer:
        return json.loads(answer.read())


# -- the exchange and the prompt loop --------------------------------------------------------
def test_a_posted_line_runs_through_the_prompt_loop_with_the_terminals_answer(tmp_path):
    session = session_at(tmp_path)
    exchange = Exchange(session)
    out = io.StringIO()
    stdin_r, stdin_w = os.pipe()  # a terminal that types nothing until told
    typed = os.fdopen(stdin_r, "r")
    repl = Repl(session, plain=True, stream=out, plain_input=typed, inbox=exchange)
    outcome = {}
    loop = threading.Thread(target=lambda: outcome.setdefault("o", repl.run()))
    loop.start()
    deadline = time.monotonic() + 10
    while not exchange.snapshot()["paused"] and time.monotonic() < deadline:
        time.sleep(0.01)
    entry = exchange.post("rule swing: if velocity <= 0 then push_left")
    assert entry["text"].startswith("added rule swing: if velocity <= 0.0 then push_left")
    assert not entry["error"] and entry["source"] == "web"
    bad = exchange.post("rule x: if velocity > 0 and then push_right")
    assert bad["error"]
    assert bad["text"].splitlines()[1].strip() == "^"
    assert "error: unexpected 'then'" in bad["text"]
    os.write(stdin_w, b"quit\n")
    loop.join(10)
    os.close(stdin_w)
    assert outcome["o"].kind == "quit"
    text = out.getvalue()
    assert "web> rule swing: if velocity <= 0 then push_left\nadded rule swing" in text
    assert "rdr> quit" in text
    kb = load(tmp_path / "valley.rdr")
    assert [r.name for r in kb.rules] == ["swing"]
    journal = (tmp_path / "valley.rdr.journal").read_text().splitlines()
    assert json.loads(journal[-1])["op"] == "add"
    lines = [(e["source"], e["line"]) for e in exchange.snapshot()["transcript"]]
    assert lines[-1] == ("terminal", "quit")
    assert exchange.snapshot()["paused"] is False


def test_a_line_posted_outside_a_pause_is_refused_and_one_left_over_is_answered(tmp_path):
    session = session_at(tmp_path)
    exchange = Exchange(session, config=ExchangeConfig(answer_timeout_s=5))
    assert exchange.post("show")["text"] == NOT_PAUSED
    exchange.opened()
    answers = []
    waiting = threading.Thread(target=lambda: answers.append(exchange.post("show")))
    waiting.start()
    while exchange._queue.empty():
        time.sleep(0.01)
    exchange.closed()  # the pause ended (the terminal typed continue) before the line was taken
    waiting.join(5)
    assert answers[0]["text"] == PAUSE_ENDED and answers[0]["error"]
    assert exchange.take(0) is None


def test_the_view_counts_the_rules_that_concluded_for_visited_states(tmp_path):
    session = session_at(tmp_path)
    session.execute("rule swing: if velocity <= 0 then push_left")
    exchange = Exchange(session, frame_of_case=red_frame, reward_per_step=-1.0)

    class Q:  # the part of a Query the exchange reads: states.case(0)
        def __init__(self, velocity):
            self.states = self
            self.velocity = velocity

        def case(self, row):
            return {"position": -0.5, "velocity": self.velocity}

    for episode, step, velocity in [(0, 0, -0.01), (0, 1, 0.01), (0, 2, -0.02), (1, 0, 0.0)]:
        exchange.watch(Q(velocity), episode, step)
    exchange.publish()
    view = exchange.snapshot()
    assert [(r["name"], r["fired"]) for r in view["rules"]] == [("swing", 3)]
    assert view["episodes"] == [{"episode": 0, "steps": 3}]
    assert exchange.frame_png().startswith(b"\x89PNG")
    assert "episode 0: 3 steps, reward -3" in exchange.curve_svg()


def test_the_curve_says_when_no_episode_has_finished():
    assert "no episode has finished yet" in curve_svg([])
    assert curve_svg([(0, 1000), (1, 161)]).count("<circle") == 2


# -- the server ----------------------------------------------------------------------------
@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.5", "localhost", "::"])
def test_the_server_refuses_any_host_but_loopback_without_the_explicit_flag(host):
    with pytest.raises(ConfigError, match=re.escape(f"serves on 127.0.0.1 only, not {host!r}")):
        WebConfig(host=host)
    assert WebConfig(host=host, expose=True).host == host


@pytest.mark.parametrize("port", [-1, 65536, True, "80"])
def test_a_bad_port_is_refused(port):
    with pytest.raises(ConfigError, match="port must be an integer in 0..65535"):
        WebConfig(port=port)


def test_the_server_binds_loopback_and_refuses_foreign_hosts_and_origins(tmp_path):
    session = session_at(tmp_path)
    exchange = Exchange(session, frame_of_case=red_frame)
    with WebServer(exchange, WebConfig(port=0)) as server:
        assert [s.getsockname()[0] for s in server._sockets] == ["127.0.0.1"]
        status, kind, body = get(server.url)
        assert status == 200 and kind.startswith("text/html") and b"rdr-advice trainer" in body
        status, kind, body = get(server.url + "frame.png")
        assert kind == "image/png" and body.startswith(b"\x89PNG")
        state = json.loads(get(server.url + "state.json")[2])
        assert state["paused"] is False and "position" in state["show"]
        with pytest.raises(urllib.error.HTTPError, match="403"):
            get(server.url + "state.json", host=f"evil.example:{server.port}")
        with pytest.raises(urllib.error.HTTPError, match="403"):
            post(server.url + "command", {"line": "save"}, Origin="http://evil.example")
        with pytest.raises(urllib.error.HTTPError, match="415"):
            urllib.request.urlopen(urllib.request.Request(
                server.url + "command", data=b'{"line": "save"}', method="POST",
                headers={"Content-Type": "text/plain"}), timeout=10)
        answer = post(server.url + "command", {"line": "save"})
        assert answer["text"] == NOT_PAUSED


def test_a_port_in_use_is_an_error(tmp_path):
    exchange = Exchange(session_at(tmp_path))
    with WebServer(exchange) as server:
        with pytest.raises(ConfigError, match=f"cannot listen on 127.0.0.1 port {server.port}"):
            WebServer(exchange, WebConfig(port=server.port))


# -- the command line ------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["--web", "0", "--web-host", "0.0.0.0"], "serves on 127.0.0.1 only, not '0.0.0.0'"),
    (["--web", "http"], "--web takes a port number (0: a free port), got 'http'"),
    (["--web", "70000"], "port must be an integer in 0..65535"),
    (["--web-host", "127.0.0.1"], "add --web [PORT]"),
], ids=["other-host", "not-a-number", "port-too-large", "host-without-web"])
def test_bad_web_options_are_errors_without_a_traceback(tmp_path, argv, message, capsys):
    rules = tmp_path / "valley.rdr"
    rules.write_text(VALLEY)
    code = main(["repl", "--rules", str(rules), "--history", "none", *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err


def test_web_without_interactive_is_refused(capsys):
    code = main(["train", "--env", MOUNTAIN_CAR, "--agent", "broad", "--episodes", "1",
                 "--web"])
    err = capsys.readouterr().err
    assert code == 2 and "--web only apply with --interactive" in err


def start(args, cwd):
    """The command with its stdin a pipe, its output read by a thread; returns the process
    once it printed the URL, with ``process.url`` and ``process.output`` (the chunks read)."""
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", RDR_ADVICE_HISTORY=os.devnull)
    process = subprocess.Popen([COMMAND, *args], cwd=str(cwd), stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env=env)
    process.output = []
    process.reader = threading.Thread(
        target=lambda: process.output.extend(iter(lambda: process.stdout.read(1), "")),
        daemon=True)
    process.reader.start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        found = URL.search("".join(process.output))
        if found:
            process.url = found.group(1)
            return process
        if process.poll() is not None and not process.reader.is_alive():
            break
        time.sleep(0.05)
    process.kill()
    raise AssertionError("no URL printed:\n" + "".join(process.output))


def finish(process, stdin_text: str = "") -> str:
    """Type ``stdin_text``, close stdin and return all the output once the command ended."""
    try:
        process.stdin.write(stdin_text)
        process.stdin.close()
    except (BrokenPipeError, ValueError):
        pass
    process.wait(60)
    process.reader.join(10)
    return "".join(process.output)


@pytest.mark.skipif(not Path(COMMAND).exists(), reason="rdr-advice is not installed")
def test_repl_web_0_prints_a_url_that_serves_the_session(tmp_path):
    rules = tmp_path / "valley.rdr"
    process = start(["repl", "--rules", str(rules), "--env", MOUNTAIN_CAR, "--seed", "1",
                          "--history", "none", "--web", "0"], tmp_path)
    url = process.url
    try:
        deadline = time.monotonic() + 20
        while not json.loads(get(url + "state.json")[2])["paused"]:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        answer = post(url + "command", {"line": "rule swing: if velocity <= 0 then push_left"})
        assert answer["text"].startswith("added rule swing")
    finally:
        out = finish(process, "quit\n")
    assert process.returncode == 0
    assert "web> rule swing: if velocity <= 0 then push_left\nadded rule swing" in out
    assert [r.name for r in load(rules).rules] == ["swing"]


@pytest.mark.skipif(not Path(COMMAND).exists(), reason="rdr-advice is not installed")
def test_in_one_pause_the_terminal_keeps_what_it_was_typing_while_the_page_runs_a_command(
        tmp_path):
    pexpect = pytest.importorskip("pexpect")
    rules = tmp_path / "valley.rdr"
    env = dict(os.environ, TERM="dumb", PROMPT_TOOLKIT_NO_CPR="1", SDL_VIDEODRIVER="dummy",
               RDR_ADVICE_HISTORY=os.devnull)
    child = pexpect.spawn(COMMAND, ["repl", "--rules", str(rules), "--env", MOUNTAIN_CAR,
                                    "--seed", "1", "--history", "none", "--web", "0"],
                          cwd=str(tmp_path), env=env, encoding="utf-8", dimensions=(50, 200),
                          timeout=30)
    try:
        child.expect(URL)
        url = child.match.group(1)
        child.expect_exact("rdr> ")
        child.send("wh")  # half a command at the terminal
        time.sleep(0.3)
        answer = post(url + "command", {"line": "rule swing: if velocity <= 0 then push_left"})
        assert answer["text"].startswith("added rule swing")
        child.expect_exact("web> rule swing: if velocity <= 0 then push_left")
        child.expect_exact("added rule swing")
        child.send("y\r")  # the terminal's line goes on: "why"
        child.expect_exact("because: velocity <= 0.0")
        child.sendline("quit")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert [r.name for r in load(rules).rules] == ["swing"]


# -- the page in a real browser ----------------------------------------------------------------
def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@pytest.mark.slow
@pytest.mark.skipif(chromium() is None, reason="no chromium on this machine (scripts/setup-venv.sh "
                    "installs Debian's chromium when run as root: apt-get install chromium)")
@pytest.mark.skipif(not Path(COMMAND).exists(), reason="rdr-advice is not installed")
def test_the_page_in_a_browser_shows_the_frame_takes_a_rule_and_shows_a_positioned_error(
        tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    rules = tmp_path / "valley.rdr"
    process = start(["train", "--env", MOUNTAIN_CAR, "--agent", "broad", "--interactive",
                          "--rules", str(rules), "--episodes", "3", "--seed", "3",
                          "--history", "none", "--author", "alice", "--no-progress",
                          "--web", "0"], tmp_path)
    url = process.url
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True,
                                        args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(url)
            page.wait_for_selector("#status.paused", timeout=30_000)
            page.wait_for_function("document.getElementById('frame').naturalWidth > 0",
                                   timeout=15_000)
            assert page.eval_on_selector("#frame", "img => img.naturalWidth") == 600
            assert "paused: before the first step" in page.inner_text("#show")

            page.fill("#line", "rule swing: if velocity <= 0 then push_left")
            page.press("#line", "Enter")
            page.wait_for_selector("text=added rule swing", timeout=15_000)
            page.wait_for_selector("#rules td:text-is('swing')", timeout=5_000)
            kb = load(rules)
            assert [r.name for r in kb.rules] == ["swing"]
            assert dict(kb.rule("swing").meta)["by"] == "alice"

            page.fill("#line", "rule x: if velocity > 0 and then push_right")
            page.press("#line", "Enter")
            error = page.wait_for_selector(".entry.error pre.reply", timeout=15_000)
            text = error.inner_text()
            assert "error: unexpected 'then'" in text
            echoed, caret = text.splitlines()[:2]
            assert echoed.strip() == "rule x: if velocity > 0 and then push_right"
            assert caret.index("^") == echoed.index("then")
            shot = os.environ.get("RDR_ADVICE_SCREENSHOT")
            if shot:
                page.screenshot(path=shot, full_page=True)

            page.fill("#line", "quit")
            page.press("#line", "Enter")
            page.wait_for_selector("text=all saved", timeout=15_000)
            browser.close()
    finally:
        out = finish(process)
    assert process.returncode == 0, out
    assert "web> rule swing: if velocity <= 0 then push_left" in out
    assert "training stopped by the trainer at episode 0, step 0" in out
    assert [r.name for r in load(rules).rules] == ["swing"]
