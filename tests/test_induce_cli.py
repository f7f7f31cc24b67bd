"""``rdr-advice induce``, ``train --save-agent`` and ``distil`` end to end at a tiny budget, and
their errors (exit 2, a positioned message, no traceback)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rdr_advice
from rdr_advice.cli import main

ROOT = Path(__file__).resolve().parents[1]
MC = "rdr_advice/MountainCar-v0"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny state-full training on mountain car with its log and its saved agent."""
    folder = tmp_path_factory.mktemp("trained")
    code = main(["train", "--env", MC, "--agent", "state-full", "--episodes", "3", "--seed", "1",
                 "--runs", "2", "--out", str(folder / "out"), "--save-agent",
                 str(folder / "agent"), "--no-progress"])
    assert code == 0
    return folder


def test_induce_writes_a_file_that_passes_check_and_prints_the_report(trained, capsys):
    capsys.readouterr()
    out = trained / "induced.rdr"
    log = trained / "out" / "interactions.jsonl"
    assert main(["induce", str(log), "--env", MC, "--out", str(out), "--max-rules", "3"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"wrote {out}: 2 rules")
    assert "fidelity to the log: 100.0%" in printed and "state space covered: 100.0%" in printed
    kb = rdr_advice.load(out, env=MC)
    assert sorted(r.condition.text() for r in kb.rules) == ["velocity <= 0.0", "velocity > 0.0"]
    assert main(["check", str(out)]) == 0
    assert ": ok: knowledge base 'induced', 2 rules" in capsys.readouterr().out
    assert main(["induce", str(log), "--schema", str(out), "--out", str(trained / "again.rdr"),
                 "--run", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    runs = [json.loads(line)["run"] for line in log.read_text().splitlines()]
    assert report["rows"] == runs.count(1) and report["fidelity"] == 1.0
    assert {"covered", "fidelity_covered", "space_covered", "rules"} <= set(report)


def test_induce_takes_a_json_schema(trained, tmp_path, capsys):
    schema = rdr_advice.loads("", env=MC).schema
    path = tmp_path / "schema.json"
    path.write_text(json.dumps(schema.to_dict()))
    out = tmp_path / "from-json.rdr"
    assert main(["induce", str(trained / "out" / "interactions.jsonl"), "--schema", str(path),
                 "--out", str(out)]) == 0
    assert rdr_advice.load(out).schema == schema


def test_train_saves_the_q_tables_and_distil_explains_the_greedy_policy(trained, capsys):
    agent = trained / "agent"
    description = json.loads((agent / "agent.json").read_text())
    assert description["kind"] == "q-table" and description["runs"] == [0, 1]
    assert description["env"] == MC and description["config"]["bins"] == 20
    with np.load(agent / "q.npz", allow_pickle=False) as data:
        assert data["q"].shape == (2, 400, 3)
    capsys.readouterr()
    out = trained / "distilled.rdr"
    assert main(["distil", "--agent", str(agent), "--out", str(out), "--episodes", "2",
                 "--run", "1", "--max-rules", "4", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    kb = rdr_advice.load(out)
    assert 1 <= len(kb.rules) <= 4 and kb.cornerstone_errors() == []
    assert report["env"] == MC and report["episodes"] == 2 and 0.0 <= report["fidelity"] <= 1.0
    assert main(["check", str(out)]) == 0
    capsys.readouterr()
    assert main(["distil", "--agent", str(agent), "--out", str(out), "--episodes", "1",
                 "--weight", "visits"]) == 0
    text = capsys.readouterr().out
    assert "1 greedy episode of state-full (run 0)" in text
    assert "fidelity per visit (unweighted)" in text


def test_distil_is_deterministic_for_a_seed(trained, capsys):
    texts = []
    for name in ("a.rdr", "b.rdr"):
        assert main(["distil", "--agent", str(trained / "agent"), "--out", str(trained / name),
                     "--episodes", "1", "--seed", "3"]) == 0
        texts.append((trained / name).read_text())
    assert texts[0] == texts[1]


@pytest.mark.slow
def test_the_dqn_is_saved_as_a_state_dict_and_distilled(tmp_path, capsys):
    agent = tmp_path / "dqn"
    assert main(["train", "--env", "rdr_advice/DomesticRobot-v0", "--agent", "dqn",
                 "--episodes", "1", "--save-agent", str(agent), "--no-progress"]) == 0
    assert json.loads((agent / "agent.json").read_text())["kind"] == "dqn"
    import torch

    state = torch.load(agent / "run-0.pt", weights_only=True)
    assert state["format"] and "online" in state
    out = tmp_path / "robot.rdr"
    assert main(["distil", "--agent", str(agent), "--out", str(out), "--episodes", "1",
                 "--max-rules", "3"]) == 0
    kb = rdr_advice.load(out)
    assert set(kb.schema.names) == {"left_distance", "right_distance", "touch"}
    assert "fidelity to the greedy policy" in capsys.readouterr().out


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


GOOD = json.dumps({"run": 0, "state": {"position": -0.5, "velocity": 0.01},
                   "advice": "push_right"})


@pytest.mark.parametrize("content, message", [
    (GOOD + "\n{\"run\": 0, \"state\": \n", ":2:21: error: not a JSON object: Expecting value"),
    ('{"state": {"position": -0.5, "velocty": 0.0}, "advice": "push_left"}\n',
     ":1:30: error: unknown feature 'velocty'; did you mean 'velocity'?"),
    ('{"state": {"position": -0.5}, "advice": "push_left"}\n',
     ":1:2: error: case is missing feature 'velocity'"),
    ('{"state": {"position": -0.5, "velocity": "fast"}, "advice": "push_left"}\n',
     ":1:30: error: feature 'velocity' is a float, got 'fast'"),
    ('{"state": {"position": -0.5, "velocity": 0.0}, "advice": "push_lef"}\n',
     ":1:58: error: unknown action 'push_lef'"),
    ('{"state": {"position": -0.5, "velocity": 0.0}, "advice": 1.0}\n',
     ":1:48: error: this is evaluative advice"),
    ('{"state": {"position": -0.5, "velocity": 0.0}}\n', ":1:1: error: the interaction has no"),
    ("[1, 2]\n", ":1:1: error: expected a JSON object"),
    ("", ": error: no interactions in the log"),
    ("\n\n", ": error: no interactions in the log"),
], ids=["bad json", "unknown feature", "missing feature", "wrong type", "unknown action",
        "evaluative", "no advice", "not an object", "empty", "blank lines"])
def test_bad_logs_are_positioned_errors_without_a_traceback(tmp_path, capsys, content, message):
    log = _write(tmp_path / "interactions.jsonl", content)
    code = main(["induce", log, "--env", MC, "--out", str(tmp_path / "x.rdr")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(log + message), err
    assert "Traceback" not in err
    assert not (tmp_path / "x.rdr").exists()


def test_a_bad_byte_and_a_missing_file_are_errors_at_the_file(tmp_path, capsys):
    log = tmp_path / "bad.jsonl"
    log.write_bytes(GOOD.encode() + b"\n{\"\xff\": 1}\n")
    assert main(["induce", str(log), "--env", MC, "--out", str(tmp_path / "x.rdr")]) == 2
    assert capsys.readouterr().err.startswith(f"{log}:2:3: error: the line is not UTF-8")
    missing = str(tmp_path / "missing.jsonl")
    assert main(["induce", missing, "--env", MC, "--out", str(tmp_path / "x.rdr")]) == 2
    assert capsys.readouterr().err.startswith(f"{missing}: error: no such file")
    assert main(["induce", str(tmp_path), "--env", MC, "--out", str(tmp_path / "x.rdr")]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path}: error: is a folder")


@pytest.mark.parametrize("argv, message", [
    (["--max-rules", "0"], "--max-rules must be a positive integer"),
    (["--min-share", "0.9"], "--min-share must lie in [0, 0.5]"),
    (["--seed", "-1"], "--seed must be a non-negative integer"),
], ids=["max rules", "min share", "seed"])
def test_bad_induce_options_are_errors(tmp_path, capsys, argv, message):
    log = _write(tmp_path / "i.jsonl", GOOD + "\n")
    assert main(["induce", log, "--env", MC, "--out", str(tmp_path / "x.rdr"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_an_unknown_environment_or_bad_schema_file_is_an_error(tmp_path, capsys):
    log = _write(tmp_path / "i.jsonl", GOOD + "\n")
    assert main(["induce", log, "--env", "rdr_advice/MountainCar-v9", "--out", "x.rdr"]) == 2
    assert "unknown environment 'rdr_advice/MountainCar-v9'" in capsys.readouterr().err
    schema = _write(tmp_path / "s.json", "{\"features\": [}")
    assert main(["induce", log, "--schema", schema, "--out", "x.rdr"]) == 2
    assert capsys.readouterr().err.startswith(f"{schema}:1:15: error: not a JSON schema")


def test_bad_agent_folders_are_errors_at_the_folder(tmp_path, capsys):
    out = str(tmp_path / "x.rdr")
    missing = str(tmp_path / "none")
    assert main(["distil", "--agent", missing, "--out", out]) == 2
    assert capsys.readouterr().err.startswith(f"{missing}: error: no such folder")
    assert main(["distil", "--agent", str(tmp_path), "--out", out]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path}: error: no agent.json here")
    (tmp_path / "agent.json").write_text("{\n  \"format\": oops\n}")
    assert main(["distil", "--agent", str(tmp_path), "--out", out]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path / 'agent.json'}:2:13: error: not JSON")
    (tmp_path / "agent.json").write_text(json.dumps({
        "format": "rdr-advice-agent", "version": 1, "kind": "q-table", "env": MC,
        "agent": "uql", "seed": 0, "runs": [0], "episodes": 1, "config": {"bins": 20}}))
    assert main(["distil", "--agent", str(tmp_path), "--out", out]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path / 'q.npz'}: error: no such file")
    np.savez(tmp_path / "q.npz", q=np.zeros((1, 400, 3)), runs=np.array([0]))
    assert main(["distil", "--agent", str(tmp_path), "--out", out, "--episodes", "1"]) == 2
    assert "prefers no action in any of the" in capsys.readouterr().err
    assert main(["distil", "--agent", str(tmp_path), "--out", out, "--run", "4"]) == 2
    assert "run 4 was not saved" in capsys.readouterr().err


@pytest.mark.parametrize("content", [b"", b"x", b"PK\x03\x04garbage", bytes(range(256)),
                                     "objects", "no q"])
def test_a_damaged_q_table_file_is_an_error_at_the_file(tmp_path, capsys, content):
    (tmp_path / "agent.json").write_text(json.dumps({
        "format": "rdr-advice-agent", "version": 1, "kind": "q-table", "env": MC,
        "agent": "uql", "seed": 0, "runs": [0], "episodes": 1, "config": {"bins": 20}}))
    q_file = tmp_path / "q.npz"
    if content == "objects":  # a pickled object array: never unpickled
        np.savez(q_file, q=np.array([object()], dtype=object))
    elif content == "no q":
        np.savez(q_file, w=np.zeros(3))
    else:
        q_file.write_bytes(content)
    assert main(["distil", "--agent", str(tmp_path), "--out", str(tmp_path / "x.rdr")]) == 2
    err = capsys.readouterr().err
    assert err == f"{q_file}: error: not the Q-tables of a saved agent (not an .npz archive " \
                  "holding a numeric array 'q')\n"


def test_save_agent_is_refused_with_interactive(tmp_path, capsys):
    assert main(["train", "--env", MC, "--agent", "rule", "--episodes", "1", "--interactive",
                 "--save-agent", str(tmp_path)]) == 2
    assert "--save-agent applies to training with a simulated user" in capsys.readouterr().err


def test_the_console_script_induces(trained, tmp_path):
    exe = Path(sys.executable).parent / "rdr-advice"
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "rdr_advice"]
    done = subprocess.run(command + ["induce", str(trained / "out" / "interactions.jsonl"),
                                     "--env", MC, "--out", str(tmp_path / "c.rdr")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "fidelity to the log" in done.stdout


@pytest.mark.slow
def test_the_experiment_script_runs_at_a_tiny_budget(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "induce_from_advice.py"),
                           "--world", "mountain-car", "--runs", "2", "--episodes", "3",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "rule-induced" in done.stdout and "same advice as rule-full's file" in done.stdout
    assert (tmp_path / "mountain-car-induced.rdr").exists()
