#!/usr/bin/env python3
"""A leaderboard submission is a program that acts: this one plays uniformly random actions.

    crona eval --remote-policy "python clients/python/examples/submit_random.py" --method random --scenes studio

`crona eval` starts an evaluation server and runs this with $CRONA_CONNECT set; the server records
every episode. $CRONA_EVAL_SCENES, $CRONA_EVAL_METHOD and $CRONA_EVAL_TEAM (default vla) choose
what is evaluated.
"""

from __future__ import annotations

import os

from crona.eval import evaluate, random_policy

if __name__ == "__main__":
    results = evaluate(
        random_policy(int(os.environ.get("CRONA_EVAL_SEED", "0"))),
        os.environ.get("CRONA_EVAL_SCENES", "studio"),
        os.environ.get("CRONA_EVAL_TEAM", "vla"),
        method=os.environ.get("CRONA_EVAL_METHOD", "random"),
        backend="remote",
        num_envs=16,
        policy_mode="sampled",  # random actions are draws, not an argmax
    )
    for scene, r in results.items():
        print(f"{scene}: {r['episodes']} episodes, succ {100 * r['means']['succ']:.1f} %")
