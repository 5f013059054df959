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
