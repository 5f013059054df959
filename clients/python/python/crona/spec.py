"""What a vectorized env offers, as plain dataclasses every backend builds the same way."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TensorSpec:
    """One batched tensor: name, numpy dtype, full shape ``[num_envs, (agents,) ...]``, the agents its
    second axis runs over (per-agent keys), inclusive bounds and a one-line description."""

    name: str
    dtype: np.dtype[Any]
    shape: tuple[int, ...]
    agents: tuple[int, ...] | None
    low: float
    high: float
    description: str

    @property
    def per_env_shape(self) -> tuple[int, ...]:
        """The shape without the env axis."""
        return self.shape[1:]

    @property
    def per_agent_shape(self) -> tuple[int, ...]:
        """The shape of one agent's row (without env and agent axes)."""
        return self.shape[2:] if self.agents is not None else self.shape[1:]

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TensorSpec:
        agents = d.get("agents")
        return cls(
            name=str(d["name"]),
            dtype=np.dtype(d["dtype"]),
            shape=tuple(int(x) for x in d["shape"]),
            agents=None if agents is None else tuple(int(a) for a in agents),
            low=float(d["low"]),
            high=float(d["high"]),
            description=str(d.get("description", "")),
        )


@dataclass(frozen=True)
class EnvSpec:
    """Static facts of a vectorized env (the same for the native and the remote backend)."""

    scene: str
    scene_hash: str
    num_envs: int
    num_agents: int
    agent_sensors: tuple[tuple[str, ...], ...]
    num_actions: int
    horizon: int
    split: str
    episodes: int
    reward: dict[str, Any]
    observations: tuple[TensorSpec, ...]
    state: tuple[TensorSpec, ...]
    metrics: tuple[str, ...]

    def observation(self, name: str) -> TensorSpec:
        for t in self.observations:
            if t.name == name:
                return t
        raise KeyError(name)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EnvSpec:
        return cls(
            scene=str(d["scene"]),
            scene_hash=str(d["scene_hash"]),
            num_envs=int(d["num_envs"]),
            num_agents=int(d["num_agents"]),
            agent_sensors=tuple(tuple(str(s) for s in a) for a in d["agent_sensors"]),
            num_actions=int(d["num_actions"]),
            horizon=int(d["horizon"]),
            split=str(d["split"]),
            episodes=int(d["episodes"]),
            reward=dict(d["reward"]),
            observations=tuple(TensorSpec.from_dict(t) for t in d["observations"]),
            state=tuple(TensorSpec.from_dict(t) for t in d["state"]),
            metrics=tuple(str(m) for m in d["metrics"]),
        )
