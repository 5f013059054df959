"""Evaluate any Python policy on crona's fixed test episodes, as the leaderboard does.

>>> from crona.eval import evaluate, sb3_policy
>>> results = evaluate(sb3_policy(model), scenes=["studio"], team="crona", method="sb3-ppo")

(``rsl_rl_policy(runner.get_inference_policy())`` does the same for an rsl-rl model.)

An evaluation plays each scene's val split once per episode in its fixed order, each episode with
its own seed, through an *evaluation env*: in-process (``backend="native"``, the result is
written to the SQLite store at ``store``, default ``$CRONA_STORE`` or
``~/.local/share/crona/results.sqlite``) or an evaluation session on a crona server
(``backend="remote"``: the server records every episode and writes its own store, ``crona serve
--store``). Either refuses reseeding, resetting again and stepping past the end
(:class:`crona.ForbiddenError`), and neither exposes the state group. ``crona leaderboard`` ranks
what the store holds.

A policy is any callable ``policy(observations, spec) -> actions``: ``observations`` is the batch's
dict of arrays (``[num_envs, carriers, ...]`` per key), ``actions`` an integer array
``[num_envs, num_agents]``. If it has ``episode_start(envs)``, that is called with a bool mask of
the envs that began a new episode (after every step; all envs after the reset), for recurrent
policies.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from crona._native import METRIC_NAMES, SCENES, eval_plan, store_default_path, store_insert
from crona.backend import Team
from crona.errors import ConfigError
from crona.spaces import flatten_agents
from crona.spec import EnvSpec

POLICY_MODES = ("deterministic", "sampled")


class Policy(Protocol):
    def __call__(self, observations: Mapping[str, npt.NDArray[Any]], spec: EnvSpec) -> npt.ArrayLike: ...


def random_policy(seed: int = 0) -> Callable[[Mapping[str, npt.NDArray[Any]], EnvSpec], npt.NDArray[np.uint8]]:
    """Uniformly random actions from a seeded generator (a reference row for the leaderboard)."""
    rng = np.random.default_rng(seed)

    def act(observations: Mapping[str, npt.NDArray[Any]], spec: EnvSpec) -> npt.NDArray[np.uint8]:
        return rng.integers(0, spec.num_actions, size=(spec.num_envs, spec.num_agents), dtype=np.uint8)

    return act


def sb3_policy(
    model: Any, *, deterministic: bool = True
) -> Callable[[Mapping[str, npt.NDArray[Any]], EnvSpec], npt.NDArray[Any]]:
    """A Stable-Baselines3 model trained on :class:`crona.sb3.CronaSB3VecEnv` (one shared policy over
    the flattened (env, agent) rows) as a policy."""

    def act(observations: Mapping[str, npt.NDArray[Any]], spec: EnvSpec) -> npt.NDArray[Any]:
        flat = flatten_agents(spec, dict(observations))
        actions, _ = model.predict(flat, deterministic=deterministic)
        return np.asarray(actions).reshape(spec.num_envs, spec.num_agents)

    return act


def rsl_rl_policy(
    policy: Any, *, deterministic: bool = True, device: str = "cpu"
) -> Callable[[Mapping[str, npt.NDArray[Any]], EnvSpec], npt.NDArray[Any]]:
    """An rsl-rl policy trained on :class:`crona.rsl_rl.CronaRslRlVecEnv` (one shared policy over the
    flattened (env, agent) rows, actions from :class:`crona.rsl_rl.CategoricalDistribution`) as a
    policy: ``policy`` is ``OnPolicyRunner.get_inference_policy()`` (or any module taking the vec
    env's observation ``TensorDict``); ``deterministic=False`` samples its actions."""
    import torch

    from crona.rsl_rl import observation_groups

    def act(observations: Mapping[str, npt.NDArray[Any]], spec: EnvSpec) -> npt.NDArray[Any]:
        groups = observation_groups(spec, observations, device=device)
        with torch.inference_mode():
            actions = policy(groups) if deterministic else policy(groups, stochastic_output=True)
        return np.asarray(actions.reshape(spec.num_envs, spec.num_agents).round().long().cpu().numpy())

    return act


def _scenes(scenes: str | Sequence[str]) -> list[str]:
    if isinstance(scenes, str):
        scenes = list(SCENES) if scenes == "all" else [s.strip() for s in scenes.split(",")]
    out = [s.lower() for s in scenes]
    unknown = [s for s in out if s not in SCENES]
    if unknown or not out:
        raise ConfigError(f"scenes: unknown {unknown or 'none given'}; allowed: {', '.join(SCENES)} or 'all'")
    return out


class _Bar:
    """A one-line progress bar on stderr (episodes recorded / total)."""

    def __init__(self, label: str, total: int, show: bool) -> None:
        self.label, self.total, self.show, self.last = label, total, show and sys.stderr.isatty(), -1.0

    def update(self, done: int) -> None:
        now = time.monotonic()
        if not self.show or (now - self.last < 0.2 and done < self.total):
            return
        self.last = now
        width = 30
        filled = width * done // max(self.total, 1)
        sys.stderr.write(f"\r{self.label:<28} [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} episodes")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _play(
    policy: Policy, backend: Any, spec: EnvSpec, progress: Callable[[], tuple[int, int]], bar: _Bar
) -> list[tuple[int, dict[str, float]]]:
    """Steps until the evaluation is complete; returns (episode_id, metrics) of every episode's
    first play, in the plan's order (env i's k-th episode is the plan's episode i + k·N)."""
    n = spec.num_envs
    start = getattr(policy, "episode_start", None)
    b = backend.reset()
    if start is not None:
        start(np.ones(n, dtype=bool))
    plays = np.zeros(n, dtype=np.int64)
    found: dict[int, tuple[int, dict[str, float]]] = {}
    total = progress()[1]
    while progress()[0] < total:
        b = backend.step(policy(b["observations"], spec))
        done = b["terminated"] | b["truncated"]
        for i in np.flatnonzero(done):
            index = int(i + plays[i] * n)
            plays[i] += 1
            if index < total:
                found[index] = (int(b["final_episode_id"][i]), {m: float(b["metrics"][m][i]) for m in METRIC_NAMES})
        if start is not None:
            start(done)
        bar.update(progress()[0])
    return [found[k] for k in sorted(found)]


def _summary(
    scene: str, episodes: list[tuple[int, dict[str, float]]], evaluation_id: int, replaced: dict[str, Any] | None = None
) -> dict[str, Any]:
    means = {m: float(np.mean([e[1][m] for e in episodes])) for m in METRIC_NAMES}
    return {
        "scene": scene,
        "episodes": len(episodes),
        "means": means,
        "evaluation_id": evaluation_id,
        "replaced": replaced,
        "per_episode": [{"episode_id": i, **m} for i, m in episodes],
    }


def evaluate(
    policy: Policy,
    scenes: str | Sequence[str] = "all",
    team: Team = "crona",
    *,
    method: str,
    backend: str = "native",
    num_envs: int = 16,
    policy_mode: str = "deterministic",
    training_seed: int | None = None,
    checkpoint: str | None = None,
    config: Mapping[str, Any] | None = None,
    curve: Sequence[Mapping[str, float]] | None = None,
    store: str | None = None,
    progress: bool = True,
    budget: Mapping[str, int] | None = None,
    model_params: int | None = None,
    **options: Any,
) -> dict[str, dict[str, Any]]:
    """Evaluates ``policy`` on every scene of ``scenes`` (``"all"``, a name, or a list) with a team
    and records the results (see the module doc). ``policy_mode`` says how the policy acts
    (``"deterministic"`` or ``"sampled"``); ``training_seed``, ``checkpoint`` and ``config`` describe
    the run on the leaderboard, ``curve`` (``[{"step", "succ", "ret"}, ...]``) its training curve,
    ``budget`` (``{"env_steps", "updates", "optimizer_steps"}``: what it was trained with; rows of
    different budgets are never ranked as one) and ``model_params`` (its parameter count, the
    leaderboard's Size) — these three are stored by the native backend only. Other options go to the backend (``depth_resolution``, and for
    ``remote`` ``connect``, ``timeout_s``, ...). Returns per scene: ``episodes``, ``means`` (every
    metric), ``evaluation_id`` (the store's id; 0 when the server keeps no store), ``replaced`` and
    ``per_episode``.

    The same run (method, ``training_seed``, checkpoint, training budget) evaluated again on a scene
    with the same team, policy mode and protocol version replaces its earlier evaluation: the native
    backend then prints a line on stderr saying which (and when it was stored) and returns it as
    ``replaced`` (``{"id", "created", "episodes", "succ", "message"}``, else None); a remote
    evaluation's server logs it (``replaced`` is None there)."""
    if not isinstance(method, str) or not method:
        raise ConfigError("method: the leaderboard name of what is evaluated, a non-empty string")
    if policy_mode not in POLICY_MODES:
        raise ConfigError(f"policy_mode: is {policy_mode!r}; allowed: {', '.join(POLICY_MODES)}")
    if backend not in ("native", "remote"):
        raise ConfigError(f"backend: is {backend!r}; allowed: native, remote")
    if backend == "remote" and store is not None:
        raise ConfigError("store: a remote evaluation is stored by the server (`crona serve --store PATH`), not here")
    if backend == "remote" and (budget is not None or model_params is not None):
        raise ConfigError(
            "budget, model_params: recorded by native evaluations only (an evaluation "
            "session's request has no field for them yet); use backend='native'"
        )
    budget_record = _budget(budget)
    if model_params is not None and (not isinstance(model_params, int) or model_params < 0):
        raise ConfigError(f"model_params: is {model_params!r}; allowed: a parameter count ≥ 0")
    forbidden = {"split", "order", "seed", "state", "horizon", "evaluation"} & set(options)
    if forbidden:
        raise ConfigError(f"{', '.join(sorted(forbidden))}: fixed by the evaluation protocol; leave unset")
    results: dict[str, dict[str, Any]] = {}
    for scene in _scenes(scenes):
        if backend == "native":
            results[scene] = _evaluate_native(
                policy,
                scene,
                team,
                num_envs,
                policy_mode,
                store,
                progress,
                dict(
                    method=method,
                    seed=training_seed,
                    checkpoint=checkpoint,
                    checkpoint_hash=None,
                    config=dict(config) if config is not None else None,
                    source="python",
                    curve=[
                        {"step": int(p["step"]), "succ": float(p["succ"]), "ret": float(p["ret"])} for p in curve or []
                    ],
                    budget=budget_record,
                    model_params=model_params,
                ),
                options,
            )
        else:
            results[scene] = _evaluate_remote(
                policy,
                scene,
                team,
                num_envs,
                progress,
                dict(
                    method=method,
                    training_seed=training_seed,
                    policy_mode=policy_mode,
                    checkpoint=checkpoint,
                    config=dict(config) if config is not None else None,
                    source="python",
                ),
                options,
            )
    return results


def _budget(budget: Mapping[str, int] | None) -> dict[str, int] | None:
    """A training budget as the store keeps it, checked."""
    if budget is None:
        return None
    keys = ("env_steps", "updates", "optimizer_steps")
    if not isinstance(budget, Mapping) or set(budget) != set(keys):
        raise ConfigError(f"budget: is {budget!r}; allowed: a mapping of exactly {', '.join(keys)}")
    if not all(isinstance(budget[k], int) and budget[k] >= 0 for k in keys):
        raise ConfigError(f"budget: is {dict(budget)!r}; every value must be an int ≥ 0")
    return {k: int(budget[k]) for k in keys}


def _evaluate_native(
    policy: Policy,
    scene: str,
    team: Team,
    num_envs: int,
    mode: str,
    store: str | None,
    progress: bool,
    submission: dict[str, Any],
    options: dict[str, Any],
) -> dict[str, Any]:
    from crona.native import NativeBackend

    plan_size = _val_episodes(scene)
    backend = NativeBackend(
        scene, min(num_envs, plan_size), team, split="val", order="sequential", evaluation=True, **options
    )
    try:
        env = backend.env
        bar = _Bar(f"{submission['method']} on {scene}", plan_size, progress)
        episodes = _play(policy, backend, backend.spec, lambda: env.eval_progress or (0, 0), bar)
        record = env.eval_record(mode)
        assert record is not None, "the evaluation completed, so it has a record"
        evaluation_id, replaced = store_insert(store or store_default_path(), json.dumps(submission), record)
    finally:
        backend.close()
    if replaced is not None:
        print(f"crona.eval: evaluation {evaluation_id} {replaced['message']}", file=sys.stderr)
    return _summary(scene, episodes, evaluation_id, replaced)


def _evaluate_remote(
    policy: Policy,
    scene: str,
    team: Team,
    num_envs: int,
    progress: bool,
    evaluation: dict[str, Any],
    options: dict[str, Any],
) -> dict[str, Any]:
    from crona.remote import RemoteBackend

    plan_size = _val_episodes(scene)
    backend = RemoteBackend(scene, min(num_envs, plan_size), team, evaluation=evaluation, **options)
    try:
        assert backend.eval_plan is not None, "an evaluation session has a plan"
        total = len(backend.eval_plan["episode_ids"])

        def done() -> tuple[int, int]:
            p = backend.eval_progress
            return (int(p["episodes_done"]), total) if p else (0, total)

        bar = _Bar(f"{evaluation['method']} on {scene}", total, progress)
        episodes = _play(policy, backend, backend.spec, done, bar)
        p = backend.eval_progress or {}
        if p.get("store_error"):
            print(f"crona.eval: the server could not store the result: {p['store_error']}", file=sys.stderr)
        evaluation_id = int(p.get("result_id", 0))
    finally:
        backend.close()
    return _summary(scene, episodes, evaluation_id)


def _val_episodes(scene: str) -> int:
    return len(eval_plan(scene)["episode_ids"])


__all__ = ["POLICY_MODES", "Policy", "evaluate", "random_policy", "rsl_rl_policy", "sb3_policy"]
