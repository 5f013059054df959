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
- ``remote``: the remote backend against a local server this script starts (``crona bench serve``:
  ``crona serve``'s defaults, replies over the socket), decoded into fresh arrays, with compact
  batches (the instruction embedding only for envs that started an episode);
- ``remote full``: the same with ``compact=False`` (every observation in every reply);
- ``remote in-place``: compact, with ``copy=False`` against a server with ``--shm-mb 16`` (replies
  through shared memory, decoded into the backend's own arrays: the fastest local setup).

Each remote measurement is paired with its bare transport baseline, in the same process and the
same run: after every step, one Zenoh query through the backend's own session (same config, same
shared-memory setting) to a queryable beside the server that answers from its callback, with no
work, a payload of that step's reply byte count, the request being the step request's size. The
``vs bare`` column is the remote rate over that bare rate (1.0: serving and decoding cost nothing
beyond moving the bytes).

Every measurement runs in a fresh process (and every remote one against a fresh server), so each
starts with the same empty in-memory sensor caches: hearing teams compute audio until their
caches fill, and a process that had already played the same trajectories would replay them from
its caches; ``--warm`` has each measurement play its steps once untimed first, so that hearing
teams measure stepping and transport rather than audio rendering (the Rust column is then still
cold). Rust and Python measurements alternate, ``--repeat`` times, and the best of each is
reported (the machine may be shared). ``--cpu`` reports rates per CPU-second of the stepping
process instead of per wall-clock second (less sensitive to a neighbour taking the core).

    python clients/python/bench.py --scene ranch --envs 1,16,64 --steps 2000 [--json]
    python clients/python/bench.py --crona-bin target/release/crona   # an already built binary
    python clients/python/bench.py --team vla --envs 16,64 --kinds remote,remote_full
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
    cmd = ([args.crona_bin] if args.crona_bin else ["cargo", "run", "--quiet", "--release", "--bin", "crona", "--"]) + [
        "bench",
        "env",
        "--scene",
        args.scene,
        "--envs",
        str(n),
        "--steps",
        str(args.steps),
        "--team",
        args.team,
        "--resolution",
        str(args.resolution),
        "--json",
    ]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    row = json.loads(out)[0]
    rate = row["agent_steps_per_cpu_s"] if args.cpu else row["agent_steps_per_s"]
    return float(rate), float(row["copy_limit_agent_steps_per_s"])


def start_server(args: argparse.Namespace, *extra: str) -> tuple[subprocess.Popen[bytes], str]:
    """A fresh local server on a free loopback port, for the remote backend: `crona bench serve`,
    a `crona serve` (no result store) that also answers the bare transport queries."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    cmd = ([args.crona_bin] if args.crona_bin else ["cargo", "run", "--quiet", "--release", "--bin", "crona", "--"]) + [
        "bench",
        "serve",
        "--listen",
        endpoint,
        "--id",
        "bench",
        *extra,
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
KINDS = ("native", "in_place", "vector", "remote", "remote_full", "remote_in_place")
#: The remote kinds: each also measures its bare transport baseline.
REMOTE_KINDS = ("remote", "remote_full", "remote_in_place")


class Bare:
    """The bare transport baseline of a remote backend: Zenoh queries through its own session to
    the queryable beside its server (``crona bench serve``), each asking for a reply of the byte
    count of a step's reply, with a request of the step request's size; read as the backend reads
    a reply (the payload's bytes, then the query's end)."""

    def __init__(self, backend: Any, num_agents: int) -> None:
        from crona.v1 import service_pb2, tensor_pb2

        shard = backend._shards[0]
        n = backend.num_envs
        step = service_pb2.StepRequest(
            schema_version=1,
            token=shard.token,
            client_id=backend._client_id,
            actions=tensor_pb2.Tensor(
                name="actions", dtype=tensor_pb2.DTYPE_U8, shape=[n, num_agents], data=bytes(n * num_agents)
            ),
        )
        self.request_len = max(8, step.ByteSize())
        timeout = float(backend.options.get("timeout_s", 30.0))
        self.querier = backend._zenoh.declare_querier(f"crona/v1/bench/{shard.server}/bare", timeout=timeout)
        self.requests: dict[int, bytes] = {}

    def ask(self, size: int) -> None:
        request = self.requests.get(size)
        if request is None:
            request = self.requests[size] = size.to_bytes(8, "little") + bytes(self.request_len - 8)
        got = 0
        for r in self.querier.get(payload=request):
            got = len(r.ok.payload.to_bytes())
        if got != size:
            raise RuntimeError(f"bare reply of {got} bytes, asked for {size}")


def python_rate(args: argparse.Namespace, kind: str, n: int, remote: str | None = None) -> dict[str, float]:
    """Agent-steps/s of one Python measurement, in this process (``rate``); for the remote kinds
    also ``bare_rate`` (the paired bare transport baseline) and ``reply_bytes`` (mean per step)."""
    rng = np.random.default_rng(7)
    if kind == "vector":
        env = crona.make_vec(args.scene, n, team=args.team, depth_resolution=args.resolution)
        a = env.num_agents
        restart: Any = lambda: env.reset(seed=0)
        restart()
        step = env.step
    else:
        options: dict[str, Any] = dict(
            depth_resolution=args.resolution, copy=kind not in ("in_place", "remote_in_place")
        )
        if remote is not None:
            options.update(backend="remote", connect=remote, compact=kind != "remote_full")
        backend = crona.make_backend(args.scene, n, args.team, **options)
        a = backend.num_agents
        restart = lambda: backend.reset(0)
        restart()
        step = backend.step  # type: ignore[assignment]
    actions = [rng.integers(0, 4, size=(n, a), dtype=np.int64) for _ in range(64)]
    warmup = max(args.steps // 10, 10)
    clock = time.process_time if args.cpu else time.perf_counter
    if args.warm:
        # Play the steps below once untimed, then again from the same reset: the sensor caches
        # (the server's, for the remote kinds) then hold these trajectories.
        for k in list(range(warmup)) + list(range(args.steps)):
            step(actions[k % 64])
        restart()
    if kind in REMOTE_KINDS:
        # Paired: each step, then one bare query for that step's reply bytes (wall clock).
        remote_backend: Any = backend
        bare = Bare(remote_backend, a)
        for k in range(warmup):
            step(actions[k % 64])
            bare.ask(remote_backend.reply_bytes)
        spent = {"remote": 0.0, "bare": 0.0}
        total_bytes = 0
        for k in range(args.steps):
            t = clock()
            step(actions[k % 64])
            spent["remote"] += clock() - t
            size = remote_backend.reply_bytes
            total_bytes += size
            t = time.perf_counter()
            bare.ask(size)
            spent["bare"] += time.perf_counter() - t
        work = args.steps * n * a
        return {
            "rate": work / spent["remote"],
            "bare_rate": work / spent["bare"],
            "reply_bytes": total_bytes / args.steps,
        }
    for k in range(warmup):
        step(actions[k % 64])
    t = clock()
    for k in range(args.steps):
        step(actions[k % 64])
    return {"rate": args.steps * n * a / (clock() - t)}


def fresh_rate(args: argparse.Namespace, kind: str, n: int) -> dict[str, float]:
    """:func:`python_rate` in a fresh Python process (and, for the remote kinds, a fresh server)."""
    server = None
    cmd = (
        [sys.executable, __file__, "--one", kind, "--envs", str(n)]
        + [
            f"--{k}={v}"
            for k, v in (
                ("scene", args.scene),
                ("team", args.team),
                ("steps", args.steps),
                ("resolution", args.resolution),
            )
        ]
        + (["--cpu"] if args.cpu else [])
        + (["--warm"] if args.warm else [])
    )
    try:
        if kind.startswith("remote"):
            server, endpoint = start_server(args, *(["--shm-mb", "16"] if kind == "remote_in_place" else []))
            cmd += ["--connect", endpoint]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return {k: float(v) for k, v in json.loads(out.splitlines()[-1]).items()}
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
    p.add_argument(
        "--warm",
        action="store_true",
        help="play each measurement's steps once untimed first (warm sensor caches: stepping and transport, not audio rendering)",
    )
    p.add_argument(
        "--kinds", default=",".join(KINDS), help=f"Python measurements, comma-separated (of {', '.join(KINDS)})"
    )
    p.add_argument("--one", choices=KINDS, help=argparse.SUPPRESS)  # one measurement (a child process)
    p.add_argument("--connect", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps(python_rate(args, args.one, int(args.envs), args.connect)))
        return
    report(args, measure(args))


def measure(args: argparse.Namespace) -> list[dict[str, Any]]:
    wanted = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = set(wanted) - set(KINDS)
    if unknown:
        raise SystemExit(f"--kinds: unknown {', '.join(sorted(unknown))}; allowed: {', '.join(KINDS)}")
    kinds = [k for k in KINDS if k in wanted and not (args.no_remote and k.startswith("remote"))]
    rows: list[dict[str, Any]] = []
    for n in [int(x) for x in args.envs.split(",")]:
        best = dict.fromkeys(("rust", "copy", *KINDS), 0.0)
        bare = dict.fromkeys(REMOTE_KINDS, 0.0)
        reply_bytes = dict.fromkeys(REMOTE_KINDS, 0.0)
        for _ in range(args.repeat):
            rust, copy = rust_rate(args, n)
            best["rust"] = max(best["rust"], rust)
            best["copy"] = max(best["copy"], copy)
            for kind in kinds:
                got = fresh_rate(args, kind, n)
                best[kind] = max(best[kind], got["rate"])
                if kind in REMOTE_KINDS:
                    bare[kind] = max(bare[kind], got["bare_rate"])
                    reply_bytes[kind] = got["reply_bytes"]
        row: dict[str, Any] = {
            "scene": args.scene,
            "team": args.team,
            "envs": n,
            "steps": args.steps,
            "per": "cpu_second" if args.cpu else "second",
            "rust_agent_steps_per_s": best["rust"],
            # Rust stepping plus one copy of the observation bytes (what fresh arrays cost at least).
            "rust_plus_copy_agent_steps_per_s": 1 / (1 / best["rust"] + 1 / best["copy"]),
        }
        for kind in kinds:
            row[f"python_{kind}_agent_steps_per_s"] = best[kind]
            row[f"{kind}_ratio"] = best[kind] / best["rust"]
            if kind in REMOTE_KINDS:
                row[f"{kind}_bare_agent_steps_per_s"] = bare[kind]
                row[f"{kind}_vs_bare"] = best[kind] / bare[kind]
                row[f"{kind}_reply_bytes"] = reply_bytes[kind]
        rows.append(row)
    return rows


def report(args: argparse.Namespace, rows: list[dict[str, Any]]) -> None:
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    titles = {
        "native": "native",
        "in_place": "in-place",
        "vector": "gym vector",
        "remote": "remote",
        "remote_full": "remote full",
        "remote_in_place": "remote in-place",
    }
    kinds = [k for k in KINDS if f"{k}_ratio" in rows[0]]

    def head(k: str) -> str:
        extra = f" {'bare /s':>10} {'vs bare':>7} {'reply KB':>8}" if k in REMOTE_KINDS else ""
        return f" {titles[k] + ' /s':>19} {'ratio':>5}" + extra

    def cell(r: dict[str, Any], k: str) -> str:
        extra = (
            f" {r[f'{k}_bare_agent_steps_per_s']:>10.0f} {r[f'{k}_vs_bare']:>7.2f} {r[f'{k}_reply_bytes'] / 1024:>8.1f}"
            if k in REMOTE_KINDS
            else ""
        )
        return f" {r[f'python_{k}_agent_steps_per_s']:>19.0f} {r[f'{k}_ratio']:>5.2f}" + extra

    print(f"{'envs':>5} {'rust /s':>11} {'rust+copy /s':>12}" + "".join(head(k) for k in kinds))
    for r in rows:
        print(
            f"{r['envs']:>5} {r['rust_agent_steps_per_s']:>11.0f} {r['rust_plus_copy_agent_steps_per_s']:>12.0f}"
            + "".join(cell(r, k) for k in kinds)
        )


if __name__ == "__main__":
    main()
