"""The REPL front end (prompt_toolkit pipe input) and the human user at training pauses."""

from __future__ import annotations

import io

import numpy as np
import pytest
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

import rdr_advice
from rdr_advice.advice import BroadAdvice, OnlineClusterAdvice, RuleAdvice, StateEncoder, States
from rdr_advice.repl import Repl
from rdr_advice.session import CONTINUE, QUIT, Outcome, Session
from rdr_advice.users import SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE, Query
from rdr_advice.users.human import (EarlyEpisodeEnd, FeatureCollision, HumanUser, PauseConfig,
                                    TrainingStopped)

VALLEY = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
  touch: bool
}
actions { push_left, do_nothing, push_right }

rule left_slope: if position < -0.53 then push_right
  case { position: -0.7, velocity: 0.01, touch: false }
"""
ENTER = "\r"
CTRL_C = "\x03"
CTRL_D = "\x04"


@pytest.fixture
def rules_file(tmp_path):
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY)
    return path


def drive(session, keys: str, **kwargs):
    """Run the REPL on ``keys`` typed at the prompt; returns (outcome, what it printed)."""
    out = io.StringIO()
    with create_pipe_input() as pipe:
        pipe.send_text(keys)
        outcome = Repl(session, input=pipe, output=DummyOutput(), stream=out).run(**kwargs)
    return outcome, out.getvalue()


def test_a_rule_typed_with_tab_completion_is_added_and_saved(rules_file):
    session = Session.open(rules_file)
    session.set_case({"position": -0.8, "velocity": -0.03, "touch": False})
    outcome, text = drive(session, "rule if veloc\t< 0 then push_l\t" + ENTER + "quit" + ENTER)
    assert outcome.kind == QUIT
    assert "added rule rule_2: if velocity < 0.0 then push_left" in text
    assert rdr_advice.load(rules_file).rule("rule_2").action == "push_left"


def test_refused_then_accepted_with_a_condition_then_undone_saved_and_reloaded(rules_file):
    session = Session.open(rules_file)
    session.set_case({"position": -0.8, "velocity": 0.03, "touch": False})
    keys = ENTER.join([
        "rule fast: if velocity > 0 then push_left",        # changes left_slope's cornerstone
        "suggest",
        "rule fast: if velocity > 0.02 then push_left",     # excludes it: accepted
        "why",
        "undo",
        "rule fast: if velocity > 0.02 then push_left",
        "save",
        "quit"]) + ENTER
    outcome, text = drive(session, keys)
    assert outcome.kind == QUIT
    assert "refused: the rule would change 1 cornerstone case:" in text
    assert "velocity > 0.02" in text.split("conditions for a rule giving push_left")[1]
    assert text.count("added rule fast: if velocity > 0.02 then push_left") == 2
    assert "undid rule fast" in text
    assert "path:    left_slope > fast" in text
    reloaded = rdr_advice.load(rules_file)
    assert reloaded == session.kb
    assert reloaded.classify({"position": -0.8, "velocity": 0.03, "touch": False}).rule == "fast"
    assert reloaded.classify({"position": -0.7, "velocity": 0.01, "touch": False}).rule == \
        "left_slope"


def test_an_error_shows_a_caret_and_the_prompt_comes_back(rules_file):
    session = Session.open(rules_file)
    session.set_case({"position": -0.8, "velocity": 0.03, "touch": False})
    _, text = drive(session, "rule if velocty > 0 then push_left" + ENTER + "cases" + ENTER
                    + "quit" + ENTER)
    assert "  rule if velocty > 0 then push_left\n          ^\nerror: unknown feature " \
           "'velocty'; did you mean 'velocity'?" in text
    assert "1 cornerstone case:" in text


def test_ctrl_c_once_warns_and_a_second_in_a_row_quits(rules_file):
    session = Session.open(rules_file)
    outcome, text = drive(session, CTRL_C + "help" + ENTER + CTRL_C + CTRL_C)
    assert outcome.kind == QUIT
    assert text.count("press Ctrl-C again") == 2  # the help in between reset the count
    assert text.rstrip().endswith("all saved")


def test_after_a_ctrl_c_pause_one_more_ctrl_c_quits(rules_file):
    outcome, _ = drive(Session.open(rules_file), CTRL_C, interrupted=True)
    assert outcome.kind == QUIT


def test_end_of_input_quits(rules_file):
    outcome, text = drive(Session.open(rules_file), CTRL_D)
    assert outcome.kind == QUIT and "0 changes this session, all saved" in text


def test_the_plain_reader_serves_pipes(rules_file):
    session = Session.open(rules_file)
    out = io.StringIO()
    outcome = Repl(session, plain=True, stream=out,
                   plain_input=io.StringIO("state position=-0.8 velocity=0.03 touch=false\n"
                                           "rule if velocity > 0.02 then push_left\n")).run()
    assert outcome.kind == QUIT
    assert "rdr> rule if velocity > 0.02 then push_left\nadded rule" in out.getvalue()


# -- the human user ------------------------------------------------------------------------
class ScriptedRepl:
    """Stands in for the terminal: each pause runs the next list of command lines."""

    def __init__(self, session, pauses):
        self.session = session
        self.pauses = list(pauses)
        self.banners = []
        self.printed = []

    def run(self, *, banner=None, interrupted=False):
        self.banners.append(banner)
        lines = self.pauses.pop(0) if self.pauses else ["continue"]
        for line in lines:
            reply = self.session.execute(line)
            self.printed.append(reply.text)
            if reply.outcome is not None:
                return reply.outcome
        return Outcome(CONTINUE)


@pytest.fixture
def schema(rules_file):
    return rdr_advice.load(rules_file).schema


def query(schema, position, velocity, *, episode=0, step=0, intended=1, source=SOURCE_POLICY,
          touch=False):
    raw = np.array([[position, velocity, float(touch)]])
    states = States.from_raw(raw, StateEncoder(schema))
    return Query(states, np.array([intended]), np.array([source]), np.zeros(1, dtype=bool),
                 schema.actions, episode=np.array([episode]), step=np.array([step]))


def human(rules_file, script, **kwargs):
    session = Session.open(rules_file)
    repl = ScriptedRepl(session, script)
    return HumanUser(session, repl=repl, handle_sigint=False, **kwargs), repl


def test_it_pauses_before_the_first_step_and_at_each_episodes_first_uncovered_state(
        rules_file, schema):
    user, repl = human(rules_file, [])
    seen = []
    for episode in range(3):
        for step, position in enumerate([-0.8, -0.4, -0.3, -0.2]):  # -0.8 is covered
            before = len(repl.banners)
            response = user.advise(query(schema, position, 0.0, episode=episode, step=step))
            assert not response.any
            if len(repl.banners) > before:
                seen.append((episode, step))
    assert seen == [(0, 0), (0, 1), (1, 1), (2, 1)]
    assert "paused: before the first step" in repl.banners[0]
    assert "paused: first state of the episode that no rule covers" in repl.banners[1]


@pytest.mark.parametrize("pauses, expected", [
    (PauseConfig.never(), []),
    (PauseConfig(start=False, first_uncovered=False, every_steps=3), [0, 3, 6]),
    (PauseConfig(start=False, first_uncovered=False, every_episodes=4), [4]),
    (PauseConfig(start=False, first_uncovered=False, every_uncovered=True), [1, 2, 3, 5, 6, 7]),
    (PauseConfig(start=False, first_uncovered=False, on_collision=True), [2, 6]),
], ids=["never", "every-3-steps", "every-4-episodes", "every-uncovered", "on-collision"])
def test_pause_flags_choose_the_pauses(rules_file, schema, pauses, expected):
    user, repl = human(rules_file, [], pauses=pauses)
    paused = []
    for t in range(8):
        episode, step = divmod(t, 4)
        before = len(repl.banners)
        user.advise(query(schema, [-0.8, -0.4, -0.3, -0.2][step], 0.0, episode=episode * 2 + 2,
                          step=step, touch=step == 2))
        if len(repl.banners) > before:
            paused.append(t)
    assert paused == expected


def test_continue_n_pauses_again_after_n_steps(rules_file, schema):
    user, repl = human(rules_file, [["continue 3"], ["continue"]],
                       pauses=PauseConfig(first_uncovered=False))
    paused = []
    for t in range(10):
        before = len(repl.banners)
        user.advise(query(schema, -0.8, 0.0, step=t))
        if len(repl.banners) > before:
            paused.append(t)
    assert paused == [0, 3]
    assert "paused: the steps given to continue are done" in repl.banners[1]


def test_a_pause_shows_the_intended_action_how_it_was_chosen_and_a_frame(rules_file, schema,
                                                                        tmp_path):
    frames = tmp_path / "frames"
    user, repl = human(rules_file, [], frame=lambda q: np.zeros((4, 6, 3), dtype=np.uint8),
                       frames_dir=frames)
    user.advise(query(schema, -0.4, 0.0, intended=0, source=SOURCE_EXPLORE))
    banner = repl.banners[0]
    assert "agent intends: push_left (exploration, a random action (epsilon-greedy))" in banner
    assert "rules advise:  no advice (no rule fires; the root's default)" in banner
    (png,) = frames.glob("*.png")
    assert f"frame: {png}" in banner
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_a_rule_given_at_a_pause_reaches_the_agent_model_and_this_step(rules_file, schema):
    model = RuleAdvice(1, schema)  # as the agent factory builds it: empty
    user, repl = human(rules_file, [["rule slow: if velocity < 0.01 then push_left", "continue"]],
                       model=model)
    q = query(schema, -0.4, 0.0)
    response = user.advise(q)
    assert response.given[0] and schema.actions[response.action[0]] == "push_left"
    assert response.rules[0].name == "slow"
    model.record(np.array([0]), q.states, response.action, rules=[response.rules[0]])
    assert model.kbs[0] == user.session.kb  # the session's rules, mirrored
    assert model.describe_entry(0, int(model.lookup(q.states).entry[0])) == "rule slow"
    covered = query(schema, -0.8, 0.03)
    assert schema.actions[model.lookup(covered.states).value[0]] == "push_right"


def test_undo_at_a_pause_is_mirrored_into_the_agent_model(rules_file, schema):
    model = RuleAdvice(1, schema)
    user, repl = human(rules_file, [["rule slow: if velocity < 0.01 then push_left", "continue"],
                                    ["undo", "continue"]], model=model,
                       pauses=PauseConfig(every_steps=1))
    user.advise(query(schema, -0.4, 0.0))
    assert model.lookup(query(schema, -0.4, 0.0).states).value[0] == 0
    response = user.advise(query(schema, -0.4, 0.0, step=1))
    assert not response.any
    assert model.lookup(query(schema, -0.4, 0.0).states).entry[0] == -1
    assert rdr_advice.load(rules_file) == rdr_advice.loads(VALLEY)


def test_stored_advice_is_explained_by_its_rule_path(rules_file, schema):
    model = RuleAdvice(1, schema)
    user, repl = human(rules_file, [], model=model)
    user.advise(query(schema, -0.8, 0.0, intended=2, source=SOURCE_REUSE))
    assert ("agent intends: push_right (stored advice followed (PPR): rule left_slope, path "
            "left_slope)") in repl.banners[0]


def test_advise_gives_single_state_advice_to_a_broad_agent_and_is_refused_for_rules_only(
        rules_file, schema):
    broad = BroadAdvice(RuleAdvice(1, schema), OnlineClusterAdvice(1, 3))
    user, repl = human(rules_file, [["advise do_nothing"]], model=broad)
    response = user.advise(query(schema, -0.4, 0.0))
    assert response.given[0] and response.action[0] == 1 and not response.rules
    user, repl = human(rules_file, [["advise do_nothing", "quit"]], model=RuleAdvice(1, schema))
    with pytest.raises(TrainingStopped):
        user.advise(query(schema, -0.4, 0.0, episode=4, step=7))
    assert "this agent keeps advice as rules only" in repl.printed[0]


def test_quit_stops_training_and_keeps_every_accepted_rule(rules_file, schema):
    user, repl = human(rules_file, [["rule slow: if velocity < 0.01 then push_left", "quit"]])
    with pytest.raises(TrainingStopped) as stopped:
        user.advise(query(schema, -0.4, 0.0, episode=2, step=5))
    assert (stopped.value.episode, stopped.value.step) == (2, 5)
    assert rdr_advice.load(rules_file).rule("slow").meta["episode"] == 2


def test_a_real_repl_serves_several_pauses_from_typed_input(rules_file, schema):
    session = Session.open(rules_file)
    out = io.StringIO()
    with create_pipe_input() as pipe:
        pipe.send_text("show" + ENTER + "continue" + ENTER
                       + "rule if velocity < 0.01 then push_left" + ENTER + "continue" + ENTER)
        repl = Repl(session, input=pipe, output=DummyOutput(), stream=out)
        user = HumanUser(session, repl=repl, handle_sigint=False,
                         pauses=PauseConfig(every_steps=1))
        first = user.advise(query(schema, -0.4, 0.0))
        second = user.advise(query(schema, -0.3, 0.0, step=1))
    assert not first.any and second.given[0] and second.action[0] == 0
    assert "added rule rule_2" in out.getvalue()


def test_collision_detectors():
    touch = FeatureCollision.for_schema(rdr_advice.loads(VALLEY).schema)
    assert touch.feature == "touch" and touch({"touch": True}, 0, 3)
    early = EarlyEpisodeEnd(100)
    hits = [early({}, e, s) for e, s in [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]]
    assert hits == [False, False, True, False, True]
    full = EarlyEpisodeEnd(2)
    assert [full({}, e, s) for e, s in [(0, 0), (0, 1), (1, 0)]] == [False, False, False]


def test_history_is_kept_in_a_file(rules_file, tmp_path):
    session = Session.open(rules_file)
    history = tmp_path / "state" / "history"
    with create_pipe_input() as pipe:
        pipe.send_text("cases" + ENTER + "quit" + ENTER)
        Repl(session, input=pipe, output=DummyOutput(), stream=io.StringIO(),
             history=history).run()
    assert "+cases" in history.read_text()


def test_syncing_a_rule_model_keeps_entry_ids_by_rule_name(rules_file, schema):
    from rdr_advice.users.human import sync_rule_model

    model = RuleAdvice(1, rdr_advice.load(rules_file))
    q = query(schema, -0.8, 0.0)
    before = int(model.lookup(q.states).entry[0])
    kb = rdr_advice.load(rules_file)
    kb.refine({"position": -0.3, "velocity": 0.0, "touch": False}, "push_left",
              "position > -0.4", name="near")
    sync_rule_model(model, kb)
    assert int(model.lookup(q.states).entry[0]) == before
    near = model.lookup(query(schema, -0.3, 0.0).states)
    assert near.value[0] == 0 and model.describe_entry(0, int(near.entry[0])) == "rule near"
