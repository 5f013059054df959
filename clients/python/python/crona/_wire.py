"""The wire codec of the remote backend: crona's values ↔ the messages of ``schemas/crona/v1``
(the generated modules in :mod:`crona.v1`). Tensors are little-endian and row-major; a wire error
becomes the crona exception of its code. Knows nothing of Zenoh or of shards."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np
import numpy.typing as npt

from crona.backend import Team, missing_extra
from crona.errors import ActionError, ConfigError, ForbiddenError, RemoteError, StateError

try:
    from crona.v1 import env_pb2, error_pb2, service_pb2, tensor_pb2
except ImportError as _e:  # protobuf, the `remote` extra, is not installed
    raise missing_extra("remote", _e) from _e

SCHEMA_VERSION = 1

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
SPLITS = {"train": env_pb2.SPLIT_TRAIN, "val": env_pb2.SPLIT_VAL}
ORDERS = {"random": env_pb2.EPISODE_ORDER_RANDOM, "sequential": env_pb2.EPISODE_ORDER_SEQUENTIAL}
_CONFIG_CODES = {
    error_pb2.INVALID_ARGUMENT,
    error_pb2.UNKNOWN_SCENE,
    error_pb2.UNKNOWN_TEAM,
    error_pb2.UNKNOWN_SENSOR,
    error_pb2.LIMIT_EXCEEDED,
    # make (or a session operation) on a key with a wildcard: a server id like "*" in `servers`.
    error_pb2.AMBIGUOUS_KEY,
}


def error(server: str, e: error_pb2.Error) -> Exception:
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


def team_text(team: Team) -> str:
    """A team as the wire's text (``"depth+pose,audio+pose"``, or a preset name)."""
    if isinstance(team, str):
        return team
    agents = []
    for a in team:
        agents.append(a if isinstance(a, str) else "+".join(str(s) for s in a))
    return ",".join(agents)


def check_hold(hold: npt.ArrayLike, n: int) -> npt.NDArray[np.uint8]:
    """A hold mask as wire bytes: a bool array shaped ``[num_envs]``."""
    flags = np.asarray(hold)
    if flags.dtype != np.bool_ or flags.shape != (n,):
        raise ActionError(f"hold: expected a numpy bool array shaped [{n}] (True: the env does not move this step)")
    return flags.astype(np.uint8)


def spec_dict(s: env_pb2.EnvSpec) -> dict[str, Any]:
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


def eval_request(e: dict[str, Any]) -> service_pb2.EvalRequest:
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


def put(dest: npt.NDArray[Any], t: tensor_pb2.Tensor, server: str, rows: npt.NDArray[np.intp] | None = None) -> None:
    """Copies wire tensor ``t`` (little-endian, row-major) into ``dest``, or into its rows
    ``rows``; a bool destination takes U8 flags. A tensor of another dtype or size is a
    :class:`RemoteError`."""
    if t.dtype != _WIRE_DTYPES.get(dest.dtype):
        raise RemoteError(f"server {server}: tensor {t.name!r} has dtype {t.dtype}, expected {dest.dtype}")
    if rows is None and _LITTLE_ENDIAN and dest.dtype != np.bool_:
        # The wire bytes are the array's bytes: one copy, no numpy call.
        data = t.data
        if len(data) != dest.nbytes:
            raise RemoteError(
                f"server {server}: tensor {t.name!r} has {len(data)} bytes, expected {dest.nbytes} ({list(dest.shape)})"
            )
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


def put_all(dest: dict[str, npt.NDArray[Any]], tensors: Any, rows: Any, what: str, server: str) -> None:
    """Copies named wire tensors into ``dest[name]`` at ``rows`` (a slice of contiguous rows, or env indices)."""
    for t in tensors:
        arr = dest.get(t.name)
        if arr is None:
            raise RemoteError(f"server {server}: unknown {what} {t.name!r}; the spec has {sorted(dest)}")
        if isinstance(rows, slice):
            put(arr[rows], t, server)
        else:
            put(arr, t, server, rows)
