"""The conformance kit from Python (crona.conformance, written from schemas/README.md without calling
into Rust): the generator is the documented one, every committed golden rollout
(schemas/conformance/golden.json) gives its digest on each backend under test, and a digest moves
when any byte of a batch does (but not with rows the kit leaves out)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import crona
from crona import conformance as kit

ROOT = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
GOLDEN = ROOT / "schemas" / "conformance" / "golden.json"
ROLLOUTS = kit.load_golden(GOLDEN)


def test_the_generator_is_the_documented_one() -> None:
    # SplitMix64's reference outputs (seeded 0: the state advances by the gamma before mixing).
    gamma = 0x9E3779B97F4A7C15
    assert [kit.splitmix64(k * gamma % 2**64) for k in range(3)] == [
        0xE220A8397B1DCDAF,
        0x6E789E6AA1B965F4,
        0x06C45D188009454F,
    ]
    # The README's worked example: seed 7, step 3, env 1, agent 0.
    h0 = kit.splitmix64(7)
    h1 = kit.splitmix64(h0 ^ 3)
    h2 = kit.splitmix64(h1 ^ 1)
    h3 = kit.splitmix64(h2 ^ 0)
    assert f"{h0:016x} {h1:016x} {h2:016x} {h3:016x} {h3 % 8}" == (
        "63cbe1e459320dd7 6baa78681a99f995 10490351134c1271 98d418404b511c72 2"
    )
    assert kit.action_hash(7, 3, 1, 0) == h3 and kit.action(7, 3, 1, 0) == 1
    assert kit.actions(0, 0, 2, 2).tolist() == [[0, 1], [1, 1]]
    counts = np.bincount([kit.action(3, s, e, a) for s in range(300) for e in range(8) for a in range(2)], minlength=4)
    assert np.allclose(counts / counts.sum(), [1 / 8, 5 / 8, 1 / 8, 1 / 8], atol=0.025)


@pytest.mark.parametrize("entry", ROLLOUTS, ids=kit.label)
def test_every_golden_rollout_gives_its_digest(backend: str, entry: dict[str, Any]) -> None:
    b = kit.golden_backend(entry, backend)
    try:
        d = kit.rollout(b, entry["seed"], entry["steps"])
    finally:
        b.close()
    got = {
        "sha256": d.sha256,
        "batches": d.batches,
        "bytes": d.bytes,
        "terminated": d.terminated,
        "truncated": d.truncated,
    }
    assert got == {k: entry[k] for k in got}, kit.label(entry)


def test_a_backend_that_hands_out_its_own_arrays_gives_the_same_digest(backend: str) -> None:
    entry = ROLLOUTS[0]
    b = kit.golden_backend(entry, backend, copy=False)
    try:
        assert kit.rollout(b, entry["seed"], entry["steps"]).sha256 == entry["sha256"]
    finally:
        b.close()


class Tampered:
    """A backend whose batch of one step is changed by ``change`` (a copy: the backend's own arrays
    stay as they are)."""

    def __init__(self, inner: crona.Backend, step: int, change: Any) -> None:
        self.inner, self.at, self.change, self.steps = inner, step, change, 0

    @property
    def spec(self) -> crona.EnvSpec:
        return self.inner.spec

    @property
    def num_envs(self) -> int:
        return self.inner.num_envs

    @property
    def num_agents(self) -> int:
        return self.inner.num_agents

    def reset(self, seed: int | None = None) -> crona.Batch:
        return self.inner.reset(seed)

    def step(self, actions: Any, hold: Any = None) -> crona.Batch:
        batch = self.inner.step(actions)
        self.steps += 1
        if self.steps - 1 == self.at:
            batch = copy_batch(batch)
            self.change(batch)
        return batch

    def close(self) -> None:
        self.inner.close()


def copy_batch(batch: crona.Batch) -> crona.Batch:
    out: dict[str, Any] = {}
    for k, v in batch.items():
        if isinstance(v, dict):
            out[k] = {name: a.copy() for name, a in v.items()}
        elif isinstance(v, np.ndarray):
            out[k] = v.copy()
        else:
            out[k] = list(v)
    return out  # type: ignore[return-value]


def first_step_with_an_end(entry: dict[str, Any]) -> tuple[int, int, int]:
    """The first step of the rollout on which an env's episode ends, that env, and an env that goes on."""
    b = kit.golden_backend(entry, "native")
    try:
        b.reset(entry["seed"])
        for step in range(entry["steps"]):
            batch = b.step(kit.actions(entry["seed"], step, b.num_envs, b.num_agents))
            done = batch["terminated"] | batch["truncated"]
            if done.any() and not done.all():
                return step, int(np.flatnonzero(done)[0]), int(np.flatnonzero(~done)[0])
    finally:
        b.close()
    raise AssertionError("no step ends some episodes and not others")


def flip(a: np.ndarray[Any, Any], index: int) -> None:
    """Changes one byte of element ``index`` of ``a`` (row-major), in place."""
    flat = a.reshape(-1)
    assert np.shares_memory(flat, a)
    flat.view(np.uint8)[(index % a.size) * a.itemsize] ^= 1


def test_a_changed_byte_changes_the_digest_and_rows_left_out_do_not() -> None:
    entry = next(e for e in ROLLOUTS if e["team"] == "crona" and e["state"])
    step, ended, going = first_step_with_an_end(entry)
    spec = kit.golden_backend(entry, "native").spec
    a = spec.num_agents
    audio = spec.observation("audio").per_env_shape
    changes = {
        "observation": lambda b: flip(b["observations"]["audio"], going * int(np.prod(audio)) + 77),
        "first observation key": lambda b: flip(b["observations"][spec.observations[0].name], 0),
        "state": lambda b: flip(b["state"][spec.state[-1].name], -1),
        "reward": lambda b: flip(b["reward"], going),
        "terminated": lambda b: flip(b["terminated"], going),
        "collided": lambda b: flip(b["collided"], going * a + 1),
        "episode id": lambda b: flip(b["episode_id"], going),
        "final observation": lambda b: flip(b["final_observations"]["depth"][ended], 3),
        "final episode id": lambda b: flip(b["final_episode_id"], ended),
        "metric": lambda b: flip(b["metrics"]["dist"], ended),
        "instruction": lambda b: b["instruction"].__setitem__(going, ("find the sink",) + b["instruction"][going][1:]),
    }
    for what, change in changes.items():
        t = Tampered(kit.golden_backend(entry, "native"), step, change)
        assert kit.rollout(t, entry["seed"], entry["steps"]).sha256 != entry["sha256"], what

    def unfinished_rows(b: crona.Batch) -> None:
        flip(b["final_observations"]["depth"][going], 0)
        flip(b["final_episode_id"], going)
        flip(b["metrics"]["spl"], going)

    t = Tampered(kit.golden_backend(entry, "native"), step, unfinished_rows)
    assert kit.rollout(t, entry["seed"], entry["steps"]).sha256 == entry["sha256"]


def test_the_module_checks_a_golden_file_and_fails_on_a_changed_digest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads(GOLDEN.read_text())
    doc["rollouts"] = [dict(ROLLOUTS[2])]
    good = tmp_path / "good.json"
    good.write_text(json.dumps(doc))
    assert kit.main(["--golden", str(good)]) == 0
    doc["rollouts"][0]["sha256"] = "0" * 64
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    assert kit.main(["--golden", str(bad)]) == 1
    out = capsys.readouterr()
    assert f"FAIL  {kit.label(ROLLOUTS[2])}" in out.out and "1 rollouts differ" in out.err
