"""The REPL's `coverage [LOG]` command (issue 15): over the uniform space when editing, over the
states the agent visited so far when training, over a training log's states when given one."""

from __future__ import annotations

import json

import pytest

import rdr_advice
from rdr_advice.session import PauseInfo, Session, SessionConfig
from rdr_advice.testing import coverage, coverage_of
from rdr_advice.users.human import HumanUser, PauseConfig
from rdr_advice.visited import VisitedStates

from .test_repl import VALLEY, ScriptedRepl, query
from .test_repl_cli import PROMPT, say, spawn


def state(position=0.0, velocity=0.0, touch=False):
    return {"position": position, "velocity": velocity, "touch": touch}


@pytest.fixture
def rules_file(tmp_path):
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY + "rule moving_right: if velocity > 0.01 then push_right\n")
    return path


@pytest.fixture
def session(rules_file):
    s = Session.open(rules_file, config=SessionConfig(author="tester"))
    s.set_case(state(-0.8, 0.03))
    return s


def share_line(text: str, label: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(label))


def test_coverage_when_editing_is_the_exact_share_of_the_whole_state_space(session):
    reply = session.execute("coverage")
    assert not reply.error, reply.text
    exact = coverage(session.kb)
    lines = reply.text.splitlines()
    assert lines[0] == "coverage of the whole state space (exact): 2 rules"
    assert share_line(reply.text, "left_slope ") == (f"left_slope             push_right  "
                                                      f"{100 * exact.per_rule['left_slope']:6.2f}%")
    assert share_line(reply.text, "uncovered") == f"uncovered (no advice)  {100 * exact.uncovered:6.2f}%"
    assert "never fired" not in reply.text  # that is for given states


def test_coverage_of_a_log_measures_its_states_and_names_the_rules_that_never_fired(
        session, tmp_path):
    log = tmp_path / "states.jsonl"
    states = [state(-0.9, 0.0), state(-0.7, -0.01), state(0.2, 0.0), state(0.3, -0.02)]
    log.write_text("".join(json.dumps({"run": 0, "episode": 0, "step": 10 * i, "state": s,
                                       "kind": "visited"}) + "\n" for i, s in enumerate(states)))
    reply = session.execute(f"coverage {log}")
    assert not reply.error, reply.text
    assert reply.text.splitlines()[0] == f"coverage over 4 visited states in {log}: 2 rules"
    assert share_line(reply.text, "left_slope ").endswith(" 50.00%")
    assert share_line(reply.text, "total (some advice)").endswith(" 50.00%")
    assert reply.text.splitlines()[-1] == "1 rule never fired for these states: moving_right"
    assert session.execute(f'coverage "{log}"').text == reply.text  # a quoted path too


def test_coverage_of_a_bad_or_missing_log_is_an_error_at_its_place(session, tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"run": 0, "state": {"position": -0.5, "velocty": 0.0}}\n')
    reply = session.execute(f"coverage {bad}")
    assert reply.error
    assert reply.text.splitlines() == [
        f"{bad}:1:40: error: unknown feature 'velocty'; did you mean 'velocity'?",
        '{"run": 0, "state": {"position": -0.5, "velocty": 0.0}}',
        " " * 39 + "^"]
    reply = session.execute("coverage nothere.jsonl")
    assert reply.error and reply.text == "nothere.jsonl: error: No such file or directory"
    assert not session.execute("show").error  # the session goes on


def test_coverage_while_training_is_over_the_states_visited_so_far(session):
    session.training = True
    reply = session.execute("coverage")
    assert reply.error and "no visited states yet" in reply.text
    session.visited = VisitedStates(limit=4)
    states = [state(-0.9 + 0.1 * k, 0.02) for k in range(10)]
    for s in states:
        if session.visited.due():
            session.visited.keep(s)
    reply = session.execute("coverage")
    assert not reply.error, reply.text
    assert reply.text.splitlines()[0] == ("coverage over 3 of the 10 states visited so far "
                                          "(every 4th): 2 rules")
    expected = coverage_of(session.kb, [states[0], states[4], states[8]])
    assert share_line(reply.text, "left_slope ").endswith(f"{100 * expected.per_rule['left_slope']:6.2f}%")


def test_the_human_user_keeps_the_visited_states_for_the_coverage_command(rules_file):
    session = Session.open(rules_file)
    pauses = PauseConfig(start=False, first_uncovered=False, every_steps=6)
    repl = ScriptedRepl(session, [["coverage"], ["coverage"]])
    user = HumanUser(session, repl=repl, handle_sigint=False, pauses=pauses)
    assert session.visited is user.visited
    schema = session.kb.schema
    for step in range(8):
        user.advise(query(schema, -0.9 + 0.1 * step, 0.0, step=step))
    first, second = repl.printed
    assert first.splitlines()[0] == "coverage over 1 of the 1 state visited so far (every state): 2 rules"
    assert second.splitlines()[0] == ("coverage over 7 of the 7 states visited so far (every "
                                      "state): 2 rules")
    assert [s["position"] for s in user.visited.states][:2] == [-0.9, pytest.approx(-0.8)]


def test_coverage_is_in_help_and_completes_log_files(session, tmp_path, monkeypatch):
    assert "coverage [LOG]" in session.execute("help").text
    (tmp_path / "states.jsonl").write_text("")
    monkeypatch.chdir(tmp_path)
    assert session.completions("coverage st") == ("st", ["states.jsonl"])


def test_coverage_at_a_paused_training_in_a_terminal(tmp_path):
    path = tmp_path / "mc.rdr"
    child = spawn(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "rule",
                   "--interactive", "--rules", str(path), "--episodes", "1", "--seed", "0",
                   "--history", "none", "--no-pause-at-start", "--pause", "never",
                   "--pause-every-steps", "300"], tmp_path)
    child.expect_exact(PROMPT)  # at step 0: one state visited
    say(child, "rule left: if velocity <= 0 then push_left")
    child.sendline("continue")
    child.expect_exact(PROMPT)  # at step 300
    text = say(child, "coverage")
    lines = text.splitlines()
    assert "coverage over 301 of the 301 states visited so far (every state): 1 rule" in lines
    assert any(line.startswith("left                   push_left  ") for line in lines)
    child.sendline("quit")
    child.expect_exact("training stopped by the trainer")
    child.close()
    assert [r.name for r in rdr_advice.load(path).rules] == ["left"]
