"""The conformance kit in pure Python: the seeded action stream, the canonical bytes of a batch and
their SHA-256, on any :class:`crona.backend.Backend`.

Written from the definition in ``schemas/README.md`` ("Conformance kit"), independently of the Rust
implementation (``crona_sim::env::rollout``, behind ``crona rollout``); both must give the digests
committed in ``schemas/conformance/golden.json``. In short:

- reset with the seed, then on step ``s`` (0: the first step after the reset) agent ``a`` of env
  ``e`` plays :func:`action` ``(seed, s, e, a)``: SplitMix64 chained over the four counters,
  ``h = sm(sm(sm(sm(seed) ^ s) ^ e) ^ a)``, and ``ACTION_TABLE[h % 8]``;
- every batch (the reset's, then each step's) adds :func:`batch_bytes` to one SHA-256.

Run ``python -m crona.conformance --golden schemas/conformance/golden.json`` (``--backend remote
--connect tcp/HOST:7447`` for a server) to check a checkout or a server against the goldens.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crona.backend import Backend, Batch, make_backend
from crona.spec import EnvSpec

#: Version of the kit's definition (generator and byte order) this module implements.
KIT_VERSION = 1

#: The action of each residue ``h % 8``: 0 STOP, 1-5 MOVE_FORWARD, 6 TURN_LEFT, 7 TURN_RIGHT.
ACTION_TABLE = (0, 1, 1, 1, 1, 1, 2, 3)

_MASK = (1 << 64) - 1


def splitmix64(x: int) -> int:
    """SplitMix64's output function on a 64-bit integer (arithmetic mod 2**64)."""
    z = (x + 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def action_hash(seed: int, step: int, env: int, agent: int) -> int:
    """``sm(sm(sm(sm(seed) ^ step) ^ env) ^ agent)``."""
    h = splitmix64(seed & _MASK)
    for counter in (step, env, agent):
        h = splitmix64(h ^ counter)
    return h


def action(seed: int, step: int, env: int, agent: int) -> int:
    """The action of agent ``agent`` of env ``env`` (its index in the whole vectorized env) on step
    ``step`` (0: the first after the reset) of the rollout with seed ``seed``."""
    return ACTION_TABLE[action_hash(seed, step, env, agent) % 8]


def actions(seed: int, step: int, num_envs: int, num_agents: int) -> np.ndarray[Any, np.dtype[np.uint8]]:
    """Every action of step ``step``, ``uint8 [num_envs, num_agents]``."""
    return np.array([[action(seed, step, e, a) for a in range(num_agents)] for e in range(num_envs)], dtype=np.uint8)


def _le(array: np.ndarray[Any, Any], dtype: np.dtype[Any]) -> bytes:
    """The elements of ``array`` as ``dtype``, little-endian, row-major (bool as u8 0/1)."""
    if array.dtype == np.bool_:
        return np.ascontiguousarray(array, dtype=np.uint8).tobytes()
    return np.ascontiguousarray(array, dtype=dtype.newbyteorder("<")).tobytes()


def batch_bytes(spec: EnvSpec, batch: Batch) -> Iterator[bytes]:
    """The canonical bytes of one batch, in order (``N`` envs, ``A`` agents, ``D`` the envs whose
    episode ended on this batch, ``terminated | truncated``, ascending; little-endian):

    1. every observation in ``spec.observations`` order, whole;
    2. every state tensor in ``spec.state`` order, whole;
    3. ``reward`` f32 [N], ``terminated`` u8 [N], ``truncated`` u8 [N], ``collided`` u8 [N, A],
       ``episode_id`` u32 [N];
    4. for every observation key in spec order the final-observation rows of ``D``; then
       ``final_episode_id`` u32 of ``D``; then for every metric in ``spec.metrics`` order its f32 of ``D``;
    5. for every env and agent, the instruction text's UTF-8 length (u32) and bytes."""
    f32, u8, u32 = np.dtype(np.float32), np.dtype(np.uint8), np.dtype(np.uint32)
    for t in spec.observations:
        yield _le(batch["observations"][t.name], t.dtype)
    for t in spec.state:
        yield _le(batch["state"][t.name], t.dtype)
    yield _le(batch["reward"], f32)
    yield _le(batch["terminated"], u8)
    yield _le(batch["truncated"], u8)
    yield _le(batch["collided"], u8)
    yield _le(batch["episode_id"], u32)
    done = np.flatnonzero(np.asarray(batch["terminated"]) | np.asarray(batch["truncated"]))
    for t in spec.observations:
        yield _le(batch["final_observations"][t.name][done], t.dtype)
    yield _le(batch["final_episode_id"][done], u32)
    for m in spec.metrics:
        yield _le(batch["metrics"][m][done], f32)
    texts = batch["instruction"]
    if len(texts) != spec.num_envs:
        raise ValueError(f"instruction: {len(texts)} rows, expected {spec.num_envs}")
    for row in texts:
        if len(row) != spec.num_agents:
            raise ValueError(f"instruction: a row of {len(row)} texts, expected {spec.num_agents}")
        for text in row:
            data = text.encode("utf-8")
            yield struct.pack("<I", len(data))
            yield data


@dataclass
class Digest:
    """What a rollout digested: the SHA-256 (hex) of every batch's canonical bytes in order, the
    batches and bytes, the env-steps with ``terminated`` and with ``truncated`` set, and (traced) each
    batch's own SHA-256."""

    sha256: str
    batches: int
    bytes: int
    terminated: int
    truncated: int
    batch_sha256: list[str] = field(default_factory=list)


class RolloutDigest:
    """A rollout's digest, batch by batch."""

    def __init__(self, spec: EnvSpec, trace: bool = False) -> None:
        self._spec = spec
        self._whole = hashlib.sha256()
        self._trace = trace
        self._batch_sha256: list[str] = []
        self.batches = self.bytes = self.terminated = self.truncated = 0

    def push(self, batch: Batch) -> None:
        one = hashlib.sha256() if self._trace else None
        for chunk in batch_bytes(self._spec, batch):
            self._whole.update(chunk)
            if one is not None:
                one.update(chunk)
            self.bytes += len(chunk)
        if one is not None:
            self._batch_sha256.append(one.hexdigest())
        self.batches += 1
        self.terminated += int(np.count_nonzero(batch["terminated"]))
        self.truncated += int(np.count_nonzero(batch["truncated"]))

    def finish(self) -> Digest:
        return Digest(
            self._whole.hexdigest(), self.batches, self.bytes, self.terminated, self.truncated, list(self._batch_sha256)
        )


def rollout(backend: Backend, seed: int, steps: int, trace: bool = False) -> Digest:
    """Plays the conformance rollout on ``backend``: ``reset(seed)``, then ``steps`` steps of the
    :func:`action` stream, digesting every batch."""
    spec = backend.spec
    digest = RolloutDigest(spec, trace)
    digest.push(backend.reset(seed))
    for step in range(steps):
        digest.push(backend.step(actions(seed, step, spec.num_envs, spec.num_agents)))
    return digest.finish()


def load_golden(path: str | Path) -> list[dict[str, Any]]:
    """The rollouts of a golden file (``schemas/conformance/golden.json``)."""
    data = json.loads(Path(path).read_text())
    if data.get("kit_version") != KIT_VERSION:
        raise ValueError(f"{path}: kit_version is {data.get('kit_version')!r}, this module implements {KIT_VERSION}")
    rollouts: list[dict[str, Any]] = data["rollouts"]
    return rollouts


def golden_backend(entry: dict[str, Any], backend: str = "native", **options: Any) -> Backend:
    """The backend a golden rollout runs on: the entry's scene, envs, team, horizon and state (paper
    defaults otherwise), with ``options`` (the remote backend's connection, say)."""
    if entry.get("horizon") is not None:
        options["horizon"] = int(entry["horizon"])
    return make_backend(
        str(entry["scene"]),
        int(entry["envs"]),
        str(entry["team"]),
        backend=backend,
        state=bool(entry.get("state", False)),
        **options,
    )


def label(entry: dict[str, Any]) -> str:
    """A golden rollout in one line (as ``crona rollout --golden`` prints it)."""
    horizon = f" horizon {entry['horizon']}" if entry.get("horizon") is not None else ""
    state = " state" if entry.get("state") else ""
    return (
        f"{entry['scene']} {entry['team']} envs {entry['envs']} seed {entry['seed']} "
        f"steps {entry['steps']}{horizon}{state}"
    )


def check_golden(
    path: str | Path,
    backend: str = "native",
    report: Callable[[dict[str, Any], Digest], None] | None = None,
    **options: Any,
) -> list[tuple[dict[str, Any], Digest]]:
    """Plays every rollout of a golden file on ``backend``; returns those whose digest differs
    (with what they gave). ``report`` sees each rollout as it is done."""
    wrong = []
    for entry in load_golden(path):
        b = golden_backend(entry, backend, **options)
        try:
            d = rollout(b, int(entry["seed"]), int(entry["steps"]))
        finally:
            b.close()
        if report is not None:
            report(entry, d)
        if d.sha256 != entry["sha256"]:
            wrong.append((entry, d))
    return wrong


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m crona.conformance", description=__doc__.split("\n\n")[0])
    p.add_argument("--golden", required=True, help="a golden file (schemas/conformance/golden.json)")
    p.add_argument("--backend", default="native", choices=["native", "remote"])
    p.add_argument("--connect", action="append", help="(remote) endpoint, e.g. tcp/127.0.0.1:7447; repeatable")
    p.add_argument("--servers", type=int, help="(remote) spread the envs over this many servers")
    args = p.parse_args(argv)
    options: dict[str, Any] = {}
    if args.connect:
        options["connect"] = args.connect
    if args.servers:
        options["servers"] = args.servers

    def report(entry: dict[str, Any], d: Digest) -> None:
        print(f"{'ok  ' if d.sha256 == entry['sha256'] else 'FAIL'}  {label(entry)}  {d.sha256}", flush=True)

    wrong = check_golden(args.golden, args.backend, report, **options)
    if wrong:
        print(f"{len(wrong)} rollouts differ from {args.golden}", file=sys.stderr)
        return 1
    print(f"all rollouts match ({args.backend})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
