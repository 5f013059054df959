#!/usr/bin/env python3
"""Which reading of the CRONA paper's appendix reproduces Table 2a's model sizes?

Table 2a (tex ~555-593) reports fp32 sizes (params * 4 / 2**20 MiB) for the CRONA team
(agent 1: pose+audio+instruction, agent 2: pose+depth+instruction) and the AVLA-Collab team
(two agents with pose+audio+depth+instruction, separate weights) at "embedding size" E in
{60, 100, 140, 180}.  This script counts the parameters of several readings of the paper's
architecture and prints a markdown table, plus a decomposition of what the table implies.

    python3 readings.py            # the table and the analysis
    python3 readings.py --verify   # also rebuild the best reading from torch.nn modules and
                                   # check the closed-form count (needs torch)

Plain python; torch only for --verify.
"""

import math
import sys

PAPER = {"crona": [27.11, 28.04, 28.98, 29.92], "avla": [36.95, 37.89, 38.83, 39.76]}
ES = [60, 100, 140, 180]
TEAMS = {"crona": [("audio",), ("depth",)], "avla": [("audio", "depth"), ("audio", "depth")]}
NUM_ACTIONS, NUM_CATEGORIES, STATE_DIM = 4, 7, 42  # state: 2 agents * 4 + 3 targets * 11 + 1
AUDIO_HW = (65, 26)  # spectrogram 2 x 65 x 26


def mib(p):
    return p * 4 / 2**20


# ----------------------------------------------------------------------------- primitives
def lin(i, o, bias=True):
    return i * o + (o if bias else 0)


def conv(i, o, k, bias):
    return i * o * k * k + (o if bias else 0)


def resnet(cin, ch=(16, 32, 64, 128)):
    """7x7 stem + GN, 4 stages x 2 BasicBlocks (conv3x3+GN, conv3x3+GN, 1x1+GN shortcut on
    shape change), no conv biases, affine GroupNorm (the SMT custom_resnet18)."""
    p = conv(cin, ch[0], 7, False) + 2 * ch[0]
    c = ch[0]
    for s, o in enumerate(ch):
        for b in range(2):
            stride = (1 if s == 0 else 2) if b == 0 else 1
            p += conv(c, o, 3, False) + 2 * o + conv(o, o, 3, False) + 2 * o
            if stride != 1 or c != o:
                p += conv(c, o, 1, False) + 2 * o
            c = o
    return p


def down(n):
    return (n - 1) // 2 + 1


def audio_flat():
    h, w = AUDIO_HW
    h, w = (h - 5) // 2 + 1, (w - 5) // 2 + 1
    h, w = (h - 3) // 2 + 1, (w - 3) // 2 + 1
    return 64 * (h - 2) * (w - 2)  # 64 * 13 * 3 = 2496


BELIEF_FLAT = 128 * down(down(down(AUDIO_HW[0]))) * down(down(down(AUDIO_HW[1])))  # 4608
AUDIO_CNN = conv(2, 32, 5, True) + conv(32, 64, 3, True) + conv(64, 64, 3, True)


def mha(d, inner):
    """Multi-head attention on a width-d stream whose q/k/v are projected to `inner`
    (PyTorch's nn.MultiheadAttention is inner == d): in_proj 3*inner x d (+bias),
    out_proj d x inner (+bias)."""
    return 3 * inner * d + 3 * inner + d * inner + d


def enc_layer(d, ff, inner):  # post-norm TransformerEncoderLayer: self-attn, FF, 2 LayerNorms
    return mha(d, inner) + lin(d, ff) + lin(ff, d) + 2 * 2 * d


def dec_layer(d, ff, inner):  # TransformerDecoderLayer: self-attn, cross-attn, FF, 3 LayerNorms
    return 2 * mha(d, inner) + lin(d, ff) + lin(ff, d) + 3 * 2 * d


# ----------------------------------------------------------------------------- the model
def count(team, E, r):
    """Parameters of `team` at embedding size E under reading `r` (a dict, see DEFAULTS)."""
    v = lambda x: x(E) if callable(x) else x  # noqa: E731
    total, zhs, beliefs = 0, [], []
    for kind in TEAMS[team]:
        p, d_in, b = 0, 0, 0
        if "depth" in kind:
            dv = v(r["depth_out"])
            p += resnet(1) + lin(128 * 8 * 8, dv)
            d_in += dv
        if "audio" in kind:
            da = v(r["audio_out"])
            p += AUDIO_CNN + lin(audio_flat(), da)
            d_in += da
            if r["belief"]:
                p += resnet(2) + lin(BELIEF_FLAT, 2)  # location head
                ch = r["cat_hidden"]
                p += (
                    lin(BELIEF_FLAT, NUM_CATEGORIES)
                    if ch is None
                    else (lin(BELIEF_FLAT, v(ch)) + lin(v(ch), NUM_CATEGORIES))
                )
                b = 2 + NUM_CATEGORIES
                if r["belief_in_token"]:
                    d_in += b
        p += lin(384, r["instr_out"]) + lin(5, r["pose_out"]) + lin(4, r["action_out"])
        d_in += r["instr_out"] + r["pose_out"] + r["action_out"]
        d, f1, f2 = v(r["d_model"]), v(r["fusion_hidden"]), v(r["fusion_out"])
        h = lin(d_in, f1) + lin(f1, f2)
        if f2 != d:
            h += lin(f2, d)  # projection of the observation embedding into the stream
        inner = v(r["attn_inner"]) if r["attn_inner"] is not None else d
        h += enc_layer(d, v(r["ff_enc"]), inner) + dec_layer(d, v(r["ff_dec"]), inner)
        if r["final_norms"]:
            h += 2 * 2 * d  # nn.Transformer's encoder.norm and decoder.norm
        if "audio" in kind and r["belief"]:
            h += r["belief_goal_params"]  # e.g. Linear(9, 256) belief -> decoder query
        p += r["history_copies"] * h  # 2: actor and critic each own fusion + transformer
        z = d
        if r["history_out"] is not None:
            z = v(r["history_out"])
            p += lin(d, z)
        pin = z + (b if r["belief_policy"] else 0)
        ph = r["policy_hidden"]
        p += lin(pin, NUM_ACTIONS) if ph is None else lin(pin, v(ph)) + lin(v(ph), NUM_ACTIONS)
        total += p
        zhs.append(z)
        beliefs.append(b)
    c = sum(zhs) + (sum(beliefs) if r["belief_critic"] else 0) + (STATE_DIM if r["critic_state"] else 0)
    for h in r["critic_hidden"]:
        total += lin(c, v(h))
        c = v(h)
    total += lin(c, 1)
    return total


E_ = lambda E: E  # noqa: E731
CEIL8 = lambda E: 8 * math.ceil(E / 8)  # noqa: E731  8 heads of width ceil(E/8)

DEFAULTS = dict(
    depth_out=64,
    audio_out=128,
    belief=True,
    cat_hidden=None,
    belief_in_token=False,
    instr_out=24,
    pose_out=16,
    action_out=16,
    d_model=256,
    fusion_hidden=256,
    fusion_out=256,
    attn_inner=None,
    ff_enc=256,
    ff_dec=256,
    final_norms=False,
    history_out=None,
    belief_policy=True,
    policy_hidden=None,
    belief_critic=True,
    critic_state=True,
    critic_hidden=(),
    history_copies=1,
    belief_goal_params=0,
)


def reading(**kw):
    r = dict(DEFAULTS)
    r.update(kw)
    return r


READINGS = [
    (
        "crona v1 (model.rs before protocol 2): d_model = fusion = E, heads 8 x ceil(E/8), FF 256, critic 256",
        reading(
            d_model=E_, fusion_hidden=E_, fusion_out=E_, attn_inner=CEIL8, ff_enc=256, ff_dec=256, critic_hidden=(256,)
        ),
    ),
    ("appendix literal (SAVi SMT): d_model = FF = fusion = 256, E used nowhere", reading()),
    ("FF = E: nn.Transformer(d_model 256, dim_feedforward=E)", reading(ff_enc=E_, ff_dec=E_)),
    (
        "E = fused obs embedding: fusion 256->E, Linear(E,256) into d_model 256, FF 2048 (torch default)",
        reading(fusion_out=E_, ff_enc=2048, ff_dec=2048),
    ),
    ("E = per-modality encoder outputs (depth fc, audio fc -> E), rest literal", reading(depth_out=E_, audio_out=E_)),
    (
        "E = obs and history embeddings (z_o, z_h) + FF = E, policy MLP 256, critic 1024",
        reading(fusion_out=E_, ff_enc=E_, ff_dec=E_, history_out=E_, policy_hidden=256, critic_hidden=(1024,)),
    ),
    (
        "attention width E exactly (no rounding; 7.5-wide heads at E=60: not buildable), FF 2048",
        reading(attn_inner=E_, ff_enc=2048, ff_dec=2048),
    ),
    (
        "BEST: d_model 256, attention q/k/v width 8*ceil(E/8), FF 2048, belief in token, nn.Transformer norms",
        reading(attn_inner=CEIL8, ff_enc=2048, ff_dec=2048, belief_in_token=True, final_norms=True),
    ),
    ("BEST, but belief not in the token and no final norms", reading(attn_inner=CEIL8, ff_enc=2048, ff_dec=2048)),
    (
        "BEST + critic MLP hidden 256 (as crona-train today)",
        reading(
            attn_inner=CEIL8, ff_enc=2048, ff_dec=2048, belief_in_token=True, final_norms=True, critic_hidden=(256,)
        ),
    ),
    (
        "over-fit example found by brute force: fusion hidden 512, cat MLP 4608-16-7, FF=E, separate actor "
        "and critic transformers, z_h=E, policy MLP 256, critic 512-512 (fits, but nothing supports it)",
        reading(
            belief_in_token=True,
            cat_hidden=16,
            fusion_hidden=512,
            ff_enc=E_,
            ff_dec=E_,
            final_norms=True,
            history_copies=2,
            belief_goal_params=lin(9, 256),
            history_out=E_,
            policy_hidden=256,
            critic_hidden=(512, 512),
        ),
    ),
]


def rows_of(r):
    return {t: [count(t, e, r) for e in ES] for t in TEAMS}


def max_err(rows):
    return max(abs(mib(p) / ref - 1) for t in TEAMS for p, ref in zip(rows[t], PAPER[t], strict=True))


def table():
    print("| reading | CRONA 60 / 100 / 140 / 180 (MiB) | AVLA 60 / 100 / 140 / 180 (MiB) | max abs(ratio-1) |")
    print("|---|---|---|---|")
    print("| **paper Table 2a** | 27.11 / 28.04 / 28.98 / 29.92 | 36.95 / 37.89 / 38.83 / 39.76 | - |")
    for name, r in READINGS:
        rows = rows_of(r)
        c = " / ".join(f"{mib(p):.2f}" for p in rows["crona"])
        a = " / ".join(f"{mib(p):.2f}" for p in rows["avla"])
        print(f"| {name} | {c} | {a} | {max_err(rows) * 100:.2f}% |")


def analysis():
    # What the table itself says (least squares over each team's 4 points).
    def fit(ys):
        xm, ym = sum(ES) / 4, sum(ys) / 4
        s = sum((x - xm) * (y - ym) for x, y in zip(ES, ys, strict=True)) / sum((x - xm) ** 2 for x in ES)
        return ym - s * xm, s

    print("\n## What Table 2a implies")
    for t in TEAMS:
        a, s = fit(PAPER[t])
        print(
            f"- {t}: intercept(E=0) {a:.3f} MiB = {a * 2**18:,.0f} params; slope {s:.6f} MiB/E = "
            f"{s * 2**18:,.0f} params per unit E (team); second differences "
            f"{[round(PAPER[t][i + 2] - 2 * PAPER[t][i + 1] + PAPER[t][i], 2) for i in range(2)]} MiB -> no E^2 term"
        )
    ac, _ = fit(PAPER["crona"])
    aa, _ = fit(PAPER["avla"])
    gap = (aa - ac) * 2**18
    d = resnet(1) + lin(8192, 64)
    au = AUDIO_CNN + lin(audio_flat(), 128)
    be = resnet(2) + lin(BELIEF_FLAT, 2) + lin(BELIEF_FLAT, NUM_CATEGORIES)
    fus = (64 + 128) * 256
    lit = d + au + be + fus
    print(
        f"- AVLA - CRONA = {gap:,.0f} params (+-~2.6k from rounding). AVLA has one more depth branch "
        f"({d:,}), audio branch ({au:,}), belief predictor ({be:,}) and 192 more fusion inputs x 256 ({fus:,}) "
        f"= {lit:,}: the appendix's modules leave {gap - lit:,.0f} params ({mib(gap - lit):.2f} MiB) unexplained. "
        f"Any reading that keeps the appendix's encoders is therefore at best ~1.1% off (CRONA high, AVLA low)."
    )


# ----------------------------------------------------------------------------- torch check
def verify():
    import torch.nn as nn

    class Attn(nn.Module):  # q/k/v: d -> inner (8 heads of inner/8), out: inner -> d
        def __init__(s, d, inner):
            super().__init__()
            s.in_proj = nn.Linear(d, 3 * inner)
            s.out_proj = nn.Linear(inner, d)

    def transformer(d, ff, inner):
        m = nn.Module()
        m.enc_attn, m.dec_self, m.dec_cross = Attn(d, inner), Attn(d, inner), Attn(d, inner)
        m.enc_ff = nn.Sequential(nn.Linear(d, ff), nn.ReLU(), nn.Linear(ff, d))
        m.dec_ff = nn.Sequential(nn.Linear(d, ff), nn.ReLU(), nn.Linear(ff, d))
        m.norms = nn.ModuleList([nn.LayerNorm(d) for _ in range(2 + 3 + 2)])  # enc 2, dec 3, final 2
        return m

    class Block(nn.Module):
        def __init__(s, i, o, stride):
            super().__init__()
            s.c1, s.n1 = nn.Conv2d(i, o, 3, stride, 1, bias=False), nn.GroupNorm(8, o)
            s.c2, s.n2 = nn.Conv2d(o, o, 3, 1, 1, bias=False), nn.GroupNorm(8, o)
            if stride != 1 or i != o:
                s.dc, s.dn = nn.Conv2d(i, o, 1, stride, 0, bias=False), nn.GroupNorm(8, o)

    def resnet_t(cin):
        layers, c = [nn.Conv2d(cin, 16, 7, 1, 3, bias=False), nn.GroupNorm(8, 16)], 16
        for s, o in enumerate((16, 32, 64, 128)):
            for b in range(2):
                layers.append(Block(c, o, (1 if s == 0 else 2) if b == 0 else 1))
                c = o
        return nn.Sequential(*layers)

    def agent(kind, E):
        m, d_in, b = nn.Module(), 0, 0
        if "depth" in kind:
            m.depth, m.depth_fc = resnet_t(1), nn.Linear(8192, 64)
            d_in += 64
        if "audio" in kind:
            m.audio = nn.Sequential(
                nn.Conv2d(2, 32, 5, 2),
                nn.ReLU(),
                nn.Conv2d(32, 64, 3, 2),
                nn.ReLU(),
                nn.Conv2d(64, 64, 3, 1),
                nn.Flatten(),
                nn.Linear(2496, 128),
            )
            m.belief, m.loc, m.cat = resnet_t(2), nn.Linear(4608, 2), nn.Linear(4608, 7)
            d_in += 128 + 9
            b = 9
        m.instr, m.pose, m.act = nn.Linear(384, 24), nn.Linear(5, 16), nn.Linear(4, 16)
        d_in += 24 + 16 + 16
        m.fuse = nn.Sequential(nn.Linear(d_in, 256), nn.ReLU(), nn.Linear(256, 256))
        m.tr = transformer(256, 2048, 8 * math.ceil(E / 8))
        m.policy = nn.Linear(256 + b, 4)
        return m, b

    r = READINGS[7][1]
    for t in TEAMS:
        for E in ES:
            team = nn.Module()
            bs = []
            for i, k in enumerate(TEAMS[t]):
                a, b = agent(k, E)
                setattr(team, f"agent{i}", a)
                bs.append(b)
            team.critic = nn.Linear(2 * 256 + sum(bs) + STATE_DIM, 1)
            n = sum(p.numel() for p in team.parameters())
            assert n == count(t, E, r), (t, E, n, count(t, E, r))
            print(f"verify {t} E={E}: torch.nn count {n:,} == closed form ({mib(n):.2f} MiB)")


def breakdown(E=100):
    """Per-layer parameters of the BEST reading (belief in token, nn.Transformer final norms)."""
    A = 8 * math.ceil(E / 8)
    print(f"\n## BEST reading, layer by layer (E = {E}: attention width A = 8*ceil(E/8) = {A})")
    rows = [
        ("depth ResNet (1->16, 4x2 BasicBlocks 16/32/64/128, GN affine, no conv bias)", resnet(1), "vision agents"),
        ("depth Linear(128*8*8=8192, 64)", lin(8192, 64), "vision agents"),
        ("audio Conv(2,32,5,s2)+Conv(32,64,3,s2)+Conv(64,64,3,s1)", AUDIO_CNN, "hearing agents"),
        ("audio Linear(2496, 128)", lin(2496, 128), "hearing agents"),
        ("belief ResNet (2->16..128)", resnet(2), "hearing agents"),
        ("belief location Linear(4608, 2) + category Linear(4608, 7)", lin(4608, 2) + lin(4608, 7), "hearing agents"),
        (
            "instruction Linear(384,24) + pose Linear(5,16) + action Linear(4,16)",
            lin(384, 24) + lin(5, 16) + lin(4, 16),
            "every agent",
        ),
        (
            "fusion Linear(d_in,256)+ReLU+Linear(256,256); d_in = 56 (+64 depth) (+128 audio +9 belief)",
            None,
            "every agent",
        ),
        (f"encoder self-attn: q,k,v Linear(256,{A}) x3 + out Linear({A},256)", mha(256, A), "every agent"),
        ("decoder self-attn + cross-attn (same shapes)", 2 * mha(256, A), "every agent"),
        (
            "FF Linear(256,2048)+ReLU+Linear(2048,256), encoder and decoder",
            2 * (lin(256, 2048) + lin(2048, 256)),
            "every agent",
        ),
        ("LayerNorm(256) x (2 enc + 3 dec + 2 final)", 7 * 512, "every agent"),
        ("policy Linear(256 (+9 belief), 4)", None, "every agent"),
        ("critic Linear(256+256 + beliefs + 42 state, 1)", None, "team"),
    ]
    for name, p, who in rows:
        print(f"- {name}: {'' if p is None else f'{p:,} '}({who})")
    for t in TEAMS:
        print(f"- total {t}: {count(t, E, READINGS[7][1]):,} params = {mib(count(t, E, READINGS[7][1])):.2f} MiB")


if __name__ == "__main__":
    table()
    analysis()
    breakdown()
    if "--verify" in sys.argv:
        verify()
