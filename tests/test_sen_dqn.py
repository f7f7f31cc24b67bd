"""The [SEN] code's own DQN as options of ours (``agents.dqn.SEN_DQN``) and the robot set-up
``sen-dqn`` that runs it: the options are validated, the network ends in a softmax, the loss
fits every output as Keras fits a target vector, learning is one fit per episode in
mini-batches of 32, the same seed gives the same run, and the experiment runs from the command
line. Tiny budgets throughout."""

from __future__ import annotations

import math
import re
from dataclasses import fields, replace

import gymnasium
import numpy as np
import pytest
import torch

import envs  # noqa: F401  (registers the environments)
from agents.dqn import (PAPER_ROBOT, ROBOT_SETUPS, SEN_DQN, SEN_ROBOT, DQNAgent, DQNConfig,
                        build_robot_agent, run_robot)
from agents.factory import ClusterConfig
from agents.networks import build_q_network, frames_to_tensor
from rdr_advice.errors import ConfigError
from rdr_advice.experiments import experiment

ROOM = "rdr_advice/DomesticRobot-v0"
#: the sen-dqn set-up with short episodes and a small trainer sample for the clusters
TINY = replace(SEN_ROBOT, dqn=replace(SEN_DQN, max_episode_steps=80),
               clusters=ClusterConfig(n_clusters=2, n_init=2, trainer_steps=60))


def _frames(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)


def _step_marks(agent: DQNAgent) -> list[int]:
    """The agent's step count at each of its optimiser's steps, from now on."""
    marks: list[int] = []
    agent.optimizer.register_step_post_hook(lambda *_: marks.append(agent.steps))
    return marks


# -- the options ---------------------------------------------------------------------------
@pytest.mark.parametrize("field, value, message", [
    ("output_activation", "sigmoid", "DQN output_activation must be one of linear, softmax, "
                                     "got 'sigmoid'"),
    ("output_activation", "sofmax", "did you mean 'softmax'?"),
    ("weight_init", "he", "DQN weight_init must be one of torch, glorot, got 'he'"),
    ("optimizer", "sgd", "DQN optimizer must be one of adam, nadam, got 'sgd'"),
    ("optimizer", "nadma", "did you mean 'nadam'?"),
    ("optimizer_eps", 0.0, "DQN optimizer_eps must be a positive number, got 0.0"),
    ("optimizer_eps", "1e-7", "DQN optimizer_eps must be a positive number, got '1e-7'"),
    ("fit_schedule", "per-step", "DQN fit_schedule must be one of steps, per-episode, got "
                                 "'per-step'"),
    ("fit_targets", "all", "DQN fit_targets must be one of action, all-outputs, got 'all'"),
], ids=lambda v: str(v))
def test_bad_sen_dqn_options_are_refused_with_their_name(field, value, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        DQNConfig(**{field: value})


def test_the_sen_dqn_set_up_is_the_paper_set_up_with_the_sen_codes_dqn():
    assert ROBOT_SETUPS["sen-dqn"] is SEN_ROBOT
    for f in fields(PAPER_ROBOT):
        if f.name != "dqn":
            assert getattr(SEN_ROBOT, f.name) == getattr(PAPER_ROBOT, f.name), f.name
    dqn = SEN_ROBOT.dqn
    assert (dqn.network, dqn.activation, dqn.output_activation, dqn.weight_init) == (
        "sen", "linear", "softmax", "glorot")
    assert (dqn.loss, dqn.fit_targets, dqn.reward_scale, dqn.max_grad_norm) == (
        "mse", "all-outputs", 1.0, None)
    assert (dqn.optimizer, dqn.learning_rate, dqn.optimizer_eps) == ("nadam", 0.01, 1e-7)
    assert (dqn.fit_schedule, dqn.batch_size, dqn.buffer_size, dqn.gamma) == (
        "per-episode", 32, 50_000, 0.99)
    assert (dqn.epsilon_schedule, dqn.epsilon_start, dqn.epsilon_decay, dqn.epsilon_end) == (
        "episode-multiplicative", 1.0, 0.99, 0.01)
    # our DQN's defaults are untouched
    assert (DQNConfig().optimizer, DQNConfig().fit_schedule, DQNConfig().output_activation) == (
        "adam", "steps", "linear")


def test_the_robot_experiment_names_a_sen_dqn_configuration_with_its_sources():
    setup = experiment("robot").setup("sen-dqn")
    paper = experiment("robot").setup("paper")
    assert setup.learner == {"robot": "sen-dqn"} and setup.env == paper.env
    assert setup.ppr == paper.ppr and setup.greedy_every == paper.greedy_every
    assert list(setup.sources) == list(paper.sources)
    assert setup.sources["dqn"].startswith("[SEN] code (Supervisor.py")
    assert {k: v for k, v in setup.sources.items() if k != "dqn"} == {
        k: v for k, v in paper.sources.items() if k != "dqn"}


# -- the network and the loss --------------------------------------------------------------
def test_the_sen_dqns_outputs_are_a_softmax_distribution_over_the_actions():
    agent = build_robot_agent("dqn", seed=0, config=TINY)
    try:
        values = agent.q_values(_frames(5))
    finally:
        agent.close()
    assert values.shape == (5, 3)
    assert np.all((values > 0) & (values < 1))
    np.testing.assert_allclose(values.sum(axis=1), 1.0, rtol=1e-6)
    assert isinstance(agent.optimizer, torch.optim.NAdam)
    group = agent.optimizer.param_groups[0]
    assert (group["lr"], group["eps"]) == (0.01, 1e-7)


def test_glorot_initialisation_zeroes_the_biases_and_keeps_the_layers_and_their_names():
    net = build_q_network("sen", 3, "linear", init="glorot")
    layers = [m for m in net.modules() if isinstance(m, (torch.nn.Conv2d, torch.nn.Linear))]
    assert len(layers) == 5 and all(torch.count_nonzero(m.bias) == 0 for m in layers)
    first = layers[0].weight
    bound = math.sqrt(6.0 / (3 * 64 + 4 * 64))  # fan in 3 x 8 x 8, fan out 4 x 8 x 8
    assert float(first.detach().abs().max()) <= bound
    plain = build_q_network("sen", 3)
    assert not any(isinstance(m, torch.nn.Softmax) for m in plain.modules())
    assert net.state_dict().keys() == plain.state_dict().keys()
    with pytest.raises(ConfigError, match=re.escape("output must be one of linear, softmax")):
        build_q_network("sen", 3, output="tanh")


def test_fitting_every_output_is_the_action_loss_over_the_number_of_actions_at_first():
    """Keras' squared error over a target vector whose other entries are the network's own
    outputs: at the fit's first step only the taken action's entry differs."""
    env = gymnasium.make(ROOM, max_episode_steps=20)
    losses = {}
    for targets in ("action", "all-outputs"):
        agent = DQNAgent(env, seed=3, config=replace(SEN_DQN, fit_targets=targets))
        batch = (frames_to_tensor(_frames(8), agent.device), torch.tensor([0, 1, 2, 0, 1, 2, 0, 1]),
                 torch.linspace(-100, 1000, 8), torch.zeros(8),
                 frames_to_tensor(_frames(8, 1), agent.device))
        losses[targets] = float(agent.learn(*batch))
    env.close()
    assert losses["all-outputs"] == pytest.approx(losses["action"] / 3, rel=1e-5)


# -- one fit per episode -------------------------------------------------------------------
def test_in_the_room_each_episode_ends_with_one_fit_of_its_steps_in_batches_of_32():
    """Every step of the room is a decision, so each episode's fit takes exactly its steps:
    40 transitions, two gradient steps (32 + 8), all after the episode's last step."""
    env = gymnasium.make(ROOM, max_episode_steps=40)
    agent = DQNAgent(env, seed=1, config=SEN_DQN)
    marks = _step_marks(agent)
    result = agent.train(3)
    agent.close()
    assert result.steps[0].tolist() == [40, 40, 40]
    assert result.info["fits"] == 3 and result.info["updates"] == 6
    assert marks == [40, 40, 80, 80, 120, 120]


def test_a_tiny_sen_dqn_run_fits_once_per_episode_on_the_replay():
    """In the arena an episode's fit samples as many transitions as it had world steps, or
    the whole replay while it holds fewer (the [SEN] code's updatePolicy(self.step))."""
    agent = build_robot_agent("bpa-r", seed=2, config=TINY)
    marks = _step_marks(agent)
    before = [p.detach().clone() for p in agent.online.parameters()]
    result = agent.train(4)
    agent.close()
    assert result.info["fits"] == 4 and result.interactions[0].sum() > 0
    ends = sorted(set(marks))  # the agent steps after each episode: the replay's transitions
    assert len(ends) == 4 and ends[-1] == result.info["agent_steps"]
    expected = [math.ceil(min(world, stored) / 32)
                for world, stored in zip(result.steps[0].tolist(), ends)]
    assert [marks.count(end) for end in ends] == expected
    assert result.info["updates"] == sum(expected)
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.online.parameters()))


def test_the_same_seed_gives_the_same_sen_dqn_run_and_another_seed_another():
    def run(seed):
        result = run_robot("bpa-r", seed=seed, run=0, episodes=2, config=TINY)
        return (result.steps.tolist(), result.rewards.tolist(), result.interactions.tolist(),
                result.info["updates"])
    assert run(5) == run(5)
    assert run(5) != run(6)


# -- the command line ----------------------------------------------------------------------
def test_the_robot_experiment_runs_the_sen_dqn_configuration_from_the_command_line(
        tmp_path, capsys):
    from rdr_advice.cli import main

    out = tmp_path / "sen"
    code = main(["experiment", "robot", "--config", "sen-dqn", "--runs", "1", "--episodes",
                 "2", "--out", str(out)])
    assert code == 0
    assert "robot (sen-dqn configuration)" in capsys.readouterr().out
    report = (out / "report.md").read_text()
    assert "| name | sen-dqn |" in report
    assert "| learner.robot | sen-dqn |" in report
    assert "| sources.dqn | [SEN] code (Supervisor.py" in report
