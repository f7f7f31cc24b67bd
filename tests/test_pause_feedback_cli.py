"""What a pause shows, in a real terminal (issue 15): feedback on the episodes since the last
pause, the `frame` command, frames of every world and collision strips; driven by pexpect."""

from __future__ import annotations

from pathlib import Path

import pytest

pexpect = pytest.importorskip("pexpect")

from .terminal import PROMPT, needs_command, say  # noqa: E402
from .terminal import spawn as _spawn  # noqa: E402

pytestmark = needs_command


def spawn(args, cwd, timeout=90):
    return _spawn(args, cwd, timeout=timeout, width=240)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def quit_(child):
    child.sendline("quit")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0


def test_the_frame_command_draws_a_mountain_car_state_and_says_why_not_for_the_car(tmp_path):
    child = spawn(["repl", "--env", "rdr_advice/MountainCar-v0", "--rules", "valley.rdr",
                   "--seed", "1", "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    text = say(child, "frame")
    path = tmp_path / text.split("frame: ")[1].split()[0]
    assert path.parent.name == "valley.rdr.frames" and png_size(path) == (600, 400)
    quit_(child)
    child = spawn(["repl", "--env", "rdr_advice/SelfDrivingCar-v0", "--rules", "car.rdr",
                   "--seed", "1", "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    assert ("error: rdr_advice/SelfDrivingCar-v0 cannot be set to a state from its features: "
            "its features (eight sensors and the speed) do not say where the car is"
            in say(child, "frame"))
    quit_(child)


def test_interactive_training_tells_the_episodes_since_the_last_pause(tmp_path):
    child = spawn(["train", "--env", "rdr_advice/MountainCar-v0", "--agent", "broad",
                   "--interactive", "--rules", "valley.rdr", "--episodes", "3", "--seed", "3",
                   "--pause-every-episodes", "1", "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    start = child.before
    assert "paused: before the first step; no rule covers this state" in start
    assert "untrained here: every Q-value is 0, so the action is a random tie-break" in start
    say(child, "rule swing: if velocity <= 0 then push_left")
    # issue 15: the pause before step 0 took episode 0's first-uncovered pause
    text = say(child, "continue")
    assert "paused: first state of the episode that no rule covers" in text
    assert "no episode has ended yet\nepisode 0 so far: " in text
    say(child, "rule climb: if velocity > 0 then push_right")
    text = say(child, "continue")
    assert "since the last pause: 1 episode ended, " in text
    assert "\n  rules fired: climb " in text and "paused: start of episode 1" in text
    text = say(child, "continue")
    assert "\ntrend: steps by episode " in text and "(episodes 0-1: " in text
    quit_(child)


def test_the_car_writes_frames_and_a_strip_of_the_steps_before_a_collision(tmp_path):
    child = spawn(["train", "--env", "rdr_advice/SelfDrivingCar-v0", "--agent", "rule",
                   "--interactive", "--rules", "car.rdr", "--episodes", "20", "--seed", "1",
                   "--pause", "never", "--pause-on-collision", "--frames", "frames",
                   "--history", "none"], tmp_path)
    child.expect_exact(PROMPT)
    text = child.before.replace("\r\n", "\n")
    assert "paused: collision (episode 0 ended before its step limit)" in text
    strip = tmp_path / text.split("left to right: ")[1].split()[0]
    width, height = png_size(strip)
    assert width > 3 * height  # frames side by side
    frame = tmp_path / text.split("\nframe: ")[1].split()[0]
    assert png_size(frame) == (660, 580)
    assert f"frame: {frame.relative_to(tmp_path)}" in say(child, "frame")
    quit_(child)
