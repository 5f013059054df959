"""rsl-rl (``rsl-rl-lib`` 5.5): a ``VecEnv`` flattening (env, agent) and a Categorical action distribution.

The vec env has ``num_envs * num_agents`` rows (``env * num_agents + agent``) like :mod:`crona.sb3`;
observations are a ``TensorDict`` with one group per sensor key (zeros where an agent lacks the
sensor; images channel-first for rsl-rl's ``CNNModel``: ``pose`` ``[B, 4]``, ``depth`` ``[B, 1, 16, 16]``,
``rgb`` ``[B, 3, R, R]`` float in [0, 1], ``audio`` ``[B, 2, 65, 26]``, ``audio_wave`` ``[B, 32000]``,
``instruction`` ``[B, 384]``), ``agent`` (one-hot ``[B, A]``) and, when built with ``state=True``, ``state`` (the
centralized-training group, every state tensor flattened, ``[B, S]``). ``step`` takes actions
``[B, 1]`` (category indices, any dtype) and returns ``(obs, rewards [B], dones [B], extras)`` with
``extras["time_outs"]`` (truncated and not terminated) and ``extras["episode"]`` (``Episode/<metric>``
for the episodes that ended).

Use the distribution in rsl-rl's PPO as
``actor={"class_name": "MLPModel", ..., "distribution_cfg": {"class_name": "crona.rsl_rl:CategoricalDistribution"}}``
(or ``"crona.rsl_rl.CategoricalDistribution"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
import torch.nn as nn
from rsl_rl.env import VecEnv
from rsl_rl.modules.distribution import Distribution
from tensordict import TensorDict
from torch.distributions import Categorical

from crona.backend import Batch, Team, make_backend
from crona.spaces import flatten_agents
from crona.spec import EnvSpec


class CategoricalDistribution(Distribution):
    """``output_dim`` independent categorical actions of ``num_categories`` choices each (crona: 1 × 4).

    The model's MLP outputs ``output_dim * num_categories`` logits; samples are category indices
    as floats, shaped ``[..., output_dim]`` (rsl-rl stores actions as float tensors)."""

    def __init__(self, output_dim: int, num_categories: int = 4) -> None:
        super().__init__(output_dim)
        self.num_categories = num_categories
        self._distribution: Categorical | None = None
        self._logits: torch.Tensor | None = None

    def _reshape(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return mlp_output.reshape(*mlp_output.shape[:-1], self.output_dim, self.num_categories)

    def update(self, mlp_output: torch.Tensor) -> None:
        self._logits = self._reshape(mlp_output)
        self._distribution = Categorical(logits=self._logits, validate_args=False)

    def sample(self) -> torch.Tensor:
        assert self._distribution is not None
        sample: torch.Tensor = self._distribution.sample()  # type: ignore[no-untyped-call]
        return sample.float()

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return self._reshape(mlp_output).argmax(dim=-1).float()

    def as_deterministic_output_module(self) -> nn.Module:
        return _ArgmaxOutput(self.output_dim, self.num_categories)

    @property
    def input_dim(self) -> int:
        return int(self.output_dim) * self.num_categories

    @property
    def mean(self) -> torch.Tensor:
        """The most likely category per action (as float)."""
        assert self._logits is not None
        return self._logits.argmax(dim=-1).float()

    @property
    def std(self) -> torch.Tensor:
        """Standard deviation of the category index under the current probabilities."""
        assert self._distribution is not None
        p = self._distribution.probs
        idx = torch.arange(self.num_categories, device=p.device, dtype=p.dtype)
        m = (p * idx).sum(-1)
        return ((p * idx**2).sum(-1) - m**2).clamp_min(0).sqrt()

    @property
    def entropy(self) -> torch.Tensor:
        assert self._distribution is not None
        entropy: torch.Tensor = self._distribution.entropy()  # type: ignore[no-untyped-call]
        return entropy.sum(dim=-1)

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        assert self._logits is not None
        return (self._logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        assert self._distribution is not None
        lp: torch.Tensor = self._distribution.log_prob(outputs.long())  # type: ignore[no-untyped-call]
        return lp.sum(dim=-1)

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        old = Categorical(logits=old_params[0], validate_args=False)
        new = Categorical(logits=new_params[0], validate_args=False)
        kl: torch.Tensor = torch.distributions.kl_divergence(old, new)
        return kl.sum(dim=-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        """Small last-layer weights: near-uniform initial policy."""
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.orthogonal_(last.weight, gain=0.01)
        nn.init.zeros_(last.bias)


class _ArgmaxOutput(nn.Module):
    def __init__(self, output_dim: int, num_categories: int) -> None:
        super().__init__()
        self.output_dim = output_dim
        self.num_categories = num_categories

    def forward(self, mlp_output: torch.Tensor) -> torch.Tensor:
        shape = mlp_output.shape[:-1] + (self.output_dim, self.num_categories)
        return mlp_output.reshape(shape).argmax(dim=-1).float()


def observation_groups(
    spec: EnvSpec,
    observations: Mapping[str, np.ndarray],
    state: Mapping[str, np.ndarray] | None = None,
    device: str = "cpu",
) -> TensorDict:
    """A batch's observations (``[N, carriers, ...]`` per key) as the vec env's ``TensorDict`` of
    ``N * num_agents`` rows (see the module docs); ``state`` adds the ``state`` group."""
    flat = flatten_agents(spec, dict(observations))
    n = next(iter(observations.values())).shape[0]
    groups: dict[str, torch.Tensor] = {}
    for k, v in flat.items():
        if k == "depth":
            v = v[:, None]  # [B, 1, R, R]: one channel for rsl-rl's CNNModel
        elif k == "rgb":
            v = np.ascontiguousarray(v.transpose(0, 3, 1, 2), dtype=np.float32) / np.float32(255.0)
        elif k == "audio_wave":
            v = v.reshape(v.shape[0], -1)
        groups[k] = torch.from_numpy(v).to(device)
    if state:
        joined = np.concatenate([v.reshape(n, -1) for v in state.values()], axis=1)
        groups["state"] = torch.from_numpy(np.repeat(joined, spec.num_agents, axis=0)).to(device)
    return TensorDict(groups, batch_size=[n * spec.num_agents], device=device)


class CronaRslRlVecEnv(VecEnv):
    """See the module docs."""

    def __init__(
        self,
        scene: str,
        num_envs: int,
        team: Team = "crona",
        *,
        backend: str = "native",
        seed: int = 0,
        device: str = "cpu",
        **options: Any,
    ) -> None:
        self.backend = make_backend(scene, num_envs, team, backend=backend, seed=seed, **options)
        spec = self.backend.spec
        self.spec_ = spec
        self.envs = num_envs
        self.agents = spec.num_agents
        self.num_envs = num_envs * spec.num_agents
        self.num_actions = 1
        self.num_categories = spec.num_actions
        self.max_episode_length = spec.horizon
        self.device = device
        self.cfg: dict[str, Any] = {"scene": spec.scene, "team": team, "num_envs": num_envs, **options}
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self._obs = self._observations(self.backend.reset(seed))

    def _observations(self, b: Batch, final: bool = False) -> TensorDict:
        return observation_groups(
            self.spec_, b["final_observations"] if final else b["observations"], b["state"], self.device
        )

    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self, seed: int | None = None) -> TensorDict:
        self._obs = self._observations(self.backend.reset(seed))
        self.episode_length_buf.zero_()
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        a = actions.detach().reshape(self.envs, self.agents).round().long().cpu().numpy()
        b = self.backend.step(a)
        self._obs = self._observations(b)
        n = self.agents
        done = np.repeat(b["terminated"] | b["truncated"], n)
        time_outs = np.repeat(b["truncated"] & ~b["terminated"], n)
        self.episode_length_buf += 1
        done_t = torch.from_numpy(done).to(self.device)
        self.episode_length_buf[done_t] = 0
        extras: dict[str, Any] = {"time_outs": torch.from_numpy(time_outs).to(self.device)}
        env_done = b["terminated"] | b["truncated"]
        if env_done.any():
            extras["episode"] = {
                f"Episode/{k}": torch.from_numpy(v[env_done].astype(np.float32)) for k, v in b["metrics"].items()
            }
        reward = torch.from_numpy(np.repeat(b["reward"], n)).to(self.device)
        return self._obs, reward, done_t, extras

    def close(self) -> None:
        self.backend.close()
