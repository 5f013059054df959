#!/usr/bin/env python3
"""PPO with parameter sharing on crona, with rsl-rl (rsl-rl-lib 5.5).

crona.rsl_rl flattens (env, agent) into rsl-rl's env axis; observation groups are the sensor keys
(zeros where an agent lacks one) plus ``agent`` (one-hot). rsl-rl's CNNModel encodes the 2-D groups
(depth 1×16×16, audio 2×65×26) with a small CNN each and an MLP takes them with the 1-D groups; the
discrete action comes from crona.rsl_rl.CategoricalDistribution (rsl-rl ships only Gaussian and
Beta). Metrics go to a JSONL file, one line per iteration (format: baselines/README.md).

    python baselines/rsl_rl/train_ppo.py --scene studio --team crona --iterations 100 --out runs/rsl.jsonl
"""

from __future__ import annotations

import argparse
from typing import Any

import torch
from rsl_rl.runners import OnPolicyRunner

from crona.metrics import EpisodeWindow, JsonlWriter
from crona.rsl_rl import CronaRslRlVecEnv


class MetricsEnv(CronaRslRlVecEnv):
    """Feeds finished episodes (team return, metrics) to a window, one entry per env (not per agent)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.window = EpisodeWindow()
        self.returns = torch.zeros(self.envs, dtype=torch.float64)

    def step(self, actions: torch.Tensor) -> tuple[Any, torch.Tensor, torch.Tensor, dict[str, Any]]:
        obs, rew, dones, extras = super().step(actions)
        self.returns += rew[:: self.agents].double()
        env_done = dones[:: self.agents]
        if env_done.any():
            ep = extras["episode"]
            for j, i in enumerate(torch.nonzero(env_done).flatten().tolist()):
                metrics = {k.split("/", 1)[1]: float(v[j]) for k, v in ep.items()}
                self.window.add(float(self.returns[i]), metrics)
                self.returns[i] = 0
        return obs, rew, dones, extras


def train_cfg(groups: list[str], two_d: list[str], lr: float, steps: int) -> dict[str, Any]:
    cnn = {
        "depth": {"output_channels": [16, 32], "kernel_size": 3, "stride": [1, 2], "padding": "zeros"},
        "audio": {"output_channels": [16, 32, 32], "kernel_size": 3, "stride": 2, "padding": "zeros"},
    }
    model = {
        "class_name": "CNNModel" if two_d else "MLPModel",
        "hidden_dims": [128, 64],
        "activation": "elu",
        "obs_normalization": True,
    }
    if two_d:
        model["cnn_cfg"] = {k: cnn[k] for k in two_d}
    return {
        "num_steps_per_env": steps,
        "save_interval": 10**9,
        "obs_groups": {"actor": groups, "critic": groups},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": 4,
            "num_mini_batches": 4,
            "learning_rate": lr,
            "schedule": "fixed",
            "gamma": 0.99,
            "lam": 0.95,
            "entropy_coef": 0.01,
            "clip_param": 0.2,
        },
        "actor": {**model, "distribution_cfg": {"class_name": "crona.rsl_rl.CategoricalDistribution"}},
        "critic": dict(model),
        "logger": "tensorboard",
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", default="studio")
    p.add_argument("--team", default="crona")
    p.add_argument("--backend", default="native", choices=["native", "remote"])
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--n-steps", type=int, default=64, help="rollout length per env")
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: the machine is small and shared)")
    p.add_argument("--out", default="runs/rsl-rl-ppo.jsonl")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    env = MetricsEnv(args.scene, args.num_envs, args.team, backend=args.backend, seed=args.seed)
    obs = env.get_observations()
    groups = [k for k in obs.keys() if k != "state"]
    two_d = [k for k in groups if obs[k].dim() == 4]
    runner = OnPolicyRunner(env, train_cfg(groups, two_d, args.lr, args.n_steps), log_dir=None, device="cpu")
    writer = JsonlWriter(
        args.out, trainer="rsl_rl-ppo", scene=args.scene, team=args.team, backend=args.backend, seed=args.seed
    )
    per_iteration = args.n_steps * args.num_envs
    for it in range(1, args.iterations + 1):
        runner.learn(num_learning_iterations=1)
        writer.write(iteration=it, step=it * per_iteration, agent_steps=it * per_iteration * env.agents,
                     **env.window.summary())
    writer.close()
    env.close()
    last = writer.last
    print({k: last.get(k) for k in ("iteration", "step", "episodes", "success_rate", "spl", "return_mean", "wall_s")})


if __name__ == "__main__":
    main()
