"""The remote backend: a crona server's envs over Zenoh + protobuf (``crona serve``).

Placeholder until the protocol lands (schemas/crona/v1): it will implement
:class:`crona.backend.Backend` exactly like :class:`crona.native.NativeBackend` (same methods, same
batch dict), connecting lazily so that it pickles.
"""

from __future__ import annotations

from typing import Any

from crona.backend import Team
from crona.errors import BackendUnavailableError


class RemoteBackend:
    """Not available yet: raises :class:`crona.BackendUnavailableError`."""

    def __init__(self, scene: str, num_envs: int, team: Team = "crona", *, seed: int = 0, **options: Any) -> None:
        raise BackendUnavailableError(
            "backend='remote' needs a crona server (`crona serve`) and the remote client, which lands "
            "with the protocol/server issue; use backend='native' for in-process envs"
        )
