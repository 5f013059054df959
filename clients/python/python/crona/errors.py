"""crona's errors: one hierarchy rooted at :class:`CronaError`.

The native module defines the root and the errors the simulator raises; the remote backend adds
its own subclasses here, so ``except crona.CronaError`` catches everything crona raises.
"""

from __future__ import annotations

from crona._native import ActionError, ConfigError, CronaError, ForbiddenError, SimulationError, StateError, StoreError


class BackendUnavailableError(CronaError):
    """The requested backend cannot be used here (unknown name, or it needs a server that is not running)."""


class RemoteError(CronaError):
    """The remote server answered with an error, or could not be reached."""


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
