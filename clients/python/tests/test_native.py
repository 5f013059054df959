"""The backend interface on its own: spec, batch dict layout, validation, errors, pickling."""

from __future__ import annotations

import pickle
import threading

import numpy as np
import pytest

import crona
from crona.backend import Backend

KEYS = {
    "observations",
    "final_observations",
    "reward",
    "terminated",
    "truncated",
    "collided",
    "metrics",
    "episode_id",
    "final_episode_id",
    "instruction",
    "state",
}


def test_spec_describes_every_tensor(backend: str) -> None:
    b = crona.make_backend("ranch", 3, "crona", backend=backend, seed=1)
    assert isinstance(b, Backend)
    spec = b.spec
    assert (spec.scene, spec.num_envs, spec.num_agents, spec.num_actions) == ("ranch", 3, 2, 4)
    assert spec.agent_sensors == (("pose", "audio", "instruction"), ("pose", "depth", "instruction"))
    names = [t.name for t in spec.observations]
    assert names == ["pose", "depth", "audio", "instruction"]
    assert spec.observation("depth").shape == (3, 1, 16, 16)
    assert spec.observation("depth").agents == (1,)
    assert spec.observation("audio").shape == (3, 1, 2, 65, 26)
    assert spec.observation("pose").shape == (3, 2, 4)
    assert spec.observation("instruction").dtype == np.float32
    assert spec.metrics == tuple(crona.METRIC_NAMES)
    assert spec.horizon > 0 and spec.episodes > 0
    assert spec.state == ()


def test_batch_layout_and_fresh_arrays(backend: str) -> None:
    b = crona.make_backend("studio", 4, "vla", backend=backend, seed=3, state=True)
    spec = b.spec
    first = b.reset()
    assert set(first) == KEYS
    for t in spec.observations:
        for group in ("observations", "final_observations"):
            x = first[group][t.name]  # type: ignore[literal-required]
            assert x.shape == t.shape and x.dtype == t.dtype and x.flags.c_contiguous
    assert set(first["state"]) == {t.name for t in spec.state}
    assert first["reward"].dtype == np.float32 and first["reward"].shape == (4,)
    for k in ("terminated", "truncated"):
        assert first[k].dtype == np.bool_ and first[k].shape == (4,)  # type: ignore[literal-required]
    assert first["collided"].dtype == np.bool_ and first["collided"].shape == (4, 2)
    assert first["episode_id"].dtype == np.uint32
    assert set(first["metrics"]) == set(crona.METRIC_NAMES)
    assert all(v.dtype == np.float32 and v.shape == (4,) for v in first["metrics"].values())
    assert len(first["instruction"]) == 4 and all(len(r) == 2 and r[0] for r in first["instruction"])
    saved = {k: v.copy() for k, v in first["observations"].items()}
    second = b.step(np.ones((4, 2), dtype=np.int64))
    # The first batch's arrays were not overwritten by the step, and no array is shared.
    for k, v in saved.items():
        np.testing.assert_array_equal(first["observations"][k], v)
        assert not np.shares_memory(first["observations"][k], second["observations"][k])
    assert not np.shares_memory(first["reward"], second["reward"])


def test_same_step_reset_keeps_final_observation(backend: str) -> None:
    b = crona.make_backend("studio", 2, "vla", backend=backend, seed=5, horizon=3)
    start = b.reset()
    ids = start["episode_id"].copy()
    for _ in range(3):
        batch = b.step(np.full((2, 2), crona.TURN_LEFT))
    assert batch["truncated"].all() and not batch["terminated"].any()
    np.testing.assert_array_equal(batch["final_episode_id"], ids)
    # Turning three times: the final pose is the start position at t = 3; the new episode starts at t = 0.
    np.testing.assert_array_equal(batch["final_observations"]["pose"][..., 3], 3.0)
    np.testing.assert_array_equal(batch["observations"]["pose"][..., 3], 0.0)
    np.testing.assert_array_equal(batch["final_observations"]["pose"][..., :2], start["observations"]["pose"][..., :2])
    assert (batch["metrics"]["timeout"] == 1.0).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(scene="nowhere"), "nowhere"),
        (dict(num_envs=0), "num_envs"),
        (dict(team="wizards"), "team"),
        (dict(team=[["depth", "smell"]]), "smell"),
        (dict(split="test"), "split"),
        (dict(horizon=0), "horizon"),
        (dict(order="backwards"), "order"),
        (dict(depth_resolution=0), "resolution"),
        (dict(seed=-1), "seed"),
        (dict(threads=0), "threads"),
        (dict(ir_cache_mb=-1), "ir_cache_mb"),
        (dict(ir_cache_mb=1 << 21), "ir_cache_mb"),
    ],
)
def test_construction_is_validated(backend: str, kwargs: dict, match: str) -> None:
    args = dict(scene="studio", num_envs=2, team="vla", seed=0)
    args.update(kwargs)
    with pytest.raises(crona.ConfigError, match=match):
        crona.make_backend(args.pop("scene"), args.pop("num_envs"), args.pop("team"), backend=backend, **args)


def test_teams_as_lists(backend: str) -> None:
    b = crona.make_backend("studio", 1, [["depth", "pose"], "audio+pose"], backend=backend)
    assert b.spec.agent_sensors == (("pose", "depth"), ("pose", "audio"))


@pytest.mark.parametrize(
    "actions, match",
    [
        (np.zeros((3, 2), dtype=np.int64), "shape"),
        (np.zeros(5, dtype=np.int64), "shape"),
        (np.zeros((2, 2), dtype=np.float32), "dtype"),
        (np.array([[0, 4], [0, 0]]), r"actions\[1\] \(env 0, agent 1\) is 4"),
        (np.array([[0, 0], [-1, 0]]), "is -1"),
        ([[0, 0], [0, "x"]], "dtype"),
    ],
)
def test_actions_are_validated(backend: str, actions: object, match: str) -> None:
    b = crona.make_backend("studio", 2, "vla", backend=backend)
    b.reset(0)
    with pytest.raises(crona.ActionError, match=match):
        b.step(actions)  # type: ignore[arg-type]
    # A flat array and any integer dtype are fine, and nothing was stepped by the bad call.
    b.step(np.zeros(4, dtype=np.uint8))
    b.step(np.zeros((2, 2), dtype=np.int32))


def test_errors_form_one_hierarchy(backend: str) -> None:
    for e in (
        crona.ConfigError,
        crona.ActionError,
        crona.StateError,
        crona.SimulationError,
        crona.RemoteError,
        crona.BackendUnavailableError,
    ):
        assert issubclass(e, crona.CronaError) and not issubclass(e, RuntimeError)
    b = crona.make_backend("studio", 1, "vla", backend=backend)
    with pytest.raises(crona.StateError, match="reset"):
        b.step(np.zeros((1, 2), dtype=np.int64))
    b.close()
    b.close()
    with pytest.raises(crona.CronaError):
        crona.make_backend("studio", 1, "vla", backend="carrier-pigeon")


def test_native_env_closed_raises_state_error() -> None:
    env = crona._native.NativeVecEnv("studio", 1, "vla")
    env.close()
    with pytest.raises(crona.StateError, match="closed"):
        env.reset()


def test_pickle_rebuilds_lazily(backend: str) -> None:
    b = crona.make_backend("studio", 2, "vla", backend=backend, seed=11)
    want = b.reset()["observations"]["depth"]
    copy = pickle.loads(pickle.dumps(b))
    got = copy.reset()["observations"]["depth"]
    np.testing.assert_array_equal(got, want)


def test_steps_release_the_gil() -> None:
    """Two threads stepping two envs: both make progress, and results equal sequential ones."""
    envs = [crona.make_backend("studio", 8, "vla", seed=s) for s in (1, 2)]
    seq = [crona.make_backend("studio", 8, "vla", seed=s) for s in (1, 2)]
    out: dict[int, float] = {}

    def run(i: int, e: Backend) -> None:
        e.reset()
        total = 0.0
        for k in range(300):
            total += float(e.step(np.full((8, 2), k % 4))["reward"].sum())
        out[i] = total

    threads = [threading.Thread(target=run, args=(i, e)) for i, e in enumerate(envs)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, e in enumerate(seq):
        e.reset()
        total = 0.0
        for k in range(300):
            total += float(e.step(np.full((8, 2), k % 4))["reward"].sum())
        assert out[i] == total


def test_one_env_from_two_threads_is_a_state_error_not_a_crash() -> None:
    e = crona._native.NativeVecEnv("studio", 256, "vla")
    e.reset()
    errors: list[BaseException] = []

    def run() -> None:
        try:
            for _ in range(200):
                e.step(np.zeros((256, 2), dtype=np.int64))
        except BaseException as ex:  # noqa: BLE001
            errors.append(ex)

    threads = [threading.Thread(target=run) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(isinstance(x, crona.StateError) for x in errors)


def test_python_runs_while_a_step_is_in_rust() -> None:
    """While one thread is inside step (GIL released), another thread keeps running Python: it sees
    the stepping thread's `inside` flag set in most of its samples (with the GIL held: never)."""
    e = crona.make_backend("ranch", 4096, "vla", seed=0)
    e.reset()
    actions = np.ones((4096, 2), dtype=np.int64)
    inside = False
    done = False

    def run() -> None:
        nonlocal inside, done
        for _ in range(30):
            inside = True
            e.step(actions)
            inside = False
        done = True

    t = threading.Thread(target=run)
    seen = total = 0
    t.start()
    while not done:
        total += 1
        seen += inside
    t.join()
    assert total > 0 and seen / total > 0.3, (seen, total)


def _assert_same_batch(want: dict, got: dict, step: int) -> None:
    """``got`` (a copy=False batch) holds what ``want`` (a fresh batch) holds: every key, dtype
    and shape; final observations where done."""
    assert set(got) == KEYS
    done = want["terminated"] | want["truncated"]
    for k, v in want["observations"].items():
        g = got["observations"][k]
        assert g.dtype == v.dtype and g.shape == v.shape, (step, k)
        np.testing.assert_array_equal(g, v, err_msg=f"step {step}: {k}")
        np.testing.assert_array_equal(got["final_observations"][k][done], want["final_observations"][k][done])
    for k, v in want["state"].items():
        np.testing.assert_array_equal(got["state"][k], v, err_msg=f"step {step}: state {k}")
    for k in ("reward", "terminated", "truncated", "collided", "episode_id", "final_episode_id"):
        assert got[k].dtype == want[k].dtype and got[k].shape == want[k].shape, (step, k)
        np.testing.assert_array_equal(got[k], want[k], err_msg=f"step {step}: {k}")
    for k, v in want["metrics"].items():
        np.testing.assert_array_equal(got["metrics"][k], v, err_msg=f"step {step}: {k}")
    assert got["instruction"] == want["instruction"], step


def test_copy_false_rewrites_its_own_arrays_with_the_same_values(backend: str) -> None:
    """copy=False gives, batch for batch, what fresh native batches give, in arrays the env keeps."""
    kwargs = dict(seed=5, state=True)
    fresh = crona.make_backend("studio", 5, "crona", **kwargs)
    own = crona.make_backend("studio", 5, "crona", backend=backend, copy=False, **kwargs)
    rng = np.random.default_rng(1)
    first = own.reset()
    _assert_same_batch(fresh.reset(), first, 0)
    ended = 0
    for step in range(1, 60):
        actions = rng.integers(0, 4, size=(5, 2))
        want = fresh.step(actions)
        got = own.step(actions)
        _assert_same_batch(want, got, step)
        ended += int((want["terminated"] | want["truncated"]).sum())
        # Fresh dicts, the same arrays, rewritten in place.
        assert got is not first and got["observations"] is not first["observations"]
        for k, v in got["observations"].items():
            assert v is first["observations"][k]
        assert got["reward"] is first["reward"] and got["metrics"]["succ"] is first["metrics"]["succ"]
        assert got["instruction"] is first["instruction"]
    assert ended > 5, "random agents end episodes"
    assert type(bool(got["terminated"][0])) is bool
    own.close()


def test_copy_false_survives_pickling_and_is_accepted_everywhere(backend: str) -> None:
    b = crona.make_backend("studio", 2, "vla", backend=backend, seed=11, copy=False)
    want = b.reset()["observations"]["depth"].copy()
    clone = pickle.loads(pickle.dumps(b))
    np.testing.assert_array_equal(clone.reset()["observations"]["depth"], want)
    clone.close()
    b.close()


def test_hold_masks_are_validated(backend: str) -> None:
    b = crona.make_backend("studio", 2, "vla", backend=backend, seed=1)
    b.reset()
    acts = np.ones((2, 2), dtype=np.int64)
    for bad in (np.array([True]), np.array([1, 0]), [[True, False]]):
        with pytest.raises(crona.ActionError, match="hold"):
            b.step(acts, hold=bad)
    held = b.step(acts, hold=np.array([True, False]))
    assert held["reward"][0] == 0 and not held["terminated"][0]
    b.close()


def test_ir_cache_size_changes_speed_not_what_is_heard() -> None:
    """The IR cache's memory changes speed only: a 2 MB cache hears what the default one does."""
    envs = [crona.make_backend("studio", 2, "crona", seed=3, ir_cache_mb=mb) for mb in (2, None)]
    first = [e.reset() for e in envs]
    assert first[0]["observations"]["audio"].tobytes() == first[1]["observations"]["audio"].tobytes()
    rng = np.random.default_rng(0)
    for _ in range(6):
        actions = rng.integers(0, 4, size=(2, 2))
        out = [e.step(actions) for e in envs]
        assert out[0]["observations"]["audio"].tobytes() == out[1]["observations"]["audio"].tobytes()
    for e in envs:
        e.close()
