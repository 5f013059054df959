#!/usr/bin/env python3
"""Train-step time of crona-train against the PyTorch reference of the same model, on the same
rollout and the same weights, in one run; and the env's share of a rollout's wall time.

    .venv/bin/python tests/parity/train/bench_train_step.py \
        --config baselines/configs/main/studio-crona.toml --iters 3 [--device cuda] [--threads N]

(from the repository root; the binary is $CRONA_TRAIN_BIN, else
target/release/crona-train)

A train step is one full PPO optimizer step on the whole rollout (num_envs × rollout_steps
samples): losses, backward, global grad-norm clip, Adam. Prints one JSON object.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from safetensors.torch import load_file

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(HERE))
import reference  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", required=True)
    ap.add_argument("--iters", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--out")
    ap.add_argument("--reuse", action="store_true", help="reuse --out's dump (skip collecting the rollout)")
    ap.add_argument("--rounds", type=int, default=2, help="alternate Rust and PyTorch timing this many times")
    args = ap.parse_args()
    binary = os.environ.get("CRONA_TRAIN_BIN", str(ROOT / "target/release/crona-train"))
    out = Path(args.out or tempfile.mkdtemp(prefix="crona-bench-"))
    if args.threads:
        torch.set_num_threads(args.threads)
    if not args.reuse:
        subprocess.run(
            [
                binary,
                "dump-step",
                "--config",
                args.config,
                "--out",
                str(out),
                "--device",
                args.device,
                "--warmup",
                str(args.warmup),
                "--iters",
                str(args.iters),
            ],
            check=True,
        )
    step = json.loads((out / "step.json").read_text())
    dev = torch.device(args.device)
    ro = {k: v.to(dev) for k, v in load_file(out / "rollout.safetensors").items()}
    net = reference.TeamNet(step["agents"], step["model"]).to(dev)
    net.load_state_dict({k: v.to(dev) for k, v in load_file(out / "weights.safetensors").items()})
    p = step["ppo"]
    critic = [v for k, v in net.named_parameters() if k.startswith("critic.")]
    actor = [v for k, v in net.named_parameters() if not k.startswith("critic.")]
    opt = torch.optim.Adam(
        [{"params": actor, "lr": p["actor_lr"]}, {"params": critic, "lr": p["critic_lr"]}], eps=p["adam_eps"]
    )

    def torch_steps(k):
        out = []
        for _ in range(k):
            t0 = time.perf_counter()
            loss = reference.losses(net, ro, step["model"], p, step["model"]["cache_len"])["total"]
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), p["max_grad_norm"])
            opt.step()
            if dev.type == "cuda":
                torch.cuda.synchronize()
            out.append((time.perf_counter() - t0) * 1e3)
        return out

    def rust_steps(k):
        r = subprocess.run(
            [
                binary,
                "time-steps",
                "--config",
                args.config,
                "--dump",
                str(out),
                "--device",
                args.device,
                "--iters",
                str(k),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        return json.loads(r.stdout.strip().splitlines()[-1])["step_ms"]

    torch_steps(args.warmup)
    rust_all, torch_all = [], []
    for _ in range(args.rounds):
        rust_all += rust_steps(args.iters)
        torch_all += torch_steps(args.iters)
    rust_all.sort()
    times = sorted(torch_all)
    rust = rust_all[len(rust_all) // 2]
    torch_ms = times[len(times) // 2]
    n, t = ro["adv"].shape
    print(
        json.dumps(
            {
                "config": args.config,
                "device": args.device,
                "torch_threads": torch.get_num_threads(),
                "rust_threads": step["threads"],
                "samples_per_step": n * t,
                "rust_step_ms": rust,
                "rust_step_ms_all": rust_all,
                "dump_step_ms": step["step_ms"],
                "torch_step_ms": torch_ms,
                "torch_step_ms_all": times,
                "ratio_rust_over_torch": rust / torch_ms,
                "ratio_of_minima": rust_all[0] / times[0],
                "rollout_s": step["rollout_s"],
                "rollout_env_share": step["rollout_env_s"] / step["rollout_s"],
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
