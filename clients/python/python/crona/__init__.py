"""crona: cross-modal multi-agent audio-visual navigation.

>>> import crona
>>> env = crona.make_vec("ranch", 16, team="crona", seed=0)   # a Gymnasium VectorEnv
>>> backend = crona.make_backend("ranch", 16, "crona")         # the raw batched env (dict of numpy arrays)

Metrics: ``crona.METRICS[name]`` (``unit``, ``definition``), tabled in :mod:`crona.backend`. Errors:
every one a :class:`crona.CronaError` (``ConfigError``, ``ActionError``, ``StateError``,
``ForbiddenError``, ``StoreError``, ``SimulationError``, ``RemoteError``, ``BackendUnavailableError``).

Adapters: :mod:`crona.gym` (registered ids ``crona/Ranch-v0``, ``crona/Ranch-single-v0``, ...),
:mod:`crona.vector`, :mod:`crona.pettingzoo`, :mod:`crona.sb3`, :mod:`crona.rsl_rl`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from crona.backend import BACKENDS, Backend, Batch, Team, make_backend
from crona.errors import (
    ActionError,
    BackendUnavailableError,
    ConfigError,
    CronaError,
    ForbiddenError,
    RemoteError,
    SimulationError,
    StateError,
    StoreError,
)
from crona.spec import EnvSpec, TensorSpec
from crona.vector import CronaVectorEnv

if TYPE_CHECKING:
    from crona._native import METRIC_NAMES, METRICS, NUM_ACTIONS, SCENES

#: The constants of the native module, read from it on first use: ``import crona`` (and so
#: :mod:`crona.remote`) works without the compiled extension.
_NATIVE_CONSTANTS = ("METRIC_NAMES", "METRICS", "NUM_ACTIONS", "SCENES")


def __getattr__(name: str) -> Any:
    if name in _NATIVE_CONSTANTS:
        from crona import _native

        value = getattr(_native, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'crona' has no attribute {name!r}")


#: Actions.
STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3


def make_vec(
    scene: str,
    num_envs: int,
    team: Team = "crona",
    backend: str = "native",
    seed: int = 0,
    **options: Any,
) -> CronaVectorEnv:
    """A Gymnasium vector env of ``num_envs`` envs of ``team`` in benchmark scene ``scene``.

    ``backend``: ``"native"`` (in-process) or ``"remote"`` (a crona server). Options: ``split``
    (``"train"``/``"val"``), ``horizon``, ``state``, ``order`` (``"random"``/``"sequential"``),
    ``depth_resolution``, ``threads``, ``ir_cache_mb`` (native), ``autoreset_mode``
    (``"same_step"``/``"next_step"``)."""
    return CronaVectorEnv(scene, num_envs, team, backend=backend, seed=seed, **options)


def _register() -> None:
    from crona.gym import register_envs

    register_envs()


_register()

__all__ = [
    "BACKENDS",
    "METRICS",
    "METRIC_NAMES",
    "MOVE_FORWARD",
    "NUM_ACTIONS",
    "SCENES",
    "STOP",
    "TURN_LEFT",
    "TURN_RIGHT",
    "ActionError",
    "Backend",
    "BackendUnavailableError",
    "Batch",
    "ConfigError",
    "CronaError",
    "CronaVectorEnv",
    "EnvSpec",
    "ForbiddenError",
    "RemoteError",
    "SimulationError",
    "StateError",
    "StoreError",
    "Team",
    "TensorSpec",
    "make_backend",
    "make_vec",
]
