"""The remote backend (crona.remote, pure Python over Zenoh + the generated schema modules)
against `crona serve` processes: it matches the native backend byte for byte, also spread over
two servers; errors are crona errors; it pickles; it renders."""

from __future__ import annotations

import pickle
from collections.abc import Iterator

import numpy as np
import pytest

import crona
import crona.remote
from conftest import free_endpoint, start_server, wait_until_up


@pytest.fixture(scope="module")
def two_servers() -> Iterator[list[str]]:
    endpoints = [free_endpoint(), free_endpoint()]
    procs = [start_server(e, f"py-{i}") for i, e in enumerate(endpoints)]
    try:
        for e in endpoints:
            wait_until_up(e)
        yield endpoints
    finally:
        for p in procs:
            p.kill()
            p.wait()


def same(a: crona.Batch, b: crona.Batch) -> None:
    for group in ("observations", "final_observations", "metrics", "state"):
        assert a[group].keys() == b[group].keys(), group  # type: ignore[literal-required]
        for k in a[group]:  # type: ignore[literal-required]
            x, y = a[group][k], b[group][k]  # type: ignore[literal-required]
            assert x.dtype == y.dtype and x.shape == y.shape, (group, k)
            assert x.tobytes() == y.tobytes(), (group, k)
    for k in ("reward", "terminated", "truncated", "collided", "episode_id", "final_episode_id"):
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k  # type: ignore[literal-required]
    assert a["instruction"] == b["instruction"]


def lockstep(remote: crona.Backend, native: crona.Backend, steps: int) -> int:
    same(remote.reset(3), native.reset(3))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        actions = rng.integers(0, 4, size=(native.num_envs, native.num_agents))
        r, n = remote.step(actions), native.step(actions)
        same(r, n)
        ended += int((n["terminated"] | n["truncated"]).sum())
    return ended


def test_copy_false_over_two_servers_fills_one_set_of_arrays(two_servers: list[str]) -> None:
    """Each shard's reply is written into its rows of the backend's own arrays."""
    opts = dict(seed=2, horizon=25)
    own = crona.make_backend("studio", 5, "crona", backend="remote", connect=two_servers, servers=2, copy=False, **opts)
    native = crona.make_backend("studio", 5, "crona", backend="native", **opts)
    first = own.reset(3)
    same(first, native.reset(3))
    rng = np.random.default_rng(4)
    for _ in range(40):
        actions = rng.integers(0, 4, size=(5, 2))
        got, want = own.step(actions), native.step(actions)
        done = want["terminated"] | want["truncated"]
        for k, v in want["observations"].items():
            assert got["observations"][k] is first["observations"][k]
            assert got["observations"][k].tobytes() == v.tobytes(), k
            assert got["final_observations"][k][done].tobytes() == want["final_observations"][k][done].tobytes(), k
        for k in ("reward", "terminated", "truncated", "collided", "episode_id", "final_episode_id"):
            assert got[k] is first[k] and got[k].tobytes() == want[k].tobytes(), k  # type: ignore[literal-required]
        for k, v in want["metrics"].items():
            assert got["metrics"][k].tobytes() == v.tobytes(), k
        assert got["instruction"] == want["instruction"] and got["instruction"] is first["instruction"]
    own.close()


def test_replies_through_shared_memory_match_native() -> None:
    """A server with a shared-memory pool hands its replies over through it, and they hold the
    same bytes as native batches."""
    if not crona.remote._may_lock(crona.remote._SHARED_MEMORY_NEED):
        pytest.skip("this process may not lock the memory a shared-memory receiver needs (ulimit -l)")
    endpoint = free_endpoint()
    proc = start_server(endpoint, "py-shm", "--shm-mb", "8")
    try:
        wait_until_up(endpoint)
        opts = dict(seed=9, state=True)
        remote = crona.make_backend("studio", 6, "crona", backend="remote", connect=endpoint, shared_memory=True, **opts)
        native = crona.make_backend("studio", 6, "crona", backend="native", **opts)
        assert lockstep(remote, native, 30) >= 0
        shard = remote._shards[0]  # type: ignore[attr-defined]
        request = crona.remote.service_pb2.StepRequest(
            schema_version=1, token=shard.token,
            actions=crona.remote.tensor_pb2.Tensor(name="actions", dtype=crona.remote.tensor_pb2.DTYPE_U8, shape=[6, 2], data=bytes(12)),
        )
        replies = [r for r in shard.queriers["step"].get(payload=request.SerializeToString()) if r.ok is not None]
        assert len(replies) == 1 and replies[0].ok.payload.as_shm() is not None, "the reply came through shared memory"
        remote.close()
    finally:
        proc.kill()
        proc.wait()


def test_shared_memory_option_is_validated() -> None:
    with pytest.raises(crona.ConfigError, match="shared_memory"):
        crona.make_backend("studio", 1, "crona", backend="remote", connect=free_endpoint(), shared_memory="yes")


def test_spread_over_two_servers_matches_native(two_servers: list[str]) -> None:
    opts = dict(seed=5, state=True, horizon=30)
    remote = crona.make_backend("studio", 5, "crona", backend="remote", connect=two_servers, servers=2, **opts)
    native = crona.make_backend("studio", 5, "crona", backend="native", **opts)
    assert remote.spec == native.spec
    assert lockstep(remote, native, 70) >= 5
    remote.close()


def test_remote_errors_are_crona_errors(two_servers: list[str]) -> None:
    with pytest.raises(crona.ConfigError, match="UNKNOWN_SCENE"):
        crona.make_backend("mars", 2, "vla", backend="remote", connect=two_servers[0])
    with pytest.raises(crona.ConfigError, match="UNKNOWN_TEAM"):
        crona.make_backend("studio", 2, "quartet", backend="remote", connect=two_servers[0])
    with pytest.raises(crona.ConfigError, match="unknown option"):
        crona.make_backend("studio", 2, "vla", backend="remote", connect=two_servers[0], colour="red")
    b = crona.make_backend("studio", 2, "vla", backend="remote", connect=two_servers[0])
    with pytest.raises(crona.StateError, match="NOT_RESET"):
        b.step(np.ones((2, 2), np.int64))
    b.reset()
    with pytest.raises(crona.ActionError):
        b.step(np.full((2, 2), 9))
    with pytest.raises(crona.ActionError):
        b.step(np.ones((3, 2), np.int64))
    with pytest.raises(crona.ActionError):
        b.step(np.ones((2, 2), np.float32))
    assert isinstance(b, crona.remote.RemoteBackend)
    png = b.render(1, pixels_per_m=16)
    assert png.startswith(b"\x89PNG")
    b.close()
    with pytest.raises(crona.StateError):
        b.step(np.ones((2, 2), np.int64))
    with pytest.raises(crona.RemoteError, match="found 0 live|cannot reach"):
        crona.make_backend("studio", 2, "vla", backend="remote", connect=free_endpoint())


def test_remote_backend_pickles_and_connects_lazily(two_servers: list[str]) -> None:
    b = crona.make_backend("apartment", 3, "vla", backend="remote", connect=two_servers[1], seed=4)
    copy = pickle.loads(pickle.dumps(b))
    native = crona.make_backend("apartment", 3, "vla", backend="native", seed=4)
    assert lockstep(copy, native, 20) >= 0
    b.close()
    copy.close()
