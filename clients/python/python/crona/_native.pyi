"""Type stubs of the native module ``crona._native`` (PyO3, over crona-sim)."""

from collections.abc import Sequence
from typing import Any, Final, final

import numpy as np
import numpy.typing as npt

# The errors it raises are crona.errors' own classes (pure Python), re-exported.
from crona.errors import ActionError as ActionError
from crona.errors import ConfigError as ConfigError
from crona.errors import CronaError as CronaError
from crona.errors import ForbiddenError as ForbiddenError
from crona.errors import SimulationError as SimulationError
from crona.errors import StateError as StateError
from crona.errors import StoreError as StoreError

NUM_ACTIONS: Final[int]
METRIC_NAMES: Final[list[str]]
#: Every metric's ``paper`` column, ``unit`` and ``definition``, by name (``crona_sim::task::METRICS``).
METRICS: Final[dict[str, dict[str, str]]]
SCENES: Final[list[str]]

__all__ = [
    "ActionError",
    "ConfigError",
    "CronaError",
    "METRIC_NAMES",
    "METRICS",
    "NUM_ACTIONS",
    "NativeVecEnv",
    "SCENES",
    "SimulationError",
    "StateError",
    "ForbiddenError",
    "StoreError",
    "store_insert",
    "store_default_path",
    "eval_plan",
]

def store_insert(path: str, submission: str, record: str) -> tuple[int, dict[str, Any] | None]:
    """Writes one evaluation (JSON of crona-eval's Submission and EvalRecord) to the SQLite store at ``path``;
    returns its id and, when it replaced an earlier evaluation (same run, scene, episode set, mode, team and
    protocol version), ``{"id", "created", "episodes", "succ", "message"}`` of that one, else None."""

def eval_plan(scene: str) -> dict[str, Any]:
    """The fixed test set of benchmark ``scene``: ``episode_ids`` (in order), ``episode_set`` (hash), ``protocol_version``."""

def store_default_path() -> str:
    """``$CRONA_STORE``, else ``~/.local/share/crona/results.sqlite``."""

@final
class NativeVecEnv:
    """``num_envs`` in-process envs of a team in one benchmark scene.

    ``reset`` and ``step`` return a fresh dict (see ``crona.backend``): ``observations``,
    ``final_observations`` (dict[str, ndarray]), ``reward`` (float32 [N]), ``terminated``,
    ``truncated`` (bool [N]), ``collided`` (bool [N, A]), ``metrics`` (dict[str, float32 [N]]),
    ``episode_id``, ``final_episode_id`` (uint32 [N]), ``instruction`` (list[tuple[str, ...]]),
    ``state`` (dict[str, ndarray]).

    With ``copy=False`` the dict is fresh but its arrays and instruction list are the env's
    own, rewritten in place by the next call (the simulator writes straight into them; no copy,
    no allocation), as with Gymnasium's ``copy=False``; final-observation rows of envs that are
    not done then hold whatever they held before."""

    def __new__(
        cls,
        scene: str,
        num_envs: int,
        team: str | Sequence[str | Sequence[str]] | None = None,
        *,
        split: str = "train",
        seed: int = 0,
        horizon: int | None = None,
        state: bool = False,
        order: str = "random",
        depth_resolution: int = 16,
        threads: int | None = None,
        ir_cache_mb: int | None = None,
        evaluation: bool = False,
        copy: bool = True,
    ) -> NativeVecEnv: ...
    @property
    def spec(self) -> dict[str, Any]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_agents(self) -> int: ...
    @property
    def closed(self) -> bool: ...
    def reset(self, seed: int | None = None) -> dict[str, Any]: ...
    def step(
        self, actions: npt.NDArray[np.integer[Any]], hold: npt.NDArray[np.bool_] | None = None
    ) -> dict[str, Any]: ...
    def close(self) -> None: ...
    @property
    def eval_plan(self) -> dict[str, Any] | None: ...
    @property
    def eval_progress(self) -> tuple[int, int] | None: ...
    def eval_record(self, policy_mode: str = "deterministic") -> str | None: ...
