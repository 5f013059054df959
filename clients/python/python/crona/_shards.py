"""Sharding in the remote backend: N envs spread over k servers, each a contiguous shard
(``first_env``, ``total_envs`` on the wire), so that together they play exactly the episodes one
env of N would; and each shard's reply written into its rows of the whole batch."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from crona import _wire
from crona._arena import BatchPool
from crona.backend import Batch
from crona.errors import RemoteError
from crona.spec import EnvSpec
from crona.v1 import env_pb2, service_pb2, tensor_pb2


def shard_sizes(n: int, k: int) -> list[int]:
    """The envs of each of ``k`` shards of ``n`` envs, in order: the first ``n % k`` one larger."""
    return [n // k + (1 if i < n % k else 0) for i in range(k)]


class Shard:
    """One session on one server: envs ``offset .. offset + num_envs`` of the backend."""

    def __init__(self, server: str, session: service_pb2.Session, offset: int) -> None:
        self.server = server
        self.session_id = session.session_id
        self.token = session.token
        self.offset = offset
        self.num_envs = session.spec.num_envs
        self.num_agents = session.spec.num_agents
        self.spec = session.spec
        self.base = f"crona/v1/server/{server}/session/{session.session_id}"
        #: The instruction texts of each env's agents, as the batch's rows.
        self.texts: list[tuple[str, ...]] = [("",) * self.num_agents] * self.num_envs
        self.queriers: dict[str, Any] = {}
        #: A compact session's per-episode observations (``spec.per_episode``): this shard's
        #: rows, kept between replies (only the envs that started an episode get new rows).
        self.per_episode: dict[str, npt.NDArray[Any]] = {}
        #: The step request, built once: each step only sets its action bytes (and hold).
        self._step_request: service_pb2.StepRequest | None = None

    @property
    def rows(self) -> slice:
        """The shard's rows of the backend's batch."""
        return slice(self.offset, self.offset + self.num_envs)

    def keep_per_episode(self, spec: EnvSpec, own: Batch | None) -> None:
        """Makes the store of a compact session's per-episode rows: with ``own`` (``copy=False``)
        the shard's rows of those arrays, else arrays of its own, copied into every batch."""
        unknown = set(self.spec.per_episode) - {t.name for t in spec.observations}
        if unknown:
            raise RemoteError(f"server {self.server}: spec.per_episode names {sorted(unknown)}, not observations")
        for t in spec.observations:
            if t.name in self.spec.per_episode:
                self.per_episode[t.name] = (
                    own["observations"][t.name][self.rows]
                    if own is not None
                    else np.zeros((self.num_envs, *t.shape[1:]), t.dtype)
                )

    def step_request(
        self, client_id: str, actions: npt.NDArray[np.uint8], hold: npt.NDArray[np.uint8] | None
    ) -> service_pb2.StepRequest:
        """The step request of the shard's rows of ``actions`` (``[num_envs, num_agents]`` of the
        whole backend) and ``hold``: one message, rewritten for every step (the caller serializes
        it at once)."""
        r = self._step_request
        if r is None:
            tensor = tensor_pb2.Tensor(
                name="actions", dtype=tensor_pb2.DTYPE_U8, shape=[self.num_envs, self.num_agents]
            )
            r = self._step_request = service_pb2.StepRequest(
                schema_version=_wire.SCHEMA_VERSION, token=self.token, client_id=client_id, actions=tensor
            )
        r.actions.data = actions[self.rows].tobytes()
        if hold is None:
            r.ClearField("hold")
        else:
            r.hold.CopyFrom(
                tensor_pb2.Tensor(
                    name="hold", dtype=tensor_pb2.DTYPE_U8, shape=[self.num_envs], data=hold[self.rows].tobytes()
                )
            )
        return r

    def fill(self, out: Batch, b: env_pb2.Batch, pool: BatchPool | None) -> None:
        """Writes the shard's reply ``b`` into its rows of ``out``: a fresh batch from ``pool``, or
        with ``pool=None`` the backend's own arrays (``copy=False``), rewritten every reply."""
        server = self.server
        rows = self.rows
        kept = self.per_episode
        if kept:
            # Compact: per-episode observations come as rows of the envs that started an
            # episode (after a reset, every env); the shard keeps the other envs' rows.
            _wire.put_all(
                out["observations"], [t for t in b.observations if t.name not in kept], rows, "observation", server
            )
            _wire.put_all(kept, [t for t in b.observations if t.name in kept], slice(None), "observation", server)
            if b.HasField("started"):
                started = np.frombuffer(b.started.data, "<u4").astype(np.intp)
                if started.size and (started[-1] >= self.num_envs or (started[1:] <= started[:-1]).any()):
                    raise RemoteError(f"server {server}: started must be ascending envs of the shard's {self.num_envs}")
                _wire.put_all(kept, b.per_episode, started, "per-episode observation", server)
            elif len(b.per_episode):
                raise RemoteError(f"server {server}: per-episode rows without started envs")
            if pool is not None:
                for name, arr in kept.items():
                    out["observations"][name][rows] = arr
        else:
            _wire.put_all(out["observations"], b.observations, rows, "observation", server)
        _wire.put_all(out["state"], b.state, rows, "state", server)
        for key in ("reward", "terminated", "truncated", "collided", "episode_id"):
            _wire.put(out[key][rows], getattr(b, key), server)  # type: ignore[literal-required]
        metrics, final_ids = out["metrics"], out["final_episode_id"]
        if pool is None:  # rows of envs that did not end read zero, as in a fresh batch
            for m in metrics.values():
                m[rows] = 0
            final_ids[rows] = 0
        if b.HasField("finals"):
            local = np.frombuffer(b.finals.envs.data, np.uint32).astype(np.intp)
            if local.size and (local.max() >= self.num_envs):
                raise RemoteError(f"server {server}: finals name env {local.max()}, the shard has {self.num_envs}")
            envs = local + self.offset
            if pool is not None:
                pool.ended(envs)
            _wire.put_all(out["final_observations"], b.finals.observations, envs, "final observation", server)
            _wire.put_all(metrics, b.finals.metrics, envs, "metric", server)
            _wire.put(final_ids, b.finals.episode_id, server, envs)
        texts = self.texts
        for i in b.instructions:
            if not (0 <= i.env < self.num_envs and 0 <= i.agent < self.num_agents):
                raise RemoteError(
                    f"server {server}: an instruction for env {i.env}, agent {i.agent}; the shard has {self.num_envs} x {self.num_agents}"
                )
            row = list(texts[i.env])
            row[i.agent] = i.text
            texts[i.env] = tuple(row)
        out["instruction"][rows] = texts
