"""`train --interactive` with the generic DQN learners (issue 13): a person at the prompt
advises a DQN on gymnasium envs we do not ship -- Acrobot-v1 (6 dims: dqn-mlp by default)
and CartPole-v1 with `--learner dqn-mlp`; driven by pexpect in a real terminal."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("torch")
pexpect = pytest.importorskip("pexpect")

from .kb_examples import ACROBOT  # noqa: E402
from .terminal import PROMPT, needs_command, say  # noqa: E402
from .terminal import spawn as _spawn  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
pytestmark = needs_command

SWING = "rule swing: if speed1 > 0.0 then torque_right\n"


def spawn(args, cwd):
    return _spawn(args, cwd, timeout=120, width=240)


def test_a_person_writes_a_rule_that_an_acrobot_dqn_then_follows(tmp_path):
    (tmp_path / "acrobot.rdr").write_text(ACROBOT + SWING)
    child = spawn(["train", "--env", "Acrobot-v1", "--agent", "rule", "--interactive",
                   "--rules", "acrobot.rdr", "--episodes", "1", "--seed", "0",
                   "--pause-every-steps", "60", "--frames", "frames", "--out", "out",
                   "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    start = child.before.replace("\r\n", "\n")
    assert "training rule on Acrobot-v1 for 1 episode" in start
    assert "  speed1  " in start and "frame: frames/episode0000-step00000.png" in start
    text = say(child, "continue")
    assert "paused: every 60 steps" in text and "rules fired: swing " in text
    # a rule for where the swing rule is silent, made for the paused state if it holds there
    speed1 = float(text.split("  speed1  ")[1].split()[0])
    condition = "speed1 <= 0.0" if speed1 <= 0 else "speed1 > 0.0 and cos1 > -2"
    action = "torque_left" if speed1 <= 0 else "no_torque"
    reply = say(child, f"rule person: if {condition} then {action}")
    assert "error" not in reply
    text = say(child, "continue")
    assert "rules fired: " in text and "person " in text.split("rules fired: ")[1]
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    assert "rule person: if " in (tmp_path / "acrobot.rdr").read_text()
    frames = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert frames[:3] == ["episode0000-step00000.png", "episode0000-step00060.png",
                          "episode0000-step00120.png"]
    config = json.loads((tmp_path / "out" / "config.json").read_text())
    assert config["env"] == "Acrobot-v1" and config["stopped"] is True


def test_one_off_advice_to_a_cartpole_dqn_is_an_interaction(tmp_path):
    shutil.copy(ROOT / "examples" / "cartpole.rdr", tmp_path / "cartpole.rdr")
    child = spawn(["train", "--env", "CartPole-v1", "--learner", "dqn-mlp",
                   "--agent", "non-persistent", "--interactive", "--rules", "cartpole.rdr",
                   "--episodes", "50", "--seed", "2", "--pause-every-steps", "10",
                   "--out", "out", "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    for _ in range(3):
        say(child, "advise push_left")
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    log = [json.loads(line) for line in
           (tmp_path / "out" / "interactions.jsonl").read_text().splitlines()]
    assert [record["advice"] for record in log] == ["push_left"] * 3
    assert len({(record["episode"], record["step"]) for record in log}) == 3
    assert all(set(record["state"]) == {"cart_position", "cart_velocity", "pole_angle",
                                        "pole_velocity"} for record in log)


@pytest.mark.parametrize("argv, message", [
    (["--env", "Acrobot-v1", "--agent", "bpa-r"],
     "train --interactive with the dqn-mlp learner trains the rule and non-persistent agents"),
    (["--env", "Acrobot-v1", "--learner", "tabular", "--agent", "rule"],
     "tabular Q-learning over bins takes at most 4 dims"),
])
def test_what_the_interactive_dqn_does_not_train_is_refused(tmp_path, capsys, argv, message):
    from rdr_advice.cli import main

    (tmp_path / "acrobot.rdr").write_text(ACROBOT + SWING)
    code = main(["train", *argv, "--interactive", "--rules", str(tmp_path / "acrobot.rdr"),
                 "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err
