"""Rule texts shared by the tests (the issue's example and small variants)."""

VALLEY = """# a comment
knowledge_base "valley"               # optional name
features {                            # required unless the file names an env (see below)
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
  blocked: bool
  speed: float in [1.0, 5.0] step 0.5
  mode: enum {cruise, park}
}
actions { push_left, do_nothing, push_right }
default none                          # the root's conclusion; `none` means no advice (the default)

rule left_slope: if position < -0.53 then push_right
  case { position: -0.7, velocity: 0.01, blocked: false, speed: 2.0, mode: cruise }
  except {
    rule climbing: if velocity >= 0 then push_right
    rule falling:  if velocity < 0 then push_left
  }
rule moving_right: if velocity > 0 and not blocked then push_right
rule parked: if mode in {park} or (speed <= 1.5 and -0.2 < position < 0.1) then none
"""

HEADER = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
  blocked: bool
  speed: float in [1.0, 5.0] step 0.5
  mode: enum {cruise, park}
}
actions { push_left, do_nothing, push_right }
"""


def state(position=0.0, velocity=0.0, blocked=False, speed=3.0, mode="cruise"):
    return dict(position=position, velocity=velocity, blocked=blocked, speed=speed, mode=mode)


#: gymnasium's Acrobot-v1 (no schema of its own): its six observation values declared in order
ACROBOT = """env "Acrobot-v1"
features {
  cos1: float in [-1, 1]
  sin1: float in [-1, 1]
  cos2: float in [-1, 1]
  sin2: float in [-1, 1]
  speed1: float in [-12.567, 12.567]
  speed2: float in [-28.275, 28.275]
}
actions { torque_left, no_torque, torque_right }
"""
