#!/usr/bin/env python3
"""A leaderboard submission is a program that acts: this one plays uniformly random actions.

    crona eval --remote-policy "python clients/python/examples/submit_random.py" --method random --scenes studio

`crona eval` starts an evaluation server and runs this with $CRONA_CONNECT set; the server records
every episode. The variables `crona eval --help` lists choose what is evaluated:
$CRONA_EVAL_SCENES, $CRONA_EVAL_METHOD, $CRONA_EVAL_TEAM (default vla), $CRONA_EVAL_SEED (the
training seed recorded, and this policy's random seed; `crona eval --seeds 0,1` runs it once per
seed), $CRONA_EVAL_MODE (default sampled: random actions are draws, not an argmax) and
$CRONA_EVAL_ENVS (default 16).
"""

from __future__ import annotations

import os

from crona.eval import evaluate, random_policy

if __name__ == "__main__":
    seed = os.environ.get("CRONA_EVAL_SEED")
    results = evaluate(
        random_policy(int(seed or "0")),
        os.environ.get("CRONA_EVAL_SCENES", "studio"),
        os.environ.get("CRONA_EVAL_TEAM", "vla"),
        method=os.environ.get("CRONA_EVAL_METHOD", "random"),
        backend="remote",
        num_envs=int(os.environ.get("CRONA_EVAL_ENVS", "16")),
        policy_mode=os.environ.get("CRONA_EVAL_MODE", "sampled"),
        training_seed=None if seed is None else int(seed),
    )
    for scene, r in results.items():
        print(f"{scene}: {r['episodes']} episodes, succ {100 * r['means']['succ']:.1f} %")
