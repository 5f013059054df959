#!/usr/bin/env python3
"""PPO with parameter sharing on crona, with Stable-Baselines3.

One policy for every agent of the team: crona.sb3 flattens (env, agent) into SB3's env axis, each
agent observing the union of the team's sensors (zeros for what it lacks) plus a one-hot of its index.
A small CNN encodes depth (16×16) and the binaural spectrogram (2×65×26), which SB3's default
NatureCNN cannot take. Metrics go to a JSONL file, one line per rollout (format: baselines/README.md).

    python baselines/sb3/train_ppo.py --scene studio --team crona --timesteps 200000 --out runs/sb3.jsonl
    python baselines/sb3/train_ppo.py --policy random --iterations 20 --out runs/random.jsonl
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

import crona
from crona.metrics import EpisodeWindow, JsonlWriter, run_random
from crona.sb3 import CronaSB3VecEnv


class CronaExtractor(BaseFeaturesExtractor):
    """CNNs for depth and audio, linear layers for the instruction; pose scaled; all concatenated."""

    def __init__(self, observation_space: gym.spaces.Dict, horizon: int = 500, features_dim: int = 128) -> None:
        super().__init__(observation_space, features_dim)
        s = observation_space.spaces
        self.encoders = nn.ModuleDict()
        width = 0
        if "depth" in s:
            r = s["depth"].shape[-1]
            self.encoders["depth"] = nn.Sequential(
                nn.Unflatten(1, (1, r)),  # [B, R, R] -> [B, 1, R, R]
                nn.Conv2d(1, 16, 3, padding=1), nn.ReLU(),
                nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
                nn.Flatten(), nn.Linear(32 * math.ceil(r / 2) ** 2, 64), nn.ReLU(),
            )
            width += 64
        if "audio" in s:
            self.encoders["audio"] = nn.Sequential(
                nn.Conv2d(2, 16, (5, 3), stride=(2, 1), padding=(2, 1)), nn.ReLU(),   # 65×26 -> 33×26
                nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),                 # -> 17×13
                nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),                 # -> 9×7
                nn.Flatten(), nn.Linear(32 * 9 * 7, 64), nn.ReLU(),
            )
            width += 64
        if "instruction" in s:
            self.encoders["instruction"] = nn.Sequential(nn.Linear(s["instruction"].shape[0], 32), nn.ReLU())
            width += 32
        self.register_buffer("pose_scale", torch.tensor([0.1, 0.1, 1 / math.pi, 1.0 / horizon]))
        width += 4 + s["agent"].shape[0]
        self.head = nn.Sequential(nn.Linear(width, features_dim), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = [enc(obs[k]) for k, enc in self.encoders.items()]
        parts.append(obs["pose"] * self.pose_scale)
        parts.append(obs["agent"])
        return self.head(torch.cat(parts, dim=1))


class JsonlCallback(BaseCallback):
    """One JSONL line per rollout over the episodes that ended in it (agent 0's row of each env)."""

    def __init__(self, writer: JsonlWriter, num_agents: int) -> None:
        super().__init__()
        self.writer, self.num_agents = writer, num_agents
        self.window = EpisodeWindow()
        self.iteration = 0

    def _on_step(self) -> bool:
        for k, info in enumerate(self.locals["infos"]):
            if k % self.num_agents == 0 and "episode" in info:
                self.window.add(info["episode"]["r"], info["metrics"])
        return True

    def _on_rollout_end(self) -> None:
        self.iteration += 1
        agent_steps = int(self.num_timesteps)
        row = self.writer.write(
            iteration=self.iteration,
            step=agent_steps // self.num_agents,
            agent_steps=agent_steps,
            **self.window.summary(),
        )
        if self.verbose:
            print(row, flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", default="studio")
    p.add_argument("--team", default="crona")
    p.add_argument("--backend", default="native", choices=["native", "remote"])
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--n-steps", type=int, default=128, help="rollout length per env")
    p.add_argument("--timesteps", type=int, default=200_000, help="agent-steps to train")
    p.add_argument("--iterations", type=int, default=None, help="rollouts to train (overrides --timesteps)")
    p.add_argument("--policy", default="ppo", choices=["ppo", "random"])
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: the machine is small and shared)")
    p.add_argument("--out", default="runs/sb3-ppo.jsonl")
    p.add_argument("--verbose", action="store_true")
    p.add_argument("--evaluate", action="store_true",
                   help="then evaluate the policy on the scene's fixed test episodes (crona.eval) and store the result")
    p.add_argument("--method", default=None, help="leaderboard name (default: sb3-ppo / sb3-random)")
    p.add_argument("--store", default=None, help="result store for --evaluate (native backend; default $CRONA_STORE)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    env = CronaSB3VecEnv(args.scene, args.num_envs, args.team, backend=args.backend, seed=args.seed)
    a = env.agents
    rollout = args.n_steps * env.num_envs
    iterations = args.iterations if args.iterations is not None else max(1, args.timesteps // rollout)
    writer = JsonlWriter(
        args.out, trainer=f"sb3-{args.policy}", scene=args.scene, team=args.team, backend=args.backend, seed=args.seed
    )
    if args.policy == "random":
        last = run_random(env.backend, writer, iterations, args.n_steps, seed=args.seed)
    else:
        model = PPO(
            "MultiInputPolicy",
            env,
            n_steps=args.n_steps,
            batch_size=min(256, rollout),
            n_epochs=4,
            learning_rate=args.lr,
            gamma=0.99,
            gae_lambda=0.95,
            ent_coef=0.01,
            clip_range=0.2,
            policy_kwargs=dict(
                features_extractor_class=CronaExtractor,
                features_extractor_kwargs=dict(horizon=env.spec_.horizon),
                net_arch=dict(pi=[64], vf=[64]),
            ),
            seed=args.seed,
            device="cpu",
            verbose=0,
        )
        cb = JsonlCallback(writer, a)
        cb.verbose = int(args.verbose)
        model.learn(total_timesteps=iterations * rollout, callback=cb)
        last = writer.last
    writer.close()
    env.close()
    print({k: last.get(k) for k in ("iteration", "step", "episodes", "success_rate", "spl", "return_mean", "wall_s")})
    if args.evaluate:
        from crona.eval import evaluate, random_policy, sb3_policy

        policy = random_policy(args.seed) if args.policy == "random" else sb3_policy(model)
        results = evaluate(
            policy, [args.scene], args.team, method=args.method or f"sb3-{args.policy}", backend=args.backend,
            training_seed=args.seed, config=vars(args), curve=read_curve(args.out),
            store=args.store if args.backend == "native" else None,
        )
        for scene, r in results.items():
            m = r["means"]
            print(f"evaluation on {scene}: {r['episodes']} episodes, succ {100 * m['succ']:.1f} %, "
                  f"spl {m['spl']:.3f}, stored as evaluation {r['evaluation_id']}")


def read_curve(path: str) -> list[dict[str, float]]:
    """The training curve (agent-steps, success rate, mean return) of a metrics JSONL file."""
    import json

    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return [{"step": int(r["agent_steps"]), "succ": float(r.get("success_rate") or 0.0),
             "ret": float(r.get("return_mean") or 0.0)} for r in rows if "agent_steps" in r]


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    _ = crona  # the package registers its envs on import
    main()
