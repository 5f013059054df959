"""Gymnasium spaces from tensor specs."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from crona.spec import EnvSpec, TensorSpec


def box(t: TensorSpec, shape: tuple[int, ...]) -> spaces.Box:
    """A Box over ``shape`` with the tensor's dtype and bounds."""
    if np.issubdtype(t.dtype, np.floating):
        info = np.finfo(t.dtype)
        low, high = max(t.low, float(info.min)), min(t.high, float(info.max))
    else:
        iinfo = np.iinfo(t.dtype)
        low, high = max(t.low, iinfo.min), min(t.high, iinfo.max)
    return spaces.Box(low=low, high=high, shape=shape, dtype=t.dtype.type)


def env_observation_space(spec: EnvSpec, squeeze_agents: bool = False) -> spaces.Dict:
    """One env's observation: every key shaped ``[carriers, ...]`` (or without the agent axis)."""
    return spaces.Dict(
        {t.name: box(t, t.per_agent_shape if squeeze_agents else t.per_env_shape) for t in spec.observations}
    )


def agent_keys(spec: EnvSpec, agent: int) -> dict[str, int]:
    """The observation keys agent ``agent`` carries, each with its row on the key's agent axis."""
    out: dict[str, int] = {}
    for t in spec.observations:
        if t.agents is not None and agent in t.agents:
            out[t.name] = t.agents.index(agent)
    return out


def agent_observation_space(spec: EnvSpec, agent: int) -> spaces.Dict:
    """One agent's observation: the keys it carries, without env and agent axes."""
    keys = agent_keys(spec, agent)
    return spaces.Dict({t.name: box(t, t.per_agent_shape) for t in spec.observations if t.name in keys})


def shared_observation_space(spec: EnvSpec) -> spaces.Dict:
    """The union of every agent's keys (zeros for a key an agent lacks) plus ``agent``, a one-hot of the
    agent's index: the observation of a policy shared by all agents of a heterogeneous team."""
    d: dict[str, spaces.Space[object]] = {t.name: box(t, t.per_agent_shape) for t in spec.observations}
    d["agent"] = spaces.Box(0.0, 1.0, shape=(spec.num_agents,), dtype=np.float32)
    return spaces.Dict(d)


def flatten_agents(spec: EnvSpec, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``[N, carriers, ...]`` per key → ``[N * A, ...]`` per key (zero rows for non-carriers) plus ``agent``."""
    n, a = next(iter(obs.values())).shape[0], spec.num_agents
    out: dict[str, np.ndarray] = {}
    for t in spec.observations:
        x = obs[t.name]
        assert t.agents is not None
        if len(t.agents) == a:
            out[t.name] = x.reshape((n * a,) + t.per_agent_shape)
        else:
            full = np.zeros((n, a) + t.per_agent_shape, dtype=t.dtype)
            full[:, list(t.agents)] = x
            out[t.name] = full.reshape((n * a,) + t.per_agent_shape)
    out["agent"] = np.tile(np.eye(a, dtype=np.float32), (n, 1))
    return out
