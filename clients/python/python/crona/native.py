"""The in-process backend: ``crona._native.NativeVecEnv`` behind the :class:`crona.backend.Backend` interface."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from crona._native import NativeVecEnv
from crona.backend import Batch, Team
from crona.errors import ConfigError
from crona.spec import EnvSpec

#: The options of the native backend (besides scene, num_envs, team and seed).
OPTIONS = ("split", "horizon", "state", "order", "depth_resolution", "threads", "ir_cache_mb", "evaluation", "copy")
#: Options only the remote backend takes.
_REMOTE_ONLY = ("connect", "servers", "timeout_s", "make_timeout_s", "zenoh_config", "shared_memory")


#: What each argument takes (checked here: the native module's own type errors do not name the argument).
_KINDS: dict[str, tuple[Any, str]] = {
    "scene": (str, "a scene name"),
    "team": (object, "a preset, a string like 'depth+pose,audio+pose' or one entry per agent"),
    "num_envs": (int, "an int"),
    "seed": (int, "an int"),
    "split": (str, "'train' or 'val'"),
    "horizon": (int | None, "an int or None"),
    "state": (bool, "True or False"),
    "order": (str, "'random' or 'sequential'"),
    "depth_resolution": (int, "an int"),
    "threads": (int | None, "an int or None"),
    "ir_cache_mb": (int | None, "an int (MB) or None"),
    "evaluation": (bool, "True or False"),
    "copy": (bool, "True or False"),
}


def _check_kinds(args: dict[str, Any]) -> None:
    for name, value in args.items():
        kind, what = _KINDS.get(name, (object, ""))
        if isinstance(value, np.integer):
            value = int(value)
        wrong_bool = isinstance(value, bool) and kind is not bool  # True is an int to Python, not here
        if wrong_bool or not isinstance(value, kind):
            raise ConfigError(f"{name}: is {value!r}, must be {what}")


def _build(args: dict[str, Any]) -> NativeVecEnv:
    """The native env; a wrong option type is a :class:`ConfigError` like every other bad option."""
    _check_kinds(args)
    try:
        return NativeVecEnv(**args)
    except TypeError as e:  # PyO3's argument conversion (what the checks above do not catch)
        raise ConfigError(f"native backend: {e}") from None


class NativeBackend:
    """In-process envs over crona-sim. Options are validated at construction; pickling keeps only
    the options, and an unpickled copy builds its envs on first use (it must be reset before stepping)."""

    def __init__(self, scene: str, num_envs: int, team: Team = "crona", *, seed: int = 0, **options: Any) -> None:
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            remote = [o for o in unknown if o in _REMOTE_ONLY]
            hint = f" ({', '.join(remote)}: options of the remote backend, backend='remote')" if remote else ""
            raise ConfigError(
                f"native backend: unknown option(s) {', '.join(unknown)}{hint}; allowed: {', '.join(sorted(OPTIONS))}"
            )
        if not isinstance(team, str):
            try:
                team = [a if isinstance(a, str) else list(a) for a in team]
            except TypeError:
                raise ConfigError(
                    f"team: is {team!r}; expected a preset (single, vla, ala, avla, crona), a string like "
                    "'depth+pose,audio+pose' or one entry per agent"
                ) from None
        self._args: dict[str, Any] = dict(scene=scene, num_envs=num_envs, team=team, seed=seed, **options)
        self._env: NativeVecEnv | None = _build(self._args)
        self._spec: EnvSpec | None = None

    @property
    def env(self) -> NativeVecEnv:
        """The native env (built now if this is an unpickled copy)."""
        if self._env is None:
            self._env = _build(self._args)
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
