"""Smoke tests of the external baselines: a few PPO iterations each, metrics JSONL as documented."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crona.metrics import EpisodeWindow, read_jsonl

ROOT = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
REQUIRED = {"step", "agent_steps", "episodes", "window_episodes", "return_mean", "success_rate", "spl", "wall_s",
            "detect_mean"}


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
        assert "detect_rate" not in r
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


def test_metrics_files_name_detect_for_what_it_is(tmp_path: Path) -> None:
    w = EpisodeWindow()
    for found in (2.0, 1.0, 3.0):
        w.add(1.0, {"succ": 0.0, "spl": 0.0, "soft_spl": 0.0, "detect": found, "steps": 10.0})
    s = w.summary()
    assert s["detect_mean"] == 2.0 and "detect_rate" not in s
    # A file written before the rename reads with the new name.
    old = tmp_path / "old.jsonl"
    old.write_text(json.dumps({"iteration": 1, "detect_rate": 1.5}) + "\n" + json.dumps({"iteration": 2, "detect_mean": 0.5}) + "\n")
    assert [r["detect_mean"] for r in read_jsonl(old)] == [1.5, 0.5]
