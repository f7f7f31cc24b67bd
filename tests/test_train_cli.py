"""``rdr-advice train`` end to end at a tiny budget, and its errors."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from rdr_advice.agent_names import AGENT_NAMES, AgentSpec, resolve_agent
from rdr_advice.cli import main
from rdr_advice.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
MC = "rdr_advice/MountainCar-v0"


def test_train_writes_episodes_interactions_and_config(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", "--env", MC, "--agent", "rule-half", "--episodes", "2", "--seed", "1",
                 "--runs", "2", "--out", str(out), "--no-progress"])
    assert code == 0
    summary = capsys.readouterr().out
    assert summary.startswith("trained rule-half on rdr_advice/MountainCar-v0: 2 runs x 2")
    with open(out / "episodes.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["run"], r["episode"]) for r in rows] == [("0", "0"), ("0", "1"), ("1", "0"),
                                                         ("1", "1")]
    assert all(int(r["steps"]) > 0 and float(r["reward"]) == -int(r["steps"]) for r in rows)
    log = [json.loads(line) for line in (out / "interactions.jsonl").read_text().splitlines()]
    assert len(log) == sum(int(r["interactions"]) for r in rows) > 0
    assert {"episode", "step", "state", "advice", "source"} <= set(log[0])
    assert log[0]["source"] == "rule" and set(log[0]["state"]) == {"position", "velocity"}
    config = json.loads((out / "config.json").read_text())
    assert config["spec"] == {"kind": "rule", "user": "half", "advice": "informative"}
    assert config["q_learning"]["alpha"] == 0.25


def test_train_takes_a_kind_with_user_and_advice_and_a_rules_file(tmp_path, capsys):
    rules = ROOT / "envs" / "knowledge" / "mc-quarter.rdr"
    code = main(["train", "--env", MC, "--agent", "persistent", "--user", "realistic",
                 "--advice", "evaluative", "--episodes", "1", "--no-progress"])
    assert code == 0
    code = main(["train", "--env", MC, "--agent", "rule", "--rules", str(rules),
                 "--accuracy", "0.9", "--availability", "0.5", "--ppr", "entry-use",
                 "--episodes", "1", "--no-progress"])
    assert code == 0
    assert capsys.readouterr().out.count("trained ") == 2


@pytest.mark.parametrize("argv, message", [
    (["--agent", "pi-x"], "unknown agent 'pi-x'"),
    (["--agent", "pi-r", "--user", "half"], "contradicts it"),
    (["--agent", "rule", "--advice", "evaluative"], "informative advice only"),
    (["--agent", "uql", "--user", "realistic"], "takes no --user"),
    (["--agent", "rule-avoid"], "not defined for rdr_advice/MountainCar-v0"),
    (["--agent", "pi-r", "--episodes", "0"], "--episodes must be a positive integer"),
    (["--agent", "pi-r", "--accuracy", "1.5"], "--accuracy must lie in [0, 1]"),
    (["--agent", "pi-r", "--ppr", "weekly"], "--ppr must be one of"),
    (["--agent", "pi-r", "--advice", "informativ"], "did you mean 'informative'"),
    (["--agent", "pi-r", "--env", "rdr_advice/MountainCar-v1"], "did you mean"),
], ids=["unknown agent", "short name and user", "evaluative rules", "uql with user",
        "level of the car", "zero episodes", "accuracy", "ppr", "advice", "env"])
def test_bad_options_are_errors_without_a_traceback(argv, message, capsys):
    base = ["train", "--env", MC, "--episodes", "1", "--no-progress"]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_console_script_trains(tmp_path):
    exe = Path(sys.executable).parent / "rdr-advice"
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "rdr_advice"]
    done = subprocess.run(command + ["train", "--env", MC, "--agent", "pi-r", "--episodes", "1",
                                     "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "trained pi-r" in done.stdout
    assert (tmp_path / "episodes.csv").read_text().startswith("run,episode,steps,reward")


def test_every_short_name_resolves_to_a_valid_agent():
    for name, spec in AGENT_NAMES.items():
        assert resolve_agent(name) == spec
    assert resolve_agent("pi-r") == AgentSpec("persistent", "realistic", "informative")
    assert resolve_agent("npe-o") == AgentSpec("non-persistent", "optimistic", "evaluative")
    assert resolve_agent("state-half") == AgentSpec("persistent", "half", "informative")
    assert resolve_agent("rule-half") == AgentSpec("rule", "half", "informative")
    assert resolve_agent("bpa-r") == AgentSpec("bpa", "realistic", "informative")
    assert resolve_agent("pi-r-noppr") == AgentSpec("no-ppr", "realistic", "informative")
    assert resolve_agent("broad", "half") == AgentSpec("broad", "half", "informative")
    with pytest.raises(ConfigError, match="did you mean 'no-ppr'"):
        resolve_agent("noppr")


def test_train_shows_a_progress_bar_when_asked(capsys):
    assert main(["train", "--env", MC, "--agent", "uql", "--episodes", "2", "--progress"]) == 0
    assert "training" in capsys.readouterr().err


@pytest.mark.parametrize("env, agent", [("rdr_advice/MountainCar-v0", "pi-r"),
                                        ("rdr_advice/DomesticRobot-v0", "npi-r")])
def test_ctrl_c_keeps_the_episodes_that_finished(tmp_path, env, agent):
    import json
    import os
    import re
    import signal
    import subprocess
    import sys
    import threading
    import time

    cli = os.path.join(os.path.dirname(sys.executable), "rdr-advice")
    out = tmp_path / "out"
    child = subprocess.Popen([cli, "train", "--env", env, "--agent", agent, "--episodes",
                              "100000", "--seed", "0", "--out", str(out), "--progress"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, SDL_VIDEODRIVER="dummy"))
    err_parts: list[str] = []
    reader = threading.Thread(target=lambda: err_parts.extend(iter(
        lambda: child.stderr.read(1), "")), daemon=True)
    reader.start()
    # Ctrl-C once the progress bar shows a finished episode (however loaded the machine is)
    finished = re.compile(r"\|\s*[1-9][0-9]*/100000")
    deadline = time.monotonic() + 300
    while not finished.search("".join(err_parts)) and time.monotonic() < deadline:
        assert child.poll() is None, "".join(err_parts)
        time.sleep(0.1)
    child.send_signal(signal.SIGINT)
    child.wait(timeout=120)
    reader.join(10)
    err = "".join(err_parts)
    assert child.returncode == 130, err
    assert "stopped: wrote the finished episodes" in err and "Traceback" not in err
    config = json.loads((out / "config.json").read_text())
    assert config["stopped"] is True and config["episodes_done"][0] >= 1
    rows = (out / "episodes.csv").read_text().splitlines()
    assert len(rows) == config["episodes_done"][0] + 1


def test_pause_flags_without_interactive_are_refused(capsys):
    code = main(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "rule-half",
                 "--episodes", "1", "--pause", "never", "--pause-every-steps", "5",
                 "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "--pause, --pause-every-steps only apply with --interactive" in err
