"""A Gymnasium ``VectorEnv`` over a backend: one env = one team, actions ``[num_envs, num_agents]``.

Autoreset, declared in ``metadata["autoreset_mode"]``:

- ``SAME_STEP`` (default, the core's own mode, exact and fast): an env that ends on a step returns
  its new episode's first observation; the finished episode's last observation is in
  ``infos["final_obs"]`` (a dict of ``[N, ...]`` arrays, rows valid where ``infos["_final_obs"]``)
  and its metrics in ``infos["final_info"]``.
- ``NEXT_STEP``: an env that ends returns its last observation; on the next step its action is
  ignored and it returns the new episode's first observation with reward 0. The core resets on the
  same step and cannot hold one env while the others step, so this mode runs one backend of one env
  per env (env i seeded ``seed * 65536 + i``): exact, but slower than ``SAME_STEP``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crona.backend import Backend, Batch, Team, make_backend
from crona.errors import ConfigError
from crona.spaces import env_observation_space

BackendFactory = Callable[[int, int], Backend]
"""``(num_envs, seed) -> Backend``."""


def _mode(mode: AutoresetMode | str) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    key = str(mode).replace("_", "").replace("-", "").lower()
    for m in AutoresetMode:
        if m.value.lower() == key or m.name.replace("_", "").lower() == key:
            return m
    raise ConfigError(f"autoreset_mode: {mode!r} is not supported; allowed: next_step, same_step")


class CronaVectorEnv(VectorEnv[dict[str, np.ndarray], np.ndarray, np.ndarray]):
    """``num_envs`` crona envs as one Gymnasium vector env."""

    def __init__(
        self,
        scene: str,
        num_envs: int,
        team: Team = "crona",
        *,
        backend: str = "native",
        seed: int = 0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        squeeze_agents: bool | None = None,
        **options: Any,
    ) -> None:
        mode = _mode(autoreset_mode)
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP):
            raise ConfigError(f"autoreset_mode: {mode.value} is not supported; allowed: next_step, same_step")
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self._seed = seed

        def factory(n: int, s: int) -> Backend:
            return make_backend(scene, n, team, backend=backend, seed=s, **options)

        self._factory = factory
        if mode == AutoresetMode.SAME_STEP:
            self._backends = [factory(num_envs, seed)]
        else:
            self._backends = [factory(1, self._sub_seed(seed, i)) for i in range(num_envs)]
        self.backend = self._backends[0]
        spec = self.backend.spec
        self.spec_ = spec
        self.num_envs = num_envs
        self.num_agents = spec.num_agents
        self._squeeze = spec.num_agents == 1 if squeeze_agents is None else squeeze_agents
        if self._squeeze and spec.num_agents != 1:
            raise ConfigError("squeeze_agents: only for a team of one agent")
        self.single_observation_space = env_observation_space(spec, self._squeeze)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        if self._squeeze:
            self.single_action_space: spaces.Space[Any] = spaces.Discrete(spec.num_actions)
        else:
            self.single_action_space = spaces.MultiDiscrete([spec.num_actions] * spec.num_agents)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pending = np.zeros(num_envs, dtype=bool)
        self._stash: list[dict[str, np.ndarray] | None] = [None] * num_envs

    @staticmethod
    def _sub_seed(seed: int, i: int) -> int:
        return (seed * 65536 + i) % (1 << 63)

    def _obs(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not self._squeeze:
            return obs
        return {k: v.reshape((v.shape[0],) + v.shape[2:]) for k, v in obs.items()}

    def _info(self, b: Batch) -> dict[str, Any]:
        done = b["terminated"] | b["truncated"]
        info: dict[str, Any] = {"episode_id": b["episode_id"], "collided": b["collided"]}
        if done.any():
            info["final_info"] = {"metrics": b["metrics"], "episode_id": b["final_episode_id"]}
            info["_final_info"] = done
        return info

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if isinstance(seed, list):
            seed = seed[0]
        super().reset(seed=seed)
        self._pending[:] = False
        if len(self._backends) == 1 and self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            b = self.backend.reset(seed)
            return self._obs(b["observations"]), self._info(b)
        batches = [
            be.reset(None if seed is None else self._sub_seed(seed, i)) for i, be in enumerate(self._backends)
        ]
        merged = _concat(batches)
        return self._obs(merged["observations"]), self._info(merged)

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions)
        if self._squeeze:
            actions = actions.reshape(self.num_envs, 1)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            b = self.backend.step(actions)
            info = self._info(b)
            done = b["terminated"] | b["truncated"]
            if done.any():
                info["final_obs"] = self._obs(b["final_observations"])
                info["_final_obs"] = done
            return self._obs(b["observations"]), b["reward"], b["terminated"], b["truncated"], info
        return self._step_next(actions.reshape(self.num_envs, self.num_agents))

    def _step_next(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        batches: list[Batch] = []
        for i, be in enumerate(self._backends):
            if self._pending[i]:
                # The new episode began when the last one ended; show its first observation now.
                stash = self._stash[i]
                assert stash is not None
                batches.append(stash)  # type: ignore[arg-type]
                self._stash[i] = None
                continue
            b = be.step(actions[i : i + 1])
            if b["terminated"][0] or b["truncated"][0]:
                reset: dict[str, Any] = dict(b)
                reset["reward"] = np.zeros(1, dtype=np.float32)
                reset["terminated"] = np.zeros(1, dtype=bool)
                reset["truncated"] = np.zeros(1, dtype=bool)
                reset["collided"] = np.zeros_like(b["collided"])
                reset["final_episode_id"] = np.zeros(1, dtype=np.uint32)
                reset["metrics"] = {k: np.zeros_like(v) for k, v in b["metrics"].items()}
                self._stash[i] = reset  # type: ignore[assignment]
                ended: dict[str, Any] = dict(b)
                ended["observations"] = b["final_observations"]
                ended["episode_id"] = b["final_episode_id"]
                batches.append(ended)  # type: ignore[arg-type]
            else:
                batches.append(b)
        merged = _concat(batches)
        done = merged["terminated"] | merged["truncated"]
        self._pending = done.copy()
        return (
            self._obs(merged["observations"]),
            merged["reward"],
            merged["terminated"],
            merged["truncated"],
            self._info(merged),
        )

    def close_extras(self, **kwargs: Any) -> None:
        for be in self._backends:
            be.close()


def _concat(batches: list[Batch] | list[dict[str, Any]]) -> Batch:
    """Joins single-env batches along the env axis."""
    rows: list[dict[str, Any]] = [dict(b) for b in batches]
    first = rows[0]
    out: dict[str, Any] = {}
    for key, value in first.items():
        if isinstance(value, dict):
            out[key] = {k: np.concatenate([b[key][k] for b in rows]) for k in value}
        elif isinstance(value, list):
            out[key] = [row for b in rows for row in b[key]]
        else:
            out[key] = np.concatenate([b[key] for b in rows])
    return out  # type: ignore[return-value]
