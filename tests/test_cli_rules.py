"""End-to-end tests of `rdr-advice check`, `fmt` and `explain`."""

import json
import os
import subprocess
import sys

import pytest

from rdr_advice.cli import main

from .kb_examples import HEADER, VALLEY

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")


@pytest.fixture
def valley(tmp_path):
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY)
    return path


def test_check_prints_a_one_line_summary(valley, capsys):
    assert main(["check", str(valley)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f"{valley}: ok: knowledge base 'valley', 5 rules")


def test_check_reports_every_error_with_caret_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.rdr"
    bad.write_text(HEADER + "rule a: if velocty > 0 then push_right\nrule b: if blocked then lft\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"{bad}:9:12: error: unknown feature 'velocty'; did you mean 'velocity'?"
    assert err[1] == "rule a: if velocty > 0 then push_right"
    assert err[2] == " " * 11 + "^"
    assert err[3].startswith(f"{bad}:10:25: error: unknown action 'lft'")


def test_check_warns_about_constants_outside_a_range(tmp_path, capsys):
    path = tmp_path / "far.rdr"
    path.write_text(HEADER + "rule far: if position > 3 then push_left\n")
    assert main(["check", str(path)]) == 0
    assert f"{path}:9:25: warning: 3.0 is outside the range" in capsys.readouterr().err


def test_missing_file_is_exit_2_without_traceback(tmp_path):
    result = subprocess.run([CLI, "check", str(tmp_path / "nope.rdr")], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr == f"{tmp_path / 'nope.rdr'}: error: no such file\n"


def test_fmt_prints_canonical_text_and_write_rewrites_atomically(valley, capsys):
    assert main(["fmt", str(valley)]) == 0
    canonical = capsys.readouterr().out
    assert "rule falling: if velocity < 0.0 then push_left" in canonical
    assert main(["fmt", str(valley), "--write"]) == 0
    assert valley.read_text() == canonical
    assert sorted(p.name for p in valley.parent.iterdir()) == ["valley.rdr"]


def test_explain_json_and_text(valley, capsys):
    args = ["explain", str(valley), "--state", "position=-0.7", "--state", "velocity=-0.01",
            "--state", "blocked=false", "--state", "speed=2.0", "--state", "mode=cruise"]
    assert main(args + ["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["action"] == "push_left" and data["rule"] == "falling"
    assert data["path"] == ["left_slope", "falling"]
    assert data["effective_condition"] == "position < -0.53 and not (velocity >= 0.0) and velocity < 0.0"
    assert main(args) == 0
    assert "advice: push_left" in capsys.readouterr().out


@pytest.mark.parametrize("state, message", [
    (["position=abc"], "feature 'position' is a float, got 'abc'"),
    (["positon=0.1"], "unknown feature 'positon'; did you mean 'position'?"),
    (["position=0.1"], "case is missing feature 'velocity'"),
    (["blocked"], "--state wants NAME=VALUE"),
])
def test_explain_rejects_bad_states_with_exit_2(valley, capsys, state, message):
    args = ["explain", str(valley)]
    for s in state:
        args += ["--state", s]
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_unknown_command_and_python_dash_m(valley):
    result = subprocess.run([sys.executable, "-m", "rdr_advice", "check", str(valley)],
                            capture_output=True, text=True)
    assert result.returncode == 0 and "ok:" in result.stdout
    result = subprocess.run([CLI, "frobnicate"], capture_output=True, text=True)
    assert result.returncode == 2 and "invalid choice" in result.stderr
