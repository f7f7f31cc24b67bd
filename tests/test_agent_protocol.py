"""agents.protocol.Agent: the learners' one interface (train, close, a typed result)."""

from agents.dqn import build_robot_agent
from agents.factory import build_tabular_agent
from agents.protocol import Agent, TrainingResult
from rdr_advice.agent_names import resolve_agent
from tests.test_dqn import TINY_ROBOT


def test_the_tabular_agent_trains_to_a_typed_result_and_closes_its_environments():
    agent = build_tabular_agent("rdr_advice/MountainCar-v0", resolve_agent("pi-o"), seed=0,
                                runs=2)
    assert isinstance(agent, Agent)
    closed = []
    inner = agent.env.close
    agent.env.close = lambda: (closed.append(True), inner())
    result = agent.train(1)
    assert isinstance(result, TrainingResult) and result.steps.shape == (2, 1)
    agent.close()
    assert closed == [True]


def test_the_robot_dqn_is_an_agent_too():
    agent = build_robot_agent("dqn", seed=0, config=TINY_ROBOT)
    try:
        assert isinstance(agent, Agent)
        assert isinstance(agent.train(1), TrainingResult)
    finally:
        agent.close()


def test_an_object_without_close_is_not_an_agent():
    class Learner:
        def train(self, episodes, *, progress=False, greedy_every=None):
            return None

    assert not isinstance(Learner(), Agent)
