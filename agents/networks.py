"""The Q-networks of the DQN agent: image in, one Q-value per action out.

Every network takes a batch of images as ``(n, 3, 64, 64)`` floats in ``[0, 1]`` (channels
first; :func:`frames_to_tensor` turns the environment's ``(n, 64, 64, 3)`` uint8 frames into
that on the network's device) and returns ``(n, n_actions)`` Q-values.

``sen``
    the small CNN of Nguyen et al. (2023, [SEN]) as written in their code: conv 4 filters 8 x 8,
    max-pool 2, conv 8 filters 4 x 4, max-pool 2, conv 16 filters 2 x 2, max-pool 2 (all
    convolutions stride 1 with "same" padding, so 64 -> 32 -> 16 -> 8), dense 256, dense
    ``n_actions``. The [SEN] code gives every layer a *linear* activation, which makes the whole
    network one linear map of the image; ``activation="relu"`` (the default) puts a ReLU after
    each convolution and the hidden dense layer, ``"linear"`` reproduces the code.
``nature``
    the CNN of Mnih et al. (2015) on 64 x 64 inputs: conv 32 filters 8 x 8 stride 4, conv 64
    filters 4 x 4 stride 2, conv 64 filters 3 x 3 stride 1 (64 -> 15 -> 6 -> 4), dense 512,
    dense ``n_actions``, ReLU after every hidden layer (``activation`` as above).
"""

from __future__ import annotations

import numpy as np

from rdr_advice.checks import positive_int
from rdr_advice.errors import ConfigError, did_you_mean
from rdr_advice.extras import require

torch = require("torch", extra="dqn", purpose="the robot's DQN")
nn = torch.nn

__all__ = ["NETWORKS", "ACTIVATIONS", "SenCNN", "NatureCNN", "build_q_network",
           "frames_to_tensor", "IMAGE_SHAPE"]

#: the frame shape every network expects from the environment (height, width, channels)
IMAGE_SHAPE = (64, 64, 3)
ACTIVATIONS = ("relu", "linear")


def _activation(name: str) -> nn.Module:
    if name == "relu":
        return nn.ReLU()
    if name == "linear":
        return nn.Identity()
    raise ConfigError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {name!r}")


def _same(kernel: int) -> nn.Module:
    """Keras' "same" padding for a stride-1 ``kernel``: ``(kernel - 1) // 2`` before, the rest
    after (even kernels pad one more at the right and bottom)."""
    before = (kernel - 1) // 2
    after = kernel - 1 - before
    return nn.ZeroPad2d((before, after, before, after))


class SenCNN(nn.Module):
    """The [SEN] CNN (see the module docstring)."""

    def __init__(self, n_actions: int, activation: str = "relu") -> None:
        super().__init__()
        act = _activation
        self.features = nn.Sequential(
            _same(8), nn.Conv2d(3, 4, kernel_size=8), act(activation), nn.MaxPool2d(2),
            _same(4), nn.Conv2d(4, 8, kernel_size=4), act(activation), nn.MaxPool2d(2),
            _same(2), nn.Conv2d(8, 16, kernel_size=2), act(activation), nn.MaxPool2d(2),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(16 * 8 * 8, 256), act(activation),
                                  nn.Linear(256, n_actions))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


class NatureCNN(nn.Module):
    """The Nature-DQN CNN on 64 x 64 inputs (see the module docstring)."""

    def __init__(self, n_actions: int, activation: str = "relu") -> None:
        super().__init__()
        act = _activation
        self.features = nn.Sequential(
            nn.Conv2d(3, 32, kernel_size=8, stride=4), act(activation),
            nn.Conv2d(32, 64, kernel_size=4, stride=2), act(activation),
            nn.Conv2d(64, 64, kernel_size=3, stride=1), act(activation),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(64 * 4 * 4, 512), act(activation),
                                  nn.Linear(512, n_actions))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


#: network name -> class
NETWORKS: dict[str, type[nn.Module]] = {"sen": SenCNN, "nature": NatureCNN}


def build_q_network(name: str, n_actions: int, activation: str = "relu") -> nn.Module:
    """A fresh network ``name`` (a key of :data:`NETWORKS`) with ``n_actions`` outputs.

    Its weights come from torch's default initialisation and so from torch's global generator;
    callers that need reproducible weights seed it (see :class:`agents.dqn.DQNAgent`).
    Raises :class:`ConfigError` for an unknown name or activation or a bad ``n_actions``.
    """
    if name not in NETWORKS:
        hint = did_you_mean(name, NETWORKS)
        extra = f"; did you mean {hint!r}?" if hint else ""
        raise ConfigError(f"unknown network {name!r} (networks: {', '.join(NETWORKS)}){extra}")
    positive_int("n_actions", n_actions)
    _activation(activation)
    return NETWORKS[name](int(n_actions), activation)


def frames_to_tensor(frames: np.ndarray, device: torch.device) -> torch.Tensor:
    """``(n, 64, 64, 3)`` uint8 frames -> ``(n, 3, 64, 64)`` float32 in ``[0, 1]`` on ``device``.

    The uint8 array crosses to the device as it is (a quarter of the bytes of floats) and is
    converted there, once per batch.
    """
    t = torch.from_numpy(frames)
    if t.device != device:
        t = t.to(device, non_blocking=True)
    return t.permute(0, 3, 1, 2).float().div_(255.0)
