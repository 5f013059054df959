"""crona's errors: one hierarchy rooted at :class:`CronaError`.

Pure Python, so that every part of the package can raise them without the compiled extension
(:mod:`crona.remote` runs without it). The native module ``crona._native`` raises these same
classes (and re-exports the ones it raises), so ``except crona.CronaError`` catches everything
crona raises, whichever backend raised it.
"""

from __future__ import annotations


class CronaError(Exception):
    """Root of every error crona raises."""


class ConfigError(CronaError):
    """The env could not be built from these options (scene, team, num_envs, split, horizon, ...)."""


class ActionError(CronaError):
    """The actions passed to step have the wrong type, shape or values."""


class StateError(CronaError):
    """The call does not fit the env's state: step before reset, a closed env, or an env in use by another thread."""


class ForbiddenError(CronaError):
    """The call is not allowed on this env: an evaluation refuses reseeding, a second reset, stepping past its
    end and privileged options."""


class StoreError(CronaError):
    """The result store could not be opened or written (the message names the file)."""


class SimulationError(CronaError):
    """The simulator failed while resetting or stepping (an internal error: please report it)."""


class BackendUnavailableError(CronaError):
    """The requested backend cannot be used here (unknown name, or it needs a server that is not running)."""


class RemoteError(CronaError):
    """The remote server answered with an error, or could not be reached."""


# The errors the native module used to define were named `crona.X` (its module was `crona`); they
# keep that name in tracebacks and pickles (`crona` exports every one).
for _cls in (CronaError, ConfigError, ActionError, StateError, ForbiddenError, StoreError, SimulationError):
    _cls.__module__ = "crona"
del _cls

__all__ = [
    "ActionError",
    "BackendUnavailableError",
    "ConfigError",
    "CronaError",
    "ForbiddenError",
    "RemoteError",
    "SimulationError",
    "StateError",
    "StoreError",
]
