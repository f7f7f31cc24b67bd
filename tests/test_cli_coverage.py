"""End-to-end tests of `rdr-advice coverage`, and of the verification warnings of `check`."""

import json
import os
import subprocess
import sys

import pytest

import rdr_advice
from rdr_advice.cli import main
from rdr_advice.testing import coverage

from .kb_examples import HEADER, VALLEY

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")


@pytest.fixture
def valley(tmp_path):
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY)
    return path


@pytest.fixture
def broken(tmp_path):
    path = tmp_path / "broken.rdr"
    path.write_text(HEADER + "rule slope: if position < -0.53 then push_right\n"
                             "  except { rule flat: if position > 0.0 then push_left }\n"
                             "rule steep: if position < -0.8 then push_left\n"
                             "rule never: if 5.0 < speed < 5.0 then do_nothing\n")
    return path


def test_coverage_prints_the_table_and_findings(valley, capsys):
    assert main(["coverage", str(valley)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == f"{valley}: coverage (exact) of knowledge base 'valley': 5 rules, 5 features, 3 actions"
    assert "  climbing             push_right   18.61%" in lines
    assert "(root: no rule fires)  none         22.15%" in lines
    assert "push_right   34.31%" in lines
    assert "total (some advice)     52.92%" in lines
    assert "uncovered (no advice)   47.08%" in lines
    assert (f"{valley}:16:10: warning: rule 'climbing' is redundant: removing it (and its "
            "exceptions) changes no state's advice") in lines
    assert any(line.startswith("gaps (no rule gives advice; 22.15% in all)") for line in lines)


def test_coverage_json_has_the_documented_keys_and_agrees_with_the_library(valley, capsys):
    assert main(["coverage", str(valley), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"total", "per_action", "per_rule", "unreachable", "redundant", "shadowed",
            "uncovered", "gaps", "method", "root", "findings"} <= set(data)
    exact = coverage(rdr_advice.load(valley))
    assert data["method"] == "exact"
    assert data["total"] == exact.total and data["per_action"] == dict(exact.per_action)
    assert data["per_rule"] == dict(exact.per_rule)
    assert data["redundant"] == ["climbing", "parked"]
    assert data["unreachable"] == [] and data["shadowed"] == []
    assert data["gaps"][0]["condition"].endswith("mode == cruise")


def test_coverage_json_lists_unreachable_and_shadowed_rules(broken, capsys):
    assert main(["coverage", str(broken), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["unreachable"] == ["flat", "steep", "never"]
    assert data["shadowed"] == ["steep"]
    steep = [f for f in data["findings"] if f["kind"] == "shadowed"][0]
    assert (steep["line"], steep["column"], steep["related"]) == (11, 6, ["slope"])


def test_coverage_with_samples_reports_standard_errors(valley, capsys):
    assert main(["coverage", str(valley), "--samples", "4000", "--seed", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "sample" and data["samples"] == 4000 and data["seed"] == 2
    assert abs(data["total"] - coverage(rdr_advice.load(valley)).total) <= 4 * data["standard_errors"]["total"]
    assert main(["coverage", str(valley), "--samples", "4000"]) == 0
    assert "% ± " in capsys.readouterr().out


def test_coverage_of_a_bad_file_exits_2_with_the_error(tmp_path, capsys):
    bad = tmp_path / "bad.rdr"
    bad.write_text(HEADER + "rule a: if velocty > 0 then push_right\n")
    assert main(["coverage", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{bad}:9:12: error: unknown feature 'velocty'; did you mean 'velocity'?")


def test_coverage_with_zero_samples_exits_2(valley, capsys):
    assert main(["coverage", str(valley), "--samples", "0"]) == 2
    assert "samples must be a positive integer, got 0" in capsys.readouterr().err


def test_coverage_of_a_missing_file_exits_2_without_traceback(tmp_path):
    result = subprocess.run([CLI, "coverage", str(tmp_path / "nope.rdr")], capture_output=True,
                            text=True)
    assert result.returncode == 2
    assert result.stderr == f"{tmp_path / 'nope.rdr'}: error: no such file\n"


def test_check_warns_about_unreachable_and_shadowed_rules_with_their_positions(broken):
    result = subprocess.run([CLI, "check", str(broken)], capture_output=True, text=True)
    assert result.returncode == 0
    err = result.stderr.splitlines()
    assert (f"{broken}:10:17: warning: rule 'flat' is unreachable: its condition 'position > "
            "0.0' holds for no state that reaches its parent 'slope'") in err
    assert any(line.startswith(f"{broken}:11:6: warning: rule 'steep' is shadowed by earlier "
                               "sibling 'slope'") for line in err)
    assert (f"{broken}:12:6: warning: rule 'never' is unreachable: its condition "
            "'5.0 < speed < 5.0' holds for no state") in err
    assert result.stdout.startswith(f"{broken}: ok:")


def test_check_of_a_clean_file_prints_no_verification_warnings(valley, capsys):
    assert main(["check", str(valley)]) == 0
    assert capsys.readouterr().err == ""


def test_coverage_reads_the_features_of_an_environment_with_env(tmp_path, capsys):
    pytest.importorskip("envs")
    path = tmp_path / "mc.rdr"
    path.write_text("rule moving_right: if velocity > 0 then push_right\n")
    assert main(["coverage", str(path), "--env", "rdr_advice/MountainCar-v0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["per_action"] == {"push_left": 0.0, "do_nothing": 0.0, "push_right": 0.5}
