"""Stable-Baselines3: a ``VecEnv`` that flattens (env, agent) for parameter sharing.

SB3 sees ``num_envs * num_agents`` envs, row ``env * num_agents + agent``. Every row observes the
union of the team's keys (zeros where that agent lacks a sensor) plus ``agent``, a one-hot of its
index, so one policy serves a heterogeneous team. Every agent of an env gets the team reward and
the env's done flag. When an episode ends, each of its rows' info holds ``terminal_observation``,
``TimeLimit.truncated`` (truncated and not terminated), ``episode`` (``r``, ``l``, ``t``, as SB3's
Monitor writes it) and the episode's ``metrics``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from crona.backend import Team, make_backend
from crona.spaces import flatten_agents, shared_observation_space


class CronaSB3VecEnv(VecEnv):
    def __init__(
        self,
        scene: str,
        num_envs: int,
        team: Team = "crona",
        *,
        backend: str = "native",
        seed: int = 0,
        **options: Any,
    ) -> None:
        self.backend = make_backend(scene, num_envs, team, backend=backend, seed=seed, **options)
        self.spec_ = self.backend.spec
        self.envs = num_envs
        self.agents = self.spec_.num_agents
        self.render_mode = None
        self._seed: int | None = seed
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(num_envs, dtype=np.float64)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._t0 = time.time()
        super().__init__(
            num_envs * self.agents,
            shared_observation_space(self.spec_),
            gym.spaces.Discrete(self.spec_.num_actions),
        )

    def reset(self) -> dict[str, np.ndarray]:
        seed = self._seeds[0] if self._seeds[0] is not None else self._seed
        self._seed = None
        b = self.backend.reset(seed)
        self._reset_seeds()
        self._returns[:] = 0
        self._lengths[:] = 0
        self.reset_infos = [{"instruction": t} for row in b["instruction"] for t in row]
        return flatten_agents(self.spec_, b["observations"])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.envs, self.agents)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async first"
        b = self.backend.step(self._actions)
        a = self.agents
        reward = b["reward"]
        self._returns += reward
        self._lengths += 1
        done = b["terminated"] | b["truncated"]
        obs = flatten_agents(self.spec_, b["observations"])
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            final = flatten_agents(self.spec_, b["final_observations"])
            t = round(time.time() - self._t0, 6)
            for i in np.flatnonzero(done):
                metrics = {k: float(v[i]) for k, v in b["metrics"].items()}
                episode = {"r": float(self._returns[i]), "l": int(self._lengths[i]), "t": t}
                timeout = bool(b["truncated"][i] and not b["terminated"][i])
                for j in range(a):
                    k = i * a + j
                    infos[k] = {
                        "terminal_observation": {key: v[k].copy() for key, v in final.items()},
                        "TimeLimit.truncated": timeout,
                        "episode": episode,
                        "metrics": metrics,
                    }
            self._returns[done] = 0
            self._lengths[done] = 0
        return obs, np.repeat(reward, a), np.repeat(done, a), infos

    def close(self) -> None:
        self.backend.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:  # type: ignore[type-arg]
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
