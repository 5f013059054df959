"""A Gymnasium ``VectorEnv`` over a backend: one env = one team, actions ``[num_envs, num_agents]``.

Autoreset, declared in ``metadata["autoreset_mode"]``:

- ``SAME_STEP`` (default, the core's own mode, exact and fast): an env that ends on a step returns
  its new episode's first observation; the finished episode's last observation is in
  ``infos["final_obs"]`` (a dict of ``[N, ...]`` arrays, rows valid where ``infos["_final_obs"]``)
  and its metrics in ``infos["final_info"]``.
- ``NEXT_STEP``: an env that ends returns its last observation; on the next step its action is
  ignored and it returns the new episode's first observation with reward 0. Built on the core's
  same-step reset: the step after an episode ended holds that env (``Backend.step(..., hold=)``),
  so it shows the first observation the core made when the last episode ended while the others
  step. The same envs, seeds and episodes as ``SAME_STEP``, in one batched step (plus a copy of
  the rows of the envs that end).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crona.backend import Backend, Batch, Team, make_backend
from crona.errors import ConfigError
from crona.spaces import env_observation_space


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

        self.backend: Backend = make_backend(scene, num_envs, team, backend=backend, seed=seed, **options)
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
        #: NEXT_STEP: the envs whose episode ended on the last step (held on the next).
        self._pending = np.zeros(num_envs, dtype=bool)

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
        b = self.backend.reset(seed)
        return self._obs(b["observations"]), self._info(b)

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
        # Envs that ended on the last step stand still now: they show the first observation of
        # their next episode (made when the last one ended), with reward 0 and no flags.
        hold = self._pending
        b = self.backend.step(actions, hold=hold) if hold.any() else self.backend.step(actions)
        done = b["terminated"] | b["truncated"]
        observations = b["observations"]
        if done.any():
            # Envs that end show their episode's last observation now, the next one's first on
            # the next step. New arrays: a copy=False backend's own must keep the first.
            batch: dict[str, Any] = dict(b)
            observations = {}
            for k, v in b["observations"].items():
                v = v.copy()
                v[done] = b["final_observations"][k][done]
                observations[k] = v
            episode_id = b["episode_id"].copy()
            episode_id[done] = b["final_episode_id"][done]
            batch["episode_id"] = episode_id
            b = batch  # type: ignore[assignment]
        self._pending = done
        return self._obs(observations), b["reward"], b["terminated"], b["truncated"], self._info(b)

    def close_extras(self, **kwargs: Any) -> None:
        self.backend.close()
