"""PettingZoo: one crona env as a ``ParallelEnv`` with one PettingZoo agent per crona agent.

Agents are ``agent_0``, ``agent_1``, ...; each observes only its own sensors (a Dict space of the keys
it carries, no env or agent axis) and acts with ``Discrete(4)``. The team reward goes to every agent.
When the episode ends, ``agents`` empties; ``reset()`` starts the next one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from crona.backend import Batch, Team, make_backend
from crona.spaces import agent_keys, agent_observation_space


class CronaParallelEnv(ParallelEnv[str, dict[str, np.ndarray], int]):
    metadata: dict[str, Any] = {"name": "crona_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self, scene: str, team: Team = "crona", *, backend: str = "native", seed: int = 0, **options: Any
    ) -> None:
        self.backend = make_backend(scene, 1, team, backend=backend, seed=seed, **options)
        spec = self.backend.spec
        self.possible_agents = [f"agent_{a}" for a in range(spec.num_agents)]
        self.agents: list[str] = []
        self._keys = [agent_keys(spec, a) for a in range(spec.num_agents)]
        self._observation_spaces = {
            name: agent_observation_space(spec, a) for a, name in enumerate(self.possible_agents)
        }
        self._action_spaces = {name: spaces.Discrete(spec.num_actions) for name in self.possible_agents}
        self._next: Batch | None = None
        self.render_mode = None

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._action_spaces[agent]

    def _obs(self, obs: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        return {
            name: {k: obs[k][0, row] for k, row in self._keys[a].items()} for a, name in enumerate(self.possible_agents)
        }

    def _infos(self, b: Batch) -> dict[str, dict[str, Any]]:
        return {
            name: {"instruction": b["instruction"][0][a], "episode_id": int(b["episode_id"][0])}
            for a, name in enumerate(self.possible_agents)
        }

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, Any]]]:
        if seed is None and self._next is not None:
            b = self._next
        else:
            b = self.backend.reset(seed)
        self._next = None
        self.agents = list(self.possible_agents)
        return self._obs(b["observations"]), self._infos(b)

    def step(
        self, actions: dict[str, int]
    ) -> tuple[
        dict[str, dict[str, np.ndarray]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        # An agent missing from `actions` (PettingZoo allows it for dead agents) does STOP.
        a = np.array([int(actions.get(name, 0)) for name in self.possible_agents], dtype=np.int64)
        b = self.backend.step(a.reshape(1, -1))
        terminated, truncated = bool(b["terminated"][0]), bool(b["truncated"][0])
        reward = float(b["reward"][0])
        if terminated or truncated:
            self._next = b
            obs = self._obs(b["final_observations"])
            metrics = {k: float(v[0]) for k, v in b["metrics"].items()}
            infos: dict[str, dict[str, Any]] = {
                name: {"episode_id": int(b["final_episode_id"][0]), "metrics": metrics} for name in self.agents
            }
        else:
            obs = self._obs(b["observations"])
            infos = self._infos(b)
        live = self.agents
        out = (
            {n: obs[n] for n in live},
            {n: reward for n in live},
            {n: terminated for n in live},
            {n: truncated for n in live},
            {n: infos[n] for n in live},
        )
        if terminated or truncated:
            self.agents = []
        return out

    def state(self) -> np.ndarray:
        raise NotImplementedError("build the env with state=True and read backend batches for the state group")

    def close(self) -> None:
        self.backend.close()


def parallel_env(
    scene: str, team: Team = "crona", backend: str = "native", seed: int = 0, **options: Any
) -> CronaParallelEnv:
    """A PettingZoo ``ParallelEnv`` of one crona env (see the module docs)."""
    return CronaParallelEnv(scene, team, backend=backend, seed=seed, **options)
