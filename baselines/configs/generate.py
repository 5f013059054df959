#!/usr/bin/env python3
"""Writes one crona-train config per cell of the paper's tables (main results, ablations a-c).

Every value not written here is crona-train's default, which is the paper's (see
baselines/crona-train/README.md). Re-run after changing the grid: python3 generate.py
"""

from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENES = ["studio", "corridor", "apartment", "ranch", "maze"]
# The Single-Agent is "a large monolithic model [that] takes all available modalities as
# input" (tex 333): one AVLA agent with every width doubled, so that each of its parts is at
# least as large as the same part of a two-agent AVLA team together (tests/paper.rs checks).
SINGLE_MODEL = {
    "d_model": 512,
    "embed_size": 200,
    "transformer_ff": 4096,
    "resnet_channels": [32, 64, 128, 256],
    "depth_out": 128,
    "audio_channels": [64, 128, 128],
    "audio_hidden": 256,
    "instruction_out": 48,
    "pose_out": 32,
    "action_out": 32,
}
METHODS = {"single": "single", "vla-collab": "vla", "ala-collab": "ala", "avla-collab": "avla", "crona": "crona"}


def write(path, name, scene, team, model=None, env=None, comment=""):
    lines = [
        f"# {comment}" if comment else None,
        f'name = "{name}"',
        "",
        "[env]",
        f'scene = "{scene}"',
        f'team = "{team}"',
    ]
    for k, v in (env or {}).items():
        lines.append(f"{k} = {v}")
    if model:
        lines += ["", "[model]"]
        for k, v in model.items():
            lines.append(f"{k} = {str(v).lower() if isinstance(v, bool) else v}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(line for line in lines if line is not None) + "\n")


for scene in SCENES:
    for method, team in METHODS.items():
        single = method == "single"
        write(
            HERE / "main" / f"{scene}-{method}.toml",
            f"{method}",
            scene,
            team,
            model=SINGLE_MODEL if single else None,
            comment=f"Table 'scene results': {method} on {scene} (paper defaults"
            + ("; the monolithic model: every width of one agent doubled)." if single else ")."),
        )

for size in [60, 100, 140, 180]:
    for method in ["avla-collab", "crona"]:
        write(
            HERE / "ablation-embedding" / f"ranch-{method}-e{size}.toml",
            f"{method}-e{size}",
            "ranch",
            METHODS[method],
            model={"embed_size": size},
            comment=f"Ablation (a): embedding size {size} ({'pivot' if size == 100 else 'vs pivot 100'}).",
        )

for res in [4, 8, 16, 32]:
    for method in ["vla-collab", "avla-collab", "crona"]:
        write(
            HERE / "ablation-resolution" / f"ranch-{method}-r{res}.toml",
            f"{method}-r{res}",
            "ranch",
            METHODS[method],
            env={"depth_resolution": res},
            comment=f"Ablation (b): depth resolution {res}x{res} (resized to 64x64 by the encoder).",
        )

COMPONENTS = {
    "no-category-belief": {"category_belief": False},
    "no-location-belief": {"location_belief": False},
    "no-belief": {"category_belief": False, "location_belief": False},
    "critic-no-state": {"critic_state": False},
    "full": {},
}
for comp, model in COMPONENTS.items():
    for method in ["avla-collab", "crona"]:
        write(
            HERE / "ablation-components" / f"ranch-{method}-{comp}.toml",
            f"{method}-{comp}",
            "ranch",
            METHODS[method],
            model=model,
            comment=f"Ablation (c): {comp}.",
        )
