"""Smoke tests of the external baselines: a few PPO iterations each, metrics JSONL as documented."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
REQUIRED = {"step", "agent_steps", "episodes", "window_episodes", "return_mean", "success_rate", "spl", "wall_s"}


def run(script: str, tmp_path: Path, *args: str) -> list[dict]:
    out = tmp_path / "metrics.jsonl"
    subprocess.run(
        [sys.executable, str(ROOT / "baselines" / script), "--scene", "studio", "--team", "crona",
         "--num-envs", "4", "--out", str(out), *args],
        check=True,
        timeout=600,
    )
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    for r in rows:
        assert REQUIRED <= set(r), REQUIRED - set(r)
    assert [r["iteration"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[-1]["episodes"] > 0
    return rows


@pytest.mark.parametrize("policy", ["ppo", "random"])
def test_sb3_train_ppo(backend: str, policy: str, tmp_path: Path) -> None:
    rows = run("sb3/train_ppo.py", tmp_path, "--backend", backend, "--policy", policy,
               "--iterations", "3", "--n-steps", "32")
    assert len(rows) == 3 and rows[-1]["step"] == 3 * 32 * 4 and rows[-1]["agent_steps"] == 2 * rows[-1]["step"]


def test_rsl_rl_train_ppo(backend: str, tmp_path: Path) -> None:
    rows = run("rsl_rl/train_ppo.py", tmp_path, "--backend", backend, "--iterations", "3", "--n-steps", "16")
    assert len(rows) == 3 and rows[-1]["step"] == 3 * 16 * 4
