"""The backend interface: what the native and the remote vectorized env both provide.

Every adapter (Gymnasium, PettingZoo, SB3, rsl-rl) talks to a :class:`Backend` only, so a backend
plugs in without changing any adapter. A backend:

- is built from the same options (:func:`make_backend`) and validates them,
- is picklable: pickling keeps the options, never a live env or connection; the copy builds (or
  connects) lazily on first use, so SuperSuit and subprocess vector envs work,
- returns a fresh :class:`Batch` dict from ``reset`` and ``step`` (arrays never reused across calls),
  unless built with ``copy=False``: then the arrays may be the backend's own, rewritten in place by
  the next call (the native backend's fastest loop; the caller copies what it keeps).

Batch keys (``N`` = num_envs, ``A`` = num_agents; every array is a fresh, C-contiguous numpy array):

==================== ============================ =====================================================
key                  type                         meaning
==================== ============================ =====================================================
observations         dict[str, ndarray]           per ``spec.observations`` key: ``spec.shape`` and
                                                  ``spec.dtype`` (``[N, carriers, ...]``); after any
                                                  same-step reset
final_observations   dict[str, ndarray]           same keys and shapes: the last observation of the
                                                  episode that ended this step, rows valid where
                                                  ``terminated | truncated`` (zeros elsewhere)
reward               ndarray float32 [N]          team reward
terminated           ndarray bool [N]             success, or every agent called STOP
truncated            ndarray bool [N]             the horizon was reached
collided             ndarray bool [N, A]          MOVE_FORWARD found no edge
metrics              dict[str, ndarray float32]   per ``spec.metrics`` name, ``[N]``, valid where done
episode_id           ndarray uint32 [N]           episode in play (after any reset)
final_episode_id     ndarray uint32 [N]           episode that ended, valid where done (0 elsewhere)
instruction          list[tuple[str, ...]]        ``[N][A]`` instruction text ("" for agents without
                                                  the instruction sensor); the list is fresh, the
                                                  immutable per-env tuples may be shared across calls
state                dict[str, ndarray]           per ``spec.state`` key (empty unless ``state=True``)
==================== ============================ =====================================================

Metrics: ``metrics[name]`` is one float32 per env, the finished episode's value, valid where
``terminated | truncated``. The paper's definitions (``docs/paper-fidelity.md#metrics`` in the
repository says how each was read from the paper); at runtime ``crona.METRICS[name]`` gives each
one's ``unit`` and ``definition`` (both from ``crona_sim::task::METRICS``, as these lines are), and
a server's wire spec carries them too (``EnvSpec.metrics[*].description``, schemas/crona/v1):

============ ========= ===========================================================================
metric       unit      definition
============ ========= ===========================================================================
succ         1         1 if every target of the episode was found, else 0
detect       targets   targets found, a count from 0 to the episode's number of targets (not a
                       rate: an episode of 2 or 3 targets can score above 1)
dist         m         mean over agents of the geodesic distance from the agent's final position to
                       its nearest target object, found or not: along the grid to the object's
                       success region, then straight to its footprint
steps        steps     steps the episode took, up to the horizon
timeout      1         1 if the episode failed and reached the horizon
spl          1         success weighted by path length: succ · L* / max(L, L*), with L the metres
                       all agents walked and L* the shortest total team walk that finds every target
soft_spl     1         progress weighted by path length: the mean over targets of 1 if found, else
                       max(0, 1 − d_end / d_start) (nearest agent to its success region), times
                       L* / max(L, L*)
early_stop   1         1 if the episode failed before the horizon (every agent called STOP), so
                       succ + timeout + early_stop = 1
============ ========= ===========================================================================
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any, Protocol, TypedDict, runtime_checkable

import numpy as np
import numpy.typing as npt

from crona.errors import BackendUnavailableError
from crona.spec import EnvSpec

#: A team: preset name (``single``, ``vla``, ``ala``, ``avla``, ``crona``), a string like
#: ``"depth+pose,audio+pose"``, or one entry per agent (a ``"depth+pose"`` string or a list of sensor names).
Team = str | Sequence[str | Sequence[str]]


class Batch(TypedDict):
    """One reset's or step's output (see the module docs for shapes and dtypes)."""

    observations: dict[str, npt.NDArray[Any]]
    final_observations: dict[str, npt.NDArray[Any]]
    reward: npt.NDArray[np.float32]
    terminated: npt.NDArray[np.bool_]
    truncated: npt.NDArray[np.bool_]
    collided: npt.NDArray[np.bool_]
    metrics: dict[str, npt.NDArray[np.float32]]
    episode_id: npt.NDArray[np.uint32]
    final_episode_id: npt.NDArray[np.uint32]
    instruction: list[tuple[str, ...]]
    state: dict[str, npt.NDArray[np.float32]]


@runtime_checkable
class Backend(Protocol):
    """A batch of ``num_envs`` envs of one team, stepped together."""

    @property
    def spec(self) -> EnvSpec:
        """Static facts: scene, counts, sensors, horizon, tensor specs."""
        ...

    @property
    def num_envs(self) -> int: ...

    @property
    def num_agents(self) -> int: ...

    def reset(self, seed: int | None = None) -> Batch:
        """Starts every env on a new episode; ``seed`` reseeds every env's stream from (seed, env index)."""
        ...

    def step(self, actions: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Batch:
        """One integer action per (env, agent), shaped ``[num_envs, num_agents]`` or flat.

        ``hold`` (a bool array ``[num_envs]``): the envs flagged do not move this step; they show
        what they showed, with reward 0 and no flags, and their actions are ignored (how
        Gymnasium's NEXT_STEP autoreset is built on the same-step reset).

        Raises :class:`crona.ActionError` on a wrong dtype, shape or value, :class:`crona.StateError`
        before the first reset."""
        ...

    def close(self) -> None:
        """Frees the envs (or the remote session). Idempotent."""
        ...


#: Backend names and the class each resolves to (module, attribute).
BACKENDS = {"native": ("crona.native", "NativeBackend"), "remote": ("crona.remote", "RemoteBackend")}


def make_backend(
    scene: str,
    num_envs: int,
    team: Team = "crona",
    *,
    backend: str = "native",
    seed: int = 0,
    **options: Any,
) -> Backend:
    """Builds a backend by name (``"native"``: in-process; ``"remote"``: a crona server over Zenoh).

    ``options`` go to the backend: ``split``, ``horizon``, ``state``, ``order``, ``depth_resolution``,
    ``copy`` (default True; see the module docs), ``threads`` and ``ir_cache_mb`` (native: memory for
    hearing agents' IR cache, MB; a server sets its own with ``crona serve --ir-cache-mb``), and for the
    remote backend its connection options (``connect``, ``servers``, ``shared_memory``, ...; see
    :class:`crona.remote.RemoteBackend`)."""
    try:
        module_name, attr = BACKENDS[backend]
    except KeyError:
        raise BackendUnavailableError(f"backend: unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}") from None
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        if e.name == "crona._native":
            raise BackendUnavailableError(
                f"backend {backend!r} needs crona's compiled extension crona._native, which cannot be imported "
                f"here ({e}); install a crona wheel, or build crona from source with a Rust toolchain"
            ) from e
        raise missing_extra(backend, e) from e
    cls = getattr(module, attr)
    made: Backend = cls(scene, num_envs, team, seed=seed, **options)
    return made


#: The pip package of a top-level module the extras bring, where the names differ.
_PIP_NAMES = {"zenoh": "eclipse-zenoh", "google": "protobuf"}


def missing_extra(extra: str, error: ImportError) -> BackendUnavailableError:
    """The error for a backend (or adapter) whose packages, the package's extra ``extra``, are not
    installed: which module is missing and the pip command that installs them."""
    module = (error.name or "").split(".")[0]
    missing = _PIP_NAMES.get(module, module) or str(error)
    return BackendUnavailableError(
        f"backend {extra!r} needs the Python package {missing!r}, which is not installed; "
        f"install the {extra!r} extra: pip install './clients/python[{extra}]' (in a crona checkout), "
        f"or pip install 'crona[{extra}]' from a package index"
    )
