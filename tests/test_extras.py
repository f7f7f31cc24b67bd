"""The heavy dependencies are extras: rules and tabular agents work without them, and a part that
needs a missing one says which extra installs it (exit 2 on the command line, no traceback)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from rdr_advice.errors import ConfigError
from rdr_advice.extras import EXTRAS, MissingExtra, require

HEAVY = ("torch", "sklearn", "matplotlib", "pygame", "stable_baselines3")


def run_without(missing, code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where the modules ``missing`` cannot be imported."""
    block = "".join(f"sys.modules[{name!r}] = None\n" for name in missing)
    program = "import sys\n" + block + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          timeout=300)


def test_rules_tabular_agents_and_the_worlds_need_no_extra(tmp_path):
    result = run_without(HEAVY, f"""
        import rdr_advice, envs, agents.tabular
        from rdr_advice.cli import main
        kb = rdr_advice.load("examples/valley.rdr")
        assert kb.classify(dict(position=-0.7, velocity=-0.01, blocked=False, speed=2.0,
                                mode="cruise")).action == "push_left"
        code = main(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "rule",
                     "--user", "half", "--episodes", "2", "--no-progress",
                     "--out", {str(tmp_path / 'out')!r}])
        assert code == 0, code
        assert not any(m in sys.modules for m in {HEAVY!r} if sys.modules.get(m) is not None)
        print("fine")
    """)
    assert result.returncode == 0, result.stderr
    assert "fine" in result.stdout


@pytest.mark.parametrize("missing, argv, message", [
    ("sklearn", ["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "broad", "--user",
                 "half", "--episodes", "2", "--no-progress"],
     "clustering states needs scikit-learn, which is not installed: "
     "pip install 'rdr-advice[clusters]'"),
    ("matplotlib", ["experiment", "mountain-car", "--runs", "1", "--episodes", "2", "--agents",
                    "uql", "--no-progress", "--out", "OUT"],
     "the experiment's plots needs matplotlib, which is not installed: "
     "pip install 'rdr-advice[plots]'"),
    ("torch", ["train", "--env", "rdr_advice/DomesticRobot-v0", "--agent", "dqn",
               "--episodes", "1", "--no-progress"],
     "the robot's DQN needs torch, which is not installed: pip install 'rdr-advice[dqn]'"),
])
def test_a_missing_extra_is_named_on_the_command_line(tmp_path, missing, argv, message):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    result = run_without([missing], f"""
        from rdr_advice.cli import main
        sys.exit(main({argv!r}))
    """)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines()[-1] == f"rdr-advice: error: {message}"
    assert "Traceback" not in result.stderr


def test_induce_without_scikit_learn_names_the_extra(tmp_path):
    log = tmp_path / "interactions.jsonl"
    log.write_text('{"run": 0, "episode": 0, "step": 0, "state": {"position": -0.5, '
                   '"velocity": 0.01}, "advice": "push_right", "kind": "informative"}\n')
    result = run_without(["sklearn"], f"""
        from rdr_advice.cli import main
        sys.exit(main(["induce", {str(log)!r}, "--env", "rdr_advice/MountainCar-v0",
                       "--out", {str(tmp_path / 'x.rdr')!r}]))
    """)
    assert result.returncode == 2, result.stderr
    assert "inducing rules needs scikit-learn" in result.stderr
    assert "pip install 'rdr-advice[clusters]'" in result.stderr
    assert not (tmp_path / "x.rdr").exists()


def test_require_returns_the_module_and_checks_its_arguments():
    import json

    assert require("json", extra="plots", purpose="x") is json
    with pytest.raises(ConfigError, match="unknown extra 'gpu'"):
        require("json", extra="gpu", purpose="x")
    assert set(EXTRAS) == {"dqn", "clusters", "plots", "window", "sb3"}


def test_a_broken_installed_module_is_not_called_a_missing_extra(tmp_path, monkeypatch):
    (tmp_path / "brokenpkg").mkdir()
    (tmp_path / "brokenpkg" / "__init__.py").write_text("import no_such_module_anywhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError) as caught:
        require("brokenpkg", extra="plots", purpose="x")
    assert not isinstance(caught.value, MissingExtra)
    sys.modules.pop("brokenpkg", None)
