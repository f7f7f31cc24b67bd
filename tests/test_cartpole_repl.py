"""The REPL on gymnasium's CartPole-v1, an env we do not ship (issue 13's walk-through): editing
`examples/cartpole.rdr` from a reset state of the env, and training the tabular rule agent with
a person at the prompt; driven by pexpect in a real terminal."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import rdr_advice

pexpect = pytest.importorskip("pexpect")

from .terminal import PROMPT, needs_command, say, spawn  # noqa: E402

pytestmark = needs_command

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cartpole.rdr"


@pytest.fixture
def cartpole(tmp_path) -> Path:
    path = tmp_path / "cartpole.rdr"
    shutil.copy(EXAMPLE, path)
    return path


def test_the_repl_edits_cartpole_rules_from_a_reset_state_of_the_env(cartpole, tmp_path):
    child = spawn(["repl", "--rules", cartpole.name, "--seed", "4", "--history", "none"],
                  tmp_path)
    child.expect_exact(PROMPT)
    opening = child.before.replace("\r\n", "\n")
    assert ("features cart_position, cart_velocity, pole_angle, pole_velocity; actions "
            "push_left, push_right") in opening
    assert "state (reset state, seed 4)" in opening and "  pole_angle  " in opening
    # a stop rule for the cart far right, made where it holds
    say(child, "state cart_position=4.0")
    text = say(child, "rule edge: if cart_position > 3.5 then none")
    assert "added rule edge: if cart_position > 3.5 then none" in text
    text = say(child, "why")
    assert "edge" in text
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    kb = rdr_advice.load(cartpole)
    assert kb.rule("edge").action is None
    case = {"cart_position": 4.0, "cart_velocity": 0.0, "pole_angle": 0.1, "pole_velocity": 0.0}
    assert kb.classify(case).action is None


def test_a_person_trains_the_tabular_rule_agent_on_cartpole(cartpole, tmp_path):
    child = spawn(["train", "--env", "CartPole-v1", "--agent", "rule", "--interactive",
                   "--rules", cartpole.name, "--episodes", "2", "--seed", "1",
                   "--pause-every-episodes", "1", "--history", "none", "--out", "out"],
                  tmp_path, timeout=90)
    child.expect_exact(PROMPT)
    assert "training rule on CartPole-v1 for 2 episodes" in child.before
    text = say(child, "continue")
    assert "since the last pause: 1 episode ended" in text and "paused: start of episode 1" in text
    child.sendline("continue")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    lines = (tmp_path / "out" / "episodes.csv").read_text().splitlines()
    assert lines[0].startswith("run,episode,steps,reward") and len(lines) == 3
