"""Training metrics as JSONL, the format every crona trainer writes (baselines/README.md).

One JSON object per line, written after each training iteration (rollout), over the episodes that
finished since the previous line::

    {"trainer": "sb3-ppo", "scene": "studio", "team": "crona", "backend": "native", "seed": 0,
     "iteration": 3, "step": 6144, "agent_steps": 12288, "episodes": 41, "window_episodes": 12,
     "return_mean": -1.9, "success_rate": 0.25, "spl": 0.11, "soft_spl": 0.30, "detect_mean": 1.42,
     "episode_length_mean": 150.2, "wall_s": 12.8, "agent_steps_per_s": 960.0}

``step`` counts env steps (one team transition of one env; summed over envs), ``agent_steps`` =
``step * num_agents``; ``episodes`` is cumulative; the means are over the window and ``null`` when no
episode finished in it. ``detect_mean`` is the mean of the ``detect`` metric, the targets found per
episode (a count, up to the episode's targets; not a rate); files written before it was named so
call it ``detect_rate`` (:func:`read_jsonl` reads both as ``detect_mean``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from crona.backend import Backend, Batch


class EpisodeWindow:
    """Finished episodes since the last summary, and the running total."""

    def __init__(self) -> None:
        self.total = 0
        self._rows: list[tuple[float, float, float, float, float, float]] = []

    def add(self, ret: float, metrics: dict[str, float]) -> None:
        self.total += 1
        self._rows.append(
            (ret, metrics["succ"], metrics["spl"], metrics["soft_spl"], metrics["detect"], metrics["steps"])
        )

    def summary(self) -> dict[str, Any]:
        n = len(self._rows)
        keys = ("return_mean", "success_rate", "spl", "soft_spl", "detect_mean", "episode_length_mean")
        if n == 0:
            out: dict[str, Any] = dict.fromkeys(keys)
        else:
            means = np.mean(np.array(self._rows, dtype=np.float64), axis=0)
            out = {k: float(v) for k, v in zip(keys, means, strict=True)}
        out["episodes"] = self.total
        out["window_episodes"] = n
        self._rows.clear()
        return out


class BatchTracker:
    """Accumulates per-env returns from backend batches and feeds finished episodes to a window."""

    def __init__(self, num_envs: int, window: EpisodeWindow) -> None:
        self.returns = np.zeros(num_envs, dtype=np.float64)
        self.window = window

    def reset(self) -> None:
        self.returns[:] = 0

    def update(self, batch: Batch) -> None:
        self.returns += batch["reward"]
        done = batch["terminated"] | batch["truncated"]
        for i in np.flatnonzero(done):
            self.window.add(float(self.returns[i]), {k: float(v[i]) for k, v in batch["metrics"].items()})
            self.returns[i] = 0


class JsonlWriter:
    """Appends one JSON object per line (flushed), adding ``wall_s`` since construction."""

    def __init__(self, path: str | Path | None, **fixed: Any) -> None:
        self.fixed = fixed
        self.t0 = time.perf_counter()
        self._file: IO[str] | None = None
        if path is not None:
            p = Path(path)
            p.parent.mkdir(parents=True, exist_ok=True)
            self._file = p.open("w")
        self.last: dict[str, Any] = {}

    def write(self, **row: Any) -> dict[str, Any]:
        wall = time.perf_counter() - self.t0
        out = {**self.fixed, **row, "wall_s": round(wall, 3)}
        if "agent_steps" in out and wall > 0:
            out["agent_steps_per_s"] = round(out["agent_steps"] / wall, 1)
        if self._file is not None:
            self._file.write(json.dumps(out) + "\n")
            self._file.flush()
        self.last = out
        return out

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


#: Keys renamed since files were first written: old name -> new name.
RENAMED = {"detect_rate": "detect_mean"}


def read_jsonl(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a metrics file, old key names (``detect_rate``) read as the current ones."""
    rows = []
    with Path(path).open() as f:
        for line in f:
            if line.strip():
                row = json.loads(line)
                for old, new in RENAMED.items():
                    if old in row and new not in row:
                        row[new] = row.pop(old)
                rows.append(row)
    return rows


def read_curve(path: str | Path) -> list[dict[str, float]]:
    """The training curve (agent-steps, success rate, mean return) of a metrics file, as
    ``crona.eval.evaluate(curve=...)`` takes it (none if there is no such file)."""
    if not Path(path).exists():
        return []
    return [
        {
            "step": int(r["agent_steps"]),
            "succ": float(r.get("success_rate") or 0.0),
            "ret": float(r.get("return_mean") or 0.0),
        }
        for r in read_jsonl(path)
        if "agent_steps" in r
    ]


def trained_budget(path: str | Path, optimizer_steps_per_update: int) -> dict[str, int] | None:
    """What the run in a metrics file was trained with (its last line: env steps and iterations,
    one PPO update each), as ``crona.eval.evaluate(budget=...)`` takes it; None without a file."""
    rows = read_jsonl(path) if Path(path).exists() else []
    if not rows:
        return None
    last = rows[-1]
    updates = int(last["iteration"])
    return {"env_steps": int(last["step"]), "updates": updates, "optimizer_steps": updates * optimizer_steps_per_update}


def progress_line(row: dict[str, Any], iterations: int) -> str:
    """One line of progress for a metrics row: iteration, steps, episodes, the window's success rate
    and return, speed, elapsed time and the time left at that speed."""
    it, wall = int(row["iteration"]), float(row["wall_s"])
    left = wall / it * (iterations - it) if it else 0.0
    succ = row.get("success_rate")
    ret = row.get("return_mean")
    parts = [
        f"{row.get('trainer', '')} iteration {it}/{iterations}",
        f"agent-steps {row.get('agent_steps', 0)}",
        f"episodes {row.get('episodes', 0)}",
        f"succ {'-' if succ is None else f'{100 * succ:.1f} %'}",
        f"return {'-' if ret is None else f'{ret:.2f}'}",
        f"{row.get('agent_steps_per_s', 0):.0f} agent-steps/s",
        f"{_duration(wall)} elapsed, {_duration(left)} left",
    ]
    return "  ".join(parts)


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def run_random(
    backend: Backend,
    writer: JsonlWriter,
    iterations: int,
    steps_per_iteration: int,
    seed: int = 0,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """The random-policy reference: uniform actions, the same JSONL lines as a trainer (each also
    given to ``on_row``, e.g. to print progress)."""
    rng = np.random.default_rng(seed)
    n, a = backend.num_envs, backend.num_agents
    window = EpisodeWindow()
    tracker = BatchTracker(n, window)
    backend.reset(seed)
    step = 0
    for it in range(1, iterations + 1):
        for _ in range(steps_per_iteration):
            tracker.update(backend.step(rng.integers(0, 4, size=(n, a), dtype=np.int64)))
            step += n
        row = writer.write(iteration=it, step=step, agent_steps=step * a, **window.summary())
        if on_row is not None:
            on_row(row)
    return writer.last
