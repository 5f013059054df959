"""Same seed → the same observation bytes from Rust in-process and from Python (each backend).

The Rust side is the `dump_observations` binary of the crona-cross-language crate beside this file
(SimVecEnv driven directly, no Python); CRONA_DUMP_BIN names it (scripts/test.d/30-python builds
it). Both sides reset with
the seed, step with actions `(step * 7 + env * 3 + agent) % 4` and write, after the reset and each
step, every observation key's bytes, then the final observations where done (zeros elsewhere),
reward, terminated, truncated and episode ids.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import crona

SCENE, ENVS, TEAM, STEPS, HORIZON = "studio", 3, "crona", 60, 25


def python_bytes(backend: str, seed: int) -> bytes:
    b = crona.make_backend(SCENE, ENVS, TEAM, backend=backend, seed=0, horizon=HORIZON)
    a = b.spec.num_agents
    out = bytearray()

    def write(batch: crona.Batch) -> None:
        for t in b.spec.observations:
            out.extend(batch["observations"][t.name].tobytes())
        for t in b.spec.observations:
            out.extend(batch["final_observations"][t.name].tobytes())
        out.extend(batch["reward"].astype("<f4").tobytes())
        out.extend(batch["terminated"].astype(np.uint8).tobytes())
        out.extend(batch["truncated"].astype(np.uint8).tobytes())
        out.extend(batch["episode_id"].astype("<u4").tobytes())

    write(b.reset(seed))
    k = np.arange(ENVS * a)
    ended = 0
    for step in range(STEPS):
        batch = b.step(((step * 7 + (k // a) * 3 + k % a) % 4).reshape(ENVS, a))
        ended += int((batch["terminated"] | batch["truncated"]).sum())
        write(batch)
    assert ended >= ENVS  # final observations were compared too
    return bytes(out)


def rust_bytes(seed: int, tmp_path: Path) -> bytes:
    exe = os.environ.get("CRONA_DUMP_BIN")
    if not exe:
        pytest.skip("CRONA_DUMP_BIN is not set (cargo build -p crona-cross-language; scripts/test.d/30-python does)")
    out = tmp_path / f"rust-{seed}.bin"
    subprocess.run([exe, SCENE, str(ENVS), TEAM, str(seed), str(STEPS), str(out), str(HORIZON)], check=True)
    return out.read_bytes()


def test_same_seed_same_bytes_as_rust(backend: str, tmp_path: Path) -> None:
    rust = rust_bytes(7, tmp_path)
    py = python_bytes(backend, 7)
    assert len(py) == len(rust) > 0
    assert py == rust
    # Not trivially equal: another seed gives other bytes, and the run saw episodes end.
    assert rust_bytes(8, tmp_path) != rust
    assert python_bytes(backend, 8) != py


def test_same_seed_same_bytes_across_python_runs(backend: str) -> None:
    assert python_bytes(backend, 3) == python_bytes(backend, 3)
