"""End-to-end: `rdr-advice experiment` at a tiny budget, resumable, local pool and Ray alike."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rdr_advice.cli import main
from rdr_advice.experiments import ExperimentConfig, reproduce

CLI = os.path.join(os.path.dirname(sys.executable), "rdr-advice")
AGENTS = "uql,pi-r,rule-half,npe-o"


def tiny(out, **kw):
    base = dict(runs=3, episodes=3, agents=AGENTS, seed=5, progress=False)
    base.update(kw)
    return ExperimentConfig("mountain-car", out=out, **base)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    reproduce(tiny(out))
    return out


def test_outputs_have_the_documented_shape(reference):
    summary = json.loads((reference / "summary.json").read_text())
    assert {k: summary[k] for k in ("experiment", "env", "runs", "episodes", "seed")} == {
        "experiment": "mountain-car", "env": "rdr_advice/MountainCarGoalZero-v0", "runs": 3,
        "episodes": 3, "seed": 5}
    assert list(summary["agents"]) == AGENTS.split(",")
    for key, agent in summary["agents"].items():
        for field in ("steps_per_episode", "reward_per_episode", "steps_per_episode_std"):
            assert len(agent[field]) == 3
        assert agent["runs"] == 3 and agent["episodes"] == 3
        assert agent["interaction_rate"] == pytest.approx(agent["interactions"] / agent["steps"], rel=1e-6)
        for field in ("final_steps", "final_reward", "run_steps", "run_reward"):
            lo, hi = agent[field]["ci95"]
            assert lo <= agent[field]["mean"] <= hi
        rows = list(csv.DictReader((reference / f"{key}.csv").open()))
        assert len(rows) == 9 and list(rows[0]) == [
            "run", "seed", "episode", "steps", "reward", "interactions", "reuses",
            "reuse_probability", "greedy_steps", "greedy_reward"]
        # 3 episodes, greedy evaluation every 10: no greedy episode ran
        assert all(row["greedy_steps"] == row["greedy_reward"] == "" for row in rows)
        # every tabular run records its reuse (none for agents that keep no advice)
        assert all(int(row["reuses"]) >= 0 for row in rows)
        if key in ("uql", "npe-o"):
            assert all(row["reuses"] == "0" and row["reuse_probability"] == "" for row in rows)
    assert summary["agents"]["uql"]["interactions"] == 0
    assert summary["agents"]["npe-o"]["interaction_rate"] == 1.0  # optimistic, non-persistent
    for png in ("steps_per_episode.png", "reward_per_episode.png", "interactions.png"):
        data = (reference / png).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000
    report = (reference / "report.md").read_text()
    assert "| informative realistic | 134,590 (47.31%) |" in report
    assert "| HALF | 227 | not run | 3 |" in report
    assert summary["claims"] and all(set(c) == {"claim", "paper", "ours", "verdict"} and
                                     c["verdict"] in ("reproduced", "partly", "not reproduced")
                                     for c in summary["claims"])
    assert report.startswith("# mountain-car") and "## Claims" in report


def test_a_rerun_skips_finished_runs_and_gives_the_same_summary(reference, tmp_path):
    first = (reference / "summary.json").read_bytes()
    run_files = {p: p.stat().st_mtime_ns for p in reference.glob("runs/*/*.json")}
    assert run_files
    reproduce(tiny(reference))
    assert (reference / "summary.json").read_bytes() == first
    # nothing trained again: every run file is the one written before, and none was added
    assert {p: p.stat().st_mtime_ns for p in reference.glob("runs/*/*.json")} == run_files


def test_killed_and_resumed_experiment_equals_an_uninterrupted_one(reference, tmp_path):
    out = tmp_path / "killed"
    args = [CLI, "experiment", "mountain-car", "--runs", "3", "--episodes", "3", "--agents",
            AGENTS, "--seed", "5", "--chunk", "1", "--no-plots", "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if len(list(out.glob("runs/*/*.json"))) >= 3:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait()
    saved = len(list(out.glob("runs/*/*.json")))
    assert 1 <= saved <= 12
    assert subprocess.run(args, capture_output=True).returncode == 0
    assert (out / "summary.json").read_bytes() == (reference / "summary.json").read_bytes()


def test_two_local_processes_give_identical_results(reference, tmp_path):
    reproduce(tiny(tmp_path, jobs=2, chunk=2), plots=False)
    assert (tmp_path / "summary.json").read_bytes() == (reference / "summary.json").read_bytes()


@pytest.mark.slow
def test_ray_backend_gives_identical_results(reference, tmp_path):
    pytest.importorskip("ray")
    reproduce(tiny(tmp_path, jobs=2, backend="ray", agents="uql,pi-r"), plots=False)
    ours = json.loads((tmp_path / "summary.json").read_text())["agents"]
    local = json.loads((reference / "summary.json").read_text())["agents"]
    assert ours == {k: local[k] for k in ("uql", "pi-r")}


def test_changing_episodes_in_the_same_folder_is_refused(reference, capsys):
    code = main(["experiment", "mountain-car", "--runs", "3", "--episodes", "4", "--agents", "uql",
                 "--seed", "5", "--out", str(reference), "--no-progress"])
    assert code == 2
    assert "with episodes = 3, not 4" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["mountain-cat"], "unknown experiment 'mountain-cat'"),
    (["mountain-car", "--agents", "uql,pi-x"], "unknown agent 'pi-x'"),
    (["robot", "--agents", "pi-r"], "valid: dqn, npi-r, bpa-r"),
    (["mountain-car", "--runs", "0"], "--runs must be a positive integer"),
    (["mountain-car", "--backend", "mpi"], "unknown backend 'mpi'"),
])
def test_bad_arguments_exit_2_with_a_clear_message(tmp_path, capsys, args, message):
    assert main(["experiment", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_progress_bar_is_shown_when_asked(tmp_path):
    result = subprocess.run([CLI, "experiment", "mountain-car", "--runs", "1", "--episodes", "1",
                             "--agents", "uql", "--progress", "--no-plots", "--out", str(tmp_path)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "mountain-car" in result.stderr and "1/1" in result.stderr
    assert "uql:" in result.stdout and "summary.json" in result.stdout


def test_a_failing_unit_stops_the_whole_pool_with_its_error(tmp_path):
    from rdr_advice.errors import ConfigError
    from rdr_advice.experiments import run_experiment

    config = tiny(tmp_path, jobs=2, chunk=1, unit_runner="agents.no_such_module:run_unit")
    with pytest.raises(ConfigError, match="cannot load the unit runner"):
        run_experiment(config)


def test_units_report_their_run_episodes_as_they_train():
    from agents.experiments import run_unit
    from rdr_advice.experiments.runner import Unit

    calls = []
    records = run_unit(Unit("mountain-car", "rdr_advice/MountainCar-v0", "pi-r", (0, 1, 2), 4, 5),
                       progress=calls.append)
    assert sum(calls) == 12 and len(calls) >= 2 and all(n % 3 == 0 for n in calls)
    alone = run_unit(Unit("mountain-car", "rdr_advice/MountainCar-v0", "pi-r", (0, 1, 2), 4, 5))
    assert [r.steps for r in records] == [r.steps for r in alone]  # reporting changes nothing


def test_the_progress_bar_of_a_pool_counts_every_episode(tmp_path):
    result = subprocess.run([CLI, "experiment", "mountain-car", "--runs", "2", "--episodes", "6",
                             "--agents", "uql,pi-r", "--jobs", "2", "--progress", "--no-plots",
                             "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "24/24" in result.stderr and "episode" in result.stderr


def test_long_experiments_plot_moving_averages(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment
    from rdr_advice.experiments.outputs import moving_average, smoothing_window, write_outputs
    from rdr_advice.experiments.records import RunRecord

    assert smoothing_window(30) == 1 and smoothing_window(500) == 10
    assert moving_average(np.array([1.0, 2.0, 3.0, 6.0]), 2).tolist() == [1.5, 2.5, 4.5]
    rng = np.random.default_rng(0)
    records = {key: [RunRecord.from_arrays(key, 0, 0, rng.integers(100, 300, 200),
                                           rng.normal(0, 100, 200), np.zeros(200, dtype=int))]
               for key in ("dqn", "npi-r")}
    write_outputs(experiment("robot"), records, tmp_path, runs=1, episodes=200, seed=0)
    for png in ("steps_per_episode.png", "reward_per_episode.png", "interactions.png"):
        assert (tmp_path / png).read_bytes().startswith(b"\x89PNG")


# --- statistics in the outputs (summary intervals, claims, config, legend, bands) -----------

T_975_DF3 = 3.182446305284263  # Student's t, 97.5% quantile, 3 degrees of freedom


def _records(keys=("uql", "pi-r"), runs=4, episodes=20, seed=0, **fields):
    import numpy as np

    from rdr_advice.experiments.records import RunRecord

    rng = np.random.default_rng(seed)
    out = {}
    for i, key in enumerate(keys):
        out[key] = []
        for r in range(runs):
            steps = rng.integers(100 + 50 * i, 200 + 50 * i, episodes)
            extra = {name: make(steps, r) for name, make in fields.items()}
            out[key].append(RunRecord.from_arrays(key, r, 100 + r, steps, -steps.astype(float),
                                                  rng.integers(0, 3, episodes), **extra))
    return out


def test_summary_gives_final_and_whole_run_means_with_hand_checked_t_intervals():
    import math

    import numpy as np

    from rdr_advice.experiments import experiment, summarise

    records = _records()
    summary = summarise(experiment("mountain-car"), records, runs=4, episodes=20, seed=0)
    assert summary["final_episodes"] == 2
    agent = summary["agents"]["pi-r"]
    for key in ("steps_per_episode", "interactions", "interaction_rate", "steps"):
        assert key in agent  # the old keys stay
    finals = [np.mean(r.steps[-2:]) for r in records["pi-r"]]
    mean = sum(finals) / 4
    half = T_975_DF3 * math.sqrt(sum((f - mean) ** 2 for f in finals) / 3) / 2
    assert agent["final_steps"]["mean"] == pytest.approx(mean, abs=1e-6)
    assert agent["final_steps"]["ci95"] == pytest.approx([mean - half, mean + half], abs=1e-5)
    assert agent["final_reward"]["mean"] == pytest.approx(-mean, abs=1e-6)
    per_episode = [np.mean(r.steps) for r in records["pi-r"]]   # mean per episode, not total
    assert agent["run_steps"]["mean"] == pytest.approx(np.mean(per_episode), abs=1e-6)
    assert agent["total_steps"]["mean"] == pytest.approx(agent["steps"], abs=1e-6)
    assert agent["longest_episode"] == max(max(r.steps) for r in records["pi-r"])
    assert "greedy_at" not in agent and "reuse_share_per_episode" not in agent
    assert [c["claim"] for c in summary["claims"]][:1] == [
        "PI-R (with PPR) ends with fewer steps than UQL"]


def test_one_run_intervals_are_the_mean_and_the_report_labels_them(tmp_path):
    from rdr_advice.experiments import experiment, write_outputs

    summary = write_outputs(experiment("mountain-car"), _records(runs=1), tmp_path, runs=1,
                            episodes=20, seed=0, plots=False)
    final = summary["agents"]["uql"]["final_steps"]
    assert final["ci95"] == [final["mean"], final["mean"]]
    report = (tmp_path / "report.md").read_text()
    assert "† 1 run: no interval; [mean, mean] stands in its place." in report
    assert "Agents with 1 run have no interval at all" in report
    assert "(1 run: no interval)" in summary["claims"][0]["ours"]
    assert summary["claims"][0]["verdict"] in ("partly", "not reproduced")


def test_identical_records_give_byte_identical_summaries_and_reports(tmp_path):
    from rdr_advice.experiments import experiment, write_outputs

    setup = {"name": "mountain-car", "parameters": {"alpha": 0.25}}
    for folder in ("a", "b"):
        write_outputs(experiment("mountain-car"), _records(), tmp_path / folder, runs=4,
                      episodes=20, seed=0, plots=False, setup=dict(setup))
    for name in ("summary.json", "report.md"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_greedy_evaluations_and_reuse_are_summarised_and_plotted(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment, write_outputs

    def probability(steps, run):
        p = np.full(len(steps), 0.5 + 0.1 * run)
        p[0] = np.nan              # no advice held in the first episode
        return p

    records = _records(runs=3, episodes=10, reuses=lambda steps, run: steps // 4,
                       reuse_probability=probability, greedy_at=lambda s, r: (5, 10),
                       greedy_steps=lambda s, r: (150 + r, 140 + r),
                       greedy_reward=lambda s, r: (-150.0 - r, -140.0 - r))
    summary = write_outputs(experiment("mountain-car"), records, tmp_path, runs=3,
                            episodes=10, seed=0)
    agent = summary["agents"]["pi-r"]
    assert agent["greedy_at"] == [5, 10]
    assert agent["greedy_steps"] == [151.0, 141.0] and agent["greedy_reward"] == [-151.0, -141.0]
    share = np.mean([np.asarray(r.reuses) / np.asarray(r.steps) for r in records["pi-r"]], axis=0)
    assert agent["reuse_share_per_episode"] == pytest.approx(share.tolist(), abs=1e-6)
    assert agent["reuse_probability_per_episode"][0] is None
    assert agent["reuse_probability_per_episode"][1] == pytest.approx(0.6)
    assert "null" in (tmp_path / "summary.json").read_text()
    for png in ("greedy.png", "reuse.png"):
        assert (tmp_path / png).read_bytes().startswith(b"\x89PNG")
    report = (tmp_path / "report.md").read_text()
    assert "## Greedy evaluations" in report and "## Reuse of stored advice" in report
    rows = list(csv.DictReader((tmp_path / "pi-r.csv").open()))
    run1 = [row for row in rows if row["run"] == "1"]
    # the greedy episodes after training episodes 5 and 10 sit on rows 4 and 9
    assert [(row["episode"], row["greedy_steps"]) for row in run1 if row["greedy_steps"]] == [
        ("4", "151"), ("9", "141")]
    assert run1[9]["greedy_reward"] == "-141"
    assert run1[0]["reuse_probability"] == "" and float(run1[1]["reuse_probability"]) == 0.6
    assert [int(row["reuses"]) for row in run1] == list(np.asarray(records["pi-r"][1].steps) // 4)


def test_old_records_without_the_optional_fields_still_summarise(tmp_path):
    from collections import namedtuple

    from rdr_advice.experiments import experiment, write_outputs

    # records written before the reuse and greedy fields existed: only the six old fields
    Old = namedtuple("Old", "key run seed steps reward interactions")
    records = {key: [Old(key, r, r, (200, 180), (-200.0, -180.0), (1, 0)) for r in range(2)]
               for key in ("uql", "pi-r")}
    summary = write_outputs(experiment("mountain-car"), records, tmp_path, runs=2, episodes=2,
                            seed=0, plots=False)
    assert "greedy_at" not in summary["agents"]["uql"]
    assert summary["agents"]["pi-r"]["run_steps"] == {"mean": 190.0, "ci95": [190.0, 190.0]}


def test_the_configuration_is_recorded_in_full(tmp_path):
    from rdr_advice.errors import ConfigError
    from rdr_advice.experiments import experiment, write_outputs

    setup = {"name": "mountain-car", "parameters": {"alpha": 0.25, "bins": [20, 20],
                                                    "ppr": {"psi": 0.8, "schedule": "constant"}},
             "sources": ["[NCA] section 4.1"]}
    summary = write_outputs(experiment("mountain-car"), _records(), tmp_path, runs=4,
                            episodes=20, seed=0, plots=False, setup=setup)
    assert summary["config"] == setup
    assert json.loads((tmp_path / "summary.json").read_text())["config"] == setup
    report = (tmp_path / "report.md").read_text()
    assert "## Configuration" in report
    assert "| parameters.ppr.schedule | constant |" in report
    assert "| parameters.bins | 20, 20 |" in report
    with pytest.raises(ConfigError, match="setup must be JSON-able"):
        write_outputs(experiment("mountain-car"), _records(), tmp_path, runs=4, episodes=20,
                      seed=0, plots=False, setup={"alpha": float("nan")})


def test_the_legend_explains_every_agent_name(tmp_path):
    from rdr_advice.experiments import experiment, write_outputs
    from rdr_advice.experiments.report import describe_agent

    expected = {
        "uql": "unassisted Q-learning (no advice), the baseline",
        "dqn": "unassisted DQN (no advice), the baseline",
        "npi-o": "non-persistent informative advice, used on its own step only, from the "
                 "optimistic user (accuracy 100%, availability 100%)",
        "pe-o": "persistent evaluative advice, kept per state and reused through PPR, from the "
                "optimistic user (accuracy 100%, availability 100%)",
        "pi-r-noppr": "persistent informative advice, kept per state and always followed (no "
                      "PPR), from the realistic user (accuracy 94.87%, availability 47.32%)",
        "state-full": "persistent informative advice from a state-based user with the FULL "
                      "knowledge ([NCA] Tables 3-4), kept per state and reused through PPR",
        "rule-half": "advice kept as Ripple-Down Rules from a rule-based user with the HALF "
                     "knowledge ([NCA] Tables 3-4), reused through PPR",
        "bpa-r": "broad-persistent informative advice, kept per cluster of states (k-means) and "
                 "reused through PPR, from the realistic user (accuracy 94.87%, availability "
                 "47.32%)",
        "pi-r@constant": "persistent informative advice, kept per state and reused through PPR, "
                         "from the realistic user (accuracy 94.87%, availability 47.32%), with "
                         "the PPR schedule \"constant\" (psi never falls)",
        "pi-o@k9": "persistent informative advice, kept per state and reused through PPR, "
                   "from the optimistic user (accuracy 100%, availability 100%), in the variant "
                   "\"k9\"",
    }
    for key, text in expected.items():
        assert describe_agent(key) == text, key
    assert describe_agent("zzz") == "not an agent name of rdr_advice.agent_names"
    from types import SimpleNamespace    # an experiment's variants label their keys

    variants = {"pi-r@linear": SimpleNamespace(base="pi-r", label="psi -0.05 per episode")}
    assert describe_agent("pi-r@linear", variants) == (
        f"{expected['pi-r@constant'].split(', with the PPR')[0]}; psi -0.05 per episode")
    write_outputs(experiment("mountain-car"), _records(("uql", "pi-r-noppr", "rule-half")),
                  tmp_path, runs=4, episodes=20, seed=0, plots=False)
    report = (tmp_path / "report.md").read_text()
    assert f"- `rule-half`: {expected['rule-half']}" in report
    assert f"- `pi-r-noppr`: {expected['pi-r-noppr']}" in report
    assert "`i` informative" in report


def test_the_report_opens_with_the_claims_and_cites_no_missing_file(tmp_path):
    from rdr_advice.experiments import experiment, write_outputs

    write_outputs(experiment("mountain-car"), _records(), tmp_path, runs=4, episodes=20,
                  seed=0, plots=False)
    report = (tmp_path / "report.md").read_text()
    assert report.index("## Claims") < report.index("## Configuration") < report.index(
        "## Every agent")
    assert "These verdicts hold at this scale: 4 runs x 20 episodes per agent (seed 0)" in report
    assert "| claim | paper | ours | verdict |" in report
    assert "| pi-r | 4 | " in report and "] | " in report          # "mean [lo, hi]" cells
    assert "paper-facts" not in report and "shared/" not in report


def test_plots_draw_95_percent_bands_and_name_the_runs(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from rdr_advice.experiments import experiment, write_outputs

    bands, captions = [], []
    fill, suptitle, title = Axes.fill_between, Figure.suptitle, Axes.set_title
    monkeypatch.setattr(Axes, "fill_between",
                        lambda self, *a, **k: bands.append(a) or fill(self, *a, **k))
    monkeypatch.setattr(Figure, "suptitle",
                        lambda self, t, **k: captions.append(t) or suptitle(self, t, **k))
    monkeypatch.setattr(Axes, "set_title",
                        lambda self, t, *a, **k: captions.append(t) or title(self, t, *a, **k))
    write_outputs(experiment("mountain-car"), _records(episodes=120), tmp_path, runs=4,
                  episodes=120, seed=0)
    # two figures x three panels holding pi-r (UQL + PI-R in each: informative persistent,
    # PPR or not, the text's decay or constant psi), as wide as the smoothed curve
    assert len(bands) == 12 and all(len(x) == 120 - 2 + 1 for x, lo, hi in bands)
    assert all((lo <= hi).all() and (lo < hi).any() for x, lo, hi in bands)
    captions = [" ".join(c.split()) for c in captions]  # captions wrap to the figure's width
    figure_captions = [c for c in captions if "steps per episode" in c or "reward per" in c
                       or "interactions" in c]
    # steps, reward, interactions and interactions against success (mountain car's episodes
    # end early only at the goal)
    assert len(figure_captions) == 4 and all("4 runs" in c for c in figure_captions)
    assert all("95% t interval" in c for c in figure_captions)
    for png in ("steps_per_episode.png", "reward_per_episode.png", "interactions.png",
                "success.png"):
        assert (tmp_path / png).read_bytes().startswith(b"\x89PNG")


def test_runs_of_different_lengths_are_a_clear_error():
    from rdr_advice.errors import ConfigError
    from rdr_advice.experiments import experiment, summarise
    from rdr_advice.experiments.records import RunRecord

    records = {"uql": [RunRecord.from_arrays("uql", 0, 0, [1, 2], [-1.0, -2.0], [0, 0]),
                       RunRecord.from_arrays("uql", 1, 1, [1], [-1.0], [0])]}
    with pytest.raises(ConfigError, match="different numbers of episodes"):
        summarise(experiment("mountain-car"), records, runs=2, episodes=2, seed=0)


def test_success_rate_is_the_share_of_episodes_that_end_before_the_limit(tmp_path):
    from rdr_advice.experiments import experiment, summarise
    from rdr_advice.experiments.records import RunRecord

    # 10 episodes; run 0 succeeds in 2 of them (the last one among them), run 1 in 6
    steps = {0: [300] * 8 + [120, 250], 1: [300, 300, 299, 10, 300, 300, 80, 90, 100, 110]}
    records = {"bpa-r": [RunRecord.from_arrays("bpa-r", r, 0, s, [0.0] * 10, [1] * 10)
                         for r, s in steps.items()]}
    agent = summarise(experiment("robot"), records, runs=2, episodes=10, seed=0)["agents"]["bpa-r"]
    assert agent["success_rate"]["mean"] == pytest.approx(0.4)
    assert agent["final_success_rate"]["mean"] == pytest.approx(1.0)  # the last episode: both
    assert agent["success_per_episode"][:4] == [0.0, 0.0, 0.5, 0.5]
    # a t interval over the runs' shares 0.2 and 0.6: 0.4 +- 12.706 * 0.2
    lo, hi = agent["success_rate"]["ci95"]
    assert lo == pytest.approx(0.4 - 12.7062 * 0.2, abs=1e-3) and hi == pytest.approx(0.4 + 12.7062 * 0.2, abs=1e-3)
    car = summarise(experiment("self-driving-car"), {"uql": records["bpa-r"]}, runs=2,
                    episodes=10, seed=0)["agents"]["uql"]
    assert "success_rate" not in car  # crashes end the car's episodes early: no success limit


# -- the experiment folder: one process, one experiment, outputs of this run only (issue 14) --
def _experiment(out, *args, agents="uql", runs="2", episodes="1"):
    """``rdr-advice experiment mountain-car`` into ``out`` in a process of its own."""
    return subprocess.run([CLI, "experiment", "mountain-car", "--runs", runs, "--episodes",
                           episodes, "--agents", agents, "--no-progress", "--out", str(out),
                           *args], capture_output=True, text=True)


def _refused(result, message):
    """``result`` exited 2 with ``message`` on stderr and no traceback."""
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_a_second_experiment_into_a_busy_folder_is_refused_while_the_first_holds_it(tmp_path):
    import fcntl

    out = tmp_path / "busy"
    first = subprocess.Popen([CLI, "experiment", "mountain-car", "--runs", "2", "--episodes",
                              "500", "--agents", "uql", "--seed", "1", "--no-plots",
                              "--no-progress", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        lock = out / ".lock"
        while time.time() < deadline and first.poll() is None:
            if lock.exists() and lock.read_text().strip() == str(first.pid):
                break
            time.sleep(0.05)
        second = _experiment(out, "--seed", "1", "--no-plots")
        assert first.poll() is None, "the first experiment ended before the second started"
        _refused(second, f"{out}: error: the experiment folder is in use by process {first.pid}")
    finally:
        first.kill()
        first.wait()
    assert not (out / "uql.csv").exists()       # the refused process wrote nothing
    with lock.open("r+") as handle:              # a killed holder leaves the folder free
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_a_folder_locked_by_another_process_is_refused_naming_it(tmp_path):
    import fcntl

    out = tmp_path / "held"
    out.mkdir()
    with (out / ".lock").open("w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        _refused(_experiment(out, "--no-plots"),
                 f"{out}: error: the experiment folder is in use by process {os.getpid()}")
    assert _experiment(out, "--no-plots").returncode == 0   # released: it runs


def test_resuming_with_fewer_agents_removes_the_others_csvs_and_keeps_their_runs(tmp_path):
    out = tmp_path / "subset"
    assert _experiment(out, agents="uql,pi-r").returncode == 0
    assert (out / "pi-r.csv").exists() and (out / "steps_per_episode.png").exists()
    result = _experiment(out, "--no-plots", agents="uql")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.glob("*.csv")) == ["uql.csv"]
    assert not list(out.glob("*.png"))                       # plots of the earlier run gone
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["agents"]) == ["uql"]
    report = (out / "report.md").read_text()
    assert "PI-R" not in report and "No plots were drawn (`--no-plots`)." in report
    assert len(list((out / "runs" / "pi-r").glob("run-*.json"))) == 2  # kept for a later run
    first = (out / "runs" / "pi-r" / "run-0000.json").read_bytes()
    assert _experiment(out, agents="uql,pi-r").returncode == 0
    assert (out / "runs" / "pi-r" / "run-0000.json").read_bytes() == first  # not trained again
    assert sorted(p.name for p in out.glob("*.csv")) == ["pi-r.csv", "uql.csv"]


def test_a_run_file_holding_another_run_is_refused_with_its_path(tmp_path):
    out = tmp_path / "copied"
    assert _experiment(out, "--no-plots").returncode == 0
    runs = out / "runs" / "uql"
    (runs / "run-0001.json").write_bytes((runs / "run-0000.json").read_bytes())
    _refused(_experiment(out, "--no-plots"),
             f"{runs / 'run-0001.json'}: error: holds run 0 where its place promises 1")


@pytest.mark.parametrize("text", ["[1, 2]", "\"uql\"", "{broken", "\xff"])
def test_a_manifest_that_is_not_a_json_object_is_refused_with_its_path(tmp_path, text):
    out = tmp_path / "manifest"
    out.mkdir()
    (out / "experiment.json").write_bytes(text.encode("latin-1"))
    _refused(_experiment(out, "--no-plots"),
             f"{out / 'experiment.json'}: error: damaged manifest (not a JSON object)")


def test_a_plot_not_drawn_this_time_is_removed_and_not_cited(tmp_path):
    from rdr_advice.experiments import experiment, write_outputs

    exp = experiment("mountain-car")
    reuses = _records(reuses=lambda steps, r: steps // 2)
    write_outputs(exp, reuses, tmp_path, runs=4, episodes=20, seed=0)
    assert (tmp_path / "reuse.png").exists()
    (tmp_path / "notes.csv").write_text("mine\n")
    write_outputs(exp, _records(keys=("uql",)), tmp_path, runs=4, episodes=20, seed=0)
    assert not (tmp_path / "reuse.png").exists() and not (tmp_path / "pi-r.csv").exists()
    assert (tmp_path / "notes.csv").read_text() == "mine\n"   # not an agent's: left alone
    assert "reuse.png" not in (tmp_path / "report.md").read_text()


def test_the_car_report_splits_the_episodes_that_reach_the_step_limit(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment, summarise
    from rdr_advice.experiments.outputs import write_outputs
    from rdr_advice.experiments.records import RunRecord

    # run 0: one 3,000-step episode (reward 3,000) among crashes of 10 steps (reward 5);
    # run 1: crashes only; run 2: every episode at the limit
    runs = [([3000, 10, 10, 10], [3000.0, 5.0, 5.0, 5.0]), ([20, 20, 20, 20], [8.0] * 4),
            ([3000] * 4, [3000.0] * 4)]
    records = {key: [RunRecord.from_arrays(key, r, r, np.array(steps), np.array(reward),
                                           np.zeros(4, dtype=int))
                     for r, (steps, reward) in enumerate(runs)] for key in ("uql", "rule-avoid")}
    summary = summarise(experiment("self-driving-car"), records, runs=3, episodes=4, seed=0)
    agent = summary["agents"]["uql"]
    assert agent["limit_episodes"]["mean"] == pytest.approx((1 + 0 + 4) / 3)
    assert agent["runs_reaching_limit"] == 2 and agent["ended_runs"] == 2
    assert agent["ended_reward"]["mean"] == pytest.approx((5.0 + 8.0) / 2)   # run 2 left out
    assert agent["ended_steps"]["mean"] == pytest.approx((10 + 20) / 2)
    assert "limit_episodes" not in summarise(experiment("mountain-car"),
                                             {"uql": records["uql"]}, runs=3, episodes=4,
                                             seed=0)["agents"]["uql"]
    write_outputs(experiment("self-driving-car"), records, tmp_path, runs=3, episodes=4, seed=0,
                  plots=False)
    report = (tmp_path / "report.md").read_text()
    assert "## Episodes that reach the 3,000-step limit" in report
    assert "| uql | 1.7 [" in report and "| 2 of 3 | 6.5 [" in report


def test_the_car_summary_works_when_every_episode_reaches_the_limit(tmp_path):
    """Under the paper's collision reset only the limit ends an episode: the split has no
    episode that ended before it, and the summary, claims and report still work."""
    import numpy as np

    from rdr_advice.experiments import experiment, summarise
    from rdr_advice.experiments.outputs import write_outputs
    from rdr_advice.experiments.records import RunRecord

    def runs(key, level):
        return [RunRecord.from_arrays(key, r, r, np.full(5, 3000), np.full(5, level + r),
                                      np.zeros(5, dtype=int)) for r in range(3)]

    records = {"uql": runs("uql", 1800.0), "state-avoid": runs("state-avoid", 2500.0),
               "rule-avoid": runs("rule-avoid", 2400.0)}
    summary = summarise(experiment("self-driving-car"), records, runs=3, episodes=5, seed=0)
    agent = summary["agents"]["uql"]
    assert agent["ended_runs"] == 0 and "ended_reward" not in agent
    assert agent["limit_episodes"]["mean"] == 5 and agent["peak_mean_steps"] == 3000
    verdicts = {c["claim"]: c["verdict"] for c in summary["claims"]}
    assert verdicts["state-avoid collects more reward per episode than UQL over the run"] == \
        "reproduced"
    # every episode lasts 3,000 steps: the steps half and the limit sentence cannot hold
    assert verdicts["state-avoid and rule-avoid each drive more steps per episode than UQL "
                    "over the run"] == "not reproduced"
    limit = [c for c in summary["claims"] if "3,000-step limit" in c["claim"]]
    assert limit[0]["verdict"] == "not reproduced" and "contradicts" in limit[0]["paper"]
    write_outputs(experiment("self-driving-car"), records, tmp_path, runs=3, episodes=5, seed=0,
                  plots=False)
    report = (tmp_path / "report.md").read_text()
    assert "Every episode of every agent ran to the 3,000-step limit" in report


def test_the_mountain_car_report_gives_each_verdict_under_the_text_and_constant_psi(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment, summarise
    from rdr_advice.experiments.outputs import write_outputs
    from rdr_advice.experiments.records import RunRecord

    def runs(key, level):
        return [RunRecord.from_arrays(key, r, r, np.full(20, level + r), -np.full(20, level + r),
                                      np.zeros(20, dtype=int)) for r in range(3)]

    records = {"uql": runs("uql", 275), "pi-r": runs("pi-r", 276),
               "pi-r@constant": runs("pi-r@constant", 214), "pi-r-noppr": runs("pi-r-noppr", 180)}
    exp = experiment("mountain-car")
    summary = summarise(exp, records, runs=3, episodes=20, seed=0, setup={"name": "paper"})
    constant = summary["sensitivity"]["constant"]
    assert "sensitivity reading" in constant["label"]
    ours = {c["claim"]: c["verdict"] for c in summary["claims"]}
    theirs = {c["claim"]: c["verdict"] for c in constant["claims"]}
    claim = "PI-R (with PPR) ends with fewer steps than UQL"
    assert ours[claim] == "not reproduced" and theirs[claim] == "reproduced"
    # the configuration's own verdicts never count the readings' agents (pi-* matches both)
    bound = next(c for c in summary["claims"] if c["claim"].startswith("every persistent"))
    assert "@constant" not in bound["ours"] and "pi-r 0" in bound["ours"]
    write_outputs(exp, records, tmp_path, runs=3, episodes=20, seed=0, plots=False,
                  setup={"name": "paper"})
    report = (tmp_path / "report.md").read_text()
    assert "| ours: paper | verdict: paper | ours: constant | verdict: constant |" in report
    row = next(line for line in report.splitlines() if line.startswith(f"| {claim} |"))
    assert row.count("**not reproduced**") == 1 and row.count("**reproduced**") == 1
    assert "**What this scale decides:**" in report


def test_the_robot_report_gives_interactions_as_figures_not_as_a_claim(tmp_path):
    import numpy as np

    from rdr_advice.experiments import experiment
    from rdr_advice.experiments.outputs import write_outputs
    from rdr_advice.experiments.records import RunRecord

    records = {key: [RunRecord.from_arrays(key, r, r, np.full(10, 200), np.full(10, level),
                                           np.full(10, inter)) for r in range(2)]
               for key, level, inter in (("dqn", 10.0, 0), ("npi-r", 50.0, 30),
                                         ("bpa-r", 60.0, 28))}
    write_outputs(experiment("robot"), records, tmp_path, runs=2, episodes=10, seed=0,
                  plots=False)
    report = (tmp_path / "report.md").read_text()
    claims = report.split("## Claims")[1].split("## Configuration")[0]
    assert "interactions" not in claims.lower().replace("interactions are means", "")
    section = report.split("## Interactions (figures, not a claim)")[1].split("##")[0]
    assert "while maintaining the number of interactions" in section
    assert "| npi-r | 300.0 [300.0, 300.0] |" in section and "| bpa-r | 280.0 [280.0, 280.0] |" in section
