"""The in-process backend: ``crona._native.NativeVecEnv`` behind the :class:`crona.backend.Backend` interface."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from crona._native import NativeVecEnv
from crona.backend import Batch, Team
from crona.spec import EnvSpec


class NativeBackend:
    """In-process envs over crona-sim. Options are validated at construction; pickling keeps only
    the options, and an unpickled copy builds its envs on first use (it must be reset before stepping)."""

    def __init__(self, scene: str, num_envs: int, team: Team = "crona", *, seed: int = 0, **options: Any) -> None:
        if not isinstance(team, str):
            team = [a if isinstance(a, str) else list(a) for a in team]
        self._args: dict[str, Any] = dict(scene=scene, num_envs=num_envs, team=team, seed=seed, **options)
        self._env: NativeVecEnv | None = NativeVecEnv(**self._args)
        self._spec: EnvSpec | None = None

    @property
    def env(self) -> NativeVecEnv:
        """The native env (built now if this is an unpickled copy)."""
        if self._env is None:
            self._env = NativeVecEnv(**self._args)
        return self._env

    @property
    def options(self) -> dict[str, Any]:
        """The options this backend was built from."""
        return dict(self._args)

    @property
    def spec(self) -> EnvSpec:
        if self._spec is None:
            self._spec = EnvSpec.from_dict(self.env.spec)
        return self._spec

    @property
    def num_envs(self) -> int:
        return int(self._args["num_envs"])

    @property
    def num_agents(self) -> int:
        return self.spec.num_agents

    def reset(self, seed: int | None = None) -> Batch:
        return self.env.reset(seed)  # type: ignore[return-value]

    def step(self, actions: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Batch:
        env = self._env if self._env is not None else self.env
        if not isinstance(actions, np.ndarray):
            actions = np.asarray(actions)
        if hold is None:
            return env.step(actions)  # type: ignore[return-value]
        return env.step(actions, np.asarray(hold))  # type: ignore[return-value]

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    def __getstate__(self) -> dict[str, Any]:
        return {"_args": self._args, "_spec": self._spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._args = state["_args"]
        self._spec = state["_spec"]
        self._env = None

    def __repr__(self) -> str:
        a = self._args
        return f"NativeBackend(scene={a['scene']!r}, num_envs={a['num_envs']}, team={a['team']!r})"
