"""The real ``rdr-advice repl`` (and ``train --interactive``) in a terminal, driven by pexpect."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

import rdr_advice

pexpect = pytest.importorskip("pexpect")

from .terminal import PROMPT, needs_command, say, spawn  # noqa: E402

VALLEY = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
}
actions { push_left, do_nothing, push_right }

rule left_slope: if position < -0.53 then push_right
  case { position: -0.7, velocity: 0.01 }
"""
pytestmark = needs_command


def repl(tmp_path, *state):
    path = tmp_path / "valley.rdr"
    if not path.exists():
        path.write_text(VALLEY)
    args = ["repl", "--rules", str(path), "--history", "none"]
    for pair in state:
        args += ["--state", pair]
    child = spawn(args, tmp_path)
    child.expect_exact(PROMPT)
    return child, path


def test_a_terminal_session_adds_refuses_accepts_undoes_saves_and_reloads(tmp_path):
    child, path = repl(tmp_path, "position=-0.8", "velocity=0.03")
    child.send("rule if veloc\t> 0 then push_l\t\r")   # tab completion of a feature, an action
    child.expect_exact(PROMPT)
    refused = child.before
    assert "refused: the rule would change 1 cornerstone case:" in refused
    assert "cornerstone of left_slope { position: -0.7, velocity: 0.01 }" in refused
    text = say(child, "rule fast: if velocity > 0.02 then push_left")
    assert "added rule fast: if velocity > 0.02 then push_left" in text
    assert rdr_advice.load(path).rule("fast").action == "push_left"  # saved at once
    assert "undid rule fast" in say(child, "undo")
    assert [r.name for r in rdr_advice.load(path).rules] == ["left_slope"]
    say(child, "rule fast: if velocity > 0.02 then push_left")
    assert "saved" in say(child, "save")
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    reloaded = rdr_advice.load(path)
    assert [r.name for r in reloaded.rules] == ["left_slope", "fast"]
    ops = [line for line in Path(str(path) + ".journal").read_text().splitlines()]
    assert len(ops) == 4  # add, undo, add, save


def test_an_error_shows_a_caret_under_the_column_and_the_session_goes_on(tmp_path):
    child, _ = repl(tmp_path, "position=-0.8", "velocity=0.03")
    line = "rule if velocity > 0.02 then push_lft"
    text = say(child, line)
    assert f"  {line}\n  {' ' * line.index('push_lft')}^\nerror: unknown action" in text
    assert "did you mean 'push_left'?" in text
    line = "rule x: if velocity > 0 and then push_right"  # issue 14: said `unexpected end of file`
    text = say(child, line)
    assert f"  {line}\n  {' ' * line.index('then')}^\nerror: unexpected 'then'; expected '('" in text
    assert "position  -0.8" in say(child, "show")
    child.sendline("quit")
    child.expect(pexpect.EOF)


def test_a_kill_between_changes_leaves_a_file_that_loads_with_every_accepted_rule(tmp_path):
    child, path = repl(tmp_path, "position=-0.8", "velocity=0.03")
    accepted = []
    for k, (position, condition) in enumerate([(-0.8, "velocity > 0.02"),
                                               (-0.2, "position > -0.3"),
                                               (0.1, "position > 0")]):
        say(child, f"state position={position}")
        action = "do_nothing" if k == 2 else "push_left"
        text = say(child, f"rule r{k}: if {condition} then {action}")
        assert "added rule" in text, text
        accepted.append(f"r{k}")
    say(child, "state position=0.3")
    child.sendline("rule r9: if position > 0.2 then push_right")  # killed at once, mid-change
    child.kill(signal.SIGKILL)
    child.close(force=True)
    names = [r.name for r in rdr_advice.load(path).rules]
    assert names[:4] == ["left_slope"] + accepted
    assert set(names) <= {"left_slope", "r9", *accepted}


@pytest.mark.parametrize("delay", [0.0, 0.002, 0.02])
def test_a_kill_at_any_moment_of_a_change_leaves_the_file_loading(tmp_path, delay):
    import time

    child, path = repl(tmp_path, "position=-0.8", "velocity=0.03")
    say(child, "rule r0: if velocity > 0.02 then push_left")
    say(child, "state velocity=0.05")
    child.sendline("rule r1: if velocity > 0.04 then do_nothing")
    time.sleep(delay)
    child.kill(signal.SIGKILL)
    child.close(force=True)
    names = [r.name for r in rdr_advice.load(path).rules]
    assert names in (["left_slope", "r0"], ["left_slope", "r0", "r1"])


def test_ctrl_c_twice_at_the_prompt_quits_and_keeps_the_changes(tmp_path):
    child, path = repl(tmp_path, "position=-0.8", "velocity=0.03")
    say(child, "rule r0: if velocity > 0.02 then push_left")
    # a Ctrl-C typed while the prompt is being redrawn (the terminal not yet in raw mode) can
    # be lost: give the prompt a moment, as a person's reaction time does
    time.sleep(0.5)
    child.sendcontrol("c")
    child.expect_exact("press Ctrl-C again")
    child.expect_exact(PROMPT)
    time.sleep(0.5)  # let the prompt take the terminal back before the second Ctrl-C
    child.sendcontrol("c")
    child.expect_exact("1 change this session, all saved")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    assert rdr_advice.load(path).rule("r0").action == "push_left"


def test_repl_takes_a_reset_state_of_the_environment(tmp_path):
    path = tmp_path / "mc.rdr"
    child = spawn(["repl", "--env", "rdr_advice/MountainCar-v0", "--rules", str(path),
                   "--seed", "1", "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    assert "state (reset state, seed 1)" in child.before
    text = say(child, "rule if position < -0.4 then push_right")
    assert "added rule" in text
    assert "state (reset state, seed 2)" in say(child, "reset 2")
    child.sendline("quit")
    child.expect(pexpect.EOF)
    kb = rdr_advice.load(path)
    assert kb.env == "rdr_advice/MountainCar-v0" and len(kb.rules) == 1


def test_repl_on_a_rule_file_in_a_missing_folder_names_the_folder_not_a_temporary_file(
        tmp_path, capsys):
    from rdr_advice.cli import main

    target = tmp_path / "missing" / "dir" / "x.rdr"
    code = main(["repl", "--rules", str(target), "--env", "rdr_advice/MountainCar-v0",
                 "--history", "none"])
    error = capsys.readouterr().err
    assert code == 2
    assert f"there is no folder {str(target.parent)!r}" in error
    assert ".tmp" not in error and not (tmp_path / "missing").exists()


# -- rdr-advice train --interactive ----------------------------------------------------------
def train(tmp_path, *extra, episodes=3):
    path = tmp_path / "mc.rdr"
    child = spawn(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "rule",
                   "--interactive", "--rules", str(path), "--episodes", str(episodes),
                   "--seed", "0", "--history", "none", *extra], tmp_path, timeout=60)
    return child, path


def test_interactive_training_pauses_takes_rules_and_trains_to_the_end(tmp_path):
    child, path = train(tmp_path, "--out", str(tmp_path / "out"))
    child.expect_exact(PROMPT)
    assert "paused: before the first step" in child.before
    assert "agent intends: " in child.before
    assert "added rule left: if velocity <= 0.0 then push_left" in say(
        child, "rule left: if velocity <= 0 then push_left")
    child.sendline("continue")
    child.expect_exact(PROMPT)
    assert "paused: first state of the episode that no rule covers" in child.before
    say(child, "rule right: if velocity > 0 then push_right")
    child.sendline("continue")
    child.expect_exact("2 interactions in 2 pauses")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    assert [r.name for r in rdr_advice.load(path).rules] == ["left", "right"]
    assert (tmp_path / "out" / "episodes.csv").read_text().count("\n") == 4
    assert '"source": "rule"' in (tmp_path / "out" / "interactions.jsonl").read_text()


def test_ctrl_c_pauses_training_at_once_and_quit_stops_it(tmp_path):
    out = tmp_path / "out"
    child, path = train(tmp_path, "--pause", "never", "--out", str(out), episodes=100000)
    child.expect_exact("Ctrl-C pauses")
    time.sleep(2.0)  # let a few episodes finish first
    child.sendcontrol("c")
    child.expect_exact(PROMPT)
    assert "paused: Ctrl-C" in child.before
    assert "added rule left" in say(child, "rule left: if true then push_left")
    child.sendline("quit")
    child.expect_exact("training stopped by the trainer at episode")
    shown = child.before
    child.expect(pexpect.EOF)
    shown += child.before
    child.close()
    assert child.exitstatus == 0
    assert shown.count("1 rule, 1 change this session, all saved") == 1  # the summary, once
    assert [r.name for r in rdr_advice.load(path).rules] == ["left"]
    # the episodes that finished before the stop are written as after a whole run
    config = json.loads((out / "config.json").read_text())
    assert config["stopped"] is True and config["episodes_done"] >= 1
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0] == "run,episode,steps,reward,interactions,reuses"
    assert len(rows) == config["episodes_done"] + 1
    assert all(int(row.split(",")[2]) > 0 for row in rows[1:])


def test_a_kill_during_interactive_training_keeps_every_accepted_rule(tmp_path):
    child, path = train(tmp_path)
    child.expect_exact(PROMPT)
    say(child, "rule left: if velocity <= 0 then push_left")
    child.kill(signal.SIGKILL)
    child.close(force=True)
    assert [r.name for r in rdr_advice.load(path).rules] == ["left"]


def test_interactive_training_on_the_image_environment_saves_a_frame(tmp_path):
    path = tmp_path / "robot.rdr"
    child = spawn(["train", "--env", "rdr_advice/DomesticRobot-v0", "--agent", "npi-o",
                   "--interactive", "--rules", str(path), "--episodes", "1", "--seed", "0",
                   "--history", "none"], tmp_path, timeout=90)
    child.expect_exact(PROMPT)
    frame = child.before.split("frame: ")[1].split()[0]
    assert Path(frame).read_bytes().startswith(b"\x89PNG")
    assert "rules are for the rule and broad agents" in say(child, "rule if touch then "
                                                                   "turn_left")
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0


def test_a_terminal_review_of_proposed_rules_accepts_rejects_and_saves(tmp_path):
    (tmp_path / "induced.rdr").write_text(VALLEY.split("rule")[0] + """
rule climb: if velocity > 0 then push_right
  case { position: -0.2, velocity: 0.02 }
  meta { source: "induce", rank: 1, support: 40, share: 0.4, accuracy: 1.0 }
rule brake: if velocity <= 0 then push_left
  case { position: -0.2, velocity: -0.02 }
  meta { source: "induce", rank: 2, support: 60, share: 0.6, accuracy: 0.9 }
""")
    child, path = repl(tmp_path, "position=-0.8", "velocity=0.03")
    child.send("propose indu\t\r")  # tab completion of a rule file in the folder
    child.expect_exact(PROMPT)
    assert "proposal 1 of 2 from induced.rdr: rule climb: if velocity > 0.0 then push_right" \
        in child.before
    text = say(child, "accept")
    assert "added rule climb" in text and "proposal 2 of 2" in text
    text = say(child, "reject")
    assert "review of induced.rdr done: 1 accepted, 0 edited, 1 rejected, 0 skipped" in text
    assert "position  -0.8" in say(child, "show")  # the state of before is back
    child.sendline("quit")
    child.expect(pexpect.EOF)
    rule = rdr_advice.load(path).rule("climb")
    assert rule.meta["proposed_from"] == "induced.rdr" and rule.meta["support"] == 40
