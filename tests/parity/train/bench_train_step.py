#!/usr/bin/env python3
"""crona-train against the PyTorch reference of the same model, on the same weights and the
same samples, timed in alternating rounds of one run: the full update and the acting step of a
rollout, with CPU time split into user and kernel time.

    .venv/bin/python tests/parity/train/bench_train_step.py \
        --config tests/parity/train/configs/bench.toml --iters 2 --rounds 2 --rollouts 1 \
        [--compare-system-malloc] [--device cuda] [--threads N]

(from the repository root; the binary is $CRONA_TRAIN_BIN, else target/release/crona-train)

Update: one full PPO optimizer step on the whole rollout (num_envs × rollout_steps samples):
losses, backward, global grad-norm clip, Adam. Acting step: per env step of a rollout, every
agent's forward over the history cache, the sampled actions and the value (crona-train: a real
rollout, less the env's time; PyTorch: `reference.act_rollout` over the dumped rollout's
inputs, under inference mode). Prints one JSON object: medians, minima, ratios, CPU times and
the estimated wall clock of a 500 k-step run of this config.
"""

import argparse
import json
import os
import resource
import statistics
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
    ap.add_argument(
        "--warmup",
        type=int,
        default=2,
        help="untimed updates first, per process (crona-train's heap reaches its size in two)",
    )
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--out")
    ap.add_argument("--reuse", action="store_true", help="reuse --out's dump (skip collecting the rollout)")
    ap.add_argument("--rounds", type=int, default=2, help="alternate Rust and PyTorch timing this many times")
    ap.add_argument("--rollouts", type=int, default=1, help="rollouts timed per round and side (0: none)")
    ap.add_argument(
        "--compare-system-malloc",
        action="store_true",
        help="also time crona-train with --system-malloc (glibc's default treatment of large blocks)",
    )
    args = ap.parse_args()
    binary = os.environ.get("CRONA_TRAIN_BIN", str(ROOT / "target/release/crona-train"))
    out = Path(args.out or tempfile.mkdtemp(prefix="crona-bench-"))
    if args.threads:
        torch.set_num_threads(args.threads)

    def crona_train(command, iters, *extra, capture=False):
        """Runs `crona-train COMMAND` on the config and device with the warm-up; returns stdout."""
        r = subprocess.run(
            [binary, command, "--config", args.config, "--device", args.device]
            + ["--warmup", str(args.warmup), "--iters", str(iters), *extra],
            check=True,
            capture_output=capture,
            text=True,
        )
        return r.stdout

    if not args.reuse:
        crona_train("dump-step", args.iters, "--out", str(out))
    step = json.loads((out / "step.json").read_text())
    dev = torch.device(args.device)
    ro = {k: v.to(dev) for k, v in load_file(out / "rollout.safetensors").items()}
    net = reference.TeamNet(step["agents"], step["model"]).to(dev)
    weights = {k: v.to(dev) for k, v in load_file(out / "weights.safetensors").items()}
    net.load_state_dict(weights)
    p = step["ppo"]
    critic = [v for k, v in net.named_parameters() if k.startswith("critic.")]
    actor = [v for k, v in net.named_parameters() if not k.startswith("critic.")]
    opt = torch.optim.Adam(
        [{"params": actor, "lr": p["actor_lr"]}, {"params": critic, "lr": p["critic_lr"]}], eps=p["adam_eps"]
    )

    def cpu():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime, r.ru_stime

    def since(c0):
        u, k = cpu()
        return u - c0[0], k - c0[1]

    def torch_steps(k):
        out = []
        c0 = cpu()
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
        return out, since(c0)

    def torch_rollouts(k):
        out = []
        c0 = cpu()
        with torch.inference_mode():
            for _ in range(k):
                out.append(statistics.mean(reference.act_rollout(net, ro, step["model"], step["model"]["cache_len"])))
        return out, since(c0)

    def rust_steps(k, extra):
        threads = ["--threads", str(args.threads)] if args.threads else []
        stdout = crona_train(
            "time-steps", k, "--dump", str(out), "--rollouts", str(args.rollouts), *extra, *threads, capture=True
        )
        return json.loads(stdout.strip().splitlines()[-1])

    series = {"rust": [], "torch": []}
    if args.compare_system_malloc:
        series["rust_system_malloc"] = []
    torch_steps(args.warmup)
    net.load_state_dict(weights)
    for _ in range(args.rounds):
        series["rust"].append(rust_steps(args.iters, []))
        if args.compare_system_malloc:
            series["rust_system_malloc"].append(rust_steps(args.iters, ["--system-malloc"]))
        # Each round starts from the dump's weights, as the Rust side does.
        net.load_state_dict(weights)
        steps, steps_cpu = torch_steps(args.iters)
        net.load_state_dict(weights)
        acts, acts_cpu = torch_rollouts(args.rollouts) if args.rollouts else ([], (0.0, 0.0))
        series["torch"].append(
            {"timing": {"step_ms": steps, "step_cpu_s": steps_cpu, "acting_step_ms": acts, "rollout_cpu_s": acts_cpu}}
        )

    def summary(runs):
        tm = [r["timing"] for r in runs]
        steps = sorted(x for t in tm for x in t["step_ms"])
        acts = sorted(x for t in tm for x in t["acting_step_ms"])
        rollout = sorted(x for t in tm for x in t.get("rollout_step_ms", []))
        su, sk = (sum(t["step_cpu_s"][i] for t in tm) for i in (0, 1))
        ru, rk = (sum(t["rollout_cpu_s"][i] for t in tm) for i in (0, 1))
        return {
            "update_ms_median": statistics.median(steps),
            "update_ms_min": steps[0],
            "update_ms_all": steps,
            "update_cpu_user_s": su,
            "update_cpu_kernel_s": sk,
            "update_kernel_over_user": sk / su if su else None,
            "acting_step_ms_median": statistics.median(acts) if acts else None,
            "acting_step_ms_all": acts,
            # crona-train only: the rollout less the env (acting, observations, records, GAE).
            "rollout_step_ms_median": statistics.median(rollout) if rollout else None,
            "rollout_cpu_user_s": ru,
            "rollout_cpu_kernel_s": rk,
            "rollout_kernel_over_user": rk / ru if ru else None,
            "host": runs[0].get("host"),
        }

    result = {name: summary(runs) for name, runs in series.items()}
    rust, ref = result["rust"], result["torch"]
    n, t = ro["adv"].shape
    ratios = {
        "update_median": rust["update_ms_median"] / ref["update_ms_median"],
        "update_min": rust["update_ms_min"] / ref["update_ms_min"],
    }
    if args.rollouts:
        ratios["acting_step_median"] = rust["acting_step_ms_median"] / ref["acting_step_ms_median"]
    if args.compare_system_malloc:
        ratios["update_median_system_malloc"] = (
            result["rust_system_malloc"]["update_ms_median"] / ref["update_ms_median"]
        )
    # A paper-size run: per env step, acting (rollout) plus epochs × one update per
    # samples_per_step samples (the paper's 2 epochs, one mini-batch).
    epochs = p["epochs"]
    per_env_step_s = {
        name: (r["rollout_step_ms_median"] or r["acting_step_ms_median"] or 0.0) / 1e3
        + epochs * r["update_ms_median"] / 1e3 / (n * t)
        for name, r in result.items()
    }
    print(
        json.dumps(
            {
                "config": args.config,
                "device": args.device,
                "torch_threads": torch.get_num_threads(),
                "samples_per_step": n * t,
                "rollout_steps_per_rollout": t,
                "ratios_rust_over_torch": ratios,
                "paper_run_500k_hours": {k: v * 500_000 / 3600 for k, v in per_env_step_s.items()},
                "rollout_env_share": step["rollout_env_s"] / step["rollout_s"],
                **result,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
