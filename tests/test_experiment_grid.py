"""`rdr-advice experiment GRID.toml`: a user's grid of agents, for any env with a profile."""

import json
import pickle
import re
import shutil
from pathlib import Path

import pytest

from rdr_advice.cli import main
from rdr_advice.errors import ConfigFileError, RuleError
from rdr_advice.experiments import ExperimentConfig, load_grid, parse_grid, reproduce
from rdr_advice.experiments.runner import plan_units

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "cartpole-grid.toml"
TINY = ["--runs", "2", "--episodes", "3", "--no-plots", "--no-progress"]

HEAD = 'env = "CartPole-v1"\nruns = 2\nepisodes = 3\nrules = "cartpole.rdr"\n'


def write_grid(folder: Path, text: str, name: str = "grid.toml") -> Path:
    shutil.copy(ROOT / "examples" / "cartpole.rdr", folder / "cartpole.rdr")
    path = folder / name
    path.write_text(text)
    return path


def run_cli(capsys, *argv) -> tuple[int, str]:
    status = main(["experiment", *map(str, argv)])
    return status, capsys.readouterr().err


# ----------------------------------------------------------------------------- parsing

def test_the_example_grid_parses_into_an_experiment_with_per_agent_options():
    grid = load_grid(EXAMPLE)
    exp = grid.experiment
    assert (exp.name, exp.env, exp.runs, exp.episodes, exp.reference, grid.seed) == (
        "cartpole", "CartPole-v1", 5, 100, "uql", 0)
    assert exp.agents == ("uql", "rule", "persistent", "rule-noisy")
    noisy = exp.agent_options["rule-noisy"]
    assert (noisy.spec.kind, noisy.accuracy) == ("rule", 0.7)
    assert noisy.rules == str(ROOT / "examples" / "cartpole.rdr")
    assert exp.agent_options["persistent"].spec.user == "realistic"
    assert dict(exp.setup().ppr) == {"schedule": "constant", "psi": 0.8}
    assert exp.grid["agents"]["persistent"] == {"agent": "persistent", "user": "realistic"}
    json.dumps(exp.grid)  # the summary records it
    # the definition crosses to a worker process
    assert pickle.loads(pickle.dumps(exp)).agent_options == exp.agent_options


def test_the_name_defaults_to_the_file_stem_and_the_reference_to_the_first_agent(tmp_path):
    path = write_grid(tmp_path, HEAD + '[agents]\nrule = "rule"\nuql = "uql"\n', "my-pole.toml")
    exp = load_grid(path).experiment
    assert (exp.name, exp.reference, exp.setup().greedy_every) == ("my-pole", "rule", 10)


def test_units_of_a_grid_carry_its_definition_and_the_paper_units_none():
    exp = load_grid(EXAMPLE).experiment
    units = plan_units(exp, exp.agents, 2, 3, 0, 1, None, {k: [0, 1] for k in exp.agents})
    assert units and all(u.definition is exp and u.setup == "grid" for u in units)
    from rdr_advice.experiments import experiment

    paper = experiment("mountain-car")
    assert all(u.definition is None for u in plan_units(paper, ("uql",), 1, 1, 0, 1, None,
                                                        {"uql": [0]}))


BAD = [
    pytest.param(HEAD + '[agents]\nuql = "uql"\nrul = "rul"\n',
                 "grid.toml:7:7: error: unknown agent 'rul': expected a kind", id="unknown-agent"),
    pytest.param(HEAD + '[agents]\np = {agent = "persistant", user = "realistic"}\n',
                 "grid.toml:6:14: error: unknown agent 'persistant'", id="unknown-agent-inline"),
    pytest.param(HEAD + 'runs = 3\n[agents]\nuql = "uql"\n',
                 "grid.toml:5:9: error: not valid TOML: cannot overwrite a value",
                 id="toml-duplicate-key"),
    pytest.param(HEAD.replace("runs = 2", "runs = [2") + '[agents]\nuql = "uql"\n',
                 "grid.toml:3:1: error: not valid TOML: unclosed array",
                 id="toml-unclosed-array"),
    pytest.param(HEAD + 'episodes = [3\n',
                 "grid.toml:5:14: error: not valid TOML: unclosed array at the end",
                 id="toml-end-of-document"),
    pytest.param(HEAD + 'seeds = 3\n[agents]\nuql = "uql"\n',
                 "grid.toml:5:1: error: unknown key 'seeds' in the grid (keys: name, env, runs, "
                 "episodes, seed, reference, rules, greedy_every, ppr, agents, plots); did you "
                 "mean 'seed'?", id="unknown-key"),
    pytest.param(HEAD + '[ppr]\nschedul = "constant"\n[agents]\nuql = "uql"\n',
                 "grid.toml:6:1: error: unknown key 'schedul' in [ppr] (keys: psi, schedule, "
                 "decay, floor); did you mean 'schedule'?", id="unknown-ppr-key"),
    pytest.param(HEAD + '[ppr]\nschedule = "often"\n[agents]\nuql = "uql"\n',
                 "grid.toml:6:12: error: bad PPR options in [ppr]: PPR schedule must be one of",
                 id="bad-ppr-value"),
    pytest.param(HEAD + '[agents]\np = {agent = "pi-r", ppr = {psi = 2.0}}\n',
                 "grid.toml:6:35: error: bad PPR options in the ppr of agent 'p': PPR psi must "
                 "be a number in [0, 1], got 2.0", id="bad-agent-ppr"),
    pytest.param(HEAD.replace("runs = 2", "runs = 0") + '[agents]\nuql = "uql"\n',
                 "grid.toml:2:8: error: runs must be a positive integer, got 0",
                 id="runs-not-positive"),
    pytest.param(HEAD.replace("episodes = 3", "episodes = -1") + '[agents]\nuql = "uql"\n',
                 "grid.toml:3:12: error: episodes must be a positive integer, got -1",
                 id="episodes-not-positive"),
    pytest.param(HEAD.replace("runs = 2", 'runs = "2"') + '[agents]\nuql = "uql"\n',
                 "grid.toml:2:8: error: runs must be an integer, got '2' (a string)",
                 id="wrong-type"),
    pytest.param(HEAD.replace("runs = 2", "runs = true") + '[agents]\nuql = "uql"\n',
                 "grid.toml:2:8: error: runs must be an integer, got True (a boolean)",
                 id="a-boolean-is-no-integer"),
    pytest.param(HEAD.replace("CartPole-v1", "CartPol-v1") + '[agents]\nuql = "uql"\n',
                 "grid.toml:1:7: error: unknown environment 'CartPol-v1'", id="env-no-profile"),
    pytest.param(HEAD.replace("cartpole.rdr", "missing.rdr") + '[agents]\nuql = "uql"\n',
                 "grid.toml:4:9: error: no rule file 'missing.rdr'", id="rule-file-missing"),
    pytest.param(HEAD + '[agents]\nuql = "uql"\n[agents.noisy]\nagent = "rule"\naccuracy = 1.5\n',
                 "grid.toml:9:12: error: accuracy must be a number in [0, 1], got 1.5",
                 id="accuracy-out-of-range"),
    pytest.param(HEAD + '[agents]\nn = {agent = "rule", acuracy = 0.5}\n',
                 "grid.toml:6:22: error: unknown key 'acuracy' in agent 'n' (keys: agent, user, "
                 "advice, rules, accuracy, availability, ppr); did you mean 'accuracy'?",
                 id="unknown-agent-key"),
    pytest.param(HEAD.replace('rules = "cartpole.rdr"\n', "") + '[agents]\nr = "rule"\n',
                 "grid.toml:5:5: error: agent 'r' (rule) needs knowledge: 'CartPole-v1' has no "
                 "knowledge levels; give rules = FILE", id="rule-agent-without-rules"),
    pytest.param(HEAD + 'reference = "uq"\n[agents]\nuql = "uql"\n',
                 "grid.toml:5:13: error: reference 'uq' is not an agent of [agents] (agents: "
                 "uql); did you mean 'uql'?", id="unknown-reference"),
    pytest.param(HEAD + '[agents]\nuql = "uql"\n[plots]\n"all" = ["uql", "rule"]\n',
                 "grid.toml:8:9: error: plot 'all' names 'rule', which is not an agent",
                 id="unknown-plot-agent"),
    pytest.param(HEAD, "grid.toml:1:1: error: the grid has no [agents] table", id="no-agents"),
]


@pytest.mark.parametrize("text, expected", BAD)
def test_a_bad_grid_is_refused_at_its_line_and_column(tmp_path, capsys, text, expected):
    path = write_grid(tmp_path, text)
    with pytest.raises(ConfigFileError) as caught:
        load_grid(path)
    assert str(caught.value).startswith(str(tmp_path / expected))
    status, err = run_cli(capsys, path, "--out", tmp_path / "out", "--no-progress")
    assert status == 2 and "Traceback" not in err
    lines = err.splitlines()
    assert lines[0] == str(caught.value)
    assert lines[2].endswith("^")  # the offending line, with a caret under the column
    assert not (tmp_path / "out").exists()


def test_a_rule_file_that_does_not_parse_is_reported_in_the_rule_file(tmp_path, capsys):
    path = write_grid(tmp_path, HEAD.replace("cartpole.rdr", "bad.rdr") + '[agents]\nr = "rule"\n')
    (tmp_path / "bad.rdr").write_text('env "CartPole-v1"\nfeatures { x: float in [0, 1] }\n'
                                      "actions { a, b }\n")
    with pytest.raises(RuleError, match=re.escape(f"{tmp_path / 'bad.rdr'}:")):
        load_grid(path)
    status, err = run_cli(capsys, path, "--no-progress", "--out", tmp_path / "out")
    assert status == 2 and err.startswith(str(tmp_path / "bad.rdr")) and "Traceback" not in err


def test_parse_grid_reads_a_text_and_config_does_not_apply_to_a_grid(capsys):
    grid = parse_grid(HEAD.replace("cartpole.rdr", "examples/cartpole.rdr")
                      + '[agents]\nuql = "uql"\n')
    assert grid.experiment.name == "grid" and grid.path == "<string>"
    status, err = run_cli(capsys, EXAMPLE, "--config", "paper")
    assert status == 2
    assert "--config does not apply to a grid file" in err


# ----------------------------------------------------------------------------- running

@pytest.fixture(scope="module")
def cartpole(tmp_path_factory):
    out = tmp_path_factory.mktemp("cartpole")
    assert main(["experiment", str(EXAMPLE), *TINY, "--out", str(out)]) == 0
    return out


def test_the_example_grid_runs_end_to_end_with_a_claims_free_report(cartpole):
    summary = json.loads((cartpole / "summary.json").read_text())
    assert list(summary["agents"]) == ["uql", "rule", "persistent", "rule-noisy"]
    assert (summary["experiment"], summary["env"], summary["runs"], summary["episodes"]) == (
        "cartpole", "CartPole-v1", 2, 3)
    assert summary["claims"] == []
    assert summary["grid"]["agents"]["rule-noisy"] == {"agent": "rule", "accuracy": 0.7}
    assert summary["config"]["ppr"] == {"schedule": "constant", "psi": 0.8}
    assert summary["agents"]["uql"]["interactions"] == 0
    assert summary["agents"]["rule"]["interactions"] > 0
    for key, agent in summary["agents"].items():
        for field in ("final_steps", "final_reward", "run_steps", "run_reward"):
            lo, hi = agent[field]["ci95"]
            assert lo <= agent[field]["mean"] <= hi
        assert (cartpole / f"{key}.csv").exists()
    report = (cartpole / "report.md").read_text()
    assert report.startswith("# cartpole: results of the grid")
    assert "env `CartPole-v1` (learner `tabular`), reference agent `uql`" in report
    assert "## Claims" not in report and "paper" not in report.split("## Agent names")[0]
    row = next(line for line in report.splitlines() if line.startswith("| rule-noisy |"))
    assert re.search(r"\| -?[\d.,]+ \[-?[\d.,]+, -?[\d.,]+\] \|", row)  # mean [95% CI]
    assert "accuracy 0.7" in report
    manifest = json.loads((cartpole / "experiment.json").read_text())
    assert manifest["grid"] == summary["grid"]["fingerprint"]


def test_a_rerun_of_a_grid_skips_finished_runs_and_gives_the_same_summary(cartpole):
    first = (cartpole / "summary.json").read_bytes()
    run_files = {p: p.stat().st_mtime_ns for p in cartpole.glob("runs/*/*.json")}
    assert len(run_files) == 8
    assert main(["experiment", str(EXAMPLE), *TINY, "--out", str(cartpole)]) == 0
    assert (cartpole / "summary.json").read_bytes() == first
    assert {p: p.stat().st_mtime_ns for p in cartpole.glob("runs/*/*.json")} == run_files


def test_two_jobs_give_the_results_of_one(cartpole, tmp_path):
    out = tmp_path / "jobs2"
    assert main(["experiment", str(EXAMPLE), *TINY, "--out", str(out), "--jobs", "2",
                 "--agents", "rule,persistent"]) == 0
    one = json.loads((cartpole / "summary.json").read_text())["agents"]
    two = json.loads((out / "summary.json").read_text())["agents"]
    assert two == {key: one[key] for key in ("rule", "persistent")}


def test_a_grid_folder_refuses_a_grid_of_other_shared_settings(cartpole, tmp_path, capsys):
    text = EXAMPLE.read_text().replace("psi = 0.8", "psi = 0.5")
    path = write_grid(tmp_path, text, "cartpole-grid.toml")
    status, err = run_cli(capsys, path, *TINY, "--out", cartpole)
    assert status == 2 and "with grid = " in err and "choose another --out" in err


def test_a_grid_for_an_env_that_publishes_its_schema_needs_no_rules(tmp_path):
    path = tmp_path / "mc.toml"
    path.write_text('env = "rdr_advice/MountainCar-v0"\nruns = 2\nepisodes = 2\nseed = 3\n'
                    'greedy_every = 0\n[agents]\nuql = "uql"\npi-r = "pi-r"\n')
    grid = load_grid(path)
    config = ExperimentConfig(grid.experiment.name, out=tmp_path / "out", seed=grid.seed,
                              progress=False, definition=grid.experiment)
    summary = reproduce(config, plots=False)
    assert list(summary["agents"]) == ["uql", "pi-r"] and summary["seed"] == 3
    assert summary["agents"]["pi-r"]["interactions"] > 0
    assert summary["config"]["greedy_every"] is None


def test_a_grid_agent_trains_as_the_paper_s_agent_of_the_same_settings():
    from agents.experiments import run_unit
    from rdr_advice.experiments.runner import Unit

    grid = parse_grid('env = "rdr_advice/MountainCar-v0"\nruns = 2\nepisodes = 4\n'
                      '[ppr]\nschedule = "episode-multiplicative"\npsi = 0.8\ndecay = 0.05\n'
                      '[agents]\n"pi-r" = "pi-r"\n'
                      'tuned = {agent = "persistent", user = "realistic", ppr = {psi = 0.5}}\n')
    exp = grid.experiment
    [unit] = plan_units(exp, ("pi-r",), 2, 4, 5, 1, None, {"pi-r": [0, 1]}, greedy_every=2)
    paper = run_unit(Unit("mountain-car", exp.env, "pi-r", (0, 1), 4, 5, "paper", 2))
    assert [r.to_json() for r in run_unit(unit)] == [r.to_json() for r in paper]
    [tuned] = plan_units(exp, ("tuned",), 1, 4, 5, 1, None, {"tuned": [0]})
    assert exp.agent_options["tuned"].ppr == {"psi": 0.5}
    assert run_unit(tuned)[0].steps != paper[0].steps  # its own PPR, over [ppr]


def test_a_grid_on_a_dqn_env_trains_the_dqn_one_run_per_unit(tmp_path, capsys):
    pytest.importorskip("torch")
    from .kb_examples import ACROBOT

    path = write_grid(tmp_path, 'env = "Acrobot-v1"\nruns = 2\nepisodes = 1\n'
                                'rules = "acrobot.rdr"\n[agents]\nuql = "uql"\nbpa = "bpa-r"\n')

    (tmp_path / "acrobot.rdr").write_text(ACROBOT + "rule swing: if speed1 > 0 then "
                                                    "torque_right\n")
    status, err = run_cli(capsys, path, "--out", tmp_path / "out", "--runs", "2", "--episodes",
                          "1", "--no-plots", "--no-progress", "--jobs", "2")
    assert status == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["grid"]["learner"] == "dqn-mlp"
    assert summary["agents"]["bpa"]["interactions"] > 0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "- `uql`: unassisted DQN (no advice), the baseline" in report
