"""`train --save-agent` and `distil` on an env whose features only a rule file names
(gymnasium's CartPole-v1): agent.json keeps the declared features, so the saved agent -- the
tabular one and the generic DQN -- is played back on them without the rule file."""

import json
from pathlib import Path

import pytest

import rdr_advice
from rdr_advice.cli import main

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cartpole.rdr"


def _train(tmp_path, *extra) -> Path:
    folder = tmp_path / "agent"
    assert main(["train", "--env", "CartPole-v1", "--agent", "uql", "--rules", str(EXAMPLE),
                 "--episodes", "5", "--seed", "1", "--save-agent", str(folder), "--no-progress",
                 *extra]) == 0
    return folder


@pytest.mark.parametrize("learner", [[], ["--learner", "dqn-mlp"]], ids=["tabular", "dqn-mlp"])
def test_a_saved_cartpole_agent_is_distilled_over_the_files_features(tmp_path, capsys, learner):
    if learner:
        pytest.importorskip("torch")
    folder = _train(tmp_path, *learner)
    saved = json.loads((folder / "agent.json").read_text())
    assert saved["features"] == rdr_advice.load(EXAMPLE).schema.describe()
    out = tmp_path / "policy.rdr"
    assert main(["distil", "--agent", str(folder), "--out", str(out), "--episodes", "2",
                 "--weight", "visits"]) == 0  # a 5-episode agent's Q-gaps may all be 0
    assert "greedy episodes of uql" in capsys.readouterr().out
    assert rdr_advice.load(out).schema == rdr_advice.load(EXAMPLE).schema
    assert main(["check", str(out)]) == 0


def test_an_env_with_its_own_schema_saves_no_features(tmp_path):
    folder = tmp_path / "mc"
    assert main(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "uql", "--episodes",
                 "2", "--save-agent", str(folder), "--no-progress"]) == 0
    assert "features" not in json.loads((folder / "agent.json").read_text())


def test_a_damaged_features_declaration_is_an_error_at_agent_json(tmp_path, capsys):
    folder = _train(tmp_path)
    path = folder / "agent.json"
    data = json.loads(path.read_text())
    data["features"] = "features { x: float in [1, 0] }"
    path.write_text(json.dumps(data))
    assert main(["distil", "--agent", str(folder), "--out", str(tmp_path / "p.rdr")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}: error: 'features' is not a features and actions declaration")
    assert "Traceback" not in err
