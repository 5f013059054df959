"""crona.eval: evaluations play every fixed episode once, refuse what the protocol forbids, and are
recorded in the store (native: here; remote: by the server)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest
from conftest import SERVER_STORE

import crona
from crona._native import NativeVecEnv, eval_plan
from crona.errors import ConfigError, ForbiddenError
from crona.eval import evaluate, random_policy


def stored_evaluations(path: Path) -> list[tuple[str, str, int]]:
    """(method, scene, episode rows) of every evaluation in a store."""
    with sqlite3.connect(path) as db:
        tables = {r[0] for r in db.execute("select name from sqlite_master where type='table'")}
        assert {"methods", "runs", "evaluations"} <= tables, tables
        return [
            tuple(r)
            for r in db.execute(
                "select m.name, e.scene, (select count(*) from episodes p where p.evaluation = e.id) "
                "from evaluations e join runs r on e.run = r.id join methods m on r.method = m.id order by e.id"
            )
        ]


def test_native_evaluation_plays_every_val_episode_and_stores_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "results.sqlite"
    plan = eval_plan("studio")
    first = evaluate(random_policy(3), ["studio"], "vla", method="random", num_envs=8, store=str(store), progress=False)
    r = first["studio"]
    assert [e["episode_id"] for e in r["per_episode"]] == plan["episode_ids"]
    assert r["episodes"] == len(plan["episode_ids"]) and r["evaluation_id"] > 0
    assert 0.0 <= r["means"]["succ"] <= 1.0
    assert r["replaced"] is None
    assert "replaced" not in capsys.readouterr().err
    # The same policy again gives the same numbers, and replaces the same run's evaluation, saying so.
    again = evaluate(random_policy(3), "studio", "vla", method="random", num_envs=8, store=str(store), progress=False)
    assert again["studio"]["means"] == r["means"]
    assert stored_evaluations(store) == [("random", "studio", len(plan["episode_ids"]))]
    replaced = again["studio"]["replaced"]
    assert replaced is not None and replaced["id"] == r["evaluation_id"]
    assert replaced["episodes"] == r["episodes"] and replaced["succ"] == pytest.approx(r["means"]["succ"])
    err = capsys.readouterr().err
    assert f"replaced evaluation {r['evaluation_id']}" in err and "team vla" in err and replaced["created"] in err
    # Another team is another evaluation beside it, not a replacement.
    other = evaluate(random_policy(3), "studio", "crona", method="random", num_envs=8, store=str(store), progress=False)
    assert other["studio"]["replaced"] is None
    assert len(stored_evaluations(store)) == 2


def test_evaluation_envs_refuse_what_the_protocol_forbids() -> None:
    with pytest.raises(ForbiddenError, match="state group"):
        NativeVecEnv("studio", 2, "vla", split="val", order="sequential", state=True, evaluation=True)
    with pytest.raises(ForbiddenError, match="val split"):
        NativeVecEnv("studio", 2, "vla", evaluation=True)
    env = NativeVecEnv("studio", 2, "vla", split="val", order="sequential", evaluation=True)
    with pytest.raises(crona.StateError):
        env.step(np.zeros((2, 2), dtype=np.uint8))
    with pytest.raises(ForbiddenError, match="reseeded"):
        env.reset(seed=1)
    env.reset()
    with pytest.raises(ForbiddenError, match="reset once"):
        env.reset()
    assert env.eval_progress == (0, len(eval_plan("studio")["episode_ids"]))
    assert env.eval_record() is None
    with pytest.raises(ConfigError, match="fixed by the evaluation protocol"):
        evaluate(random_policy(), "studio", "vla", method="x", seed=3)
    with pytest.raises(ConfigError, match="allowed"):
        evaluate(random_policy(), "mars", "vla", method="x")


def test_remote_evaluation_is_recorded_by_the_server(backend: str) -> None:
    if backend != "remote":
        pytest.skip("needs the remote backend")
    native = evaluate(
        random_policy(5),
        "studio",
        "vla",
        method="walker-native",
        num_envs=4,
        store=str(SERVER_STORE.with_name("native.sqlite")),
        progress=False,
    )
    remote = evaluate(
        random_policy(5),
        "studio",
        "vla",
        method="walker-remote",
        backend="remote",
        num_envs=4,
        training_seed=2,
        progress=False,
    )
    assert remote["studio"]["per_episode"] == native["studio"]["per_episode"]
    assert remote["studio"]["evaluation_id"] > 0
    assert ("walker-remote", "studio", native["studio"]["episodes"]) in stored_evaluations(SERVER_STORE)
