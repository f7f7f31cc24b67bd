"""What a pause shows (issue 15): the episodes since the last pause and the trend, the greedy
policy's Q-values, frames of every world, the `frame` command and collision strips."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rdr_advice.errors import ConfigError
from rdr_advice.frames import motion_box, strip, thumbnail
from rdr_advice.session import Session
from rdr_advice.session.feedback import TrainingFeedback, sparkline
from rdr_advice.users import SOURCE_POLICY, SOURCE_REUSE, EpisodeEnd
from rdr_advice.users.human import EarlyEpisodeEnd, HumanUser, PauseConfig

# the valley, the scripted REPL, queries and the human user of the REPL's tests
from tests.test_repl import VALLEY, ScriptedRepl, human, query, rules_file, schema  # noqa: F401


def pauses_of(user, repl, steps):
    """Run ``(query, episode_end)`` pairs through the user; the indices where it paused."""
    paused = []
    for k, (q, end) in enumerate(steps):
        before = len(repl.banners)
        user.advise(q)
        if len(repl.banners) > before:
            paused.append(k)
        if end is not None:
            user.episodes_ended(EpisodeEnd(np.array([0]), np.array([end[0]]),
                                           np.array([end[1]]), np.array([end[2]])))
    return paused


# -- the summary of the episodes since the last pause --------------------------------------
def test_feedback_sums_up_the_episodes_since_the_last_pause_and_their_rules():
    feedback = TrainingFeedback()
    for step in range(4):
        feedback.step(0, followed=step % 2 == 0, rule="swing" if step < 3 else None)
    feedback.interaction()
    feedback.end(0, 4, -4.0)
    for step in range(2):
        feedback.step(1, followed=True, rule="climb")
    feedback.end(1, 2, -2.0)
    feedback.step(2, followed=False, rule="climb")
    text = feedback.report()
    assert text.splitlines()[0] == ("since the last pause: 2 episodes ended, 3.0 steps, reward "
                                    "-3.0 on average; 1 interaction; 67% of the steps followed "
                                    "stored advice")
    assert "  rules fired: swing 3, climb 2, no rule 1" in text
    assert re.search(r"\n +0 +4 +-4\.0 +1 +50%  swing 3, no rule 1\n", text)
    assert "episode 2 so far: 1 step, 0 interactions, 0% followed stored advice" in text
    assert "trend: steps by episode █▁ (episodes 0-1: 4 .. 2)" in text
    assert feedback.report() is None  # nothing new since
    feedback.step(2, followed=True, rule="climb")
    assert feedback.report().startswith("no episode ended since the last pause\nepisode 2 so "
                                        "far: 2 steps")


def test_the_trend_compares_the_last_ten_episodes_with_the_ten_before():
    feedback = TrainingFeedback()
    for episode in range(20):
        steps = 200 if episode < 10 else 100
        feedback.step(episode, followed=False, rule=None)
        feedback.end(episode, steps, -float(steps))
    text = feedback.report()
    assert ("mean steps of the last 10 episodes 100.0 against 200.0 of the 10 before, -50%"
            in text)
    assert "(the last 5)" in text
    assert sparkline([1, 2, 3]) == "▁▅█" and sparkline([5, 5]) == "▅▅"


def test_an_episode_the_agent_did_not_report_ends_when_the_next_begins():
    feedback = TrainingFeedback()
    feedback.step(0, followed=False, rule=None)
    feedback.step(1, followed=False, rule=None)
    (episode,) = feedback.episodes
    assert (episode.episode, episode.steps, episode.reward) == (0, 1, None)
    assert "1 step;" in feedback.report()


def test_a_pause_shows_the_episodes_since_the_last_one_reported_by_the_agent(rules_file,
                                                                           schema):
    user, repl = human(rules_file, [], pauses=PauseConfig(first_uncovered=False,
                                                          every_episodes=2))
    steps = []
    for episode in range(3):
        for step in range(3):
            end = (episode, 3, -3.0) if step == 2 else None
            steps.append((query(schema, -0.8, 0.0, episode=episode, step=step,
                                source=SOURCE_REUSE if step else SOURCE_POLICY), end))
    assert pauses_of(user, repl, steps) == [0, 6]
    assert repl.banners[0].startswith("state (episode 0, step 0); paused: before the first "
                                      "step")
    banner = repl.banners[1]
    assert banner.startswith("since the last pause: 2 episodes ended, 3.0 steps, reward -3.0 "
                             "on average; 0 interactions; 67% of the steps followed stored "
                             "advice\n  rules fired: left_slope 6\n")
    assert "\nstate (episode 2, step 0); paused: start of episode 2" in banner


# -- issue 15: the pause before step 0 took episode 0's first-uncovered pause ---------------
def test_a_rule_at_the_start_pause_leaves_episode_0_its_first_uncovered_pause(rules_file,
                                                                              schema):
    user, repl = human(rules_file, [["rule still: if velocity <= 0 then push_left",
                                     "continue"]])
    steps = [(query(schema, -0.4, 0.0, step=0), None), (query(schema, -0.4, 0.01, step=1), None),
             (query(schema, -0.4, 0.02, step=2), None)]
    assert pauses_of(user, repl, steps) == [0, 1]
    assert "paused: before the first step; no rule covers this state" in repl.banners[0]
    assert "paused: first state of the episode that no rule covers" in repl.banners[1]


def test_a_start_pause_left_uncovered_is_the_episodes_uncovered_pause(rules_file, schema):
    user, repl = human(rules_file, [])
    steps = [(query(schema, -0.4, 0.0, step=0), None), (query(schema, -0.4, 0.01, step=1), None)]
    assert pauses_of(user, repl, steps) == [0]


# -- how the greedy policy chose -----------------------------------------------------------
@pytest.mark.parametrize("q, expected", [
    ([0.0, 0.0, 0.0], "untrained here: every Q-value is 0, so the action is a random tie-break"),
    ([-1.5, -0.25, -3.0], "greedy policy, its best Q-value -0.25 (push_left -1.5, push_right -3)"),
    ([-1.0, 0.0, 0.0], "greedy policy: 2 actions tie at the best Q-value 0, one picked at random "
                       "(push_left -1, push_right 0)"),
    (None, "greedy policy, its best Q-value"),
], ids=["all-zero", "best", "tie", "unknown"])
def test_the_greedy_policy_is_explained_by_its_q_values(rules_file, schema, q, expected):
    user, repl = human(rules_file, [], q_values=lambda query: None if q is None else np.array(q))
    user.advise(query(schema, -0.4, 0.0, intended=1))
    assert f"agent intends: do_nothing ({expected})\n" in repl.banners[0]


# -- frames ---------------------------------------------------------------------------------
def frame_of(value: int, width: int = 8):
    image = np.zeros((6, width, 3), dtype=np.uint8)
    image[2, value % width] = 255  # a "car" that moves one pixel a step
    return image


def read_png_size(path):
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_the_frame_command_writes_the_paused_state_and_a_cornerstone_drawn_from_its_features(
        rules_file, schema, tmp_path):
    drawn = []

    def case_frame(case):
        drawn.append(dict(case))
        return frame_of(1)

    proposed = tmp_path / "proposed.rdr"
    proposed.write_text(VALLEY.replace("left_slope", "other").replace(
        "position < -0.53 then push_right", "velocity > 0.005 then push_left").replace(
        "velocity: 0.01", "velocity: 0.02"))
    user, repl = human(rules_file, [["frame", f"propose {proposed}", "frame", "reject all",
                                     "frame", "continue"]],
                       frame=lambda q: frame_of(3), frames_dir=tmp_path / "frames",
                       pause_frames=False, case_frame=case_frame)
    user.advise(query(schema, -0.4, 0.0, episode=2, step=7))
    first, _, cornerstone, _, again = repl.printed[:5]
    assert first == f"frame: {tmp_path / 'frames' / 'episode0002-step00007.png'}"
    assert "frame: " not in repl.banners[0]  # no frames at pauses unless asked for
    assert re.fullmatch(r"frame: .*/frames/state-[0-9a-f]{10}\.png", cornerstone)
    assert drawn == [{"position": -0.7, "velocity": 0.02, "touch": False}]
    assert again == first  # the paused state again after the review
    assert read_png_size(tmp_path / "frames" / "episode0002-step00007.png") == (8, 6)


def test_the_frame_command_says_why_a_state_cannot_be_drawn(rules_file, schema):
    session = Session.open(rules_file)
    session.set_case({"position": -0.4, "velocity": 0.0, "touch": False})
    reply = session.execute("frame")
    assert reply.error and reply.text.endswith(
        "error: no environment to draw the state in (start with --env ID, or train "
        "--interactive)")

    def cannot(case):
        raise ConfigError("the car's features do not say where it is")

    session.frame_writer = cannot
    reply = session.execute("frame")
    assert reply.error and reply.text.endswith("error: the car's features do not say where it is")
    assert "frame" in session.execute("help").text


def test_a_collision_pause_shows_a_strip_of_the_frames_before_it(rules_file, schema, tmp_path):
    user, repl = human(rules_file, [], frame=lambda q: frame_of(int(q.step[0])),
                       frames_dir=tmp_path, strip_length=3,
                       pauses=PauseConfig(start=False, first_uncovered=False, on_collision=True))
    steps = [(query(schema, -0.4, 0.0, step=k, touch=k == 4), None) for k in range(6)]
    assert pauses_of(user, repl, steps) == [4]
    banner = repl.banners[0]
    assert "paused: collision" in banner
    path = tmp_path / "episode0000-step00004-collision.png"
    assert f"collision: the last frames before it, left to right: {path}" in banner
    assert read_png_size(path) == (3 * 8 + 2 * 4, 6)  # 3 tiles, cut to what moved, gaps of 4


def test_a_collision_that_ended_the_episode_shows_that_episodes_last_frames(rules_file, schema,
                                                                            tmp_path):
    shown = []

    def frame(q):
        shown.append(None if q is None else int(q.step[0]))
        return frame_of(7 if q is None else int(q.step[0]))  # the final state at the end

    user, repl = human(rules_file, [], frame=frame, frames_dir=tmp_path, strip_length=4,
                       collision=EarlyEpisodeEnd(100),
                       pauses=PauseConfig(start=False, first_uncovered=False, on_collision=True))
    steps = [(query(schema, -0.4, 0.0, episode=0, step=k), (0, 3, -100.0) if k == 2 else None)
             for k in range(3)] + [(query(schema, -0.4, 0.0, episode=1, step=0), None)]
    assert pauses_of(user, repl, steps) == [3]
    assert "paused: collision (episode 0 ended before its step limit)" in repl.banners[0]
    assert shown == [0, 1, 2, None, 0, 0]  # every step, the end, then the pause's frame
    width, _ = read_png_size(tmp_path / "episode0001-step00000-collision.png")
    assert width == 4 * 8 + 3 * 4  # steps 0, 1, 2 and the final state


def test_without_frames_nothing_is_drawn_on_the_steps(rules_file, schema):
    calls = []
    user, repl = human(rules_file, [], frame=lambda q: calls.append(q) or frame_of(0),
                       pause_frames=False,
                       pauses=PauseConfig(start=False, first_uncovered=False, on_collision=True))
    pauses_of(user, repl, [(query(schema, -0.4, 0.0, step=k, touch=k == 2), None)
                           for k in range(4)])
    assert calls == [] and len(repl.banners) == 1


def test_strips_cut_every_frame_to_what_moved():
    frames = [frame_of(k, width=200) for k in (50, 60)]
    assert motion_box(frames, margin=2, least=10) == (0, 6, 48, 63)
    assert motion_box([frames[0], frames[0]]) is None
    assert strip(frames, crop=False).shape == (6, 404, 3)
    assert thumbnail(np.zeros((10, 700, 3), dtype=np.uint8), 320).shape == (4, 234, 3)


# -- the agents tell their users where episodes end -------------------------------------------
def test_the_tabular_agent_reports_every_episode_end_with_its_steps_and_reward(rules_file):
    from dataclasses import replace

    from agents.factory import build_tabular_agent
    from agents.tabular import TabularAgent, paper_config
    from rdr_advice.agent_names import resolve_agent

    spec = resolve_agent("rule", None, "informative")
    config = replace(paper_config("rdr_advice/MountainCar-v0"), max_episode_steps=60)
    built = build_tabular_agent("rdr_advice/MountainCar-v0", spec, seed=4, runs=1,
                                config=config)
    session = Session.open(rules_file.with_name("mc.rdr"), env="rdr_advice/MountainCar-v0")
    user = HumanUser(session, model=built.advice_model, repl=ScriptedRepl(session, []),
                     handle_sigint=False, pauses=PauseConfig.never())
    agent = TabularAgent(built.env, seed=4, config=config, runs=built.runs,
                         advice_model=built.advice_model, user=user, ppr=built.ppr.config,
                         advice_type="informative")
    result = agent.train(3)
    assert [e.steps for e in user.feedback.episodes] == [int(n) for n in result.steps[0]]
    assert [e.reward for e in user.feedback.episodes] == [float(r) for r in result.rewards[0]]
    assert [e.seen for e in user.feedback.episodes] == [int(n) for n in result.steps[0]]


def test_batch_envs_draw_frames_only_when_asked_and_never_a_reset_state_for_a_final_one():
    from agents.batch_env import make_batch_env

    car = make_batch_env("rdr_advice/SelfDrivingCar-v0", 1, 0, render_mode="rgb_array")
    car.reset()
    assert car.frame(0).shape == (580, 660, 3)
    for _ in range(3000):
        _, _, terminated, truncated = car.step(np.array([0]))  # accelerate into a wall
        if terminated[0] or truncated[0]:
            break
    assert car.frame(0) is None  # the vector env has already reset it
    car.restart(terminated | truncated)
    assert car.frame(0) is not None
    car.close()
    plain = make_batch_env("rdr_advice/SelfDrivingCar-v0", 1, 0)
    plain.reset()
    assert plain.frame(0) is None
    plain.close()
    valley = make_batch_env("rdr_advice/MountainCar-v0", 1, 0)
    valley.reset()
    assert valley.frame(0).shape == (400, 600, 3)
    valley.close()


def test_a_world_draws_a_state_from_its_features_or_says_why_it_cannot():
    import envs

    assert envs.frame_of_features("rdr_advice/MountainCar-v0",
                                  {"position": -0.5, "velocity": 0.0}).shape == (400, 600, 3)
    with pytest.raises(ConfigError, match=re.escape(
            "rdr_advice/SelfDrivingCar-v0 cannot be set to a state from its features: its "
            "features (eight sensors and the speed) do not say where the car is")):
        envs.frame_of_features("rdr_advice/SelfDrivingCar-v0", {"speed": 1.0})
    with pytest.raises(ConfigError, match="no drawing of a state from its features"):
        envs.frame_of_features("CartPole-v1", {})
