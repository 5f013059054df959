"""The remote backend (crona.remote, pure Python over Zenoh + the generated schema modules)
against `crona serve` processes: it matches the native backend byte for byte, also spread over
two servers; errors are crona errors; it pickles; it renders."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import free_endpoint, start_server, wait_until_up

import crona
import crona._connection
import crona._wire
import crona.remote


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


def test_fresh_batches_reuse_only_the_memory_no_one_holds(two_servers: list[str]) -> None:
    """With ``copy=True`` a batch the caller keeps is never written again, while the memory of
    batches it dropped serves the next ones (their finals zero again, as in a new batch)."""
    opts = dict(seed=7, horizon=12)
    remote = crona.make_backend("studio", 6, "crona", backend="remote", connect=two_servers, servers=2, **opts)
    native = crona.make_backend("studio", 6, "crona", backend="native", **opts)
    kept = [(remote.reset(1), native.reset(1))]
    rng = np.random.default_rng(3)
    for i in range(60):
        actions = rng.integers(0, 4, size=(6, 2))
        got, want = remote.step(actions), native.step(actions)
        same(got, want)
        if i % 10 == 0:
            kept.append((got, want))
    for got, want in kept:
        same(got, want)
    pool = remote._pool  # type: ignore[attr-defined]
    assert pool is not None and pool.allocated <= len(kept) + pool.keep, f"{pool.allocated} blocks for 61 batches"
    remote.close()


def test_replies_through_shared_memory_match_native() -> None:
    """A server with a shared-memory pool hands its replies over through it, and they hold the
    same bytes as native batches."""
    if not crona._connection.may_lock(crona._connection.SHARED_MEMORY_NEED):
        pytest.skip("this process may not lock the memory a shared-memory receiver needs (ulimit -l)")
    endpoint = free_endpoint()
    proc = start_server(endpoint, "py-shm", "--shm-mb", "8")
    try:
        wait_until_up(endpoint)
        opts = dict(seed=9, state=True)
        remote = crona.make_backend(
            "studio", 6, "crona", backend="remote", connect=endpoint, shared_memory=True, **opts
        )
        native = crona.make_backend("studio", 6, "crona", backend="native", **opts)
        assert lockstep(remote, native, 30) >= 0
        shard = remote._shards[0]  # type: ignore[attr-defined]
        request = crona.remote.service_pb2.StepRequest(
            schema_version=1,
            token=shard.token,
            client_id=remote._conn.client_id,  # type: ignore[attr-defined]
            actions=crona.remote.tensor_pb2.Tensor(
                name="actions", dtype=crona.remote.tensor_pb2.DTYPE_U8, shape=[6, 2], data=bytes(12)
            ),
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


@pytest.mark.parametrize("copy", [True, False])
def test_compact_batches_refresh_every_started_envs_instruction(two_servers: list[str], copy: bool) -> None:
    """Compact batches (the default) send the instruction embedding only for envs that started an
    episode: with episodes of at most 3 steps, every env restarts again and again, on steps of its
    own, and each batch must still equal the native one (a row left stale fails)."""
    opts = dict(seed=6, horizon=3)
    remote = crona.make_backend(
        "apartment", 7, "vla", backend="remote", connect=two_servers, servers=2, copy=copy, **opts
    )
    native = crona.make_backend("apartment", 7, "vla", backend="native", **opts)
    assert all(s.spec.per_episode == ["instruction"] for s in remote._shards)  # type: ignore[attr-defined]
    same(remote.reset(3), native.reset(3))
    full = remote.reply_bytes
    rng = np.random.default_rng(1)
    ended, smaller, changed = 0, 0, 0
    for _ in range(40):
        actions = rng.integers(0, 4, size=(7, 2))
        n, r = native.step(actions), remote.step(actions)
        done = n["terminated"] | n["truncated"]
        if copy:
            same(r, n)
        else:  # the backend's own arrays: final rows of envs that did not end keep earlier ones
            for k, v in n["observations"].items():
                assert r["observations"][k].tobytes() == v.tobytes(), k
                assert r["final_observations"][k][done].tobytes() == n["final_observations"][k][done].tobytes(), k
            assert r["episode_id"].tobytes() == n["episode_id"].tobytes()
            assert r["instruction"] == n["instruction"]
        ended += int(done.sum())
        changed += int(done.any())
        smaller += remote.reply_bytes < full
    assert ended >= 7 * 10 and changed > 0
    assert smaller > 0, "steps where not every env restarted sent fewer bytes than the reset"
    remote.close()


def test_full_batches_on_request_and_for_clients_that_do_not_ask(two_servers: list[str]) -> None:
    """``compact=False`` (and any client that leaves MakeRequest.compact_batches unset) gets every
    observation in full in every reply: the same batches, more bytes."""
    opts = dict(seed=2, horizon=4)
    steps = [np.random.default_rng(3).integers(0, 4, size=(6, 2)) for _ in range(12)]
    sizes = {}
    for compact in (False, True):
        remote = crona.make_backend(
            "studio", 6, "crona", backend="remote", connect=two_servers[0], compact=compact, **opts
        )
        native = crona.make_backend("studio", 6, "crona", backend="native", **opts)
        same(remote.reset(3), native.reset(3))
        sizes[compact] = []
        for a in steps:
            same(remote.step(a), native.step(a))
            sizes[compact].append(remote.reply_bytes)
        if not compact:
            # Raw: a step reply of a session made without compact_batches carries the instruction.
            shard = remote._shards[0]  # type: ignore[attr-defined]
            request = crona.remote.service_pb2.StepRequest(
                schema_version=1,
                token=shard.token,
                client_id=remote._conn.client_id,  # type: ignore[attr-defined]
                actions=crona.remote.tensor_pb2.Tensor(
                    name="actions", dtype=crona.remote.tensor_pb2.DTYPE_U8, shape=[6, 2], data=bytes(12)
                ),
            )
            (reply,) = [r for r in shard.queriers["step"].get(payload=request.SerializeToString()) if r.ok is not None]
            batch = crona.remote.service_pb2.StepReply.FromString(reply.ok.payload.to_bytes()).batch
            assert [t.name for t in batch.observations] == [t.name for t in remote.spec.observations]
            assert not batch.HasField("started") and not batch.per_episode
        remote.close()
    assert sum(sizes[True]) < sum(sizes[False])
    with pytest.raises(crona.ConfigError, match="compact"):
        crona.make_backend("studio", 1, "crona", backend="remote", connect=two_servers[0], compact="yes")


def _infos(z: object) -> dict[str, object]:
    """Every server's info from one query on ``crona/v1/server/*/info`` with Zenoh's default
    consolidation, by the key each reply came on."""
    request = crona.remote.service_pb2.InfoRequest(schema_version=1).SerializeToString()
    out = {}
    for r in z.get("crona/v1/server/*/info", payload=request, timeout=10.0):  # type: ignore[attr-defined]
        assert r.ok is not None
        out[str(r.ok.key_expr)] = crona.remote.service_pb2.InfoReply.FromString(r.ok.payload.to_bytes()).info
    return out


def test_wildcards_reach_every_server_but_make_nothing(two_servers: list[str]) -> None:
    """Info on a wildcard gets one reply per server (each on its own key, so the default
    consolidation keeps both); a make on a wildcard is AMBIGUOUS_KEY, a ConfigError, and makes
    no session anywhere."""
    import json

    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("connect/endpoints", json.dumps(two_servers))
    config.insert_json5("scouting/multicast/enabled", "false")
    z = zenoh.open(config)
    try:
        before = _infos(z)
        assert sorted(before) == ["crona/v1/server/py-0/info", "crona/v1/server/py-1/info"]
        with pytest.raises(crona.ConfigError, match="AMBIGUOUS_KEY") as e:
            crona.make_backend("studio", 2, "vla", backend="remote", connect=two_servers, servers=["*"])
        assert "names one server" in str(e.value)
        after = _infos(z)
        for key, info in after.items():
            assert (info.sessions, info.envs) == (before[key].sessions, before[key].envs), key  # type: ignore[attr-defined]
    finally:
        z.close()


def test_a_stolen_token_is_not_enough(two_servers: list[str]) -> None:
    """Every session request carries the client id of the lease that made the session: another
    client's request with the token and its own id is NOT_OWNER (a ForbiddenError); the token
    with the owner's id is a bearer capability, from any connection."""
    owner = crona.make_backend("studio", 2, "vla", backend="remote", connect=two_servers[0])
    thief = crona.make_backend("studio", 1, "vla", backend="remote", connect=two_servers[0])
    owner.reset()
    s = owner._shards[0]  # type: ignore[attr-defined]
    actions = crona.remote.tensor_pb2.Tensor(
        name="actions", dtype=crona.remote.tensor_pb2.DTYPE_U8, shape=[2, 2], data=bytes([1] * 4)
    )

    def step_as(client_id: str) -> object:
        request = crona.remote.service_pb2.StepRequest(
            schema_version=1, token=s.token, client_id=client_id, actions=actions
        )
        return thief._conn.request(
            s.server, f"{s.base}/step", request, crona.remote.service_pb2.StepReply, 10.0, "step"
        )  # type: ignore[attr-defined]

    for client_id in (thief._conn.client_id, ""):  # type: ignore[attr-defined]
        reply = step_as(client_id)
        assert reply.WhichOneof("result") == "error"  # type: ignore[attr-defined]
        error = crona._wire.error(s.server, reply.error)  # type: ignore[attr-defined]
        assert isinstance(error, crona.ForbiddenError) and "NOT_OWNER" in str(error), error
        assert owner._conn.client_id not in str(error)  # type: ignore[attr-defined]
    assert step_as(owner._conn.client_id).WhichOneof("result") == "batch"  # type: ignore[attr-defined]
    owner.step(np.ones((2, 2), np.int64))  # the owner's own requests carry its id
    png = owner.render(0, pixels_per_m=16)
    assert png.startswith(b"\x89PNG")
    owner.close()
    thief.close()


def test_the_remote_backend_needs_no_compiled_extension(two_servers: list[str]) -> None:
    """crona.remote is pure Python over the schema: in an interpreter where crona._native cannot be
    imported, it imports, steps a server's envs, and every committed golden rollout gives its digest;
    the native backend says what is missing."""
    root = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
    code = """
import sys
sys.modules["crona._native"] = None  # as if the extension were missing: importing it raises ImportError
import numpy as np
import crona, crona.remote
from crona import conformance
endpoint, golden = sys.argv[1], sys.argv[2]
b = crona.remote.RemoteBackend("studio", 3, "crona", seed=1, horizon=20, connect=endpoint)
b.reset()
for _ in range(25):
    batch = b.step(np.ones((3, 2), np.int64))
assert batch["observations"]["depth"].shape == (3, 1, 16, 16), batch["observations"]["depth"].shape
b.close()
try:
    crona.make_backend("studio", 1, "vla")
except crona.BackendUnavailableError as e:
    assert "crona._native" in str(e), e
else:
    raise SystemExit("the native backend without its extension")
assert conformance.main(["--golden", golden, "--backend", "remote", "--connect", endpoint]) == 0
assert sys.modules["crona._native"] is None
print("ok")
"""
    out = subprocess.run(
        [sys.executable, "-c", code, two_servers[0], str(root / "schemas" / "conformance" / "golden.json")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stdout + out.stderr
