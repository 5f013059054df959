#!/usr/bin/env python3
"""PPO with parameter sharing on crona, with Stable-Baselines3.

One policy for every agent of the team: crona.sb3 flattens (env, agent) into SB3's env axis, each
agent observing the union of the team's sensors (zeros for what it lacks) plus a one-hot of its index.
A small CNN encodes depth (16×16) and the binaural spectrogram (2×65×26), which SB3's default
NatureCNN cannot take. Metrics go to a JSONL file, one line per rollout (format: baselines/README.md),
the model beside it (--out runs/sb3.jsonl: runs/sb3.zip), and one progress line per rollout to stdout.

    python baselines/sb3/train_ppo.py --scene studio --team crona --timesteps 200000 --out runs/sb3.jsonl
    python baselines/sb3/train_ppo.py --load runs/sb3.zip --iterations 0 --evaluate --out runs/sb3.jsonl
    python baselines/sb3/train_ppo.py --policy random --iterations 20 --out runs/random.jsonl
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

import crona
from crona._native import store_default_path
from crona.metrics import EpisodeWindow, JsonlWriter, progress_line, read_curve, run_random, trained_budget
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
                nn.Conv2d(1, 16, 3, padding=1),
                nn.ReLU(),
                nn.Conv2d(16, 32, 3, stride=2, padding=1),
                nn.ReLU(),
                nn.Flatten(),
                nn.Linear(32 * math.ceil(r / 2) ** 2, 64),
                nn.ReLU(),
            )
            width += 64
        if "audio" in s:
            self.encoders["audio"] = nn.Sequential(
                nn.Conv2d(2, 16, (5, 3), stride=(2, 1), padding=(2, 1)),
                nn.ReLU(),  # 65×26 -> 33×26
                nn.Conv2d(16, 32, 3, stride=2, padding=1),
                nn.ReLU(),  # -> 17×13
                nn.Conv2d(32, 32, 3, stride=2, padding=1),
                nn.ReLU(),  # -> 9×7
                nn.Flatten(),
                nn.Linear(32 * 9 * 7, 64),
                nn.ReLU(),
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
    """One JSONL line per rollout over the episodes that ended in it (agent 0's row of each env), and
    one progress line (unless quiet)."""

    def __init__(self, writer: JsonlWriter, num_agents: int, iterations: int, quiet: bool = False) -> None:
        super().__init__()
        self.writer, self.num_agents, self.iterations, self.quiet = writer, num_agents, iterations, quiet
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
        if not self.quiet:
            print(progress_line(row, self.iterations), flush=True)


class Formatter(argparse.RawDescriptionHelpFormatter):
    """The module docs as written, and the default of every option that takes a value."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" not in text and not any(action.default is v for v in (None, False, argparse.SUPPRESS)):
            text += " (default: %(default)s)"
        return text


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=Formatter)
    p.add_argument("--scene", default="studio", help="benchmark scene (studio, corridor, apartment, ranch, maze)")
    p.add_argument("--team", default="crona", help="team preset (single, vla, ala, avla, crona) or sensors per agent")
    p.add_argument(
        "--backend",
        default="native",
        choices=["native", "remote"],
        help="native: in-process envs; remote: envs on a crona server ($CRONA_CONNECT)",
    )
    p.add_argument(
        "--num-envs", type=int, default=16, help="envs stepped together (each of the team's agents is a row)"
    )
    p.add_argument(
        "--n-steps", type=int, default=128, help="rollout length per env (one iteration: n-steps x num-envs env steps)"
    )
    p.add_argument("--timesteps", type=int, default=200_000, help="agent-steps to train")
    p.add_argument(
        "--iterations",
        type=int,
        default=None,
        help="rollouts to train (default: as many as --timesteps fill; 0 with --load: evaluate only)",
    )
    p.add_argument("--policy", default="ppo", choices=["ppo", "random"], help="ppo, or the random-policy reference")
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate")
    p.add_argument("--seed", type=int, default=0, help="seed of the envs, the network and the sampling")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: the machine is small and shared)")
    p.add_argument(
        "--out",
        default="runs/sb3-ppo.jsonl",
        help="metrics JSONL, one line per iteration (format: baselines/README.md)",
    )
    p.add_argument(
        "--model",
        default=None,
        help="where the trained model is saved (default: beside --out, its name with .zip: runs/sb3-ppo.zip)",
    )
    p.add_argument("--no-save", action="store_true", help="do not save the model")
    p.add_argument(
        "--load", default=None, metavar="MODEL", help="start from this saved model (.zip; default: a fresh one)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line per iteration")
    p.add_argument(
        "--evaluate",
        action="store_true",
        help="then evaluate the policy on the scene's fixed test episodes (crona.eval) and store the result: "
        "native: in --store; remote: in the server's store (crona serve --store)",
    )
    p.add_argument("--method", default=None, help="leaderboard name (default: sb3-ppo / sb3-random)")
    p.add_argument(
        "--store",
        default=None,
        help="result store --evaluate writes (native backend; default: $CRONA_STORE, else "
        "~/.local/share/crona/results.sqlite)",
    )
    return p


def main() -> None:
    args = parser().parse_args()
    if args.load is not None and args.policy == "random":
        raise SystemExit("train_ppo.py: --load takes a PPO model; the random policy has none")
    torch.set_num_threads(args.threads)
    env = CronaSB3VecEnv(args.scene, args.num_envs, args.team, backend=args.backend, seed=args.seed)
    a = env.agents
    rollout = args.n_steps * env.num_envs
    if args.iterations is not None:
        iterations = args.iterations
    else:
        iterations = max(1, args.timesteps // rollout)
    if iterations == 0 and args.load is None:
        raise SystemExit("train_ppo.py: --iterations 0 trains nothing: give --load MODEL to evaluate a saved model")
    model_path = (
        None if args.no_save or args.policy == "random" else Path(args.model or Path(args.out).with_suffix(".zip"))
    )
    # Evaluating a loaded model without training leaves an earlier run's metrics as they are.
    writer = JsonlWriter(
        args.out if iterations > 0 else None,
        trainer=f"sb3-{args.policy}",
        scene=args.scene,
        team=args.team,
        backend=args.backend,
        seed=args.seed,
    )
    model = None
    if args.policy == "random":
        last = run_random(
            env.backend,
            writer,
            iterations,
            args.n_steps,
            seed=args.seed,
            on_row=None if args.quiet else lambda row: print(progress_line(row, iterations), flush=True),
        )
    else:
        if args.load is not None:
            model = PPO.load(
                args.load, env=env, device="cpu", custom_objects={"n_steps": args.n_steps, "learning_rate": args.lr}
            )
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
        if iterations > 0:
            cb = JsonlCallback(writer, a, iterations, quiet=args.quiet)
            model.learn(total_timesteps=iterations * rollout, callback=cb)
        last = writer.last
        if model_path is not None and iterations > 0:
            model_path.parent.mkdir(parents=True, exist_ok=True)
            model.save(model_path)
    writer.close()
    env.close()
    if iterations > 0:
        print(
            {k: last.get(k) for k in ("iteration", "step", "episodes", "success_rate", "spl", "return_mean", "wall_s")}
        )
        print(
            f"metrics: {args.out}"
            + (f"; model: {model_path} (--load {model_path} to go on or evaluate)" if model_path is not None else "")
        )
    if args.evaluate:
        from crona.eval import evaluate, random_policy, sb3_policy

        policy = random_policy(args.seed) if model is None else sb3_policy(model)
        store = (args.store or store_default_path()) if args.backend == "native" else None
        checkpoint = model_path if model_path is not None and iterations > 0 else args.load
        # Each update: n_epochs passes over the rollout in mini-batches of batch_size.
        per_update = 0 if model is None else model.n_epochs * math.ceil(model.n_steps * model.n_envs / model.batch_size)
        native = args.backend == "native"
        results = evaluate(
            policy,
            [args.scene],
            args.team,
            method=args.method or f"sb3-{args.policy}",
            backend=args.backend,
            training_seed=args.seed,
            config=vars(args),
            curve=read_curve(args.out),
            checkpoint=str(Path(checkpoint).resolve()) if checkpoint else None,
            store=store,
            budget=trained_budget(args.out, per_update) if native else None,
            model_params=sum(p.numel() for p in model.policy.parameters()) if native and model is not None else None,
        )
        for scene, r in results.items():
            m = r["means"]
            where = (
                f"in {store} (crona leaderboard --store {store})"
                if store
                else "by the server in its store (crona serve --store)"
            )
            print(
                f"evaluation on {scene}: {r['episodes']} episodes, succ {100 * m['succ']:.1f} %, "
                f"spl {m['spl']:.3f}, stored as evaluation {r['evaluation_id']} {where}"
            )


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    _ = crona  # the package registers its envs on import
    main()
