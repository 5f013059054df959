"""The remote backend: envs on crona servers, over Zenoh + protobuf (``crona serve``).

Pure Python on ``eclipse-zenoh`` and the modules generated from ``schemas/crona/v1`` (in
:mod:`crona.v1`), so it is also the proof that the schema alone is enough to write a client.
It implements :class:`crona.backend.Backend` exactly like :class:`crona.native.NativeBackend`:
same methods, same batch dict, same bytes for the same seed. Envs may be spread over several
servers (``servers=k``): each holds a contiguous shard, and together they play exactly the
episodes one env of the whole size would. Pickling keeps only the options; a copy connects on
first use.
"""

from __future__ import annotations

import json
import math
import os
import random
import re
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from crona._arena import BatchLayout, BatchPool
from crona.backend import Batch, Team, missing_extra
from crona.errors import ActionError, ConfigError, ForbiddenError, RemoteError, StateError
from crona.spec import EnvSpec

try:
    from crona.v1 import env_pb2, error_pb2, service_pb2, tensor_pb2
except ImportError as _e:  # protobuf, the `remote` extra, is not installed
    raise missing_extra("remote", _e) from _e

SCHEMA_VERSION = 1
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Zenoh's link protocols: an endpoint is ``PROTOCOL/ADDRESS`` (``tcp/HOST:PORT``, ...).
PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")
#: The protocols whose address is ``HOST:PORT``.
_HOST_PORT = ("tcp", "udp", "tls", "quic", "ws")
NUM_ACTIONS = 4

_DTYPES: dict[int, np.dtype[Any]] = {
    tensor_pb2.DTYPE_F32: np.dtype("<f4"),
    tensor_pb2.DTYPE_U8: np.dtype("u1"),
    tensor_pb2.DTYPE_U32: np.dtype("<u4"),
}
_LITTLE_ENDIAN = sys.byteorder == "little"
#: The wire dtype each destination dtype takes (flags travel as U8).
_WIRE_DTYPES = {
    np.dtype(np.float32): tensor_pb2.DTYPE_F32,
    np.dtype(np.uint8): tensor_pb2.DTYPE_U8,
    np.dtype(np.uint32): tensor_pb2.DTYPE_U32,
    np.dtype(np.bool_): tensor_pb2.DTYPE_U8,
}
_DTYPE_NAMES = {tensor_pb2.DTYPE_F32: "float32", tensor_pb2.DTYPE_U8: "uint8", tensor_pb2.DTYPE_U32: "uint32"}
_SPLITS = {"train": env_pb2.SPLIT_TRAIN, "val": env_pb2.SPLIT_VAL}
_ORDERS = {"random": env_pb2.EPISODE_ORDER_RANDOM, "sequential": env_pb2.EPISODE_ORDER_SEQUENTIAL}
_CONFIG_CODES = {
    error_pb2.INVALID_ARGUMENT,
    error_pb2.UNKNOWN_SCENE,
    error_pb2.UNKNOWN_TEAM,
    error_pb2.UNKNOWN_SENSOR,
    error_pb2.LIMIT_EXCEEDED,
    # make (or a session operation) on a key with a wildcard: a server id like "*" in `servers`.
    error_pb2.AMBIGUOUS_KEY,
}


def _error(server: str, e: error_pb2.Error) -> Exception:
    """The crona exception of a wire error."""
    name = error_pb2.ErrorCode.Name(e.code) if e.code in error_pb2.ErrorCode.values() else str(e.code)
    text = f"server {server}: {name}: {e.message}"
    if e.code in (error_pb2.ACTION_OUT_OF_RANGE, error_pb2.ACTION_SHAPE):
        return ActionError(text)
    if e.code == error_pb2.NOT_RESET:
        return StateError(text)
    if e.code == error_pb2.FORBIDDEN:
        return ForbiddenError(text)
    if e.code == error_pb2.NOT_OWNER:
        # A session request without the client_id of the lease that made the session.
        return ForbiddenError(text)
    if e.code in _CONFIG_CODES:
        return ConfigError(text)
    err = RemoteError(text)
    err.code = name  # type: ignore[attr-defined]
    return err


#: Memory a receiver of a server's shared-memory pool locks, at most: a pool of up to 64 MB
#: (``crona serve --shm-mb`` allows no more) and Zenoh's own bookkeeping segments.
_SHARED_MEMORY_NEED = 128 << 20


def _may_lock(nbytes: int) -> bool:
    """Whether this process may lock ``nbytes`` of memory: it holds ``CAP_IPC_LOCK`` (Linux), or
    its ``RLIMIT_MEMLOCK`` allows that much."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:") and int(line.split()[1], 16) & (1 << 14):
                    return True
    except (OSError, ValueError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    except (ImportError, OSError, ValueError):
        return False
    return soft == resource.RLIM_INFINITY or soft >= nbytes


def check_endpoints(value: Any, source: str = "connect") -> list[str]:
    """The endpoints of ``connect`` (``source`` names where they came from), each checked to be a
    Zenoh endpoint ``PROTOCOL/ADDRESS`` (``tcp/HOST:PORT``); a :class:`ConfigError` says what is
    allowed otherwise (Zenoh's own error names only its source files)."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items or not all(isinstance(x, str) for x in items):
        raise ConfigError(f"{source}: is {value!r}; expected an endpoint such as {DEFAULT_ENDPOINT!r}, or a list of them")
    for ep in items:
        protocol, slash, rest = ep.partition("/")
        address = rest.split("?", 1)[0].split("#", 1)[0]
        if not slash or protocol not in PROTOCOLS or not address:
            hint = f" (did you mean 'tcp/{ep}'?)" if not slash and ":" in ep else ""
            raise ConfigError(
                f"{source}: {ep!r} is not a Zenoh endpoint{hint}; write PROTOCOL/ADDRESS, e.g. {DEFAULT_ENDPOINT!r} "
                f"(the address `crona serve` logs); protocols: {', '.join(PROTOCOLS)}"
            )
        if protocol in _HOST_PORT:
            host, colon, port = address.rpartition(":")
            if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ConfigError(f"{source}: {ep!r} needs a host and a port: write {protocol}/HOST:PORT, e.g. {DEFAULT_ENDPOINT!r}")
    return list(items)


def _zenoh_text(e: BaseException) -> str:
    """A Zenoh error's message without the source locations it carries (`` at /…/file.rs:123.``)."""
    return re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(e)).strip()


def _team_text(team: Team) -> str:
    if isinstance(team, str):
        return team
    agents = []
    for a in team:
        agents.append(a if isinstance(a, str) else "+".join(str(s) for s in a))
    return ",".join(agents)


def _check_hold(hold: npt.ArrayLike, n: int) -> npt.NDArray[np.uint8]:
    """A hold mask as wire bytes: a bool array shaped ``[num_envs]``."""
    flags = np.asarray(hold)
    if flags.dtype != np.bool_ or flags.shape != (n,):
        raise ActionError(f"hold: expected a numpy bool array shaped [{n}] (True: the env does not move this step)")
    return flags.astype(np.uint8)


def _spec_dict(s: env_pb2.EnvSpec) -> dict[str, Any]:
    """The spec dict the native module gives, from the wire spec."""

    def tensor(t: tensor_pb2.TensorSpec) -> dict[str, Any]:
        return {
            "name": t.name,
            "dtype": _DTYPE_NAMES[t.dtype],
            "shape": list(t.shape),
            "agents": list(t.agents) if t.agents else None,
            "low": t.low,
            "high": t.high,
            "description": t.description,
        }

    r = s.reward
    design = "single_object" if r.design == env_pb2.REWARD_DESIGN_SINGLE_OBJECT else "multi_object"
    return {
        "scene": s.scene,
        "scene_hash": s.scene_hash,
        "num_envs": s.num_envs,
        "num_agents": s.num_agents,
        "agent_sensors": [a.split("+") for a in s.agent_sensors],
        "num_actions": s.num_actions,
        "horizon": s.horizon,
        "split": "val" if s.split == env_pb2.SPLIT_VAL else "train",
        "episodes": s.episodes,
        "reward": {
            "design": design,
            "slack": r.slack,
            "success_reward": r.success_reward,
            "success_scale": r.success_scale,
            "distance_scale": r.distance_scale,
            "progressive_distance_scale": r.progressive_distance_scale,
            "stop_penalty": r.stop_penalty,
        },
        "observations": [tensor(t) for t in s.observations],
        "state": [tensor(t) for t in s.state],
        "metrics": [m.name for m in s.metrics],
    }


class _Shard:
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
        self.step_request: service_pb2.StepRequest | None = None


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
        "split", "horizon", "state", "order", "depth_resolution", "connect", "servers",
        "timeout_s", "make_timeout_s", "zenoh_config", "evaluation", "copy", "shared_memory",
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
        if split not in _SPLITS:
            raise ConfigError(f"split: is {split!r}; allowed: train, val")
        order = options.get("order", "random")
        if order not in _ORDERS:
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
        #: Evaluation sessions: what the session plays, and its progress after the last reply.
        self.eval_plan: dict[str, Any] | None = None
        self.eval_progress: dict[str, Any] | None = None
        self._spec: EnvSpec | None = None
        self._zenoh: Any = None
        self._shards: list[_Shard] = []
        #: With ``copy=False``: the batch every reply is decoded into.
        self._own: Batch | None = None
        #: With ``copy=True``: the blocks fresh batches are made in.
        self._pool: BatchPool | None = None
        self._closed = False
        #: Payload bytes of the replies to the last reset or step (every shard's).
        self.reply_bytes = 0
        self._reply_len = 0
        self._connect()

    # -- pickling: options only; the copy connects lazily ------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        return {"args": self._args}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._args = state["args"]
        self._spec = None
        self._zenoh = None
        self._shards = []
        self._own = None
        self._pool = None
        self._closed = False
        self.reply_bytes = 0
        self._reply_len = 0
        self.eval_plan = None
        self.eval_progress = None

    @property
    def options(self) -> dict[str, Any]:
        return dict(self._args)

    # -- connection ---------------------------------------------------------------------------
    def _connect(self) -> None:
        a = self._args
        if a.get("connect"):
            endpoints = check_endpoints(a["connect"])
        elif os.environ.get("CRONA_CONNECT"):
            endpoints = check_endpoints(os.environ["CRONA_CONNECT"], "connect (from $CRONA_CONNECT)")
        else:
            endpoints = [DEFAULT_ENDPOINT]
        try:
            import zenoh
        except ImportError as e:  # eclipse-zenoh, the `remote` extra, is not installed
            raise missing_extra("remote", e) from e
        try:
            if a.get("zenoh_config"):
                config = zenoh.Config.from_file(str(a["zenoh_config"]))
            else:
                config = zenoh.Config()
            # A Zenoh client keeps one connection; with several endpoints, join as a peer (connects to all).
            config.insert_json5("mode", json.dumps("client" if len(endpoints) == 1 else "peer"))
            config.insert_json5("connect/endpoints", json.dumps(endpoints))
            config.insert_json5("scouting/multicast/enabled", "false")
            shm = a.get("shared_memory")
            if shm is None and not a.get("zenoh_config"):
                shm = _may_lock(_SHARED_MEMORY_NEED)
            if shm is not None:
                config.insert_json5("transport/shared_memory/enabled", json.dumps(shm))
        except zenoh.ZError as e:
            what = f"zenoh_config {str(a['zenoh_config'])!r}" if a.get("zenoh_config") else "connect"
            raise ConfigError(f"{what}: {_zenoh_text(e)}") from None
        try:
            self._zenoh = zenoh.open(config)
        except Exception as e:  # zenoh raises its own ZError
            raise RemoteError(
                f"cannot reach a crona server at {', '.join(endpoints)}: {_zenoh_text(e)} (is `crona serve` running?)"
            ) from None
        self._client_id = f"c{random.getrandbits(128):032x}"
        self._lease = self._zenoh.liveliness().declare_token(f"crona/v1/alive/client/{self._client_id}")
        servers = a.get("servers", 1)
        if isinstance(servers, int):
            ids = self._wait_for_servers(servers, endpoints)
        else:
            ids = [str(s) for s in servers]
        self._make(ids)
        timeout = float(a.get("timeout_s", 30.0))
        for s in self._shards:
            # Declared once: a querier resolves its route up front, so each step sends at once.
            s.queriers = {op: self._zenoh.declare_querier(f"{s.base}/{op}", timeout=timeout) for op in ("reset", "step")}
        if a.get("copy") is False:
            assert self._spec is not None
            layout = BatchLayout(self._spec)
            self._own = layout.views(layout.new_block())
        self._keep_per_episode()

    def _keep_per_episode(self) -> None:
        """Each shard's store of its per-episode rows (compact sessions): with ``copy=False`` its
        rows of the backend's own arrays, else arrays of its own, copied into every batch."""
        if self._args.get("compact") is False:
            return
        assert self._spec is not None
        for s in self._shards:
            unknown = set(s.spec.per_episode) - {t.name for t in self._spec.observations}
            if unknown:
                raise RemoteError(f"server {s.server}: spec.per_episode names {sorted(unknown)}, not observations")
            for t in self._spec.observations:
                if t.name in s.spec.per_episode:
                    rows = slice(s.offset, s.offset + s.num_envs)
                    s.per_episode[t.name] = (
                        self._own["observations"][t.name][rows] if self._own is not None
                        else np.zeros((s.num_envs, *t.shape[1:]), t.dtype)
                    )

    def _live_servers(self) -> list[str]:
        replies = self._zenoh.liveliness().get("crona/v1/alive/server/*", timeout=2.0)
        ids = {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None}
        return sorted(ids)

    def _wait_for_servers(self, n: int, endpoints: Sequence[str]) -> list[str]:
        deadline = time.monotonic() + 10.0
        while True:
            ids = self._live_servers()
            if len(ids) >= n:
                return ids[:n] if n > 0 else ids
            if time.monotonic() > deadline:
                raise RemoteError(
                    f"found {len(ids)} live crona server(s) via {list(endpoints)}, need {n}; start one with `crona serve`"
                )
            time.sleep(0.05)

    def _request(self, server: str, key: str, message: Any, reply_type: Any, timeout: float, what: str) -> Any:
        return self._finish(self._send(key, message, timeout), server, reply_type, timeout, what)

    def _send(self, key: str, message: Any, timeout: float) -> Any:
        return (time.monotonic(), self._zenoh.get(key, payload=message.SerializeToString(), timeout=timeout))

    def _finish(self, pending: Any, server: str, reply_type: Any, timeout: float, what: str) -> Any:
        start, replies = pending
        for r in replies:
            if r.ok is None:
                raise RemoteError(f"server {server}: error reply to {what}: {r.err.payload.to_bytes()!r}")
            reply = reply_type()
            data = r.ok.payload.to_bytes()
            self._reply_len = len(data)
            try:
                reply.ParseFromString(data)
            except Exception as e:  # protobuf's DecodeError
                raise RemoteError(f"server {server}: unreadable reply to {what}: {e}") from None
            for _ in replies:  # drain
                pass
            return reply
        if time.monotonic() - start + 0.05 >= timeout:
            raise RemoteError(f"{what} on server {server}: no reply within {timeout} s")
        raise RemoteError(f"{what} on server {server}: the server is gone (no queryable answered); make a new env")

    def _make(self, servers: list[str]) -> None:
        a = self._args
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
        for i, server in enumerate(servers[:k]):
            size = n // k + (1 if i < n % k else 0)
            config = env_pb2.EnvConfig(
                scene=a["scene"],
                num_envs=size,
                team=_team_text(a["team"]),
                split=_SPLITS[a.get("split", "train")],
                order=_ORDERS[a.get("order", "random")],
                seed=a["seed"],
                first_env=offset,
                total_envs=n,
                state=bool(a.get("state", False)),
                depth=depth,
            )
            if a.get("horizon") is not None:
                config.horizon = int(a["horizon"])
            request = service_pb2.MakeRequest(
                schema_version=SCHEMA_VERSION, client_id=self._client_id, config=config,
                compact_batches=a.get("compact") is not False,
            )
            if a.get("evaluation") is not None:
                request.eval.CopyFrom(_eval_request(a["evaluation"]))
                # Unset split and order mean val and sequential in an evaluation.
                if "split" not in a:
                    config.split = env_pb2.SPLIT_UNSPECIFIED
                if "order" not in a:
                    config.order = env_pb2.EPISODE_ORDER_UNSPECIFIED
                request.config.CopyFrom(config)
            pending.append((server, offset, self._send(f"crona/v1/server/{server}/make", request, timeout)))
            offset += size
        error: Exception | None = None
        for server, off, p in pending:
            reply = self._finish(p, server, service_pb2.MakeReply, timeout, "make")
            if reply.WhichOneof("result") == "session":
                self._shards.append(_Shard(server, reply.session, off))
                if reply.session.HasField("eval"):
                    e = reply.session.eval
                    self.eval_plan = {
                        "episode_ids": list(e.episode_ids),
                        "episode_set": e.episode_set,
                        "protocol_version": e.protocol_version,
                    }
            elif error is None:
                error = _error(server, reply.error)
        if error is not None:
            self.close()
            raise error
        d = _spec_dict(self._shards[0].spec)
        d["num_envs"] = n
        for t in d["observations"] + d["state"]:
            t["shape"][0] = n
        self._spec = EnvSpec.from_dict(d)

    def _ready(self) -> None:
        if self._closed:
            raise StateError("the env is closed")
        if self._zenoh is None:
            self._connect()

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
        self._ready()
        if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= int(seed) < 2**64):
            raise ConfigError(f"seed: is {seed!r}, must be an int in 0..2**64 or None")

        def request(s: _Shard) -> Any:
            r = service_pb2.ResetRequest(schema_version=SCHEMA_VERSION, token=s.token, client_id=self._client_id)
            if seed is not None:
                r.seed = int(seed)
            return r

        return self._exchange("reset", request)

    def step(self, actions: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Batch:
        self._ready()
        n, a = self.num_envs, self.num_agents
        acts = self._check_actions(actions, n, a)
        flags = None if hold is None else _check_hold(hold, n)

        def request(s: _Shard) -> Any:
            r = s.step_request
            if r is None:
                tensor = tensor_pb2.Tensor(name="actions", dtype=tensor_pb2.DTYPE_U8, shape=[s.num_envs, a])
                r = s.step_request = service_pb2.StepRequest(
                    schema_version=SCHEMA_VERSION, token=s.token, client_id=self._client_id, actions=tensor
                )
            # Serialized at once by the caller, so the one message serves every step.
            r.actions.data = acts[s.offset : s.offset + s.num_envs].tobytes()
            if flags is None:
                r.ClearField("hold")
            else:
                mine = flags[s.offset : s.offset + s.num_envs]
                r.hold.CopyFrom(tensor_pb2.Tensor(name="hold", dtype=tensor_pb2.DTYPE_U8, shape=[s.num_envs], data=mine.tobytes()))
            return r

        return self._exchange("step", request)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._zenoh is None:
            return
        for s in self._shards:
            try:
                self._request(
                    s.server, f"{s.base}/close",
                    service_pb2.CloseRequest(schema_version=SCHEMA_VERSION, token=s.token, client_id=self._client_id),
                    service_pb2.CloseReply, 5.0, "close",
                )
            except RemoteError:
                pass  # a server that is gone has lost the session anyway
        self._shards = []
        try:
            self._lease.undeclare()
            self._zenoh.close()
        except Exception:
            pass
        self._zenoh = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    def render(self, env: int = 0, pixels_per_m: int | None = None) -> bytes:
        """A PNG bird's-eye view of env ``env`` (scene, unfound targets, agents)."""
        self._ready()
        for s in self._shards:
            if s.offset <= env < s.offset + s.num_envs:
                r = service_pb2.RenderRequest(
                    schema_version=SCHEMA_VERSION, token=s.token, client_id=self._client_id, env=env - s.offset
                )
                if pixels_per_m is not None:
                    r.pixels_per_m = pixels_per_m
                reply = self._request(s.server, f"{s.base}/render", r, service_pb2.RenderReply, float(self._args.get("timeout_s", 30.0)), "render")
                if reply.WhichOneof("result") == "error":
                    raise _error(s.server, reply.error)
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
            raise ActionError(f"actions: dtype {actions.dtype}, expected an integer dtype (values 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT)")
        if actions.shape not in ((n, a), (n * a,)):
            raise ActionError(f"actions: shape {list(actions.shape)}, expected [{n}, {a}] (num_envs, num_agents) or [{n * a}]")
        flat = actions.reshape(-1)
        # One reduction on the common path; the offending index only when there is one.
        if flat.size and (flat.max() >= NUM_ACTIONS or (actions.dtype.kind == "i" and flat.min() < 0)):
            i = int(np.flatnonzero((flat < 0) | (flat >= NUM_ACTIONS))[0])
            raise ActionError(f"actions[{i}] (env {i // a}, agent {i % a}) is {flat[i]}; allowed: 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT")
        return flat.astype(np.uint8, copy=False).reshape(n, a)

    def _exchange(self, what: str, request: Any) -> Batch:
        timeout = float(self._args.get("timeout_s", 30.0))
        pending = [(s, (time.monotonic(), s.queriers[what].get(payload=request(s).SerializeToString())))
                   for s in self._shards]
        out = self._own if self._own is not None else self._empty_batch()
        self.reply_bytes = 0
        for s, p in pending:
            reply = self._finish(p, s.server, service_pb2.StepReply, timeout, what)
            self.reply_bytes += self._reply_len
            if reply.WhichOneof("result") == "error":
                raise _error(s.server, reply.error)
            self._fill(out, s, reply.batch)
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

    def _fill(self, out: Batch, s: _Shard, b: env_pb2.Batch) -> None:
        """Writes shard ``s``'s reply into its rows of ``out``."""
        rows = slice(s.offset, s.offset + s.num_envs)
        kept = s.per_episode
        if kept:
            # Compact: per-episode observations come as rows of the envs that started an
            # episode (after a reset, every env); the shard keeps the other envs' rows.
            _put_all(out["observations"], [t for t in b.observations if t.name not in kept], rows, "observation", s.server)
            _put_all(kept, [t for t in b.observations if t.name in kept], slice(None), "observation", s.server)
            if b.HasField("started"):
                started = np.frombuffer(b.started.data, "<u4").astype(np.intp)
                if started.size and (started[-1] >= s.num_envs or (started[1:] <= started[:-1]).any()):
                    raise RemoteError(f"server {s.server}: started must be ascending envs of the shard's {s.num_envs}")
                _put_all(kept, b.per_episode, started, "per-episode observation", s.server)
            elif len(b.per_episode):
                raise RemoteError(f"server {s.server}: per-episode rows without started envs")
            if out is not self._own:
                for name, arr in kept.items():
                    out["observations"][name][rows] = arr
        else:
            _put_all(out["observations"], b.observations, rows, "observation", s.server)
        _put_all(out["state"], b.state, rows, "state", s.server)
        for key in ("reward", "terminated", "truncated", "collided", "episode_id"):
            _put(out[key][rows], getattr(b, key), s.server)  # type: ignore[literal-required]
        metrics, final_ids = out["metrics"], out["final_episode_id"]
        if self._own is not None:  # rows of envs that did not end read zero, as in a fresh batch
            for m in metrics.values():
                m[rows] = 0
            final_ids[rows] = 0
        if b.HasField("finals"):
            local = np.frombuffer(b.finals.envs.data, np.uint32).astype(np.intp)
            if local.size and (local.max() >= s.num_envs):
                raise RemoteError(f"server {s.server}: finals name env {local.max()}, the shard has {s.num_envs}")
            envs = local + s.offset
            if self._own is None and self._pool is not None:
                self._pool.ended(envs)
            _put_all(out["final_observations"], b.finals.observations, envs, "final observation", s.server)
            _put_all(metrics, b.finals.metrics, envs, "metric", s.server)
            _put(final_ids, b.finals.episode_id, s.server, envs)
        texts = s.texts
        for i in b.instructions:
            if not (0 <= i.env < s.num_envs and 0 <= i.agent < s.num_agents):
                raise RemoteError(f"server {s.server}: an instruction for env {i.env}, agent {i.agent}; the shard has {s.num_envs} x {s.num_agents}")
            row = list(texts[i.env])
            row[i.agent] = i.text
            texts[i.env] = tuple(row)
        out["instruction"][rows] = texts
        if b.HasField("eval"):
            self.eval_progress = {
                "episodes_done": b.eval.episodes_done,
                "episodes_total": b.eval.episodes_total,
                "complete": b.eval.complete,
                "result_id": b.eval.result_id,
                "store_error": b.eval.store_error,
            }


def _put(dest: npt.NDArray[Any], t: tensor_pb2.Tensor, server: str, rows: npt.NDArray[np.intp] | None = None) -> None:
    """Copies wire tensor ``t`` (little-endian, row-major) into ``dest``, or into its rows
    ``rows``; a bool destination takes U8 flags. A tensor of another dtype or size is a
    :class:`RemoteError`."""
    if t.dtype != _WIRE_DTYPES.get(dest.dtype):
        raise RemoteError(f"server {server}: tensor {t.name!r} has dtype {t.dtype}, expected {dest.dtype}")
    if rows is None and _LITTLE_ENDIAN and dest.dtype != np.bool_:
        # The wire bytes are the array's bytes: one copy, no numpy call.
        data = t.data
        if len(data) != dest.nbytes:
            raise RemoteError(f"server {server}: tensor {t.name!r} has {len(data)} bytes, expected {dest.nbytes} ({list(dest.shape)})")
        memoryview(dest).cast("B")[:] = data  # type: ignore[arg-type]  # ndarray is a buffer
        return
    src = np.frombuffer(t.data, _DTYPES[t.dtype])
    shape = dest.shape if rows is None else (len(rows), *dest.shape[1:])
    if src.size != math.prod(shape):
        raise RemoteError(f"server {server}: tensor {t.name!r} has {src.size} values, expected {list(shape)}")
    src = src.reshape(shape)
    if rows is not None:
        dest[rows] = src != 0 if dest.dtype == np.bool_ else src
    elif dest.dtype == np.bool_:
        np.not_equal(src, 0, out=dest)
    else:
        np.copyto(dest, src)


def _put_all(dest: dict[str, npt.NDArray[Any]], tensors: Any, rows: Any, what: str, server: str) -> None:
    """Copies named wire tensors into ``dest[name]`` at ``rows`` (a slice of contiguous rows, or env indices)."""
    for t in tensors:
        arr = dest.get(t.name)
        if arr is None:
            raise RemoteError(f"server {server}: unknown {what} {t.name!r}; the spec has {sorted(dest)}")
        if isinstance(rows, slice):
            _put(arr[rows], t, server)
        else:
            _put(arr, t, server, rows)


def _eval_request(e: dict[str, Any]) -> service_pb2.EvalRequest:
    """The ``EvalRequest`` of the ``evaluation`` option."""
    modes = {"deterministic": service_pb2.POLICY_MODE_DETERMINISTIC, "sampled": service_pb2.POLICY_MODE_SAMPLED}
    mode = e.get("policy_mode", "deterministic")
    if mode not in modes:
        raise ConfigError(f"evaluation.policy_mode: is {mode!r}; allowed: deterministic, sampled")
    r = service_pb2.EvalRequest(
        method=str(e["method"]),
        policy_mode=modes[mode],
        checkpoint=str(e.get("checkpoint") or ""),
        checkpoint_hash=str(e.get("checkpoint_hash") or ""),
        config_json=json.dumps(e["config"]) if e.get("config") is not None else "",
        source=str(e.get("source") or "python"),
    )
    if e.get("training_seed") is not None:
        r.training_seed = int(e["training_seed"])
    return r
