"""The Q-networks of the DQN agent: an observation in, one Q-value per action out.

The image networks (:data:`NETWORKS`) take a batch of images as ``(n, C, H, W)`` floats in
``[0, 1]`` (channels first; :func:`frames_to_tensor` turns the environment's ``(n, H, W, C)``
uint8 frames into that on the network's device); the vector network (:data:`VECTOR_NETWORKS`)
takes ``(n, d)`` float32 vectors (:func:`vectors_to_tensor`). Both return ``(n, n_actions)``
Q-values. The image networks are built for an input shape (default :data:`IMAGE_SHAPE`, the
robot's 64 x 64 x 3): the size of their flattened features is read from one forward pass of a
blank image, so any image of at least the kernels' size works; on 64 x 64 x 3 they are the
layers below, weight for weight.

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
``mlp``
    for vectors: dense 128, dense 128, dense ``n_actions`` (``activation`` after each hidden
    layer). Its input is scaled to ``[0, 1]`` by the observation's ranges where they are finite
    (:func:`unit_scale`; a :class:`~rdr_advice.wrappers.NamedFeatures` observation space holds
    the schema's ranges), and left as it is (float32) where they are not.

Every network takes two more options (:func:`build_q_network`): ``output`` (:data:`OUTPUTS`),
the activation of the last layer: ``"linear"`` (the default: one unbounded value per action, a
Q-value) or ``"softmax"`` (the [SEN] code's ``Dense(3, activation='softmax')``: the outputs are
a probability distribution over the actions, each in ``(0, 1)``, summing to 1; the DQN still
reads them as action values), and ``init`` (:data:`INITS`): ``"torch"`` (torch's default
initialisation of each layer) or ``"glorot"`` (Keras' default, which the [SEN] code keeps:
Glorot-uniform weights, zero biases). Neither adds weights, so a state dict fits every output.
"""

from __future__ import annotations

import numpy as np

from rdr_advice.checks import positive_int
from rdr_advice.errors import ConfigError, suggestion
from rdr_advice.extras import require

torch = require("torch", extra="dqn", purpose="the robot's DQN")
nn = torch.nn

__all__ = ["NETWORKS", "VECTOR_NETWORKS", "ACTIVATIONS", "OUTPUTS", "INITS", "SenCNN",
           "NatureCNN", "MLP",
           "build_q_network", "frames_to_tensor", "vectors_to_tensor", "unit_scale",
           "IMAGE_SHAPE", "MLP_HIDDEN"]

#: the frame shape every network expects from the environment (height, width, channels)
IMAGE_SHAPE = (64, 64, 3)
#: the hidden layers of the vector network
MLP_HIDDEN = (128, 128)
ACTIVATIONS = ("relu", "linear")
#: the last layer's activation: Q-values (linear), or the [SEN] code's softmax
OUTPUTS = ("linear", "softmax")
#: the initial weights: torch's default, or Keras' (Glorot-uniform weights, zero biases)
INITS = ("torch", "glorot")


def _activation(name: str) -> nn.Module:
    if name == "relu":
        return nn.ReLU()
    if name == "linear":
        return nn.Identity()
    raise ConfigError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {name!r}")


def _output(name: str) -> list[nn.Module]:
    """The layers after the last dense layer: none (``"linear"``) or a softmax over actions."""
    if name == "linear":
        return []
    if name == "softmax":
        return [nn.Softmax(dim=1)]
    raise ConfigError(f"output must be one of {', '.join(OUTPUTS)}, got {name!r}")


def _glorot(net: nn.Module) -> None:
    """Keras' default initialisation: Glorot-uniform weights and zero biases for every
    convolution and dense layer (draws from torch's global generator)."""
    for module in net.modules():
        if isinstance(module, (nn.Conv2d, nn.Linear)):
            nn.init.xavier_uniform_(module.weight)
            nn.init.zeros_(module.bias)


def _same(kernel: int) -> nn.Module:
    """Keras' "same" padding for a stride-1 ``kernel``: ``(kernel - 1) // 2`` before, the rest
    after (even kernels pad one more at the right and bottom)."""
    before = (kernel - 1) // 2
    after = kernel - 1 - before
    return nn.ZeroPad2d((before, after, before, after))


def _flat_size(features: nn.Module, input_shape: tuple[int, int, int]) -> int:
    """The number of values ``features`` makes of one ``(H, W, C)`` image (a forward pass of a
    blank one: no random numbers are drawn); a :class:`ConfigError` for an image too small."""
    h, w, c = input_shape
    try:
        with torch.no_grad():
            return int(features(torch.zeros(1, c, h, w)).shape[1])
    except RuntimeError as err:
        raise ConfigError(f"images of {h} x {w} x {c} are too small for this network "
                          f"({str(err).splitlines()[0]})") from None


class SenCNN(nn.Module):
    """The [SEN] CNN (see the module docstring)."""

    def __init__(self, n_actions: int, activation: str = "relu",
                 input_shape: tuple[int, int, int] = IMAGE_SHAPE, output: str = "linear") -> None:
        super().__init__()
        act = _activation
        self.features = nn.Sequential(
            _same(8), nn.Conv2d(input_shape[2], 4, kernel_size=8), act(activation), nn.MaxPool2d(2),
            _same(4), nn.Conv2d(4, 8, kernel_size=4), act(activation), nn.MaxPool2d(2),
            _same(2), nn.Conv2d(8, 16, kernel_size=2), act(activation), nn.MaxPool2d(2),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(_flat_size(self.features, input_shape), 256),
                                  act(activation),
                                  nn.Linear(256, n_actions), *_output(output))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


class NatureCNN(nn.Module):
    """The Nature-DQN CNN (see the module docstring), on images of ``input_shape``."""

    def __init__(self, n_actions: int, activation: str = "relu",
                 input_shape: tuple[int, int, int] = IMAGE_SHAPE, output: str = "linear") -> None:
        super().__init__()
        act = _activation
        self.features = nn.Sequential(
            nn.Conv2d(input_shape[2], 32, kernel_size=8, stride=4), act(activation),
            nn.Conv2d(32, 64, kernel_size=4, stride=2), act(activation),
            nn.Conv2d(64, 64, kernel_size=3, stride=1), act(activation),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(_flat_size(self.features, input_shape), 512),
                                  act(activation),
                                  nn.Linear(512, n_actions), *_output(output))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


def unit_scale(low, high) -> tuple[np.ndarray, np.ndarray]:
    """``(offset, scale)`` float32 arrays with ``(x - offset) * scale`` in ``[0, 1]`` for ``x``
    in ``[low, high]`` where both bounds are finite and distinct, and ``x`` itself elsewhere
    (offset 0, scale 1): how the vector network and the cluster models scale an observation."""
    low = np.asarray(low, dtype=np.float64).reshape(-1)
    high = np.asarray(high, dtype=np.float64).reshape(-1)
    finite = np.isfinite(low) & np.isfinite(high) & (high > low)
    offset = np.where(finite, low, 0.0)
    scale = np.where(finite, 1.0 / np.where(finite, high - low, 1.0), 1.0)
    return offset.astype(np.float32), scale.astype(np.float32)


class MLP(nn.Module):
    """The vector network (see the module docstring): ``n_inputs`` values, scaled by
    :func:`unit_scale` of ``low`` and ``high`` (default: unscaled), ``hidden`` layers."""

    def __init__(self, n_inputs: int, n_actions: int, activation: str = "relu", *,
                 low=None, high=None, hidden: tuple[int, ...] = MLP_HIDDEN,
                 output: str = "linear") -> None:
        super().__init__()
        n_inputs = positive_int("n_inputs", n_inputs)
        if low is None or high is None:
            low = high = np.full(n_inputs, np.inf)
        offset, scale = unit_scale(low, high)
        if offset.shape != (n_inputs,):
            raise ConfigError(f"the MLP's ranges give {offset.shape[0]} bounds for "
                              f"{n_inputs} inputs")
        self.register_buffer("offset", torch.from_numpy(offset))
        self.register_buffer("scale", torch.from_numpy(scale))
        layers: list[nn.Module] = []
        width = n_inputs
        for size in hidden:
            layers += [nn.Linear(width, int(size)), _activation(activation)]
            width = int(size)
        layers += [nn.Linear(width, n_actions), *_output(output)]
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body((x - self.offset) * self.scale)


#: image network name -> class (built for an input shape ``(H, W, C)``)
NETWORKS: dict[str, type[nn.Module]] = {"sen": SenCNN, "nature": NatureCNN}
#: vector network name -> class (built for ``n_inputs`` values)
VECTOR_NETWORKS: dict[str, type[nn.Module]] = {"mlp": MLP}


def build_q_network(name: str, n_actions: int, activation: str = "relu", *,
                    input_shape: tuple[int, ...] = IMAGE_SHAPE, low=None,
                    high=None, output: str = "linear", init: str = "torch") -> nn.Module:
    """A fresh network ``name`` with ``n_actions`` outputs for observations of
    ``input_shape``: an image network of :data:`NETWORKS` for ``(H, W, C)`` images, the vector
    network of :data:`VECTOR_NETWORKS` for ``(d,)`` vectors (``low``/``high``: the ranges its
    input is scaled by, see :func:`unit_scale`). ``output``: the last layer's activation
    (:data:`OUTPUTS`); ``init``: the initial weights (:data:`INITS`; see the module docstring).

    Its weights come from torch's initialisation (``"torch"``, then, for ``"glorot"``, a second
    pass over the layers) and so from torch's global generator; callers that need reproducible
    weights seed it (see :class:`agents.dqn.DQNAgent`).
    Raises :class:`ConfigError` for an unknown name, activation, output or init, a bad
    ``n_actions``, or a network that does not take observations of ``input_shape``.
    """
    known = (*NETWORKS, *VECTOR_NETWORKS)
    if name not in known:
        hint, extra = suggestion(name, known)
        raise ConfigError(f"unknown network {name!r} (networks: {', '.join(known)}){extra}")
    positive_int("n_actions", n_actions)
    _activation(activation)
    _output(output)
    if init not in INITS:
        raise ConfigError(f"init must be one of {', '.join(INITS)}, got {init!r}")
    shape = tuple(int(d) for d in input_shape)
    if name in VECTOR_NETWORKS:
        if len(shape) != 1:
            raise ConfigError(f"network {name!r} takes vectors; the observations are {shape} "
                              f"(images take {', '.join(NETWORKS)})")
        net = VECTOR_NETWORKS[name](shape[0], int(n_actions), activation, low=low, high=high,
                                    output=output)
    elif len(shape) != 3:
        raise ConfigError(f"network {name!r} takes (height, width, channels) images; the "
                          f"observations are {shape} (vectors take "
                          f"{', '.join(VECTOR_NETWORKS)})")
    else:
        net = NETWORKS[name](int(n_actions), activation, shape, output=output)
    if init == "glorot":
        _glorot(net)
    return net


def frames_to_tensor(frames: np.ndarray, device: torch.device) -> torch.Tensor:
    """``(n, H, W, C)`` uint8 frames -> ``(n, C, H, W)`` float32 in ``[0, 1]`` on ``device``.

    The uint8 array crosses to the device as it is (a quarter of the bytes of floats) and is
    converted there, once per batch.
    """
    t = torch.from_numpy(frames)
    if t.device != device:
        t = t.to(device, non_blocking=True)
    return t.permute(0, 3, 1, 2).float().div_(255.0)


def vectors_to_tensor(vectors: np.ndarray, device: torch.device) -> torch.Tensor:
    """``(n, d)`` vectors -> ``(n, d)`` float32 on ``device`` (the network scales them)."""
    t = torch.from_numpy(np.ascontiguousarray(vectors, dtype=np.float32))
    return t.to(device, non_blocking=True) if t.device != device else t
