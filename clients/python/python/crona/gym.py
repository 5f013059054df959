"""Gymnasium: a single env (``gymnasium.make``) and registration of the benchmark ids.

Ids (registered on ``import crona``): ``crona/{Studio,Corridor,Apartment,Ranch,Maze}-v0`` (a team,
CRONA by default; joint action ``MultiDiscrete([4] * agents)``) and ``crona/<Scene>-single-v0``
(the paper's Single-Agent setting: one agent with audio, depth and instruction; ``Discrete(4)``).
``gymnasium.make_vec(id, num_envs=N, ...)`` gives a :class:`crona.vector.CronaVectorEnv`.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from crona.backend import Team, make_backend
from crona.errors import ConfigError
from crona.spaces import env_observation_space
from crona.vector import CronaVectorEnv

SCENES = ("Studio", "Corridor", "Apartment", "Ranch", "Maze")


class CronaEnv(gymnasium.Env[dict[str, np.ndarray], Any]):
    """One crona env. For a single agent the agent axis is dropped (observation keys are that agent's
    sensors, the action is ``Discrete(4)``); for a team, keys keep their ``[carriers, ...]`` axis and the
    action is one int per agent.

    The core resets on the step an episode ends; the step returns that episode's last observation,
    and the following ``reset()`` (without a seed) starts the episode the core already began."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, scene: str, team: Team = "crona", *, backend: str = "native", seed: int = 0, **options: Any
    ) -> None:
        self.backend = make_backend(scene, 1, team, backend=backend, seed=seed, **options)
        spec = self.backend.spec
        self.num_agents = spec.num_agents
        self._squeeze = spec.num_agents == 1
        self.observation_space = env_observation_space(spec, self._squeeze)  # type: ignore[assignment]
        self.action_space: spaces.Space[Any] = (
            spaces.Discrete(spec.num_actions)
            if self._squeeze
            else spaces.MultiDiscrete([spec.num_actions] * spec.num_agents)
        )
        self._next: tuple[dict[str, np.ndarray], dict[str, Any]] | None = None

    def _obs(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if self._squeeze:
            return {k: v[0, 0] for k, v in obs.items()}
        return {k: v[0] for k, v in obs.items()}

    def _info(self, b: Any) -> dict[str, Any]:
        texts = b["instruction"][0]
        info: dict[str, Any] = {
            "episode_id": int(b["episode_id"][0]),
            "instruction": texts[0] if self._squeeze else list(texts),
        }
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and self._next is not None:
            obs, info = self._next
            self._next = None
            return obs, info
        self._next = None
        b = self.backend.reset(seed)
        return self._obs(b["observations"]), self._info(b)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        b = self.backend.step(np.asarray(action, dtype=np.int64).reshape(1, self.num_agents))
        terminated, truncated = bool(b["terminated"][0]), bool(b["truncated"][0])
        if terminated or truncated:
            self._next = (self._obs(b["observations"]), self._info(b))
            obs = self._obs(b["final_observations"])
            info: dict[str, Any] = {
                "episode_id": int(b["final_episode_id"][0]),
                "metrics": {k: float(v[0]) for k, v in b["metrics"].items()},
            }
        else:
            self._next = None
            obs = self._obs(b["observations"])
            info = self._info(b)
        info["collided"] = [bool(c) for c in b["collided"][0]]
        return obs, float(b["reward"][0]), terminated, truncated, info

    def close(self) -> None:
        self.backend.close()


def _no_render_mode(kwargs: dict[str, Any]) -> None:
    """Gymnasium passes ``render_mode``; crona's envs have none (``metadata["render_modes"]`` is
    empty), so anything but ``None`` is refused rather than dropped."""
    mode = kwargs.pop("render_mode", None)
    if mode is not None:
        raise ConfigError(
            f"render_mode={mode!r}: crona's Gymnasium envs have no render modes (allowed: None); "
            "draw an episode with `crona scenes render SCENE --episode ID --trajectory FILE`"
        )


def make_env(scene: str, team: Team = "crona", **kwargs: Any) -> CronaEnv:
    """Entry point of ``gymnasium.make``."""
    _no_render_mode(kwargs)
    return CronaEnv(scene, team, **kwargs)


def make_vector_env(scene: str, num_envs: int = 1, team: Team = "crona", **kwargs: Any) -> CronaVectorEnv:
    """Entry point of ``gymnasium.make_vec`` (``vectorization_mode`` "vector_entry_point" is the default)."""
    _no_render_mode(kwargs)
    return CronaVectorEnv(scene, num_envs, team, **kwargs)


def register_envs() -> None:
    """Registers every benchmark id (idempotent)."""
    from gymnasium.envs.registration import registry

    for scene in SCENES:
        for suffix, team in (("", "crona"), ("-single", "single")):
            env_id = f"crona/{scene}{suffix}-v0"
            if env_id in registry:
                continue
            gymnasium.register(
                id=env_id,
                entry_point="crona.gym:make_env",
                vector_entry_point="crona.gym:make_vector_env",
                kwargs={"scene": scene.lower(), "team": team},
                disable_env_checker=True,
            )
