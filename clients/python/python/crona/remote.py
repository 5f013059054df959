"""The remote backend: envs on crona servers, over Zenoh + protobuf (``crona serve``).

Pure Python on ``eclipse-zenoh`` and the modules generated from ``schemas/crona/v1`` (in
:mod:`crona.v1`), so it is also the proof that the schema alone is enough to write a client; it
imports without crona's compiled extension. It implements :class:`crona.backend.Backend` exactly
like :class:`crona.native.NativeBackend`: same methods, same batch dict, same bytes for the same
seed. Envs may be spread over several servers (``servers=k``): each holds a contiguous shard, and
together they play exactly the episodes one env of the whole size would. Pickling keeps only the
options; a copy connects on first use.

Its parts: :mod:`crona._connection` (the Zenoh session, lease, discovery, requests),
:mod:`crona._shards` (which envs each server holds, a shard's reply into its rows),
:mod:`crona._wire` (messages ↔ numpy and crona errors), :mod:`crona._arena` (the memory of
fresh batches).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt

from crona import _wire
from crona._arena import BatchLayout, BatchPool
from crona._connection import DEFAULT_ENDPOINT, PROTOCOLS, Connection, check_endpoints
from crona._shards import Shard, shard_sizes
from crona._wire import SCHEMA_VERSION
from crona.backend import Batch, Team
from crona.errors import ActionError, ConfigError, RemoteError, StateError
from crona.spec import EnvSpec
from crona.v1 import env_pb2, error_pb2, service_pb2, tensor_pb2

NUM_ACTIONS = 4

__all__ = [
    "DEFAULT_ENDPOINT",
    "NUM_ACTIONS",
    "PROTOCOLS",
    "SCHEMA_VERSION",
    "RemoteBackend",
    "check_endpoints",
    "env_pb2",
    "error_pb2",
    "service_pb2",
    "tensor_pb2",
]


class RemoteBackend:
    """Envs on crona servers. Options as the native backend (``split``, ``horizon``, ``state``,
    ``order``, ``depth_resolution``), plus ``connect`` (endpoint or list; default ``$CRONA_CONNECT``,
    else the local server ``tcp/127.0.0.1:7447``),
    ``servers`` (how many live servers to spread over, default 1, or a list of server ids),
    ``timeout_s`` (per request, default 30), ``make_timeout_s`` (default 600) and ``zenoh_config``
    (a Zenoh JSON5 file for TLS, authentication, ...). ``copy`` as the native backend's: with
    ``copy=False`` every reply is decoded into the backend's own arrays (no allocation).
    ``shared_memory`` (default ``None``: when this process may lock the memory it needs)
    receives replies of a server started with ``crona serve --shm-mb N`` on this machine
    through shared memory instead of a socket; a process that may not lock the server's pool
    (``ulimit -l``) would lose those replies, so it only takes them when allowed.
    ``compact`` (default ``True``) asks for compact batches: observations that change only when
    an episode starts (the instruction embedding) travel only for the envs that started one,
    and the backend keeps the other rows; ``False`` has every reply carry every observation.
    The batches are the same either way."""

    _OPTIONS = {
        "split",
        "horizon",
        "state",
        "order",
        "depth_resolution",
        "connect",
        "servers",
        "timeout_s",
        "make_timeout_s",
        "zenoh_config",
        "evaluation",
        "copy",
        "shared_memory",
        "compact",
    }

    #: Keys of the ``evaluation`` option (an ``EvalRequest``: the session is an evaluation).
    _EVAL_KEYS = {"method", "training_seed", "policy_mode", "checkpoint", "checkpoint_hash", "config", "source"}

    def __init__(self, scene: str, num_envs: int, team: Team = "crona", *, seed: int = 0, **options: Any) -> None:
        if "ir_cache_mb" in options:
            raise ConfigError(
                "remote backend: ir_cache_mb is the server's setting (its memory): "
                "start the server with `crona serve --ir-cache-mb N`"
            )
        unknown = set(options) - self._OPTIONS
        if unknown:
            raise ConfigError(
                f"remote backend: unknown option(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(self._OPTIONS))}"
            )
        if not isinstance(scene, str):
            raise ConfigError(f"scene: must be a string, got {type(scene).__name__}")
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise ConfigError(f"num_envs: is {num_envs!r}, must be an int >= 1")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**64:
            raise ConfigError(f"seed: is {seed!r}, must be an int in 0..2**64")
        split = options.get("split", "train")
        if split not in _wire.SPLITS:
            raise ConfigError(f"split: is {split!r}; allowed: train, val")
        order = options.get("order", "random")
        if order not in _wire.ORDERS:
            raise ConfigError(f"order: is {order!r}; allowed: random, sequential")
        evaluation = options.get("evaluation")
        if evaluation is not None:
            if not isinstance(evaluation, dict) or "method" not in evaluation:
                raise ConfigError("evaluation: must be a dict with at least 'method'")
            extra = set(evaluation) - self._EVAL_KEYS
            if extra:
                raise ConfigError(
                    f"evaluation: unknown key(s) {', '.join(sorted(extra))}; allowed: {', '.join(sorted(self._EVAL_KEYS))}"
                )
            if options.get("servers", 1) != 1:
                raise ConfigError("evaluation: an evaluation session lives on one server (servers=1)")
        for flag in ("copy", "shared_memory", "compact"):
            if flag in options and options[flag] is not None and not isinstance(options[flag], bool):
                raise ConfigError(f"{flag}: is {options[flag]!r}, must be True or False")
        self._args: dict[str, Any] = dict(scene=scene, num_envs=num_envs, team=team, seed=seed, **options)
        self._reset_state()
        self._connect()

    def _reset_state(self) -> None:
        """No connection, no session: what a new backend and an unpickled copy start from."""
        #: Evaluation sessions: what the session plays, and its progress after the last reply.
        self.eval_plan: dict[str, Any] | None = None
        self.eval_progress: dict[str, Any] | None = None
        self._spec: EnvSpec | None = None
        self._conn: Connection | None = None
        self._shards: list[Shard] = []
        #: With ``copy=False``: the batch every reply is decoded into.
        self._own: Batch | None = None
        #: With ``copy=True``: the blocks fresh batches are made in.
        self._pool: BatchPool | None = None
        self._closed = False
        #: Payload bytes of the replies to the last reset or step (every shard's).
        self.reply_bytes = 0

    # -- pickling: options only; the copy connects lazily ------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        return {"args": self._args}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._args = state["args"]
        self._reset_state()

    @property
    def options(self) -> dict[str, Any]:
        return dict(self._args)

    # -- connection ---------------------------------------------------------------------------
    def _connect(self) -> None:
        a = self._args
        self._conn = conn = Connection(a.get("connect"), a.get("zenoh_config"), a.get("shared_memory"))
        servers = a.get("servers", 1)
        if isinstance(servers, int):
            ids = conn.wait_for_servers(servers)
        else:
            ids = [str(s) for s in servers]
        self._make(ids)
        timeout = float(a.get("timeout_s", 30.0))
        for s in self._shards:
            # Declared once: a querier resolves its route up front, so each step sends at once.
            s.queriers = {op: conn.querier(f"{s.base}/{op}", timeout) for op in ("reset", "step")}
        assert self._spec is not None
        if a.get("copy") is False:
            layout = BatchLayout(self._spec)
            self._own = layout.views(layout.new_block())
        if a.get("compact") is not False:
            for s in self._shards:
                s.keep_per_episode(self._spec, self._own)

    def _make(self, servers: list[str]) -> None:
        a = self._args
        conn = self._conn
        assert conn is not None
        n = a["num_envs"]
        k = min(len(servers), n)
        if k == 0:
            raise ConfigError("servers: no server to make the envs on")
        depth = env_pb2.DepthConfig()
        if a.get("depth_resolution") is not None:
            depth.resolution = int(a["depth_resolution"])
        pending = []
        offset = 0
        timeout = float(a.get("make_timeout_s", 600.0))
        for server, size in zip(servers[:k], shard_sizes(n, k), strict=True):
            config = env_pb2.EnvConfig(
                scene=a["scene"],
                num_envs=size,
                team=_wire.team_text(a["team"]),
                split=_wire.SPLITS[a.get("split", "train")],
                order=_wire.ORDERS[a.get("order", "random")],
                seed=a["seed"],
                first_env=offset,
                total_envs=n,
                state=bool(a.get("state", False)),
                depth=depth,
            )
            if a.get("horizon") is not None:
                config.horizon = int(a["horizon"])
            request = service_pb2.MakeRequest(
                schema_version=SCHEMA_VERSION,
                client_id=conn.client_id,
                config=config,
                compact_batches=a.get("compact") is not False,
            )
            if a.get("evaluation") is not None:
                request.eval.CopyFrom(_wire.eval_request(a["evaluation"]))
                # Unset split and order mean val and sequential in an evaluation.
                if "split" not in a:
                    config.split = env_pb2.SPLIT_UNSPECIFIED
                if "order" not in a:
                    config.order = env_pb2.EPISODE_ORDER_UNSPECIFIED
                request.config.CopyFrom(config)
            pending.append((server, offset, conn.send(f"crona/v1/server/{server}/make", request, timeout)))
            offset += size
        error: Exception | None = None
        for server, off, p in pending:
            reply = conn.finish(p, server, service_pb2.MakeReply, timeout, "make")
            if reply.WhichOneof("result") == "session":
                self._shards.append(Shard(server, reply.session, off))
                if reply.session.HasField("eval"):
                    e = reply.session.eval
                    self.eval_plan = {
                        "episode_ids": list(e.episode_ids),
                        "episode_set": e.episode_set,
                        "protocol_version": e.protocol_version,
                    }
            elif error is None:
                error = _wire.error(server, reply.error)
        if error is not None:
            self.close()
            raise error
        d = _wire.spec_dict(self._shards[0].spec)
        d["num_envs"] = n
        for t in d["observations"] + d["state"]:
            t["shape"][0] = n
        self._spec = EnvSpec.from_dict(d)

    def _ready(self) -> Connection:
        if self._closed:
            raise StateError("the env is closed")
        if self._conn is None:
            self._connect()
        assert self._conn is not None
        return self._conn

    # -- the Backend interface ------------------------------------------------------------------
    @property
    def spec(self) -> EnvSpec:
        self._ready()
        assert self._spec is not None
        return self._spec

    @property
    def num_envs(self) -> int:
        return int(self._args["num_envs"])

    @property
    def num_agents(self) -> int:
        return self.spec.num_agents

    def reset(self, seed: int | None = None) -> Batch:
        conn = self._ready()
        if seed is not None and (
            not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= int(seed) < 2**64
        ):
            raise ConfigError(f"seed: is {seed!r}, must be an int in 0..2**64 or None")

        def request(s: Shard) -> Any:
            r = service_pb2.ResetRequest(schema_version=SCHEMA_VERSION, token=s.token, client_id=conn.client_id)
            if seed is not None:
                r.seed = int(seed)
            return r

        return self._exchange("reset", request)

    def step(self, actions: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Batch:
        conn = self._ready()
        n, a = self.num_envs, self.num_agents
        acts = self._check_actions(actions, n, a)
        flags = None if hold is None else _wire.check_hold(hold, n)
        return self._exchange("step", lambda s: s.step_request(conn.client_id, acts, flags))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        conn = self._conn
        if conn is None:
            return
        for s in self._shards:
            try:
                conn.request(
                    s.server,
                    f"{s.base}/close",
                    service_pb2.CloseRequest(schema_version=SCHEMA_VERSION, token=s.token, client_id=conn.client_id),
                    service_pb2.CloseReply,
                    5.0,
                    "close",
                )
            except RemoteError:
                pass  # a server that is gone has lost the session anyway
        self._shards = []
        conn.close()
        self._conn = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    def render(self, env: int = 0, pixels_per_m: int | None = None) -> bytes:
        """A PNG bird's-eye view of env ``env`` (scene, unfound targets, agents)."""
        conn = self._ready()
        for s in self._shards:
            if s.offset <= env < s.offset + s.num_envs:
                r = service_pb2.RenderRequest(
                    schema_version=SCHEMA_VERSION, token=s.token, client_id=conn.client_id, env=env - s.offset
                )
                if pixels_per_m is not None:
                    r.pixels_per_m = pixels_per_m
                timeout = float(self._args.get("timeout_s", 30.0))
                reply = conn.request(s.server, f"{s.base}/render", r, service_pb2.RenderReply, timeout, "render")
                if reply.WhichOneof("result") == "error":
                    raise _wire.error(s.server, reply.error)
                return bytes(reply.image.png)
        raise ConfigError(f"env: is {env}, must be in 0..{self.num_envs}")

    # -- internals ---------------------------------------------------------------------------
    @staticmethod
    def _check_actions(actions: npt.ArrayLike, n: int, a: int) -> npt.NDArray[np.uint8]:
        if not isinstance(actions, np.ndarray):
            try:
                actions = np.asarray(actions)
            except Exception:
                raise ActionError(f"actions: expected an integer array shaped [{n}, {a}] or [{n * a}]") from None
        if actions.dtype.kind not in "iu":
            raise ActionError(
                f"actions: dtype {actions.dtype}, expected an integer dtype (values 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT)"
            )
        if actions.shape not in ((n, a), (n * a,)):
            raise ActionError(
                f"actions: shape {list(actions.shape)}, expected [{n}, {a}] (num_envs, num_agents) or [{n * a}]"
            )
        flat = actions.reshape(-1)
        # One reduction on the common path; the offending index only when there is one.
        if flat.size and (flat.max() >= NUM_ACTIONS or (actions.dtype.kind == "i" and flat.min() < 0)):
            i = int(np.flatnonzero((flat < 0) | (flat >= NUM_ACTIONS))[0])
            raise ActionError(
                f"actions[{i}] (env {i // a}, agent {i % a}) is {flat[i]}; allowed: 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT"
            )
        return flat.astype(np.uint8, copy=False).reshape(n, a)

    def _exchange(self, what: str, request: Any) -> Batch:
        """Sends every shard's request (``request(shard)``) before waiting for any, then writes
        each reply into its rows of one batch."""
        conn = self._conn
        assert conn is not None
        timeout = float(self._args.get("timeout_s", 30.0))
        pending = [
            (s, (time.monotonic(), s.queriers[what].get(payload=request(s).SerializeToString()))) for s in self._shards
        ]
        out = self._own if self._own is not None else self._empty_batch()
        pool = None if self._own is not None else self._pool
        self.reply_bytes = 0
        for s, p in pending:
            reply = conn.finish(p, s.server, service_pb2.StepReply, timeout, what)
            self.reply_bytes += conn.reply_bytes
            if reply.WhichOneof("result") == "error":
                raise _wire.error(s.server, reply.error)
            s.fill(out, reply.batch, pool)
            if reply.batch.HasField("eval"):
                e = reply.batch.eval
                self.eval_progress = {
                    "episodes_done": e.episodes_done,
                    "episodes_total": e.episodes_total,
                    "complete": e.complete,
                    "result_id": e.result_id,
                    "store_error": e.store_error,
                }
        if self._own is None:
            return out
        # The caller's dicts are fresh; the arrays and the instruction list are the backend's.
        fresh: Batch = dict(out)  # type: ignore[assignment]
        for key in ("observations", "final_observations", "metrics", "state"):
            fresh[key] = dict(out[key])  # type: ignore[literal-required]
        return fresh

    def _empty_batch(self) -> Batch:
        """Whole-batch arrays for the shards to fill: rows every reply writes start empty, rows
        only ended envs write (final observations, metrics, final episode ids) start at zero."""
        if self._pool is None:
            assert self._spec is not None
            self._pool = BatchPool(BatchLayout(self._spec))
        return self._pool.batch()
