#!/usr/bin/env python3
"""Agent-steps/s of the Python backends against Rust in-process, measured in the same run.

Rust figures come from `crona bench env --json` (SimVecEnv stepped from Rust, random actions, the
batch's own buffers rewritten in place). The Python figures step, with the same scene, team, depth
resolution, env counts and step count:

- ``native``: ``crona.make_backend(..., backend="native")``, fresh numpy arrays out (what the
  adapters use);
- ``in-place``: the same with ``copy=False``: the env's own arrays rewritten in place, as in the Rust
  loop (the simulator writes straight into them);
- ``gym vector``: the Gymnasium vector env over the native backend;
- ``remote``: the remote backend against a ``crona serve`` this script starts.

Rust and Python rows alternate, ``--repeat`` times, and the best of each is reported (the machine
may be shared). ``--cpu`` reports rates per CPU-second of each process instead of per wall-clock
second (less sensitive to a neighbour taking the core).

    python clients/python/bench.py --scene ranch --envs 1,16,64 --steps 2000 [--json]
    python clients/python/bench.py --crona-bin target/release/crona   # an already built binary
"""

from __future__ import annotations

import os

# numpy's OpenBLAS would start a thread per core that competes with the envs for the CPU; this
# script does no linear algebra.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

import crona

ROOT = Path(__file__).resolve().parents[2]


def rust_rate(args: argparse.Namespace, n: int) -> tuple[float, float]:
    """(agent-steps/s, copy limit agent-steps/s) of `crona bench env` (per CPU-second with --cpu)."""
    cmd = (
        [args.crona_bin] if args.crona_bin else ["cargo", "run", "--quiet", "--release", "--bin", "crona", "--"]
    ) + [
        "bench", "env", "--scene", args.scene, "--envs", str(n), "--steps", str(args.steps),
        "--team", args.team, "--resolution", str(args.resolution), "--json",
    ]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    row = json.loads(out)[0]
    rate = row["agent_steps_per_cpu_s"] if args.cpu else row["agent_steps_per_s"]
    return float(rate), float(row["copy_limit_agent_steps_per_s"])


def start_server(args: argparse.Namespace) -> tuple[subprocess.Popen[bytes], str]:
    """A `crona serve` on a free loopback port, for the remote backend."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    cmd = ([args.crona_bin] if args.crona_bin else ["cargo", "run", "--quiet", "--release", "--bin", "crona", "--"]) + [
        "serve", "--no-store", "--listen", endpoint, "--id", "bench",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 600
    while True:
        try:
            crona.make_backend(args.scene, 1, args.team, backend="remote", connect=endpoint).close()
            return proc, endpoint
        except crona.CronaError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise
            time.sleep(0.2)


def python_rate(
    args: argparse.Namespace, n: int, vector: bool, remote: str | None = None, copy: bool = True
) -> float:
    rng = np.random.default_rng(7)
    if remote is not None:
        backend = crona.make_backend(
            args.scene, n, args.team, backend="remote", connect=remote, depth_resolution=args.resolution
        )
        a = backend.num_agents
        actions = [rng.integers(0, 4, size=(n, a), dtype=np.int64) for _ in range(64)]
        backend.reset(0)
        step = backend.step
    elif vector:
        env = crona.make_vec(args.scene, n, team=args.team, depth_resolution=args.resolution)
        a = env.num_agents
        actions = [rng.integers(0, 4, size=(n, a), dtype=np.int64) for _ in range(64)]
        env.reset(seed=0)
        step = env.step
    else:
        backend = crona.make_backend(args.scene, n, args.team, depth_resolution=args.resolution, copy=copy)
        a = backend.num_agents
        actions = [rng.integers(0, 4, size=(n, a), dtype=np.int64) for _ in range(64)]
        backend.reset(0)
        step = backend.step  # type: ignore[assignment]
    warmup = max(args.steps // 10, 10)
    for k in range(warmup):
        step(actions[k % 64])
    clock = time.process_time if args.cpu else time.perf_counter
    t = clock()
    for k in range(args.steps):
        step(actions[k % 64])
    return args.steps * n * a / (clock() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", default="ranch")
    p.add_argument("--team", default="depth+pose,depth+pose", help="as `crona bench env`'s default")
    p.add_argument("--envs", default="1,16,64")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--resolution", type=int, default=16)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--crona-bin", default=None, help="a built crona binary (default: cargo run --release)")
    p.add_argument("--cpu", action="store_true", help="rates per CPU-second, not per wall-clock second")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-remote", action="store_true", help="skip the remote backend")
    args = p.parse_args()
    server, endpoint = (None, None) if args.no_remote else start_server(args)
    try:
        rows = measure(args, endpoint)
    finally:
        if server is not None:
            server.kill()
            server.wait()
    report(args, rows)


def measure(args: argparse.Namespace, endpoint: str | None) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for n in [int(x) for x in args.envs.split(",")]:
        best = {"rust": 0.0, "copy": 0.0, "native": 0.0, "in_place": 0.0, "vector": 0.0, "remote": 0.0}
        for _ in range(args.repeat):
            rust, copy = rust_rate(args, n)
            best["rust"] = max(best["rust"], rust)
            best["copy"] = max(best["copy"], copy)
            best["native"] = max(best["native"], python_rate(args, n, vector=False))
            best["in_place"] = max(best["in_place"], python_rate(args, n, vector=False, copy=False))
            best["vector"] = max(best["vector"], python_rate(args, n, vector=True))
            if endpoint is not None:
                best["remote"] = max(best["remote"], python_rate(args, n, vector=False, remote=endpoint))
        rows.append({
            "scene": args.scene, "team": args.team, "envs": n, "steps": args.steps,
            "per": "cpu_second" if args.cpu else "second",
            "rust_agent_steps_per_s": best["rust"],
            # Rust stepping plus one copy of the observation bytes (what fresh arrays cost at least).
            "rust_plus_copy_agent_steps_per_s": 1 / (1 / best["rust"] + 1 / best["copy"]),
            "python_native_agent_steps_per_s": best["native"],
            "python_in_place_agent_steps_per_s": best["in_place"],
            "python_gymnasium_vector_agent_steps_per_s": best["vector"],
            "python_remote_agent_steps_per_s": best["remote"],
            "native_ratio": best["native"] / best["rust"],
            "in_place_ratio": best["in_place"] / best["rust"],
            "vector_ratio": best["vector"] / best["rust"],
            "remote_ratio": best["remote"] / best["rust"],
        })
    return rows


def report(args: argparse.Namespace, rows: list[dict[str, Any]]) -> None:
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(
        f"{'envs':>5} {'rust /s':>12} {'rust+copy /s':>13} {'native /s':>12} {'ratio':>6} {'in-place /s':>12} {'ratio':>6}"
        f" {'gym vector /s':>14} {'ratio':>6} {'remote /s':>12} {'ratio':>6}"
    )
    for r in rows:
        print(
            f"{r['envs']:>5} {r['rust_agent_steps_per_s']:>12.0f} {r['rust_plus_copy_agent_steps_per_s']:>13.0f} "
            f"{r['python_native_agent_steps_per_s']:>12.0f} "
            f"{r['native_ratio']:>6.2f} {r['python_in_place_agent_steps_per_s']:>12.0f} {r['in_place_ratio']:>6.2f} "
            f"{r['python_gymnasium_vector_agent_steps_per_s']:>14.0f} {r['vector_ratio']:>6.2f}"
            f" {r['python_remote_agent_steps_per_s']:>12.0f} {r['remote_ratio']:>6.2f}"
        )


if __name__ == "__main__":
    main()
