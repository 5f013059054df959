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
- ``remote``: the remote backend against a ``crona serve`` this script starts (its defaults:
  replies over the socket, decoded into fresh arrays);
- ``remote in-place``: the same with ``copy=False`` against ``crona serve --shm-mb 16`` (replies
  through shared memory, decoded into the backend's own arrays: the fastest local setup).

Every measurement runs in a fresh process (and every remote one against a fresh server), so each
starts with the same empty in-memory sensor caches: hearing teams compute audio until their
caches fill, and a process that had already played the same trajectories would replay them from
its caches. Rust and Python measurements alternate, ``--repeat`` times, and the best of each is
reported (the machine may be shared). ``--cpu`` reports rates per CPU-second of the stepping
process instead of per wall-clock second (less sensitive to a neighbour taking the core).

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
import sys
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


def start_server(args: argparse.Namespace, *extra: str) -> tuple[subprocess.Popen[bytes], str]:
    """A fresh `crona serve` on a free loopback port, for the remote backend."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    cmd = ([args.crona_bin] if args.crona_bin else ["cargo", "run", "--quiet", "--release", "--bin", "crona", "--"]) + [
        "serve", "--no-store", "--listen", endpoint, "--id", "bench", *extra,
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


#: Python measurements: what each steps.
KINDS = ("native", "in_place", "vector", "remote", "remote_in_place")


def python_rate(args: argparse.Namespace, kind: str, n: int, remote: str | None = None) -> float:
    """Agent-steps/s of one Python measurement, in this process."""
    rng = np.random.default_rng(7)
    if kind == "vector":
        env = crona.make_vec(args.scene, n, team=args.team, depth_resolution=args.resolution)
        a = env.num_agents
        env.reset(seed=0)
        step = env.step
    else:
        options: dict[str, Any] = dict(depth_resolution=args.resolution, copy=kind not in ("in_place", "remote_in_place"))
        if remote is not None:
            options.update(backend="remote", connect=remote)
        backend = crona.make_backend(args.scene, n, args.team, **options)
        a = backend.num_agents
        backend.reset(0)
        step = backend.step  # type: ignore[assignment]
    actions = [rng.integers(0, 4, size=(n, a), dtype=np.int64) for _ in range(64)]
    warmup = max(args.steps // 10, 10)
    for k in range(warmup):
        step(actions[k % 64])
    clock = time.process_time if args.cpu else time.perf_counter
    t = clock()
    for k in range(args.steps):
        step(actions[k % 64])
    return args.steps * n * a / (clock() - t)


def fresh_rate(args: argparse.Namespace, kind: str, n: int) -> float:
    """:func:`python_rate` in a fresh Python process (and, for the remote kinds, a fresh server)."""
    server = None
    cmd = [sys.executable, __file__, "--one", kind, "--envs", str(n)] + [
        f"--{k}={v}" for k, v in (("scene", args.scene), ("team", args.team), ("steps", args.steps), ("resolution", args.resolution))
    ] + (["--cpu"] if args.cpu else [])
    try:
        if kind.startswith("remote"):
            server, endpoint = start_server(args, *(["--shm-mb", "16"] if kind == "remote_in_place" else []))
            cmd += ["--connect", endpoint]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return float(json.loads(out.splitlines()[-1])["rate"])
    finally:
        if server is not None:
            server.kill()
            server.wait()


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
    p.add_argument("--one", choices=KINDS, help=argparse.SUPPRESS)  # one measurement (a child process)
    p.add_argument("--connect", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps({"rate": python_rate(args, args.one, int(args.envs), args.connect)}))
        return
    report(args, measure(args))


def measure(args: argparse.Namespace) -> list[dict[str, Any]]:
    kinds = [k for k in KINDS if not (args.no_remote and k.startswith("remote"))]
    rows: list[dict[str, Any]] = []
    for n in [int(x) for x in args.envs.split(",")]:
        best = dict.fromkeys(("rust", "copy", *KINDS), 0.0)
        for _ in range(args.repeat):
            rust, copy = rust_rate(args, n)
            best["rust"] = max(best["rust"], rust)
            best["copy"] = max(best["copy"], copy)
            for kind in kinds:
                best[kind] = max(best[kind], fresh_rate(args, kind, n))
        row: dict[str, Any] = {
            "scene": args.scene, "team": args.team, "envs": n, "steps": args.steps,
            "per": "cpu_second" if args.cpu else "second",
            "rust_agent_steps_per_s": best["rust"],
            # Rust stepping plus one copy of the observation bytes (what fresh arrays cost at least).
            "rust_plus_copy_agent_steps_per_s": 1 / (1 / best["rust"] + 1 / best["copy"]),
        }
        for kind in kinds:
            row[f"python_{kind}_agent_steps_per_s"] = best[kind]
            row[f"{kind}_ratio"] = best[kind] / best["rust"]
        rows.append(row)
    return rows


def report(args: argparse.Namespace, rows: list[dict[str, Any]]) -> None:
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    titles = {"native": "native", "in_place": "in-place", "vector": "gym vector", "remote": "remote",
              "remote_in_place": "remote in-place"}
    kinds = [k for k in KINDS if f"{k}_ratio" in rows[0]]
    print(f"{'envs':>5} {'rust /s':>11} {'rust+copy /s':>12}" + "".join(f" {titles[k] + ' /s':>19} {'ratio':>5}" for k in kinds))
    for r in rows:
        print(
            f"{r['envs']:>5} {r['rust_agent_steps_per_s']:>11.0f} {r['rust_plus_copy_agent_steps_per_s']:>12.0f}"
            + "".join(f" {r[f'python_{k}_agent_steps_per_s']:>19.0f} {r[f'{k}_ratio']:>5.2f}" for k in kinds)
        )


if __name__ == "__main__":
    main()
