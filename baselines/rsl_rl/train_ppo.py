#!/usr/bin/env python3
"""PPO with parameter sharing on crona, with rsl-rl (rsl-rl-lib 5.5).

crona.rsl_rl flattens (env, agent) into rsl-rl's env axis; observation groups are the sensor keys
(zeros where an agent lacks one) plus ``agent`` (one-hot). rsl-rl's CNNModel encodes the 2-D groups
(depth 1×16×16, audio 2×65×26) with a small CNN each and an MLP takes them with the 1-D groups; the
discrete action comes from crona.rsl_rl.CategoricalDistribution (rsl-rl ships only Gaussian and
Beta). Metrics go to a JSONL file, one line per iteration (format: baselines/README.md), the model
beside it (--out runs/rsl.jsonl: runs/rsl.pt), and one progress line per iteration to stdout.

    python baselines/rsl_rl/train_ppo.py --scene studio --team crona --iterations 100 --out runs/rsl.jsonl --evaluate
    python baselines/rsl_rl/train_ppo.py --load runs/rsl.pt --iterations 0 --evaluate --out runs/rsl.jsonl
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import torch
from rsl_rl.runners import OnPolicyRunner

from crona._native import store_default_path
from crona.metrics import EpisodeWindow, JsonlWriter, progress_line, read_curve, trained_budget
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
        "--n-steps", type=int, default=64, help="rollout length per env (one iteration: n-steps x num-envs env steps)"
    )
    p.add_argument(
        "--iterations", type=int, default=100, help="PPO iterations (rollout + update; 0 with --load: evaluate only)"
    )
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate")
    p.add_argument("--seed", type=int, default=0, help="seed of the envs and the network")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: the machine is small and shared)")
    p.add_argument(
        "--out",
        default="runs/rsl-rl-ppo.jsonl",
        help="metrics JSONL, one line per iteration (format: baselines/README.md)",
    )
    p.add_argument(
        "--model",
        default=None,
        help="where the trained model is saved (default: beside --out, its name with .pt: runs/rsl-rl-ppo.pt)",
    )
    p.add_argument("--no-save", action="store_true", help="do not save the model")
    p.add_argument(
        "--load",
        default=None,
        metavar="MODEL",
        help="start from this saved model (.pt, rsl-rl's OnPolicyRunner.save; default: a fresh one)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line per iteration")
    p.add_argument(
        "--evaluate",
        action="store_true",
        help="then evaluate the policy on the scene's fixed test episodes (crona.eval) and store the result: "
        "native: in --store; remote: in the server's store (crona serve --store)",
    )
    p.add_argument("--method", default="rsl_rl-ppo", help="leaderboard name")
    p.add_argument(
        "--store",
        default=None,
        help="result store --evaluate writes (native backend; default: $CRONA_STORE, else "
        "~/.local/share/crona/results.sqlite)",
    )
    return p


def main() -> None:
    args = parser().parse_args()
    if args.iterations == 0 and args.load is None:
        raise SystemExit("train_ppo.py: --iterations 0 trains nothing: give --load MODEL to evaluate a saved model")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    env = MetricsEnv(args.scene, args.num_envs, args.team, backend=args.backend, seed=args.seed)
    obs = env.get_observations()
    groups = [k for k in obs.keys() if k != "state"]
    two_d = [k for k in groups if obs[k].dim() == 4]
    runner = OnPolicyRunner(env, train_cfg(groups, two_d, args.lr, args.n_steps), log_dir=None, device="cpu")
    if args.load is not None:
        runner.load(args.load)
    model_path = None if args.no_save else Path(args.model or Path(args.out).with_suffix(".pt"))
    # Evaluating a loaded model without training leaves an earlier run's metrics as they are.
    writer = JsonlWriter(
        args.out if args.iterations > 0 else None,
        trainer="rsl_rl-ppo",
        scene=args.scene,
        team=args.team,
        backend=args.backend,
        seed=args.seed,
    )
    per_iteration = args.n_steps * args.num_envs
    for it in range(1, args.iterations + 1):
        runner.learn(num_learning_iterations=1)
        row = writer.write(
            iteration=it, step=it * per_iteration, agent_steps=it * per_iteration * env.agents, **env.window.summary()
        )
        if not args.quiet:
            print(progress_line(row, args.iterations), flush=True)
    writer.close()
    if model_path is not None and args.iterations > 0:
        model_path.parent.mkdir(parents=True, exist_ok=True)
        runner.save(str(model_path), infos={"args": vars(args)})
    env.close()
    if args.iterations > 0:
        last = writer.last
        print(
            {k: last.get(k) for k in ("iteration", "step", "episodes", "success_rate", "spl", "return_mean", "wall_s")}
        )
        print(
            f"metrics: {args.out}"
            + (f"; model: {model_path} (--load {model_path} to go on or evaluate)" if model_path is not None else "")
        )
    if args.evaluate:
        from crona.eval import evaluate, rsl_rl_policy

        store = (args.store or store_default_path()) if args.backend == "native" else None
        checkpoint = model_path if model_path is not None and args.iterations > 0 else args.load
        algorithm = train_cfg([], [], args.lr, args.n_steps)["algorithm"]
        per_update = algorithm["num_learning_epochs"] * algorithm["num_mini_batches"]
        native = args.backend == "native"
        policy = runner.get_inference_policy(device="cpu")
        results = evaluate(
            rsl_rl_policy(policy),
            [args.scene],
            args.team,
            method=args.method,
            backend=args.backend,
            training_seed=args.seed,
            config=vars(args),
            curve=read_curve(args.out),
            checkpoint=str(Path(checkpoint).resolve()) if checkpoint else None,
            store=store,
            budget=trained_budget(args.out, per_update) if native else None,
            model_params=sum(p.numel() for m in (runner.alg.actor, runner.alg.critic) for p in m.parameters())
            if native
            else None,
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
    main()
