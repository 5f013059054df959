"""Smoke tests of the external baselines: a few PPO iterations each, metrics JSONL as documented, one
progress line per iteration, the model saved beside the metrics, `--evaluate` of a saved model into
the result store, and `--help` showing every default."""

from __future__ import annotations

import json
import os
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from crona.metrics import EpisodeWindow, read_jsonl

ROOT = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
REQUIRED = {
    "step",
    "agent_steps",
    "episodes",
    "window_episodes",
    "return_mean",
    "success_rate",
    "spl",
    "wall_s",
    "detect_mean",
}
SCRIPTS = ["sb3/train_ppo.py", "rsl_rl/train_ppo.py"]


def script(name: str, *args: str) -> str:
    """Runs a baseline script; returns its stdout."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "baselines" / name), *args],
        check=True,
        timeout=600,
        stdout=subprocess.PIPE,
        text=True,
    )
    return out.stdout


def run(name: str, tmp_path: Path, *args: str) -> tuple[list[dict], str]:
    out = tmp_path / "metrics.jsonl"
    stdout = script(name, "--scene", "studio", "--team", "crona", "--num-envs", "4", "--out", str(out), *args)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    for r in rows:
        assert REQUIRED <= set(r), REQUIRED - set(r)
        assert "detect_rate" not in r
    assert [r["iteration"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[-1]["episodes"] > 0
    # One progress line per iteration, as it happens.
    progress = re.findall(r"^\S+ iteration (\d+)/(\d+) .*agent-steps/s.*left$", stdout, re.M)
    assert progress == [(str(i), str(len(rows))) for i in range(1, len(rows) + 1)], stdout
    return rows, stdout


@pytest.mark.parametrize("policy", ["ppo", "random"])
def test_sb3_train_ppo(backend: str, policy: str, tmp_path: Path) -> None:
    rows, stdout = run(
        "sb3/train_ppo.py", tmp_path, "--backend", backend, "--policy", policy, "--iterations", "3", "--n-steps", "32"
    )
    assert len(rows) == 3 and rows[-1]["step"] == 3 * 32 * 4 and rows[-1]["agent_steps"] == 2 * rows[-1]["step"]
    # The model is saved beside the metrics (the random policy has none).
    assert (tmp_path / "metrics.zip").exists() == (policy == "ppo")
    if policy == "ppo":
        assert f"model: {tmp_path / 'metrics.zip'}" in stdout


def test_rsl_rl_train_ppo(backend: str, tmp_path: Path) -> None:
    rows, stdout = run("rsl_rl/train_ppo.py", tmp_path, "--backend", backend, "--iterations", "3", "--n-steps", "16")
    assert len(rows) == 3 and rows[-1]["step"] == 3 * 16 * 4
    assert (tmp_path / "metrics.pt").exists() and f"model: {tmp_path / 'metrics.pt'}" in stdout


@pytest.mark.parametrize(
    "name, suffix, method", [("sb3/train_ppo.py", ".zip", "sb3-ppo"), ("rsl_rl/train_ppo.py", ".pt", "rsl_rl-ppo")]
)
def test_a_saved_model_is_evaluated_into_the_store_it_names(
    name: str, suffix: str, method: str, tmp_path: Path
) -> None:
    out, store = tmp_path / "run.jsonl", tmp_path / "results.sqlite"
    common = ["--scene", "studio", "--team", "vla", "--num-envs", "4", "--n-steps", "16", "--out", str(out), "--quiet"]
    script(name, *common, "--iterations", "1")
    model = out.with_suffix(suffix)
    assert model.exists()
    metrics = out.read_text()
    stdout = script(name, *common, "--iterations", "0", "--load", str(model), "--evaluate", "--store", str(store))
    assert out.read_text() == metrics, "evaluating a saved model leaves the run's metrics as they were"
    said = re.search(
        r"^evaluation on studio: (\d+) episodes, .* stored as evaluation (\d+) in (\S+) "
        r"\(crona leaderboard --store \S+\)$",
        stdout,
        re.M,
    )
    assert said is not None, stdout
    assert Path(said.group(3)) == store
    with sqlite3.connect(store) as db:
        ((stored_method, checkpoint, env_steps, updates, optimizer_steps, params),) = db.execute(
            "SELECT m.name, r.checkpoint, r.budget_env_steps, r.budget_updates, r.budget_optimizer_steps, "
            "r.model_params FROM evaluations e JOIN runs r ON e.run = r.id "
            "JOIN methods m ON r.method = m.id WHERE e.id = ?",
            (int(said.group(2)),),
        ).fetchall()
    assert stored_method == method and checkpoint == str(model.resolve())
    # The budget the model was trained with (one iteration of 4 envs × 16 steps) and its size go
    # to the leaderboard, so it is never ranked with other budgets unannounced.
    assert (env_steps, updates) == (4 * 16, 1) and optimizer_steps > 0 and params > 0


@pytest.mark.parametrize("name", SCRIPTS)
def test_help_shows_every_default(name: str) -> None:
    text = script(name, "--help")
    options = [e for e in re.split(r"\n(?=  -)", text.split("options:", 1)[1]) if e.strip()]
    assert len(options) > 15
    with_values = [e for e in options if re.match(r"\s*--[\w-]+ \S", e)]  # options that take a value
    assert len(with_values) > 10
    for entry in with_values:
        assert "default" in entry, entry
    assert "(default: 16)" in " ".join(next(e for e in options if "--num-envs" in e).split())
    assert "--evaluate" in text and "results.sqlite" in text and "--load" in text


def test_metrics_files_name_detect_for_what_it_is(tmp_path: Path) -> None:
    w = EpisodeWindow()
    for found in (2.0, 1.0, 3.0):
        w.add(1.0, {"succ": 0.0, "spl": 0.0, "soft_spl": 0.0, "detect": found, "steps": 10.0})
    s = w.summary()
    assert s["detect_mean"] == 2.0 and "detect_rate" not in s
    # A file written before the rename reads with the new name.
    old = tmp_path / "old.jsonl"
    old.write_text(
        json.dumps({"iteration": 1, "detect_rate": 1.5})
        + "\n"
        + json.dumps({"iteration": 2, "detect_mean": 0.5})
        + "\n"
    )
    assert [r["detect_mean"] for r in read_jsonl(old)] == [1.5, 0.5]
