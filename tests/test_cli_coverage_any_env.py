"""End-to-end tests of `rdr-advice coverage --env ID` for environments we do not ship: gymnasium's
CartPole-v1 (no schema: the rule file declares its features) and Acrobot-v1 (named by its
default profile, x0 ... x5), exact, sampled and within a training's state log."""

import json
from pathlib import Path

import pytest

from rdr_advice.cli import main

from .kb_examples import ACROBOT

ROOT = Path(__file__).resolve().parent.parent
CARTPOLE_RULES = ROOT / "examples" / "cartpole.rdr"


def _json(capsys, *argv) -> dict:
    assert main(["coverage", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cartpole_file_covers_every_state_split_evenly(capsys):
    data = _json(capsys, str(CARTPOLE_RULES), "--env", "CartPole-v1")
    assert data["method"] == "exact"
    assert data["total"] == pytest.approx(1.0)
    assert data["per_action"] == pytest.approx({"push_left": 0.5, "push_right": 0.5})
    # pole_angle > 0 is half the range; pole_velocity < -0.5 is 3/7 of [-3.5, 3.5]
    assert data["per_rule"]["swinging_back_left"] == pytest.approx(0.5 * 3 / 7)
    assert data["per_rule"]["leaning_right"] == pytest.approx(0.5 * 4 / 7)


def test_a_file_without_env_line_takes_the_features_it_declares(tmp_path, capsys):
    text = CARTPOLE_RULES.read_text().replace('env "CartPole-v1"\n', "")
    path = tmp_path / "noenv.rdr"
    path.write_text(text)
    assert _json(capsys, str(path), "--env", "CartPole-v1")["per_action"] == pytest.approx(
        {"push_left": 0.5, "push_right": 0.5})


def test_sampled_coverage_agrees_with_the_exact_one(capsys):
    data = _json(capsys, str(CARTPOLE_RULES), "--env", "CartPole-v1", "--samples", "4000",
                 "--seed", "3")
    assert data["method"] == "sample"
    assert data["total"] == 1.0
    assert abs(data["per_action"]["push_left"] - 0.5) < 0.05




def test_acrobot_rules_over_the_features_its_file_declares(tmp_path, capsys):
    path = tmp_path / "acrobot.rdr"
    path.write_text(ACROBOT + "rule swing: if speed1 > 0.0 then torque_right\n"
                                     "rule back: if speed1 < -6.2835 then torque_left\n")
    data = _json(capsys, str(path), "--env", "Acrobot-v1")
    assert data["per_rule"]["swing"] == pytest.approx(0.5)
    assert data["per_rule"]["back"] == pytest.approx(0.25)
    assert data["per_action"] == pytest.approx(
        {"torque_left": 0.25, "no_torque": 0.0, "torque_right": 0.5})


def test_a_file_declaring_too_few_features_is_refused(tmp_path, capsys):
    path = tmp_path / "short.rdr"
    path.write_text('env "Acrobot-v1"\nfeatures { speed1: float in [-1, 1] }\n'
                    "actions { a, b, c }\nrule r: if speed1 > 0 then a\n")
    assert main(["coverage", str(path), "--env", "Acrobot-v1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:2:") and "6" in err and "Traceback" not in err


def test_coverage_within_the_states_a_cartpole_agent_visited(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--env", "CartPole-v1", "--agent", "rule", "--rules",
                 str(CARTPOLE_RULES), "--episodes", "3", "--seed", "1", "--out", str(out),
                 "--log-states", "4", "--no-progress"]) == 0
    capsys.readouterr()
    log = out / "states.jsonl"
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert rows and {"state", "episode", "step"} <= set(rows[0])
    data = _json(capsys, str(CARTPOLE_RULES), "--env", "CartPole-v1", "--within", str(log))
    assert data["states"] == len(rows)
    assert data["total"] == 1.0  # the file advises in every state

    def pushes_left(state):
        if state["pole_angle"] > 0.0:
            return state["pole_velocity"] < -0.5
        return not state["pole_velocity"] > 0.5

    left = sum(pushes_left(r["state"]) for r in rows)
    assert data["per_action"]["push_left"] == pytest.approx(left / len(rows))


@pytest.mark.parametrize("text, env, message", [
    ("rule a: if pole_angle > 0.0 then push_right\n", "CartPole-v1",
     "1:1: error: environment 'CartPole-v1' publishes no FeatureSchema; declare its "
     "observation's features"),
    ("rule a: if speed1 > 0.0 then torque_right\n", "Acrobot-v1",
     "1:1: error: environment 'Acrobot-v1' publishes no FeatureSchema"),
    (ACROBOT + "rule a: if speed9 > 0.0 then torque_right\n", "Acrobot-v1",
     "11:12: error: unknown feature 'speed9'"),
    ('env "CartPole-v1"\nrule a: if x0 > 0 then a1\n', "Acrobot-v1",
     "1:1: error: file is bound to env 'CartPole-v1' but 'Acrobot-v1' was asked for"),
])
def test_bad_files_are_positioned_errors(tmp_path, capsys, text, env, message):
    path = tmp_path / "bad.rdr"
    path.write_text(text)
    assert main(["coverage", str(path), "--env", env]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{message}" in err
    assert "Traceback" not in err


def test_an_unknown_environment_names_the_close_match(tmp_path, capsys):
    path = tmp_path / "a.rdr"
    path.write_text("rule a: if x0 > 0 then a1\n")
    assert main(["coverage", str(path), "--env", "Acrobat-v1"]) == 2
    err = capsys.readouterr().err
    assert "unknown environment 'Acrobat-v1'" in err and "did you mean 'Acrobot-v1'?" in err
