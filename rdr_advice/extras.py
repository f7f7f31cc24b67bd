"""Optional dependencies: the heavy parts of rdr-advice are extras, named when they are missing.

Rules, the rule language, coverage, the tabular agents, PPR and the simulated users need only
the core dependencies (numpy, gymnasium, lark, ...). What needs more is an extra of the package,
installed with ``pip install 'rdr-advice[EXTRA]'`` (the README's set-up installs them all):

=============  ===================  ===============================================
extra          distribution         used by
=============  ===================  ===============================================
``dqn``        torch                the robot's DQN (``agents.dqn``, ``agents.networks``)
``clusters``   scikit-learn         the clustering advice models (broad, persistent
                                    DQN advice) and ``induce``/``distil``
``plots``      matplotlib           the experiments' PNG plots
``window``     pygame               ``render_mode="human"`` windows of the worlds
``sb3``        stable-baselines3    ``rdr_advice.integrations.sb3``
=============  ===================  ===============================================

:func:`require` imports a module of an extra where it is first used; when it is missing the
error says what needed it and the command that installs it, instead of a bare
``ModuleNotFoundError`` deep in a call.
"""

from __future__ import annotations

import importlib

from .errors import ConfigError, RdrAdviceError

__all__ = ["MissingExtra", "require", "EXTRAS"]

#: extra -> the distribution it installs (the table above)
EXTRAS = {"dqn": "torch", "clusters": "scikit-learn", "plots": "matplotlib",
          "window": "pygame", "sb3": "stable-baselines3"}


class MissingExtra(RdrAdviceError, ImportError):
    """An optional dependency is not installed; the message names the extra that installs it.
    The command line prints it as ``rdr-advice: error: MESSAGE`` and exits 2."""


def require(module: str, *, extra: str, purpose: str):
    """Import and return ``module`` (a dotted name), or raise :class:`MissingExtra` naming
    ``purpose`` (what needs it, e.g. ``"the broad agent's clusters"``) and ``extra`` (a key of
    :data:`EXTRAS`). An :class:`ImportError` from inside an installed module is not a missing
    extra and goes on unchanged."""
    if extra not in EXTRAS:
        raise ConfigError(f"unknown extra {extra!r}; expected one of {', '.join(EXTRAS)}")
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        top = module.split(".")[0]
        if err.name is not None and err.name.split(".")[0] != top:
            raise  # the module is there; something it imports is broken
        raise MissingExtra(f"{purpose} needs {EXTRAS[extra]}, which is not installed: "
                           f"pip install 'rdr-advice[{extra}]'") from None
