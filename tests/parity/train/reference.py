"""PyTorch reference of crona-train's networks and PPO loss (same parameter names, same
safetensors), used by the parity test and the train-step benchmark.

The history transformer uses torch.nn.TransformerEncoderLayer / TransformerDecoderLayer
themselves (post-norm, ReLU, batch_first), so the Rust layers are checked against PyTorch's.
"""

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

NUM_ACTIONS = 4
NUM_CATEGORIES = 7
AUDIO_SHAPE = (2, 65, 26)


def down(n):
    return (n - 1) // 2 + 1


class ResidualBlock(nn.Module):
    def __init__(self, i, o, stride, groups):
        super().__init__()
        self.conv1 = nn.Conv2d(i, o, 3, stride, 1, bias=False)
        self.norm1 = nn.GroupNorm(groups, o)
        self.conv2 = nn.Conv2d(o, o, 3, 1, 1, bias=False)
        self.norm2 = nn.GroupNorm(groups, o)
        self.has_down = stride != 1 or i != o
        if self.has_down:
            self.down = nn.Conv2d(i, o, 1, stride, 0, bias=False)
            self.down_norm = nn.GroupNorm(groups, o)

    def forward(self, x):
        h = F.relu(self.norm1(self.conv1(x)))
        h = self.norm2(self.conv2(h))
        s = self.down_norm(self.down(x)) if self.has_down else x
        return F.relu(h + s)


class ResNet(nn.Module):
    def __init__(self, cin, channels, groups):
        super().__init__()
        self.stem = nn.Conv2d(cin, channels[0], 7, 1, 3, bias=False)
        self.stem_norm = nn.GroupNorm(groups, channels[0])
        c = channels[0]
        self.nblocks = 0
        for s, o in enumerate(channels):
            stride = 1 if s == 0 else 2
            for b in range(2):
                setattr(self, f"block{s * 2 + b}", ResidualBlock(c, o, stride if b == 0 else 1, groups))
                c = o
                self.nblocks += 1

    def forward(self, x):
        h = F.relu(self.stem_norm(self.stem(x)))
        for i in range(self.nblocks):
            h = getattr(self, f"block{i}")(h)
        return h.flatten(1)


class DepthEncoder(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.size = m["depth_input"]
        s = down(down(down(self.size)))
        ch = m["resnet_channels"]
        self.resnet = ResNet(1, ch, m["groupnorm_groups"])
        self.fc = nn.Linear(ch[3] * s * s, m["depth_out"])

    def forward(self, d):
        x = F.interpolate(d.unsqueeze(1), size=(self.size, self.size), mode="bilinear", align_corners=False)
        return self.fc(self.resnet(x))


class AudioEncoder(nn.Module):
    def __init__(self, m):
        super().__init__()
        _, h, w = AUDIO_SHAPE
        h1, w1 = (h - 5) // 2 + 1, (w - 5) // 2 + 1
        h2, w2 = (h1 - 3) // 2 + 1, (w1 - 3) // 2 + 1
        c0, c1, c2 = m["audio_channels"]
        self.flat = c2 * (h2 - 2) * (w2 - 2)
        self.conv1 = nn.Conv2d(2, c0, 5, 2)
        self.conv2 = nn.Conv2d(c0, c1, 3, 2)
        self.conv3 = nn.Conv2d(c1, c2, 3, 1)
        self.has_fc = m["audio_hidden"] > 0
        if self.has_fc:
            self.fc = nn.Linear(self.flat, m["audio_hidden"])

    def forward(self, a):
        h = self.conv3(F.relu(self.conv2(F.relu(self.conv1(a))))).flatten(1)
        return F.relu(self.fc(h)) if self.has_fc else h


class BeliefPredictor(nn.Module):
    def __init__(self, m):
        super().__init__()
        _, h, w = AUDIO_SHAPE
        ch = m["resnet_channels"]
        flat = ch[3] * down(down(down(h))) * down(down(down(w)))
        self.resnet = ResNet(2, ch, m["groupnorm_groups"])
        self.loc = nn.Linear(flat, 2)
        self.cat = nn.Linear(flat, NUM_CATEGORIES)

    def forward(self, a):
        f = self.resnet(a)
        return self.loc(f), self.cat(f)


def step_encoding(t, e):
    half = (e + 1) // 2
    freq = torch.exp(torch.arange(half, dtype=torch.float32, device=t.device) * (-math.log(10000.0) * 2.0 / e))
    ang = t.float().unsqueeze(-1) * freq
    return torch.stack([ang.sin(), ang.cos()], -1).flatten(-2)[..., :e]


def history_mask(qpos, kpos, qep, kep, window):
    diff = qpos[:, None] - kpos[None, :]
    time_ok = (diff >= 0) & (diff <= window)
    ok = (qep[:, :, None] == kep[:, None, :]) & time_ok[None]
    return torch.zeros(ok.shape, device=ok.device).masked_fill(~ok, float("-inf"))


def _heads(attn):
    """(heads, head_dim) of crona's Attention or torch's MultiheadAttention."""
    return (attn.heads, attn.head_dim) if isinstance(attn, Attention) else (attn.num_heads, attn.head_dim)


def keys_values(attn, x):
    """The keys and values `[B, L, heads × head_dim]` that `attn` projects of `x [B, L, D]`."""
    _, wk, wv = attn.in_proj_weight.chunk(3)
    _, bk, bv = attn.in_proj_bias.chunk(3)
    return F.linear(x, wk, bk), F.linear(x, wv, bv)


def attend(attn, q, kv, mask):
    """`attn` of `q [B, Q, D]` over projected keys and values, additive mask `[B, Q, K]`."""
    heads, hd = _heads(attn)
    b, nq, _ = q.shape
    k, v = kv
    wq = attn.in_proj_weight.chunk(3)[0]
    bq = attn.in_proj_bias.chunk(3)[0]
    split = lambda x, n: x.view(b, n, heads, hd).transpose(1, 2)
    qh, kh, vh = split(F.linear(q, wq, bq), nq), split(k, k.shape[1]), split(v, v.shape[1])
    scores = qh @ kh.transpose(-2, -1) / math.sqrt(hd) + mask.unsqueeze(1)
    return attn.out_proj((scores.softmax(-1) @ vh).transpose(1, 2).reshape(b, nq, -1))


def encoder_step(layer, q, kv, mask):
    """A post-norm encoder layer (crona's or torch's) with queries `q` over projected keys."""
    h = layer.norm1(q + attend(layer.self_attn, q, kv, mask))
    return layer.norm2(h + layer.linear2(F.relu(layer.linear1(h))))


def decoder_step(layer, q, tgt, memory, mask):
    h = layer.norm1(q + attend(layer.self_attn, q, tgt, mask))
    h = layer.norm2(h + attend(layer.multihead_attn, h, memory, mask))
    return layer.norm3(h + layer.linear2(F.relu(layer.linear1(h))))


class Attention(nn.Module):
    """Multi-head attention with torch's parameter layout on a d_model stream, projected to
    heads × ceil(E / heads) (E: the paper's embedding size) and back."""

    def __init__(self, d, e, heads):
        super().__init__()
        self.heads = heads
        self.head_dim = -(-e // heads)
        inner = self.heads * self.head_dim
        self.in_proj_weight = nn.Parameter(torch.empty(3 * inner, d))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * inner))
        self.out_proj = nn.Linear(inner, d)
        nn.init.xavier_uniform_(self.in_proj_weight)

    def forward(self, q, kv, mask):
        return attend(self, q, keys_values(self, kv), mask)


class EncoderLayer(nn.Module):
    def __init__(self, d, e, heads, ff):
        super().__init__()
        self.self_attn = Attention(d, e, heads)
        self.linear1, self.linear2 = nn.Linear(d, ff), nn.Linear(ff, d)
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)

    def forward(self, q, kv, mask):
        return encoder_step(self, q, keys_values(self.self_attn, kv), mask)


class DecoderLayer(nn.Module):
    def __init__(self, d, e, heads, ff):
        super().__init__()
        self.self_attn = Attention(d, e, heads)
        self.multihead_attn = Attention(d, e, heads)
        self.linear1, self.linear2 = nn.Linear(d, ff), nn.Linear(ff, d)
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)

    def forward(self, q, tgt, memory, mask):
        tgt = keys_values(self.self_attn, tgt)
        return decoder_step(self, q, tgt, keys_values(self.multihead_attn, memory), mask)


class AgentNet(nn.Module):
    def __init__(self, kind, m):
        super().__init__()
        e = m["d_model"]
        self.kind = kind
        self.heads = m["heads"]
        self.embed = e
        d_in = m["pose_out"] + m["action_out"]
        if kind["depth"]:
            self.depth = DepthEncoder(m)
            d_in += m["depth_out"]
        if kind["audio"]:
            self.audio = AudioEncoder(m)
            d_in += m["audio_hidden"] if m["audio_hidden"] > 0 else self.audio.flat
        self.belief_dim = 0
        if kind["audio"]:
            self.belief_dim = 2 * int(m["location_belief"]) + NUM_CATEGORIES * int(m["category_belief"])
            if m["location_belief"] or m["category_belief"]:
                self.belief = BeliefPredictor(m)
        if kind["instruction"]:
            self.instruction = nn.Linear(384, m["instruction_out"])
            d_in += m["instruction_out"]
        self.pose = nn.Linear(5, m["pose_out"])
        self.action = nn.Linear(NUM_ACTIONS, m["action_out"])
        self.fuse1 = nn.Linear(d_in, e)
        self.fuse2 = nn.Linear(e, e)
        inner = m["heads"] * -(-m["embed_size"] // m["heads"])
        if inner == e:
            # torch's own layers: the attention width is the model width (parity.toml)
            self.torch_layers = True
            self.encoder = nn.TransformerEncoderLayer(e, m["heads"], m["transformer_ff"], dropout=0.0, batch_first=True)
            self.decoder = nn.TransformerDecoderLayer(e, m["heads"], m["transformer_ff"], dropout=0.0, batch_first=True)
        else:
            # attention projected to heads × ceil(E / heads) and back, as crona-train (the
            # paper-size model: 8 × 13 on 256; parity-odd.toml)
            self.torch_layers = False
            self.encoder = EncoderLayer(e, m["embed_size"], m["heads"], m["transformer_ff"])
            self.decoder = DecoderLayer(e, m["embed_size"], m["heads"], m["transformer_ff"])
        self.policy = nn.Linear(e + self.belief_dim, NUM_ACTIONS)

    def embed_obs(self, depth, audio, instruction, pose, prev):
        parts = []
        if self.kind["depth"]:
            parts.append(self.depth(depth))
        if self.kind["audio"]:
            parts.append(self.audio(audio))
        if self.kind["instruction"]:
            parts.append(F.relu(self.instruction(instruction)))
        parts.append(F.relu(self.pose(pose)))
        onehot = F.one_hot(prev, NUM_ACTIONS + 1)[..., :NUM_ACTIONS].float()
        parts.append(F.relu(self.action(onehot)))
        return self.fuse2(F.relu(self.fuse1(torch.cat(parts, -1))))

    def history(self, tokens, ep, t, window):
        b, seq_len, _ = tokens.shape
        pos = torch.arange(seq_len, device=tokens.device)
        mask = history_mask(pos, pos, ep, ep, window)
        if not self.torch_layers:
            enc = self.encoder(tokens, tokens, mask)
            q = tokens[:, seq_len - t :]
            return self.decoder(q, tokens, enc, mask[:, seq_len - t :])
        mask = mask.repeat_interleave(self.heads, 0)
        enc = self.encoder(tokens, src_mask=mask)
        dec = self.decoder(tokens, enc, tgt_mask=mask, memory_mask=mask)
        return dec[:, seq_len - t :]

    def logits(self, zh, belief):
        if self.belief_dim > 0:
            return self.policy(torch.cat([zh, belief], -1))
        return self.policy(zh)


class Critic(nn.Module):
    def __init__(self, d_in, hidden):
        super().__init__()
        self.hidden = hidden
        self.l1 = nn.Linear(d_in, hidden if hidden > 0 else 1)
        if hidden > 0:
            self.l2 = nn.Linear(hidden, 1)

    def forward(self, x):
        if self.hidden == 0:
            return self.l1(x).squeeze(-1)
        return self.l2(F.relu(self.l1(x))).squeeze(-1)


def state_dim(agents):
    return agents * 4 + 3 * (2 + NUM_CATEGORIES + 2) + 1


class TeamNet(nn.Module):
    def __init__(self, agents, m):
        """agents: list of {depth, audio, instruction, net} as crona-train's step.json writes."""
        super().__init__()
        self.m = m
        self.agent_net = [a["net"] for a in agents]
        self.nets = []
        for i, a in enumerate(agents):
            if a["net"] == len(self.nets):
                net = AgentNet(a, m)
                setattr(self, f"agent{i}", net)
                self.nets.append(net)
        n = len(agents)
        belief = sum(self.nets[i].belief_dim for i in self.agent_net)
        d_in = n * m["d_model"] + belief + (state_dim(n) if m["critic_state"] else 0)
        self.critic = Critic(d_in, m["critic_hidden"])

    def agent(self, a):
        return self.nets[self.agent_net[a]]

    def value(self, zhs, beliefs, state):
        parts = []
        for a, z in enumerate(zhs):
            parts.append(z)
            if beliefs[a] is not None and self.agent(a).belief_dim > 0:
                parts.append(beliefs[a])
        if self.m["critic_state"]:
            parts.append(state)
        return self.critic(torch.cat(parts, -1))


def surrogate(logp, old, adv, clip):
    ratio = (logp - old).exp()
    return torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()


def value_loss(v, old, ret, clip):
    clipped = old + (v - old).clamp(-clip, clip)
    return torch.maximum((v - ret) ** 2, (clipped - ret) ** 2).mean()


def entropy(logits):
    logp = logits.log_softmax(-1)
    return -(logp.exp() * logp).sum(-1)


def belief_loss(goal, cat, valid):
    per = torch.zeros_like(valid)
    if goal is not None:
        per = per + ((goal[0] - goal[1]) ** 2).sum(-1)
    if cat is not None:
        per = per + F.binary_cross_entropy_with_logits(cat[0], cat[1], reduction="none").sum(-1)
    return (per * valid).sum() / valid.sum().clamp_min(1.0)


def losses(net, ro, m, p, window):
    """The same loss as crona-train's Trainer::losses on a whole rollout (dict of tensors)."""
    n, t = ro["adv"].shape
    adv = ro["adv"]
    if p["normalize_advantage"]:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    zhs, bs = [], []
    j = ent_sum = bel = 0.0
    agents = len(net.agent_net)
    for a in range(agents):
        an = net.agent(a)
        g = lambda k, a=a: ro.get(f"a{a}.{k}")
        fl = lambda x: None if x is None else x.flatten(0, 1)
        tok = an.embed_obs(fl(g("depth")), fl(g("audio")), fl(g("instruction")), fl(g("pose")), fl(g("prev_action")))
        tok = (tok + step_encoding(fl(g("steps")), m["d_model"])).view(n, t, -1)
        seq = torch.cat([g("prefix"), tok], 1)
        ep = torch.cat([ro["prefix_ep"], ro["ep"]], 1)
        zh = an.history(seq, ep, t, window)
        belief = g("belief")
        logits = an.logits(zh, belief)
        logp = logits.log_softmax(-1).gather(-1, g("action").unsqueeze(-1)).squeeze(-1)
        ent = entropy(logits).mean()
        j = j + surrogate(logp, g("logp"), adv, p["clip"]) + ent * p["entropy"]
        ent_sum = ent_sum + ent
        if hasattr(an, "belief"):
            goal, cat = an.belief(fl(g("audio")))
            gl = ro["goal_label"].flatten(0, 1)[:, a]
            cl = ro["cat_label"].flatten(0, 1)[:, a]
            valid = ro["label_valid"].flatten(0, 1)[:, a]
            bel = bel + belief_loss(
                (goal, gl) if m["location_belief"] else None,
                (cat, cl) if m["category_belief"] else None,
                valid,
            )
        zhs.append(zh)
        bs.append(belief)
    v = net.value(zhs, bs, ro["state"])
    lv = value_loss(v, ro["value"], ro["ret"], p["value_clip"])
    total = -p["mu"] * j + (1 - p["mu"]) / agents * lv + m["belief_coef"] * bel
    return {"total": total, "policy": -j, "value": lv, "belief": bel, "entropy": ent_sum / agents}


class _KvCache:
    """Keys and values of one attention, `[N, capacity, width]` each, written in place."""

    def __init__(self, n, cap, width):
        self.k, self.v = torch.zeros(n, cap, width), torch.zeros(n, cap, width)

    def write(self, at, kv):
        self.k[:, at : at + kv[0].shape[1]] = kv[0]
        self.v[:, at : at + kv[1].shape[1]] = kv[1]

    def prefix(self, n):
        return self.k[:, :n], self.v[:, :n]


def act_rollout(net, ro, m, window):
    """The acting pass of a rollout, as crona-train's Actor runs it: one env step at a time,
    every agent's observation embedding, one query through the encoder and decoder over the
    history cache (each attention's keys and values of past tokens kept, the step's own
    appended in place), the belief predictor and its EMA, the policy's sampled
    action, then the centralized value. Inputs are the dumped rollout's, so the work per step is
    the Rust rollout's (which also steps the env, timed apart). Returns the wall time of each
    step in ms. Call under torch.inference_mode()."""
    import time

    n, t = ro["adv"].shape
    agents = len(net.agent_net)
    e = m["d_model"]
    prefix = ro["prefix_ep"].shape[1]
    cap = prefix + t
    caches, beliefs = [], [None] * agents
    for a in range(agents):
        an = net.agent(a)
        heads, head_dim = _heads(an.encoder.self_attn)
        width = heads * head_dim
        c = [_KvCache(n, cap, width) for _ in range(3)]  # encoder self, decoder self, memory
        if prefix > 0:
            pos = torch.arange(prefix)
            pmask = history_mask(pos, pos, ro["prefix_ep"], ro["prefix_ep"], window)
            p = ro[f"a{a}.prefix"]
            c[0].write(0, keys_values(an.encoder.self_attn, p))
            c[1].write(0, keys_values(an.decoder.self_attn, p))
            enc = encoder_step(an.encoder, p, c[0].prefix(prefix), pmask)
            c[2].write(0, keys_values(an.decoder.multihead_attn, enc))
        caches.append(c)
    ep_all = torch.cat([ro["prefix_ep"], ro["ep"]], 1)
    alpha = m["belief_alpha"]
    times = []
    for s in range(t):
        t0 = time.perf_counter()
        k = prefix + s + 1
        pos = torch.arange(k)
        mask = history_mask(pos[-1:], pos, ep_all[:, k - 1 : k], ep_all[:, :k], window)
        zhs, bs = [], []
        for a in range(agents):
            an = net.agent(a)
            g = lambda key, a=a, s=s: None if f"a{a}.{key}" not in ro else ro[f"a{a}.{key}"][:, s]
            x = an.embed_obs(g("depth"), g("audio"), g("instruction"), g("pose"), g("prev_action"))
            x = (x + step_encoding(g("steps"), e)).unsqueeze(1)
            c = caches[a]
            c[0].write(k - 1, keys_values(an.encoder.self_attn, x))
            c[1].write(k - 1, keys_values(an.decoder.self_attn, x))
            enc = encoder_step(an.encoder, x, c[0].prefix(k), mask)
            c[2].write(k - 1, keys_values(an.decoder.multihead_attn, enc))
            zh = decoder_step(an.decoder, x, c[1].prefix(k), c[2].prefix(k), mask).squeeze(1)
            belief = None
            if hasattr(an, "belief"):
                goal, cat = an.belief(g("audio"))
                pose = g("pose")
                parts = []
                if m["location_belief"]:
                    d = goal - pose[:, :2]
                    c, sn = pose[:, 2].cos(), pose[:, 2].sin()
                    parts.append(torch.stack([c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]], -1))
                if m["category_belief"]:
                    parts.append(cat.sigmoid())
                inst = torch.cat(parts, 1)
                if beliefs[a] is not None:
                    start = (g("steps") == 0).unsqueeze(1)
                    inst = torch.where(start, inst, inst * alpha + beliefs[a] * (1 - alpha))
                beliefs[a] = inst
                belief = inst
            logp_all = an.logits(zh, belief).log_softmax(-1)
            action = logp_all.exp().multinomial(1, True)
            logp_all.gather(1, action)
            action.squeeze(1).tolist()
            zhs.append(zh)
            bs.append(belief)
        net.value(zhs, bs, ro["state"][:, s])
        times.append((time.perf_counter() - t0) * 1e3)
    return times
