"""A DQN with the interactive advice of the tabular agents: the domestic robot's, and any env's.

:class:`DQNAgent` learns Q-values of an observation: an image with a CNN (:mod:`agents.networks`:
the small [SEN] CNN or the Nature one; the robot's 64 x 64 x 3 image, or any ``(H, W, C)``
uint8 image) or a feature vector with an MLP (``network="mlp"``; the generic learners of
:mod:`agents.generic_dqn`), an experience replay of uint8 frames or float32 vectors
(:mod:`agents.replay`), a
target network copied every ``target_update_every`` steps and an epsilon-greedy policy whose
epsilon falls linearly from ``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay_steps``
agent steps (``epsilon_schedule="episode-multiplicative"``: ``epsilon_start`` times
``epsilon_decay`` per finished episode, floored at ``epsilon_end``, the [SEN] code's).
Its advice machinery is the tabular agents' (:mod:`agents.tabular`): an
:class:`~rdr_advice.advice.AdviceModel`, a :class:`~rdr_advice.users.User` and
:class:`~rdr_advice.ppr.PPR`, stepped by the one advised step
(:class:`rdr_advice.advised.AdvisedStep`: lookup, PPR, user, record, log).

One step (informative advice; ``reuse="before-policy"``, the default)::

    u            = 3 + user.uniforms_per_step uniforms from the run's "agent" stream
    stored       = advice_model.lookup(state)                     # persistent agents
    a_intended   = stored action with PPR probability psi (u[1]),
                   else a uniformly random action (u[2]) with probability epsilon (u[0]),
                   else argmax Q(image)                           # one forward pass
    user         sees (state, a_intended, how it was chosen, whether the state is covered)
    a            = the user's action where it advises (always executed), else a_intended
    advice_model.record(...) where it advised                      # persistent agents
    image', r    = env.step(a);  replay.push(a, r, terminated, image')
    every train_every steps once learning_starts steps are stored:
        one gradient step on a batch of batch_size transitions
    every target_update_every steps: target network <- online network

``reuse="random-branch"`` (the [SEN] code's ``normal_action``) consults stored advice only in
the random branch of epsilon-greedy: with probability epsilon (u[0]) the random action (u[2]) is
replaced by the stored one with the PPR probability (u[1]), else argmax Q. ``store_true_action``
records the user's ``Response.true_action`` (the trainer's action before its accuracy noise,
[SEN] code) instead of the executed one.

An *agent step* is a step the agent acts on: every environment step of the room; with a reflex
environment (the arena) a decision state, after which the environment drives by reflex to the
next one (``info["world_steps"]``). Interactions, the replay (one transition from decision to
decision, with the summed reward), learning, epsilon's linear schedule and PPR's ``end_step``
count agent steps; the reported steps of an episode are its *world* steps (reflex included;
``info["world_steps"]`` of its ``reset`` and ``step`` calls, 1 per step without it).

Greedy evaluation (``train(episodes, greedy_every=N)``): after every ``N`` finished training
episodes one greedy episode (argmax Q, no advice, no exploration, no learning, no user) on a
separate copy of the environment, first reset with the run's ``"greedy"`` seed; it draws no
random numbers, so the training is the same with or without it.

A *state* as the advice models and users see it (:class:`~rdr_advice.advice.States`, one row):
``features`` are the environment's ``info["features"]`` (the robot's left/right distance,
touch; an env wrapped by :class:`~rdr_advice.wrappers.NamedFeatures`, its named features: what a
person is shown, what rules read and what the interaction log keeps); for a vector observation
``vector`` is the observation scaled to ``[0, 1]`` where its ranges are finite; for an image
it is the image's embedding for the
cluster models (``cluster_features``, see :data:`CLUSTER_FEATURES`): ``"gray"``
(:func:`image_features`: the grayscale image, mean-pooled ``downsample`` x ``downsample``,
flattened, in ``[0, 1]``, as [SEN] clustered flattened grayscale images; 4 x 4 blocks wash the
one heading pixel out) or ``"pose"`` (:func:`pose_features`: where the robot's blue disc is in
the image and which way its white nose pixel points, which keeps the heading). The vector is
computed only for persistent models, which read it.

The learning target is ``reward_scale * r + gamma * (1 - terminated) * max_a' Q_target(s', a')``
(``double_q``: the online network picks ``a'``); a truncated episode bootstraps from its final
image. ``reward_scale`` shrinks the robot's +1000 / -100 rewards for the optimiser only: the
optimal policy is unchanged and every reported reward is the environment's.

Randomness, per run: the weights from a torch seed and the replay's sampling from a numpy
generator, both children of the run's ``"agent"`` seed sequence; the per-step uniforms from the
run's ``"agent"`` stream (:class:`~agents.streams.RunStreams`); the environment from the run's
``"env"`` seed. On the CPU the same seed gives the same results bit for bit (with the same
``num_threads``); CUDA kernels may differ in the last bits between runs.

Checkpoints (:meth:`DQNAgent.save` / :meth:`DQNAgent.load`) are ``torch.save`` of a dict of state
dicts (online and target network, optimiser) and plain counters, read back with
``torch.load(..., weights_only=True)``; the replay buffer, the advice and the random streams are
not kept.

The robot's experiments (:func:`run_robot`, keys ``dqn``, ``npi-r``, ``bpa-r``; any
``uql``/``non-persistent``/``bpa`` spec via :func:`build_robot_agent`): the user is a
:class:`~rdr_advice.users.StateUser` whose oracle is the planner of
:mod:`rdr_advice.users.robot_oracle` with the preset's accuracy and availability; the bpa
agent's k-means ([SEN]: k = 2) is fitted on the images of the trainer driving its own copy of
the room (``ClusterConfig.trainer_steps`` agent steps with ``trainer_epsilon`` random actions).
:data:`ROBOT_SETUPS` names three configurations: ``"ours"`` (the room, today's defaults),
``"paper"`` (the [SEN] code's arena, reflex, epsilon, PPR and trainer) and ``"sen-dqn"`` (the
paper set-up with the [SEN] code's own DQN, :data:`SEN_DQN`).

The [SEN] code's DQN is a set of options of this one (:data:`SEN_DQN`): a softmax output
(``output_activation``), linear hidden layers (``activation``), Keras' initial weights
(``weight_init``), squared error over every output against a target vector
(``loss="mse"``, ``fit_targets="all-outputs"``), raw rewards (``reward_scale=1``), Nadam at 0.01
(``optimizer``, ``learning_rate``, ``optimizer_eps``) and one fit per episode
(``fit_schedule="per-episode"``, :meth:`DQNAgent.fit`): after each episode, as many distinct
transitions as the episode had world steps (at most those stored) sampled from the replay,
their targets computed once, one epoch over them in shuffled mini-batches of ``batch_size``,
then the target network copied.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from rdr_advice.advice import (INFORMATIVE, AdviceModel, KMeansAdvice, NoAdvice,
                               OnlineClusterAdvice, RuleAdvice, States)
from rdr_advice.advised import AdvisedStep
from rdr_advice.agent_names import PRESET_NAMES, AgentSpec, resolve_agent, short_name
from rdr_advice.checks import is_int, is_number, positive_int
from rdr_advice.errors import ConfigError, PathError, suggestion
from rdr_advice.extras import require
from rdr_advice.ppr import PPR, PPRConfig
from rdr_advice.users import (SOURCE_EXPLORE, SOURCE_POLICY, SOURCE_REUSE,
                              StateUser, User, UserProfile, preset)

from envs import ARENA_ID, ROOM_ID

from .factory import ClusterConfig
from .networks import (ACTIVATIONS, IMAGE_SHAPE, INITS, NETWORKS, OUTPUTS, VECTOR_NETWORKS,
                       build_q_network, frames_to_tensor, unit_scale, vectors_to_tensor)
from .progress import progress_bar
from .replay import ReplayBatch, ReplayBuffer
from .streams import RunStreams, run_ids, run_int_seed, run_seed_sequence
from .tabular import TrainingResult

torch = require("torch", extra="dqn", purpose="the robot's DQN")
F = torch.nn.functional

__all__ = ["DQNConfig", "DQNAgent", "image_features", "pose_features", "cluster_vectors",
           "RobotConfig", "ROBOT_ENV", "ARENA_ENV", "ROBOT_ENVS", "ROBOT_KEYS", "ROBOT_CLUSTERS",
           "ROBOT_SETUPS", "PAPER_ROBOT", "SEN_DQN", "SEN_ROBOT", "robot_setup", "robot_spec",
           "build_robot_agent", "run_robot", "train_robot", "make_robot_env", "trainer_images",
           "trainer_rollout", "DEVICES", "LOSSES", "EPSILON_SCHEDULES", "REUSE_MODES",
           "OPTIMIZERS", "FIT_SCHEDULES", "FIT_TARGETS", "CLUSTER_FEATURES", "resolve_device",
           "RunAfterRun"]

#: the robot's room (the world names its ids: :data:`envs.ROOM_ID`)
ROBOT_ENV = ROOM_ID
#: the [SEN] code's arena (the robot's machinery with ``world="arena"``, reflex driving)
ARENA_ENV = ARENA_ID
ROBOT_ENVS = (ROBOT_ENV, ARENA_ENV)
#: how epsilon falls: linearly over agent steps, or by a factor per finished episode ([SEN])
EPSILON_SCHEDULES = ("linear", "episode-multiplicative")
#: where stored advice is consulted: before the policy (ours), or in its random branch ([SEN])
REUSE_MODES = ("before-policy", "random-branch")
#: the cluster models' view of an image: pooled grayscale, or the robot's position and heading
CLUSTER_FEATURES = ("gray", "pose")
#: the robot experiment's agent keys (the lead's runner calls :func:`run_robot` with these)
ROBOT_KEYS = ("dqn", "npi-r", "bpa-r")
DEVICES = ("auto", "cpu", "cuda")
LOSSES = ("huber", "mse")
#: the optimisers of the Q-network (torch's own)
OPTIMIZERS = ("adam", "nadam")
#: when the network learns: every few agent steps (ours), or once per episode ([SEN] code)
FIT_SCHEDULES = ("steps", "per-episode")
#: what the loss compares: the taken action's output, or every output (Keras' target vector)
FIT_TARGETS = ("action", "all-outputs")
CHECKPOINT_FORMAT = "rdr-advice-dqn"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class DQNConfig:
    """Parameters of the DQN (see the module docstring); keyword arguments, all validated."""

    network: str = "sen"
    """The Q-network (:mod:`agents.networks`): for images ``"sen"`` ([SEN]'s small CNN) or
    ``"nature"`` (Mnih et al. 2015), for feature vectors ``"mlp"``."""
    activation: str = "relu"
    """Hidden-layer activation: ``"relu"``, or ``"linear"`` as in the [SEN] code."""
    gamma: float = 0.99
    """Discount factor ([SEN]: 0.99)."""
    learning_rate: float = 2.5e-4
    """Adam's step size."""
    batch_size: int = 32
    """Transitions per gradient step."""
    train_every: int = 4
    """Environment steps between gradient steps."""
    buffer_size: int = 50_000
    """Replay capacity in frames ([SEN]: 50,000 transitions); 12 KiB a frame."""
    learning_starts: int = 1_000
    """Environment steps before the first gradient step."""
    target_update_every: int = 1_000
    """Environment steps between copies of the online network into the target network."""
    epsilon_start: float = 1.0
    """Exploration rate at the first step."""
    epsilon_end: float = 0.05
    """Exploration rate after ``epsilon_decay_steps`` steps, and from then on."""
    epsilon_decay_steps: int = 30_000
    """Agent steps over which epsilon falls linearly (100 episodes of 300 steps)."""
    epsilon_schedule: str = "linear"
    """``"linear"`` (over ``epsilon_decay_steps``) or ``"episode-multiplicative"``: epsilon
    is ``max(epsilon_end, epsilon_start * epsilon_decay ** episodes)`` after ``episodes``
    finished episodes (the [SEN] code: 1.0, x0.99, floor 0.01)."""
    epsilon_decay: float = 0.99
    """The factor per finished episode of ``"episode-multiplicative"``."""
    reward_scale: float = 0.01
    """Factor on the rewards the optimiser sees (reported rewards are unscaled)."""
    loss: str = "huber"
    """Temporal-difference loss: ``"huber"`` (smooth L1) or ``"mse"``."""
    max_grad_norm: float | None = 10.0
    """Gradient-norm clip per step; ``None`` for no clipping."""
    double_q: bool = False
    """Double DQN: the online network picks the next action, the target network values it."""
    max_episode_steps: int | None = None
    """Episode limit; ``None`` keeps the environment's (the robot: 300, as in [SEN]; the
    arena counts them in world steps, reflex included)."""
    device: str = "auto"
    """``"auto"`` (CUDA when ``torch.cuda.is_available()``), ``"cpu"`` or ``"cuda"``."""
    num_threads: int | None = 1
    """``torch.set_num_threads`` for the process when the agent is built; ``None`` leaves it.
    One thread is the robust choice on a small shared CPU and when runs go side by side in
    processes (docs/dqn.md has the measurements)."""
    output_activation: str = "linear"
    """The network's last layer (:data:`agents.networks.OUTPUTS`): ``"linear"`` (Q-values) or
    ``"softmax"`` (the [SEN] code's: the outputs are a distribution over the actions, each in
    ``(0, 1)``, and the DQN reads them as action values: targets, argmax)."""
    weight_init: str = "torch"
    """The initial weights (:data:`agents.networks.INITS`): ``"torch"`` (torch's default) or
    ``"glorot"`` (Keras' default, which the [SEN] code keeps: Glorot-uniform, zero biases)."""
    optimizer: str = "adam"
    """:data:`OPTIMIZERS`: ``"adam"`` (``torch.optim.Adam``) or ``"nadam"``
    (``torch.optim.NAdam``: Adam with Nesterov momentum and the momentum schedule 0.004 of
    Keras' ``Nadam``, the [SEN] code's), with step size ``learning_rate``."""
    optimizer_eps: float = 1e-8
    """The optimiser's epsilon (torch's default, 1e-8; Keras' is 1e-7)."""
    fit_schedule: str = "steps"
    """When the network learns (:data:`FIT_SCHEDULES`). ``"steps"``: one gradient step on
    ``batch_size`` transitions (sampled with replacement) every ``train_every`` agent steps once
    ``learning_starts`` are stored; the target network is copied every ``target_update_every``
    agent steps. ``"per-episode"`` (the [SEN] code's ``execute`` -> ``updatePolicy(self.step)``
    -> ``trainNetwork``): after each episode one *fit* (:meth:`DQNAgent.fit`) on
    ``min(the episode's world steps, the replay's transitions)`` distinct transitions sampled
    from the whole replay: their targets computed once, then one epoch over them in shuffled
    mini-batches of ``batch_size`` (Keras' ``fit(epochs=1)``, whose batch is 32), that is
    ``ceil(n / batch_size)`` gradient steps; then the target network is copied.
    ``train_every``, ``learning_starts`` and ``target_update_every`` do not apply to it."""
    fit_targets: str = "action"
    """What the loss compares (:data:`FIT_TARGETS`). ``"action"``: the taken action's output
    with its temporal-difference target. ``"all-outputs"`` (the [SEN] code's ``trainNetwork``,
    which hands Keras' ``fit`` a target vector): every output, the taken action's with its
    target and each other action's with the online network's own output when the targets were
    computed (held fixed through a fit); the loss is the mean over all outputs."""

    def __post_init__(self) -> None:
        known = (*NETWORKS, *VECTOR_NETWORKS)
        if self.network not in known:
            hint, extra = suggestion(str(self.network), known)
            raise ConfigError(f"unknown network {self.network!r} (networks: "
                              f"{', '.join(known)}){extra}")
        if self.activation not in ACTIVATIONS:
            raise ConfigError(f"activation must be one of {', '.join(ACTIVATIONS)}, got "
                              f"{self.activation!r}")
        if self.loss not in LOSSES:
            raise ConfigError(f"loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        if self.device not in DEVICES:
            raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {self.device!r}")
        for name, known in (("epsilon_schedule", EPSILON_SCHEDULES),
                            ("output_activation", OUTPUTS), ("weight_init", INITS),
                            ("optimizer", OPTIMIZERS), ("fit_schedule", FIT_SCHEDULES),
                            ("fit_targets", FIT_TARGETS)):
            value = getattr(self, name)
            if value not in known:
                hint, extra = suggestion(str(value), known)
                raise ConfigError(f"DQN {name} must be one of {', '.join(known)}, got "
                                  f"{value!r}{extra}")
        for name in ("gamma", "epsilon_start", "epsilon_end", "epsilon_decay"):
            value = getattr(self, name)
            if not is_number(value) or not 0.0 <= value <= 1.0:
                raise ConfigError(f"DQN {name} must be a number in [0, 1], got {value!r}")
        for name in ("learning_rate", "reward_scale", "optimizer_eps"):
            value = getattr(self, name)
            if not is_number(value) or not math.isfinite(value) or value <= 0:
                raise ConfigError(f"DQN {name} must be a positive number, got {value!r}")
        for name in ("batch_size", "train_every", "target_update_every", "epsilon_decay_steps"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise ConfigError(f"DQN {name} must be a positive int, got {value!r}")
        if not is_int(self.buffer_size) or self.buffer_size < 2:
            raise ConfigError(f"DQN buffer_size must be an int of at least 2, got "
                              f"{self.buffer_size!r}")
        if not is_int(self.learning_starts) or self.learning_starts < 0:
            raise ConfigError(f"DQN learning_starts must be an int >= 0, got "
                              f"{self.learning_starts!r}")
        if self.max_grad_norm is not None and (not is_number(self.max_grad_norm)
                                               or not self.max_grad_norm > 0):
            raise ConfigError(f"max_grad_norm must be a positive number or None, got "
                              f"{self.max_grad_norm!r}")
        if not isinstance(self.double_q, bool):
            raise ConfigError(f"double_q must be True or False, got {self.double_q!r}")
        if self.max_episode_steps is not None and (not is_int(self.max_episode_steps)
                                                   or self.max_episode_steps < 1):
            raise ConfigError(f"max_episode_steps must be a positive int or None, got "
                              f"{self.max_episode_steps!r}")
        if self.num_threads is not None and (not is_int(self.num_threads)
                                             or self.num_threads < 1):
            raise ConfigError(f"num_threads must be a positive int or None, got "
                              f"{self.num_threads!r}")

    def epsilon(self, step: int, episodes: int = 0) -> float:
        """Epsilon at agent step ``step`` (0-based) of the linear schedule, or after
        ``episodes`` finished episodes of the multiplicative one."""
        if self.epsilon_schedule == "episode-multiplicative":
            return max(self.epsilon_end, self.epsilon_start * self.epsilon_decay ** episodes)
        frac = min(1.0, step / self.epsilon_decay_steps)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)


def resolve_device(name: str) -> torch.device:
    """``"auto"`` -> CUDA if available else CPU; ``"cuda"`` without a GPU is a ConfigError."""
    if name not in DEVICES:
        raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {name!r}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' was asked for but torch sees no CUDA device; use "
                          "device='auto' or 'cpu'")
    return torch.device(name)


_GRAY = np.array([0.299, 0.587, 0.114], dtype=np.float32) / 255.0


def image_features(frames: np.ndarray, downsample: int = 4) -> np.ndarray:
    """``(n, H, W, 3)`` uint8 frames -> ``(n, (H / d) * (W / d))`` float64 in ``[0, 1]``: the
    grayscale image (ITU-R 601 luma) mean-pooled over ``d x d`` blocks, flattened row by row.

    Raises :class:`ConfigError` when ``downsample`` does not divide the image.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3:
        raise ConfigError(f"image_features needs (n, H, W, 3) frames, got shape {frames.shape}")
    n, h, w, _ = frames.shape
    d = downsample
    if not is_int(d) or d < 1 or h % d or w % d:
        raise ConfigError(f"downsample must be a positive int dividing {h} x {w}, got {d!r}")
    gray = frames.reshape(-1, 3) @ _GRAY
    pooled = gray.reshape(n, h // d, d, w // d, d).sum(axis=(2, 4), dtype=np.float64)
    pooled *= 1.0 / (d * d)
    return pooled.reshape(n, -1)


#: the robot's colours in the image (``envs.domestic_robot.ROBOT_COLOUR`` and ``NOSE_COLOUR``)
_BODY_COLOUR = (30, 70, 210)
_NOSE_COLOUR = (255, 255, 255)


def pose_features(frames: np.ndarray) -> np.ndarray:
    """``(n, H, W, 3)`` uint8 frames of the robot -> ``(n, 4)`` float64 in ``[0, 1]``: the
    column and row of the robot's centre (the mean of its blue disc and white nose pixels)
    over the image's width and height, and ``(1 + cos h) / 2``, ``(1 + sin h) / 2`` of the
    heading ``h`` the nose pixel points to from the centre (image up = north). Read from the
    image alone, so the clusters see what the agent sees; unlike pooled grayscale they keep
    the heading. A frame without the robot's pixels gives the centre of the image, heading 0.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3:
        raise ConfigError(f"pose_features needs (n, H, W, 3) frames, got shape {frames.shape}")
    n, h, w, _ = frames.shape
    nose = (frames == np.array(_NOSE_COLOUR, dtype=frames.dtype)).all(axis=3)
    body = (frames == np.array(_BODY_COLOUR, dtype=frames.dtype)).all(axis=3) | nose
    rows = np.arange(h, dtype=np.float64)[None, :, None]
    cols = np.arange(w, dtype=np.float64)[None, None, :]

    def centre(mask):
        count = mask.sum(axis=(1, 2)).astype(np.float64)
        safe = np.maximum(count, 1.0)
        return ((mask * rows).sum(axis=(1, 2)) / safe, (mask * cols).sum(axis=(1, 2)) / safe,
                count > 0)

    r, c, seen = centre(body)
    nr, nc, nose_seen = centre(nose)
    angle = np.where(nose_seen & seen, np.arctan2(r - nr, nc - c), 0.0)
    out = np.empty((n, 4))
    out[:, 0] = np.where(seen, c / max(w - 1, 1), 0.5)
    out[:, 1] = np.where(seen, r / max(h - 1, 1), 0.5)
    out[:, 2] = (1.0 + np.cos(angle)) / 2.0
    out[:, 3] = (1.0 + np.sin(angle)) / 2.0
    return out


def cluster_vectors(frames: np.ndarray, kind: str = "gray", downsample: int = 4) -> np.ndarray:
    """The cluster models' vectors of ``(n, 64, 64, 3)`` frames: ``"gray"``
    (:func:`image_features` with ``downsample``) or ``"pose"`` (:func:`pose_features`)."""
    if kind == "gray":
        return image_features(frames, downsample)
    if kind == "pose":
        return pose_features(frames)
    raise ConfigError(f"cluster features must be one of {', '.join(CLUSTER_FEATURES)}, got "
                      f"{kind!r}")


class DQNAgent:
    """One DQN learner on one environment, with an optional advice model, user and PPR.

    ``env``: a gymnasium environment with ``Discrete`` actions and observations that are
    either uint8 images ``(H, W, C)`` (the domestic robot's ``(64, 64, 3)``; an image network
    of :data:`~agents.networks.NETWORKS`) or vectors ``(d,)`` (e.g. an env wrapped by
    :class:`rdr_advice.wrappers.NamedFeatures`; the ``"mlp"`` network, its input scaled by the
    observation space's finite ranges); ``config.network`` must fit them. Its
    ``info["features"]`` (where it gives them) are the named features the advice models and
    users read, and its schema's action names (``env.unwrapped.schema`` or a wrapper's
    ``schema``) name the actions. ``seed`` and ``run`` select the random streams (see the
    module docstring). ``advice_model``: ``None`` (non-persistent or unassisted: a
    :class:`NoAdvice`), a one-run model that reads ``states.vector`` (k-means or online
    clusters: an image's :func:`cluster_vectors`, a vector scaled to ``[0, 1]`` where its
    ranges are finite), or a one-run :class:`~rdr_advice.advice.RuleAdvice` (reads the named
    features; its user hands over rules). ``user``: ``None`` for the unassisted DQN, else an
    informative user (one that hands over rules only with a ``RuleAdvice``). ``ppr``: the reuse schedule (default psi
    0.8, -0.05 per episode). ``image_downsample``: the block size of :func:`image_features`.
    ``log_interactions``: keep one record per interaction in the result's log.
    ``reuse``: ``"before-policy"`` (stored advice, with PPR, before epsilon-greedy) or
    ``"random-branch"`` (only in epsilon-greedy's random branch, [SEN] code).
    ``store_true_action``: a persistent agent stores the user's ``Response.true_action`` (the
    user must report it: ``StateUser(report_true_action=True)``) instead of the executed
    action. ``cluster_features``: ``"gray"`` or ``"pose"`` (:func:`cluster_vectors`).
    ``greedy_env``: a function of no arguments that makes the environment greedy evaluation
    plays in (default: ``gymnasium.make(env.spec)``, a copy of ``env``).
    """

    def __init__(self, env, *, seed: int, run: int = 0, config: DQNConfig | None = None,
                 advice_model: AdviceModel | None = None, user: User | None = None,
                 ppr: PPRConfig | None = None, image_downsample: int = 4,
                 log_interactions: bool = False, reuse: str = "before-policy",
                 store_true_action: bool = False, cluster_features: str = "gray",
                 greedy_env=None) -> None:
        self.config = config if config is not None else DQNConfig()
        if not isinstance(self.config, DQNConfig):
            raise ConfigError(f"config must be a DQNConfig, got {type(self.config).__name__}")
        cfg = self.config
        if not is_int(run) or run < 0:
            raise ConfigError(f"run must be a non-negative int, got {run!r}")
        self.env = env
        self.seed = seed
        self.run = int(run)
        space = env.observation_space
        shape = tuple(space.shape or ())
        #: whether observations are images (uint8 ``(H, W, C)``) rather than vectors ``(d,)``
        self.images = len(shape) == 3 and np.dtype(space.dtype) == np.uint8
        if not self.images and len(shape) != 1:
            raise ConfigError(f"the DQN takes uint8 (height, width, channels) images or 1-D "
                              f"vectors; the environment's observations are {shape} of "
                              f"{space.dtype} (flatten them: gymnasium.wrappers."
                              "FlattenObservation)")
        if self.images != (cfg.network in NETWORKS):
            kind, fits = (("images", NETWORKS) if self.images else ("vectors", VECTOR_NETWORKS))
            raise ConfigError(f"network {cfg.network!r} does not take the environment's "
                              f"observations ({kind} of shape {shape}); {kind} take "
                              f"{', '.join(fits)}")
        self.obs_shape = shape
        self._obs_dtype = np.uint8 if self.images else np.float32
        self._to_tensor = frames_to_tensor if self.images else vectors_to_tensor
        low = high = None
        if not self.images:
            low, high = np.asarray(space.low), np.asarray(space.high)
            self._vector_scale = unit_scale(low, high)
        from rdr_advice.wrappers import schema_of

        schema = schema_of(env)
        self.action_names = tuple(schema.actions) if schema is not None else tuple(
            str(a) for a in range(env.action_space.n))
        self.n_actions = int(env.action_space.n)
        if advice_model is None:
            advice_model = NoAdvice(1, self.n_actions, INFORMATIVE)
        if advice_model.n_runs != 1:
            raise ConfigError(f"a DQNAgent is one run; its advice model holds "
                              f"{advice_model.n_runs}")
        if advice_model.advice_type != INFORMATIVE:
            raise ConfigError("the DQN takes informative advice only")
        if user is not None and user.advice_type != INFORMATIVE:
            raise ConfigError(f"the DQN takes informative advice only; the user gives "
                              f"{user.advice_type} advice")
        if user is not None and user.gives_rules and not isinstance(advice_model, RuleAdvice):
            raise ConfigError("this DQN's advice model keeps single-state advice; a user who "
                              "hands over rules needs a RuleAdvice model (the rule agent)")
        if reuse not in REUSE_MODES:
            raise ConfigError(f"reuse must be one of {', '.join(REUSE_MODES)}, got {reuse!r}")
        if not isinstance(store_true_action, bool):
            raise ConfigError(f"store_true_action must be True or False, got "
                              f"{store_true_action!r}")
        if store_true_action and advice_model.persistent and (
                user is None or not getattr(user, "reports_true_action", False)):
            raise ConfigError("store_true_action needs a user that reports its true action "
                              "(StateUser(..., report_true_action=True))")
        if greedy_env is not None and not callable(greedy_env):
            raise ConfigError(f"greedy_env must be a function that makes an environment, got "
                              f"{type(greedy_env).__name__}")
        self.advice_model = advice_model
        self.user = user
        self.ppr = PPR(ppr if ppr is not None else PPRConfig(), 1)
        #: the advised step (lookup, PPR, user, record, log); ``None`` for the unassisted DQN
        self.advisor = (AdvisedStep(advice_model, user, self.ppr, actions=self.action_names,
                                    runs=[self.run], log=bool(log_interactions),
                                    store_true_action=store_true_action)
                        if user is not None or advice_model.persistent else None)
        self.reuse = reuse
        self.store_true_action = store_true_action
        self.image_downsample = int(image_downsample)
        self.cluster_features = cluster_features
        if self.images:
            cluster_vectors(np.zeros((1, *shape), dtype=np.uint8), cluster_features,
                            self.image_downsample)
        self.log_interactions = bool(log_interactions)
        self.greedy_env = greedy_env
        self._greedy: object | None = None   # the greedy evaluation's environment, made once

        if cfg.num_threads is not None:
            torch.set_num_threads(cfg.num_threads)
        self.device = resolve_device(cfg.device)
        agent_seq = run_seed_sequence(seed, self.run, "agent")
        replay_seq, torch_seq = agent_seq.spawn(2)
        torch_seed = int(torch_seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        with torch.random.fork_rng(devices=[]):  # the global generator is left untouched
            torch.manual_seed(torch_seed)
            net = dict(input_shape=shape, low=low, high=high, output=cfg.output_activation,
                       init=cfg.weight_init)
            self.online = build_q_network(cfg.network, self.n_actions, cfg.activation, **net)
            self.target = build_q_network(cfg.network, self.n_actions, cfg.activation, **net)
        self.target.load_state_dict(self.online.state_dict())
        # channels-last weights match the frames' layout (frames_to_tensor permutes without a
        # copy), which oneDNN and cuDNN convolve fastest
        self.online.to(self.device, memory_format=torch.channels_last)
        self.target.to(self.device, memory_format=torch.channels_last)
        self.target.requires_grad_(False)
        optimizer = torch.optim.NAdam if cfg.optimizer == "nadam" else torch.optim.Adam
        self.optimizer = optimizer(self.online.parameters(), lr=cfg.learning_rate,
                                   eps=cfg.optimizer_eps)
        self.replay = ReplayBuffer(cfg.buffer_size, shape, np.random.default_rng(replay_seq),
                                   dtype=self._obs_dtype)
        self._user_width = user.uniforms_per_step if user is not None else 0
        self.streams = RunStreams(seed, 3 + self._user_width, runs=[self.run], block=1024,
                                  purpose="agent")
        self.steps = 0       # agent steps taken (decisions, with reflex)
        self.updates = 0     # gradient steps taken
        self.fits = 0        # per-episode fits (fit_schedule="per-episode")
        self.episodes = 0    # episodes finished
        self.world_steps = 0  # environment world steps (reflex included)
        self._env_seeded = False

    # -- acting --------------------------------------------------------------------------
    def q_values(self, frames: np.ndarray) -> np.ndarray:
        """``(n, n_actions)`` Q-values of ``(n, *obs_shape)`` observations (no gradients)."""
        with torch.inference_mode():
            return self.online(self._to_tensor(np.asarray(frames, dtype=self._obs_dtype),
                                               self.device)).float().cpu().numpy()

    def greedy_action(self, frame: np.ndarray) -> int:
        """The action of the highest Q-value for one observation (first on ties)."""
        with torch.inference_mode():
            q = self.online(self._to_tensor(frame[None], self.device))
            return int(q.argmax(dim=1)[0])

    def epsilon(self) -> float:
        """Epsilon at the current step (and episode)."""
        return self.config.epsilon(self.steps, self.episodes)

    # -- learning ------------------------------------------------------------------------
    def batch_tensors(self, batch: ReplayBatch):
        """A sampled batch as device tensors ``(obs, action, reward, terminated, next_obs)``:
        the frames converted once to floats (images in ``[0, 1]``)."""
        dev, to_tensor = self.device, self._to_tensor
        return (to_tensor(batch.obs, dev),
                torch.from_numpy(batch.action).to(dev, non_blocking=True),
                torch.from_numpy(batch.reward).to(dev, non_blocking=True),
                torch.from_numpy(batch.terminated).to(dev, non_blocking=True),
                to_tensor(batch.next_obs, dev))

    def td_target(self, reward: torch.Tensor, terminated: torch.Tensor,
                  next_obs: torch.Tensor) -> torch.Tensor:
        """``(n,)`` temporal-difference targets ``reward_scale * r + gamma * (1 - terminated) *
        max_a' Q_target(s', a')`` (``double_q``: the online network picks ``a'``), without
        gradients."""
        cfg = self.config
        with torch.no_grad():
            next_q = self.target(next_obs)
            if cfg.double_q:
                pick = self.online(next_obs).argmax(dim=1, keepdim=True)
                best = next_q.gather(1, pick).squeeze(1)
            else:
                best = next_q.max(dim=1).values
            return reward * cfg.reward_scale + cfg.gamma * (1.0 - terminated) * best

    def _full_targets(self, out: torch.Tensor, action: torch.Tensor,
                      target: torch.Tensor) -> torch.Tensor | None:
        """``fit_targets="all-outputs"``: the ``(n, A)`` target vectors, the outputs ``out``
        (detached) with the taken actions' replaced by ``target``; ``None`` for ``"action"``."""
        if self.config.fit_targets != "all-outputs":
            return None
        full = out.detach().clone()
        full[torch.arange(full.shape[0], device=full.device), action] = target
        return full

    def _gradient_step(self, out: torch.Tensor, action: torch.Tensor, target: torch.Tensor,
                       full: torch.Tensor | None) -> torch.Tensor:
        """One optimiser step on the loss of the online outputs ``out`` (``(n, A)``, with
        gradients): the taken actions' against ``target``, or with ``full`` (see
        :meth:`_full_targets`) every output against it."""
        cfg = self.config
        if full is None:
            out, full = out.gather(1, action.unsqueeze(1)).squeeze(1), target
        loss = F.smooth_l1_loss(out, full) if cfg.loss == "huber" else F.mse_loss(out, full)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(self.online.parameters(), cfg.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        return loss.detach()

    def learn(self, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
              terminated: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """One gradient step on a batch of device tensors; returns the loss (a 0-d tensor, not
        synchronised). This is all of an update but the sampling: the benchmark's bare loop."""
        target = self.td_target(reward, terminated, next_obs)
        out = self.online(obs)
        return self._gradient_step(out, action, target, self._full_targets(out, action, target))

    def update(self) -> torch.Tensor:
        """Sample a batch from the replay and take one gradient step on it."""
        return self.learn(*self.batch_tensors(self.replay.sample(self.config.batch_size)))

    def fit(self, n: int) -> int:
        """The [SEN] code's per-episode fit (``fit_schedule="per-episode"``; its
        ``trainNetwork`` and Keras' ``fit(states, targets, epochs=1)``): ``min(n, transitions
        stored)`` distinct transitions sampled from the replay, their targets computed once
        with the networks as they are (:meth:`td_target`; with ``fit_targets="all-outputs"``
        the target vectors too), then one epoch over them in mini-batches of ``batch_size`` in
        an order shuffled by the replay's generator, one gradient step each. The target network
        is not copied here (:meth:`sync_target`). Returns the number of transitions fitted
        (0 with an empty replay)."""
        n = min(positive_int("n", n), len(self.replay))
        if n == 0:
            return 0
        obs, action, reward, terminated, next_obs = self.batch_tensors(
            self.replay.sample(n, replace=False))
        target = self.td_target(reward, terminated, next_obs)
        with torch.no_grad():
            full = self._full_targets(self.online(obs), action, target)
        order = torch.from_numpy(self.replay.rng.permutation(n)).to(self.device)
        size = self.config.batch_size
        for start in range(0, n, size):
            rows = order[start:start + size]
            self._gradient_step(self.online(obs[rows]), action[rows], target[rows],
                                None if full is None else full[rows])
        self.fits += 1
        return n

    def sync_target(self) -> None:
        """Copy the online network's weights into the target network."""
        self.target.load_state_dict(self.online.state_dict())

    # -- states for the advice machinery -------------------------------------------------
    def _states(self, frame: np.ndarray, info: dict, vector: bool) -> States:
        feats = info.get("features") if isinstance(info, dict) else None
        columns = ({name: np.array([value]) for name, value in feats.items()}
                   if feats else None)
        return States(1, features=columns, vector=self.vector_of(frame) if vector else None)

    def vector_of(self, obs: np.ndarray) -> np.ndarray:
        """The cluster models' ``(1, d)`` view of one observation: an image's
        :func:`cluster_vectors`, a vector scaled to ``[0, 1]`` where its ranges are finite
        (what k-means is fitted on and looked up with)."""
        if self.images:
            return cluster_vectors(obs[None], self.cluster_features, self.image_downsample)
        offset, scale = self._vector_scale
        return ((np.asarray(obs, dtype=np.float64) - offset) * scale)[None]

    def _advised_action(self, advisor: AdvisedStep, obs, info, u: np.ndarray, eps: float,
                        random_branch: bool) -> tuple[int, bool, bool, float]:
        """One advised step's action (the module docstring's step; ``u``: the step's uniforms,
        explore, PPR, random action, then the user's); returns it with whether stored advice
        was followed, whether the model held advice, and the probability of following it."""
        A = self.n_actions
        states = self._states(obs, info, self.advice_model.persistent)
        if not random_branch:
            def own():  # epsilon-greedy, only when the stored advice is not followed
                if u[0, 0] < eps:
                    return min(int(u[0, 2] * A), A - 1), SOURCE_EXPLORE
                return self.greedy_action(obs), SOURCE_POLICY

            uniforms = np.concatenate((u[:, 1:2], u[:, 3:]), axis=1)
            advised = advisor.step(states, own, uniforms)
            return (int(advised.action[0]), bool(advised.reused[0]), bool(advised.covered[0]),
                    float(advised.probability[0]))
        # the [SEN] code's normal_action: stored advice only in epsilon-greedy's random branch
        stored = advisor.lookup(states)
        if u[0, 0] < eps:
            action, source = min(int(u[0, 2] * A), A - 1), SOURCE_EXPLORE
            stored = advisor.follow(stored, u[:, 1])
            if stored.follow[0]:
                action, source = int(stored.lookup.value[0]), SOURCE_REUSE
        else:
            action, source = self.greedy_action(obs), SOURCE_POLICY
        advised = advisor.consult(states, np.array([action]), np.array([source]), stored,
                                  u[:, 3:])
        advisor.end_step()
        return (int(advised.action[0]), bool(stored.follow[0]), bool(stored.covered[0]),
                float(stored.probability[0]))

    # -- training ------------------------------------------------------------------------
    def train(self, episodes: int, *, progress=False,
              greedy_every: int | None = None) -> TrainingResult:
        """Run ``episodes`` episodes, learning as it goes; returns their per-episode steps
        (world steps), rewards, interactions and reuses (a one-run
        :class:`~agents.tabular.TrainingResult` whose ``q`` is empty: the values live in the
        network), with ``reuse_probability`` (per episode, the mean over the agent steps on
        which the advice model held advice of the probability of following it: psi, or with
        ``reuse="random-branch"`` epsilon times psi; ``nan`` where none). Training can continue
        with another call; this agent's first call resets the environment with the run's seed.
        ``progress``: ``True`` shows a tqdm bar of episodes; a callable is called with each
        finished episode's increment instead (:mod:`agents.progress`). ``greedy_every=N``: one
        greedy episode after every ``N`` finished episodes of this call (see the module
        docstring): the result's ``greedy_at`` (the episode counts), ``greedy_steps`` and
        ``greedy_rewards`` (``(1, G)``). A ``KeyboardInterrupt`` (or a subclass, e.g. a person
        quitting the trainer) raised while training leaves with the finished episodes' result
        as its ``result`` attribute."""
        episodes = positive_int("episodes", episodes)
        if greedy_every is not None:
            positive_int("greedy_every", greedy_every)
        cfg = self.config
        env, replay, ppr = self.env, self.replay, self.ppr
        advisor = self.advisor
        random_branch = self.reuse == "random-branch"
        A = self.n_actions
        one_run = np.zeros(1, dtype=np.int64)
        steps_out = np.zeros((1, episodes), dtype=np.int64)
        rewards_out = np.zeros((1, episodes))
        inter_out = np.zeros((1, episodes), dtype=np.int64)
        reuse_out = np.zeros((1, episodes), dtype=np.int64)
        prob_out = np.full((1, episodes), np.nan)
        greedy_at: list[int] = []
        greedy_steps: list[int] = []
        greedy_rewards: list[float] = []
        if advisor is not None:  # the queries show this agent's episode count
            advisor.episode[0], advisor.step_in_episode[0] = self.episodes, 0
        inter_mark = int(advisor.interactions[0]) if advisor is not None else 0
        log_start = len(advisor.log) if advisor is not None and advisor.log is not None else 0
        bar = progress_bar(progress, episodes, "episodes")
        reset_seed = None if self._env_seeded else run_int_seed(self.seed, self.run, "env")
        self._env_seeded = True
        obs, info = env.reset(seed=reset_seed)
        replay.begin(obs)
        learning_starts, train_every = cfg.learning_starts, cfg.train_every
        target_every = cfg.target_update_every
        per_episode = cfg.fit_schedule == "per-episode"
        episodes_done = 0

        def finish(done: int) -> TrainingResult:
            g = len(greedy_at)
            log = (advisor.log[log_start:] if advisor is not None and advisor.log is not None
                   else ([] if self.log_interactions else None))
            return TrainingResult((self.run,), steps_out[:, :done], rewards_out[:, :done],
                                  inter_out[:, :done], reuse_out[:, :done], np.zeros((1, 0, A)),
                                  log, info={"config": asdict(cfg), "ppr": asdict(ppr.config),
                                             "advice_type": INFORMATIVE, "seed": self.seed,
                                             "device": str(self.device),
                                             "updates": self.updates, "fits": self.fits,
                                             "agent_steps": self.steps,
                                             "world_steps": self.world_steps,
                                             "reuse": self.reuse},
                                  reuse_probability=prob_out[:, :done].copy(),
                                  greedy_at=tuple(greedy_at),
                                  greedy_steps=np.array(greedy_steps, dtype=np.int64
                                                        ).reshape(1, g),
                                  greedy_rewards=np.array(greedy_rewards, dtype=np.float64
                                                          ).reshape(1, g))

        try:
            for episode in range(episodes):
                ep_steps = ep_inter = ep_reuse = 0
                ep_world = int(info.get("world_steps", 0)) if isinstance(info, dict) else 0
                ep_return = 0.0
                ep_covered = 0
                ep_prob = 0.0
                while True:
                    u = self.streams.next()
                    eps = cfg.epsilon(self.steps, self.episodes)
                    if advisor is None:  # the unassisted DQN: epsilon-greedy alone
                        action = (min(int(u[0, 2] * A), A - 1) if u[0, 0] < eps
                                  else self.greedy_action(obs))
                    else:
                        action, reused, covered, rate = self._advised_action(
                            advisor, obs, info, u, eps, random_branch)
                        ep_reuse += reused
                        if covered:
                            ep_covered += 1
                            ep_prob += eps * rate if random_branch else rate
                        ep_inter = int(advisor.interactions[0]) - inter_mark
                    next_obs, reward, terminated, truncated, info = env.step(action)
                    replay.push(action, reward, terminated, next_obs)
                    self.steps += 1
                    ep_steps += 1
                    ep_world += int(info.get("world_steps", 1))
                    ep_return += float(reward)
                    if not per_episode:
                        if self.steps >= learning_starts and self.steps % train_every == 0 \
                                and len(replay):
                            self.update()
                        if self.steps % target_every == 0:
                            self.sync_target()
                    if terminated or truncated:
                        break
                    obs = next_obs
                if per_episode:  # the [SEN] code: fit, copy the target, then epsilon decays
                    self.fit(ep_world)
                    self.sync_target()
                self.world_steps += ep_world
                steps_out[0, episode] = ep_world
                rewards_out[0, episode] = ep_return
                inter_out[0, episode] = ep_inter
                reuse_out[0, episode] = ep_reuse
                if ep_covered:
                    prob_out[0, episode] = ep_prob / ep_covered
                inter_mark += ep_inter
                # the user first (before env.reset: the environment shows the final state),
                # then PPR
                if advisor is not None:
                    advisor.end_episode(steps=[ep_world], returns=[ep_return])
                else:
                    ppr.end_episode(one_run)
                self.episodes += 1
                episodes_done = episode + 1
                if greedy_every is not None and episodes_done % greedy_every == 0:
                    g_steps, g_reward = self.greedy_episode()
                    greedy_at.append(episodes_done)
                    greedy_steps.append(g_steps)
                    greedy_rewards.append(g_reward)
                if bar is not None:
                    bar.update(1)
                if episode + 1 < episodes:
                    obs, info = env.reset()
                    replay.begin(obs)
        except KeyboardInterrupt as stop:
            # a stop from outside (Ctrl-C, a person quitting the trainer) keeps what finished
            stop.result = finish(done=episodes_done)
            raise
        finally:
            if bar is not None:
                bar.close()
        return finish(done=episodes)

    # -- greedy evaluation ---------------------------------------------------------------
    def greedy_episode(self) -> tuple[int, float]:
        """One greedy episode on the evaluation copy of the environment: argmax Q at every
        agent step, no advice, no exploration, no learning, no user; returns its world steps
        and reward. The copy is made on first use and reset then with the run's ``"greedy"``
        seed (later episodes continue its generator), so evaluations are reproducible and
        draw nothing from the training's streams."""
        env = self._greedy
        seed = None
        if env is None:
            env = self._greedy = self._make_greedy_env()
            seed = run_int_seed(self.seed, self.run, "greedy")
        obs, info = env.reset(seed=seed)
        steps = int(info.get("world_steps", 0))
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(self.greedy_action(obs))
            steps += int(info.get("world_steps", 1))
            total += float(reward)
            if terminated or truncated:
                return steps, total

    def _make_greedy_env(self):
        if self.greedy_env is not None:
            return self.greedy_env()
        spec = getattr(self.env, "spec", None)
        if spec is None:
            raise ConfigError("greedy evaluation needs a copy of the environment: make it with "
                              "gymnasium.make, or pass greedy_env= (a function making one)")
        import gymnasium

        return gymnasium.make(spec)

    def close(self) -> None:
        """Close the training environment and the greedy evaluation's copy."""
        if self._greedy is not None:
            self._greedy.close()
            self._greedy = None
        self.env.close()

    # -- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The agent's learnt state: a dict of state dicts and plain values (no objects), the
        format of :meth:`save`."""
        return {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                "config": asdict(self.config), "online": self.online.state_dict(),
                "target": self.target.state_dict(), "optimizer": self.optimizer.state_dict(),
                "steps": self.steps, "updates": self.updates, "fits": self.fits,
                "episodes": self.episodes}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; raises :class:`ConfigError` for another format or
        a different network."""
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise ConfigError("not a rdr-advice DQN checkpoint (no 'format': "
                              f"{CHECKPOINT_FORMAT!r})")
        if state.get("version") != CHECKPOINT_VERSION:
            raise ConfigError(f"DQN checkpoint version {state.get('version')!r}; this version "
                              f"reads {CHECKPOINT_VERSION}")
        saved = state.get("config", {})
        for name in ("network", "activation", "output_activation"):
            # a checkpoint written before a field existed holds that field's default
            value = saved.get(name, getattr(DQNConfig, name))
            if value != getattr(self.config, name):
                raise ConfigError(f"the checkpoint's {name} is {value!r}, this "
                                  f"agent's {getattr(self.config, name)!r}")
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.steps = int(state["steps"])
        self.updates = int(state["updates"])
        self.fits = int(state.get("fits", 0))
        self.episodes = int(state["episodes"])

    def save(self, path) -> Path:
        """Write :meth:`state_dict` with ``torch.save`` (atomically: a temporary file in the
        same folder, then a rename); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
        os.close(fd)
        try:
            torch.save(self.state_dict(), tmp)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    def load(self, path) -> None:
        """Read a checkpoint of :meth:`save` with ``torch.load(..., weights_only=True)`` (no
        arbitrary objects are unpickled) onto this agent's device.

        A file that is not such a checkpoint (damaged, truncated, another format, one that would
        need arbitrary objects unpickled, or one of another network) raises
        :class:`~rdr_advice.errors.PathError` naming it (``PATH: error: ...``); the agent is
        unchanged unless the checkpoint's state dicts themselves fail to load."""
        path = Path(path)
        try:
            state = torch.load(path, map_location=self.device, weights_only=True)
        except OSError:
            raise  # a missing or unreadable file: the command line names it
        except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError, ...
            raise PathError(path, f"not a rdr-advice DQN checkpoint ({_first_line(err)})"
                            ) from None
        try:
            self.load_state_dict(state)
        except ConfigError as err:
            raise PathError(path, str(err)) from None
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise PathError(path, f"a damaged DQN checkpoint ({_first_line(err)})") from None




def _first_line(err: BaseException) -> str:
    """The error's type and first sentence (torch's unpickling errors run to a page)."""
    text = str(err).strip().splitlines()
    first = text[0].split(". ")[0].rstrip(".") if text else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


# -- the domestic robot's agents -----------------------------------------------------------

#: the cluster model of the robot's bpa agent: [SEN]'s k = 2, fitted on 1,000 trainer images
ROBOT_CLUSTERS = ClusterConfig(n_clusters=2, n_init=10, trainer_steps=1000, trainer_epsilon=0.1)


@dataclass(frozen=True)
class RobotConfig:
    """Everything a robot run needs besides its key, seed and run (see :func:`run_robot`).

    The defaults are the ``"ours"`` set-up (the room, the first wave's reading); ``"paper"``
    (:data:`PAPER_ROBOT`) is the [SEN] code's. All fields are keyword arguments, validated.
    """

    dqn: DQNConfig = field(default_factory=DQNConfig)
    """The DQN's parameters."""
    ppr: PPRConfig = field(default_factory=PPRConfig)
    """Probabilistic policy reuse of the persistent agents (psi 0.8, -0.05 per episode)."""
    clusters: ClusterConfig = ROBOT_CLUSTERS
    """The bpa agent's cluster model ([SEN]: k-means with k = 2)."""
    image_downsample: int = 4
    """Block size of the grayscale image features the clusters read (64 x 64 -> 16 x 16)."""
    accuracy: float | None = None
    """Override of the user's accuracy (default: the preset's)."""
    availability: float | None = None
    """Override of the user's availability (default: the preset's)."""
    random_layout: bool = False
    """Draw a new room layout every episode instead of the fixed room (the room only)."""
    env_id: str = ROBOT_ENV
    """The environment: the room (:data:`ROBOT_ENV`) or the [SEN] arena (:data:`ARENA_ENV`,
    reflex driving: the agent acts at decision states only)."""
    reuse: str = "before-policy"
    """Where stored advice is consulted (:data:`REUSE_MODES`): ``"before-policy"`` or the
    [SEN] code's ``"random-branch"``."""
    silence_covered: bool = True
    """The persistent agents' user stays silent where the advice model covers the state
    (``False``: the [SEN] code's trainer, advising at every decision it is available for)."""
    store_true_action: bool = False
    """Store the trainer's true action (before its accuracy noise, [SEN] code) instead of the
    executed one."""
    cluster_features: str = "gray"
    """What the clusters read (:data:`CLUSTER_FEATURES`): ``"gray"`` (pooled grayscale) or
    ``"pose"`` (the robot's position and heading, read from the image)."""
    episodes: int = 500
    """Episodes per run of this set-up ([SEN] code: 500); :func:`run_robot` takes its own."""

    def __post_init__(self) -> None:
        for name, kind in (("dqn", DQNConfig), ("ppr", PPRConfig), ("clusters", ClusterConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(f"RobotConfig.{name} must be a {kind.__name__}, got "
                                  f"{type(getattr(self, name)).__name__}")
        if not is_int(self.image_downsample) or self.image_downsample < 1 \
                or 64 % self.image_downsample:
            raise ConfigError(f"image_downsample must divide 64, got {self.image_downsample!r}")
        for name in ("accuracy", "availability"):
            value = getattr(self, name)
            if value is not None and (not is_number(value) or not 0.0 <= value <= 1.0):
                raise ConfigError(f"{name} must be None or a number in [0, 1], got {value!r}")
        for name in ("random_layout", "silence_covered", "store_true_action"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.env_id not in ROBOT_ENVS:
            hint, extra = suggestion(str(self.env_id), ROBOT_ENVS)
            raise ConfigError(f"the robot's env_id must be one of {', '.join(ROBOT_ENVS)}, got "
                              f"{self.env_id!r}{extra}")
        if self.random_layout and self.env_id != ROBOT_ENV:
            raise ConfigError("random_layout draws rooms: it needs env_id "
                              f"{ROBOT_ENV!r}, not {self.env_id!r}")
        if self.reuse not in REUSE_MODES:
            raise ConfigError(f"reuse must be one of {', '.join(REUSE_MODES)}, got "
                              f"{self.reuse!r}")
        if self.cluster_features not in CLUSTER_FEATURES:
            raise ConfigError(f"cluster_features must be one of {', '.join(CLUSTER_FEATURES)}, "
                              f"got {self.cluster_features!r}")
        if not is_int(self.episodes) or self.episodes < 1:
            raise ConfigError(f"episodes must be a positive int, got {self.episodes!r}")

    def with_k(self, k: int) -> "RobotConfig":
        """This configuration with k-means' ``k`` (``clusters.n_clusters``) replaced."""
        return replace(self, clusters=replace(self.clusters, n_clusters=k))


#: the [SEN] code's robot: the arena with reflex driving (300 world steps per episode, 500
#: episodes), epsilon 1.0 x0.99 per episode (floor 0.01), per-cluster PPR rates (0.8, -0.05 per
#: decision, reset when advised) used in epsilon-greedy's random branch, a trainer who is not
#: silenced and whose true action is stored, k-means k = 2 on features that keep the heading.
#: The DQN itself is ours (Adam, Huber loss, a replay and a target network: a working DQN; the
#: [SEN] code's softmax output trained with squared error on raw rewards barely learns).
PAPER_ROBOT = RobotConfig(
    dqn=DQNConfig(epsilon_schedule="episode-multiplicative", epsilon_start=1.0,
                  epsilon_decay=0.99, epsilon_end=0.01),
    ppr=PPRConfig(psi=0.8, schedule="entry-step", decay=0.05),
    clusters=ROBOT_CLUSTERS, env_id=ARENA_ENV, reuse="random-branch", silence_covered=False,
    store_true_action=True, cluster_features="pose", episodes=500)

#: the [SEN] code's own DQN (Code/controllers/Supervisor.py of mwizard1010/robot-control):
#: ``build_network`` (every layer linear, a softmax output, Keras' Glorot initialisation, loss
#: ``'mse'``, ``Nadam(learning_rate=0.01)``, Keras' epsilon 1e-7, no clipping), ``trainNetwork``
#: (raw rewards, gamma 0.99, a target vector per transition, ``fit(epochs=1)`` in Keras' batches
#: of 32), ``execute`` (one fit per episode on ``self.step`` transitions sampled from the whole
#: replay of 50,000, then ``update_target``), and the paper set-up's epsilon (x0.99 per episode)
SEN_DQN = replace(PAPER_ROBOT.dqn, activation="linear", output_activation="softmax",
                  weight_init="glorot", loss="mse", optimizer="nadam", learning_rate=0.01,
                  optimizer_eps=1e-7, reward_scale=1.0, max_grad_norm=None, gamma=0.99,
                  buffer_size=50_000, batch_size=32, fit_schedule="per-episode",
                  fit_targets="all-outputs")

#: the paper set-up (:data:`PAPER_ROBOT`: arena, reflex, per-cluster PPR, trainer) with the
#: [SEN] code's own DQN (:data:`SEN_DQN`): a sensitivity run of the robot experiment
SEN_ROBOT = replace(PAPER_ROBOT, dqn=SEN_DQN)

#: the named robot set-ups: ``"ours"`` (the room, today's defaults), ``"paper"`` ([SEN] code,
#: our DQN) and ``"sen-dqn"`` ([SEN] code, its DQN too)
ROBOT_SETUPS: dict[str, RobotConfig] = {"ours": RobotConfig(), "paper": PAPER_ROBOT,
                                        "sen-dqn": SEN_ROBOT}


def robot_setup(name: str, *, k: int | None = None) -> RobotConfig:
    """The named set-up of :data:`ROBOT_SETUPS`, with k-means' ``k`` replaced when given."""
    if name not in ROBOT_SETUPS:
        hint, extra = suggestion(str(name), ROBOT_SETUPS)
        raise ConfigError(f"unknown robot set-up {name!r} (set-ups: "
                          f"{', '.join(ROBOT_SETUPS)}){extra}")
    config = ROBOT_SETUPS[name]
    return config if k is None else config.with_k(k)


def robot_spec(key: str | AgentSpec) -> AgentSpec:
    """The :class:`AgentSpec` of a robot agent key: ``dqn`` (= ``uql``), a kind or a short
    name of :data:`rdr_advice.agent_names.AGENT_NAMES`. Only ``uql``, ``non-persistent`` and
    ``bpa`` with informative advice and a preset user run on the robot."""
    if isinstance(key, AgentSpec):
        spec = key
    elif key == "dqn":
        spec = AgentSpec("uql")
    elif isinstance(key, str):
        spec = resolve_agent(key)
    else:
        raise ConfigError(f"agent key must be a string or an AgentSpec, got {key!r}")
    label = key if isinstance(key, str) else (short_name(spec) or spec.kind)
    if spec.kind not in ("uql", "non-persistent", "bpa"):
        raise ConfigError(f"agent {label!r} ({spec.kind}) does not run on the domestic robot; "
                          "robot agents: dqn (uql), non-persistent, bpa, e.g. "
                          f"{', '.join(ROBOT_KEYS)}")
    if spec.assisted:
        if spec.advice != INFORMATIVE:
            raise ConfigError(f"agent {label!r}: the robot's DQN takes informative advice only")
        if spec.user is not None and spec.user not in PRESET_NAMES:
            raise ConfigError(f"agent {label!r}: the robot's user is a preset "
                              f"({', '.join(PRESET_NAMES)}), not the knowledge level "
                              f"{spec.user!r}")
    return spec


def _profile(spec: AgentSpec, config: RobotConfig) -> UserProfile:
    base = preset(spec.user or "optimistic", INFORMATIVE)
    return UserProfile(
        accuracy=base.accuracy if config.accuracy is None else config.accuracy,
        availability=base.availability if config.availability is None else config.availability)


def make_robot_env(config: RobotConfig, **kwargs):
    """The robot's gymnasium environment (``config.env_id``) with the config's episode limit
    (the room: the ``TimeLimit``; the arena: its own count of world steps) and layout."""
    import gymnasium

    import envs  # noqa: F401  (registers the environments)

    if config.env_id == ARENA_ENV:
        if config.dqn.max_episode_steps is not None:
            kwargs["max_world_steps"] = config.dqn.max_episode_steps
        return gymnasium.make(ARENA_ENV, **kwargs)
    if config.dqn.max_episode_steps is not None:
        kwargs["max_episode_steps"] = config.dqn.max_episode_steps
    return gymnasium.make(ROBOT_ENV, random_layout=config.random_layout, **kwargs)


def trainer_images(config: RobotConfig, *, seed: int, run: int, steps: int,
                   epsilon: float) -> np.ndarray:
    """``(steps, 64, 64, 3)`` images seen while the trainer (the planner) drives the run's own
    trainer copy of the room (:func:`trainer_rollout`). With reflex (the arena) the images are
    the decision states the trainer acts in."""
    from rdr_advice.users.robot_oracle import RobotOracle

    env = make_robot_env(config)
    try:
        oracle = RobotOracle([env])
        dummy = States(1)
        frames = trainer_rollout(env, lambda obs, info: int(oracle.actions(dummy)[0]),
                                 seed=seed, run=run, steps=steps, epsilon=epsilon)
        return np.asarray(frames, dtype=np.uint8).reshape(steps, *IMAGE_SHAPE)
    finally:
        env.close()


def trainer_rollout(env, advise, *, seed: int, run: int, steps: int,
                    epsilon: float) -> list[np.ndarray]:
    """The ``steps`` observations of ``env`` while a trainer drives it: ``advise(obs, info)``
    gives the trainer's action (``-1``: none), replaced by a uniformly random action with
    probability ``epsilon`` and where it gives none (the run's ``"trainer"`` stream). The env
    is first reset with the run's ``"trainer"`` seed; episodes restart at their end."""
    n_actions = int(env.action_space.n)
    streams = RunStreams(seed, 2, runs=[run], purpose="trainer")
    obs, info = env.reset(seed=run_int_seed(seed, run, "trainer"))
    out = []
    for _ in range(steps):
        out.append(np.array(obs, copy=True))  # an env may hand out one buffer it rewrites
        u = streams.next()[0]
        advised = -1 if u[0] < epsilon else int(advise(obs, info))
        action = min(int(u[1] * n_actions), n_actions - 1) if advised < 0 else advised
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            obs, info = env.reset()
    return out


def build_robot_agent(key: str | AgentSpec, *, seed: int, run: int = 0,
                      config: RobotConfig | DQNConfig | None = None,
                      log_interactions: bool = False, env=None) -> DQNAgent:
    """A :class:`DQNAgent` on the domestic robot for an agent key (see :func:`robot_spec`):
    ``dqn``/``uql`` unassisted; ``non-persistent`` (``npi-*``) with the planner user and no
    memory; ``bpa`` (``bpa-*``) with k-means clusters of image features fitted on the trainer's
    images, PPR and a user who never advises a covered cluster (unless the config's
    ``silence_covered`` is off). ``env`` (default: a new one, :func:`make_robot_env`) is the
    environment the agent trains on; the user's oracle reads its robot's pose."""
    spec = robot_spec(key)
    config = _robot_config(config)
    if env is None:
        env = make_robot_env(config)
    user = None
    model = None
    if spec.assisted:
        from rdr_advice.users.robot_oracle import RobotOracle

        user = StateUser(RobotOracle([env]), _profile(spec, config), INFORMATIVE,
                         silence_covered=config.silence_covered,
                         report_true_action=config.store_true_action)
    if spec.kind == "bpa":
        cl = config.clusters
        n_actions = int(env.action_space.n)
        if cl.online:
            model = OnlineClusterAdvice(1, n_actions, INFORMATIVE, radius=cl.radius,
                                        max_clusters=cl.max_clusters)
        else:
            model = KMeansAdvice(1, cl.n_clusters, n_actions, INFORMATIVE, n_init=cl.n_init)
            images = trainer_images(config, seed=seed, run=run, steps=cl.trainer_steps,
                                    epsilon=cl.trainer_epsilon)
            model.fit_run(0, cluster_vectors(images, config.cluster_features,
                                             config.image_downsample),
                          run_int_seed(seed, run, "clusters"))
    return DQNAgent(env, seed=seed, run=run, config=config.dqn, advice_model=model, user=user,
                    ppr=config.ppr, image_downsample=config.image_downsample,
                    log_interactions=log_interactions, reuse=config.reuse,
                    store_true_action=config.store_true_action,
                    cluster_features=config.cluster_features)


def _robot_config(config) -> RobotConfig:
    if config is None:
        return RobotConfig()
    if isinstance(config, DQNConfig):
        return RobotConfig(dqn=config)
    if not isinstance(config, RobotConfig):
        raise ConfigError(f"config must be a RobotConfig or a DQNConfig, got "
                          f"{type(config).__name__}")
    return config


def run_robot(key: str, *, seed: int, run: int, episodes: int,
              config: RobotConfig | DQNConfig | None = None, progress=False,
              greedy_every: int | None = None, k: int | None = None) -> TrainingResult:
    """Train one run of a robot agent (``dqn``, ``npi-r``, ``bpa-r``, ...) for ``episodes``
    episodes and return its one-run :class:`~agents.tabular.TrainingResult` (``steps`` in
    world steps, ``rewards``, ``interactions``, ``reuses``, ``reuse_probability`` and, with
    ``greedy_every``, the greedy evaluation's fields). Runs are reproducible from ``(seed,
    run)``. ``config``: a :class:`RobotConfig` (e.g. ``ROBOT_SETUPS["paper"]``), a
    :class:`DQNConfig` or ``None`` (``"ours"``); ``k`` replaces k-means' number of clusters.
    ``progress`` as for :meth:`DQNAgent.train`."""
    config = _robot_config(config)
    if k is not None:
        config = config.with_k(k)
    agent = build_robot_agent(key, seed=seed, run=run, config=config)
    try:
        return agent.train(episodes, progress=progress if progress is not None else False,
                           greedy_every=greedy_every)
    finally:
        agent.close()


def train_robot(key: str | AgentSpec, *, seed: int, runs: int | Sequence[int] = 1,
                episodes: int, config: RobotConfig | DQNConfig | None = None,
                ppr: PPRConfig | None = None, accuracy: float | None = None,
                availability: float | None = None, rules_path=None,
                log_interactions: bool = False, progress=False,
                greedy_every: int | None = None, save_dir=None) -> TrainingResult:
    """Train runs of a robot agent one after the other (``runs``: R or the run ids) and gather
    them into one :class:`~agents.tabular.TrainingResult` (rows in run order), as
    ``rdr-advice train --env rdr_advice/DomesticRobot-v0`` does. ``ppr``, ``accuracy`` and
    ``availability`` override the config's; ``rules_path`` is refused (the robot's user is the
    planner, not a rule base). ``save_dir``: after each run, its checkpoint
    (:meth:`DQNAgent.save`) goes to ``save_dir/run-R.pt`` (:func:`agents.saving.dqn_checkpoint`)."""
    if rules_path is not None:
        raise ConfigError("--rules does not apply to the domestic robot: its user is the "
                          "planner on the known map")
    runs = run_ids(runs)
    config = _robot_config(config)
    overrides = {}
    if ppr is not None:
        overrides["ppr"] = ppr
    if accuracy is not None:
        overrides["accuracy"] = accuracy
    if availability is not None:
        overrides["availability"] = availability
    if overrides:
        config = replace(config, **overrides)

    def make(run: int) -> DQNAgent:
        return build_robot_agent(key, seed=seed, run=run, config=config,
                                 log_interactions=log_interactions)

    return RunAfterRun(make, runs, log_interactions=log_interactions,
                       save_dir=save_dir).train(episodes, progress=progress,
                                                greedy_every=greedy_every)


class RunAfterRun:
    """Runs of one-run :class:`DQNAgent` s trained one after the other, as one learner of the
    :class:`~agents.protocol.Agent` protocol: :meth:`train` builds each run's agent with
    ``make(run)``, trains it, saves its checkpoint to ``save_dir/run-R.pt``
    (:func:`agents.saving.dqn_checkpoint`) when ``save_dir`` is given, closes it, and gathers
    the runs into one :class:`~agents.tabular.TrainingResult` (rows in run order; see
    :func:`_gather_runs`). ``eager``: build run ``runs[0]``'s agent at once (so that a bad
    configuration is refused when the learner is built, not when it trains).

    Only one run's agent (and replay) lives at a time, so :meth:`train` runs once: a second
    call is a :class:`ConfigError`. A ``KeyboardInterrupt`` leaves with the finished runs and
    the interrupted run's finished episodes as its ``result``."""

    def __init__(self, make, runs, *, log_interactions: bool = False, save_dir=None,
                 eager: bool = False) -> None:
        if not callable(make):
            raise ConfigError(f"make must be a function of a run id, got {make!r}")
        self.make = make
        self.runs = run_ids(runs)
        self.log_interactions = bool(log_interactions)
        self.save_dir = save_dir
        self._trained = False
        self._first: DQNAgent | None = None
        if eager:
            self._first = make(self.runs[0])

    def train(self, episodes: int, *, progress=False,
              greedy_every: int | None = None) -> TrainingResult:
        """Train every run for ``episodes`` episodes (``progress`` and ``greedy_every`` as for
        :meth:`DQNAgent.train`, per run) and return their gathered result."""
        if self._trained:
            raise ConfigError("these runs were trained already: build the learner again to "
                              "train more runs")
        self._trained = True
        runs, parts = self.runs, []
        try:
            for run in runs:
                agent, self._first = self._first or self.make(run), None
                try:
                    parts.append(agent.train(episodes, progress=progress,
                                             greedy_every=greedy_every))
                    if self.save_dir is not None:
                        from .saving import dqn_checkpoint

                        agent.save(dqn_checkpoint(self.save_dir, run))
                finally:
                    agent.close()
        except KeyboardInterrupt as stop:
            # the finished runs and the interrupted run's finished episodes, as one result
            partial = getattr(stop, "result", None)
            done = parts + ([partial] if partial is not None else [])
            stop.result = (_gather_runs(runs[:len(done)], done, episodes,
                                        self.log_interactions) if done else None)
            raise
        return _gather_runs(runs, parts, episodes, self.log_interactions)

    def close(self) -> None:
        """Close a first run's agent that never trained (each trained run closes its own)."""
        if self._first is not None:
            self._first.close()
            self._first = None


def _gather_runs(runs, parts, episodes: int, log_interactions: bool) -> TrainingResult:
    """One :class:`TrainingResult` of one-run results, rows in run order; a run with fewer
    than ``episodes`` episodes (stopped early) is padded with -1 (nan for rewards and reuse
    probabilities); greedy evaluations a run did not reach hold -1 steps and nan rewards."""
    def padded(values, fill, dtype, width=episodes):
        out = np.full((len(parts), width), fill, dtype=dtype)
        for i, part in enumerate(parts):
            row = getattr(part, values)[0]
            out[i, :row.shape[0]] = row
        return out

    first = parts[0]
    log = None
    if log_interactions:
        log = [record for part in parts for record in (part.interaction_log or ())]
    info = dict(first.info)
    info["updates"] = [part.info["updates"] for part in parts]
    info["fits"] = [part.info.get("fits", 0) for part in parts]
    info["agent_steps"] = [part.info["agent_steps"] for part in parts]
    if "world_steps" in first.info:
        info["world_steps"] = [part.info.get("world_steps") for part in parts]
    done = np.array([part.steps.shape[1] for part in parts], dtype=np.int64)
    greedy_at = max((part.greedy_at for part in parts), key=len)
    g = len(greedy_at)
    return TrainingResult(tuple(runs), padded("steps", -1, np.int64),
                          padded("rewards", np.nan, np.float64),
                          padded("interactions", -1, np.int64), padded("reuses", -1, np.int64),
                          np.concatenate([p.q for p in parts]), log, episodes_done=done,
                          info=info,
                          reuse_probability=padded("reuse_probability", np.nan, np.float64),
                          greedy_at=tuple(greedy_at),
                          greedy_steps=padded("greedy_steps", -1, np.int64, g),
                          greedy_rewards=padded("greedy_rewards", np.nan, np.float64, g))
