//! The networks of the paper's appendix "Architecture": depth ResNet, audio CNN, auxiliary
//! belief predictor, pose / previous-action / instruction encoders, fusion MLP, history
//! transformer (one encoder and one decoder layer over a windowed, episode-masked cache),
//! per-agent policy heads and the centralized critic.
//!
//! Parameter names follow PyTorch's (`self_attn.in_proj_weight`, `norm1.weight`, ...) so the
//! PyTorch reference in `tests/parity/train/reference.py` loads the same safetensors.

use tch::nn;
use tch::{Kind, Tensor};

use crate::config::ModelConfig;

/// Discrete actions.
pub const NUM_ACTIONS: i64 = 4;
/// Target categories (category belief width).
pub const NUM_CATEGORIES: i64 = 7;
/// Instruction embedding width.
pub const INSTRUCTION_DIM: i64 = 384;
/// Relative pose features: dx, dy (start frame), cos Δθ, sin Δθ, t / horizon.
pub const POSE_FEATURES: i64 = 5;
/// Spectrogram shape.
pub const AUDIO_SHAPE: [i64; 3] = [2, 65, 26];
/// The audio CNN's kernel sizes (the paper: 5×5, 3×3, 3×3); channels are `audio_channels`.
pub const AUDIO_KERNELS: [i64; 3] = [5, 3, 3];
/// The audio CNN's strides (the paper: 2, 2, 1).
pub const AUDIO_STRIDES: [i64; 3] = [2, 2, 1];

fn conv(p: nn::Path, i: i64, o: i64, k: i64, stride: i64, pad: i64, bias: bool) -> nn::Conv2D {
    nn::conv2d(
        p,
        i,
        o,
        k,
        nn::ConvConfig {
            stride,
            padding: pad,
            bias,
            ..Default::default()
        },
    )
}

fn gn(p: nn::Path, groups: i64, c: i64) -> nn::GroupNorm {
    nn::group_norm(p, groups, c, Default::default())
}

/// conv3×3 + GN + ReLU + conv3×3 + GN, plus a projected shortcut when the shape changes.
#[derive(Debug)]
struct ResidualBlock {
    conv1: nn::Conv2D,
    norm1: nn::GroupNorm,
    conv2: nn::Conv2D,
    norm2: nn::GroupNorm,
    shortcut: Option<(nn::Conv2D, nn::GroupNorm)>,
}

impl ResidualBlock {
    fn new(p: nn::Path, i: i64, o: i64, stride: i64, groups: i64) -> Self {
        let shortcut = (stride != 1 || i != o).then(|| {
            (
                conv(&p / "down", i, o, 1, stride, 0, false),
                gn(&p / "down_norm", groups, o),
            )
        });
        ResidualBlock {
            conv1: conv(&p / "conv1", i, o, 3, stride, 1, false),
            norm1: gn(&p / "norm1", groups, o),
            conv2: conv(&p / "conv2", o, o, 3, 1, 1, false),
            norm2: gn(&p / "norm2", groups, o),
            shortcut,
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let h = x.apply(&self.conv1).apply(&self.norm1).relu();
        let h = h.apply(&self.conv2).apply(&self.norm2);
        let s = match &self.shortcut {
            Some((c, n)) => x.apply(c).apply(n),
            None => x.shallow_clone(),
        };
        (h + s).relu()
    }
}

/// The compact ResNet-18 of the appendix: 7×7 conv + GN + ReLU, four stages of two blocks
/// (strides 1, 2, 2, 2), flatten.
#[derive(Debug)]
pub struct ResNet {
    stem: nn::Conv2D,
    stem_norm: nn::GroupNorm,
    blocks: Vec<ResidualBlock>,
}

impl ResNet {
    pub fn new(p: nn::Path, in_channels: i64, channels: [i64; 4], groups: i64) -> Self {
        let stem = conv(&p / "stem", in_channels, channels[0], 7, 1, 3, false);
        let stem_norm = gn(&p / "stem_norm", groups, channels[0]);
        let mut blocks = Vec::new();
        let mut c = channels[0];
        for (s, &o) in channels.iter().enumerate() {
            let stride = if s == 0 { 1 } else { 2 };
            for b in 0..2 {
                let st = if b == 0 { stride } else { 1 };
                blocks.push(ResidualBlock::new(
                    &p / format!("block{}", s * 2 + b),
                    c,
                    o,
                    st,
                    groups,
                ));
                c = o;
            }
        }
        ResNet {
            stem,
            stem_norm,
            blocks,
        }
    }

    /// `[B, C, H, W]` → `[B, C4·H/8·W/8]` (rounded up per stride).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.apply(&self.stem).apply(&self.stem_norm).relu();
        for b in &self.blocks {
            h = b.forward(&h);
        }
        h.flatten(1, -1)
    }
}

/// Output side of a stride-2 3×3 pad-1 conv.
fn down(n: i64) -> i64 {
    (n - 1) / 2 + 1
}

/// Inputs of the depth encoder's Linear: C4 · (D/8)² (the paper: 128 · 8 · 8 = 8192).
pub fn depth_fc_in(m: &ModelConfig) -> i64 {
    let s = down(down(down(m.depth_input)));
    m.resnet_channels[3] * s * s
}

/// Inputs of the belief heads: C4 over the spectrogram's side thirds (the paper: 4608).
pub fn belief_fc_in(m: &ModelConfig) -> i64 {
    let [_, h, w] = AUDIO_SHAPE;
    m.resnet_channels[3] * down(down(down(h))) * down(down(down(w)))
}

/// Depth encoder: resize to `depth_input`², ResNet, Linear(C4·(D/8)², depth_out).
#[derive(Debug)]
pub struct DepthEncoder {
    size: i64,
    resnet: ResNet,
    fc: nn::Linear,
}

impl DepthEncoder {
    pub fn new(p: nn::Path, m: &ModelConfig) -> Self {
        DepthEncoder {
            size: m.depth_input,
            resnet: ResNet::new(&p / "resnet", 1, m.resnet_channels, m.groupnorm_groups),
            fc: nn::linear(&p / "fc", depth_fc_in(m), m.depth_out, Default::default()),
        }
    }

    /// `[B, R, R]` depth in [0, 1] → `[B, depth_out]`.
    pub fn forward(&self, depth: &Tensor) -> Tensor {
        let x = depth.unsqueeze(1);
        // Square inputs: resize-centre-crop is a resize.
        let x = x.upsample_bilinear2d([self.size, self.size], false, None, None);
        self.resnet.forward(&x).apply(&self.fc)
    }
}

/// Audio encoder: Conv(2→c0, 5, s2)+ReLU, Conv(c0→c1, 3, s2)+ReLU, Conv(c1→c2, 3, s1)
/// (`audio_channels`, the paper: 32, 64, 64), flatten, then Linear(·, audio_hidden)+ReLU when
/// `audio_hidden > 0`.
#[derive(Debug)]
pub struct AudioEncoder {
    c1: nn::Conv2D,
    c2: nn::Conv2D,
    c3: nn::Conv2D,
    fc: Option<nn::Linear>,
    pub out: i64,
}

impl AudioEncoder {
    pub fn new(p: nn::Path, m: &ModelConfig) -> Self {
        let [cin, mut h, mut w] = AUDIO_SHAPE;
        for (k, s) in AUDIO_KERNELS.iter().zip(AUDIO_STRIDES) {
            (h, w) = ((h - k) / s + 1, (w - k) / s + 1);
        }
        let [c0, c1, c2] = m.audio_channels;
        let flat = c2 * h * w;
        let fc = (m.audio_hidden > 0)
            .then(|| nn::linear(&p / "fc", flat, m.audio_hidden, Default::default()));
        let [k0, k1, k2] = AUDIO_KERNELS;
        let [s0, s1, s2] = AUDIO_STRIDES;
        AudioEncoder {
            c1: conv(&p / "conv1", cin, c0, k0, s0, 0, true),
            c2: conv(&p / "conv2", c0, c1, k1, s1, 0, true),
            c3: conv(&p / "conv3", c1, c2, k2, s2, 0, true),
            out: if m.audio_hidden > 0 {
                m.audio_hidden
            } else {
                flat
            },
            fc,
        }
    }

    pub fn forward(&self, spec: &Tensor) -> Tensor {
        let h = spec
            .apply(&self.c1)
            .relu()
            .apply(&self.c2)
            .relu()
            .apply(&self.c3);
        let h = h.flatten(1, -1);
        match &self.fc {
            Some(fc) => h.apply(fc).relu(),
            None => h,
        }
    }
}

/// Auxiliary belief predictor: spectrogram ResNet, location head Linear(4608, 2) (scene
/// coordinates / position_scale), category head Linear(4608, C) (logits; sigmoid outside).
#[derive(Debug)]
pub struct BeliefPredictor {
    resnet: ResNet,
    loc: nn::Linear,
    cat: nn::Linear,
}

impl BeliefPredictor {
    pub fn new(p: nn::Path, m: &ModelConfig) -> Self {
        let flat = belief_fc_in(m);
        BeliefPredictor {
            resnet: ResNet::new(&p / "resnet", 2, m.resnet_channels, m.groupnorm_groups),
            loc: nn::linear(&p / "loc", flat, 2, Default::default()),
            cat: nn::linear(&p / "cat", flat, NUM_CATEGORIES, Default::default()),
        }
    }

    /// `[B, 2, 65, 26]` → (goal `[B, 2]` in scene frame / scale, category logits `[B, C]`).
    pub fn forward(&self, spec: &Tensor) -> (Tensor, Tensor) {
        let f = self.resnet.forward(spec);
        (f.apply(&self.loc), f.apply(&self.cat))
    }
}

/// The paper's rotation into the agent frame: T(θ)(goal − p), T = [[cos, sin], [−sin, cos]].
pub fn to_agent_frame(goal: &Tensor, xy: &Tensor, theta: &Tensor) -> Tensor {
    let d = goal - xy;
    let dx = d.select(-1, 0);
    let dy = d.select(-1, 1);
    let (c, s) = (theta.cos(), theta.sin());
    Tensor::stack(&[&c * &dx + &s * &dy, -&s * &dx + &c * &dy], -1)
}

/// Multi-head attention with PyTorch's parameter layout, on a `d_model` stream whose
/// queries, keys and values are projected to `heads × ⌈embed / heads⌉` (the paper's
/// "embedding size", see the crate README) and back. PyTorch's `MultiheadAttention` is the
/// case `heads × ⌈embed / heads⌉ = d_model`.
#[derive(Debug)]
pub struct Attention {
    in_proj_weight: Tensor,
    in_proj_bias: Tensor,
    out_proj: nn::Linear,
    heads: i64,
    head_dim: i64,
}

impl Attention {
    pub fn new(p: nn::Path, d_model: i64, embed: i64, heads: i64) -> Self {
        let head_dim = (embed + heads - 1) / heads;
        let inner = head_dim * heads;
        let bound = (6.0 / (d_model + 3 * inner) as f64).sqrt();
        Attention {
            in_proj_weight: p.var(
                "in_proj_weight",
                &[3 * inner, d_model],
                nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
            ),
            in_proj_bias: p.zeros("in_proj_bias", &[3 * inner]),
            out_proj: nn::linear(&p / "out_proj", inner, d_model, Default::default()),
            heads,
            head_dim,
        }
    }

    /// Width of the projected queries, keys and values: heads × head_dim.
    pub fn inner(&self) -> i64 {
        self.heads * self.head_dim
    }

    /// `q [B, Q, D]`, `kv [B, K, D]`, additive mask `[B, Q, K]` → `[B, Q, D]`.
    pub fn forward(&self, q: &Tensor, kv: &Tensor, mask: &Tensor) -> Tensor {
        self.attend(q, &self.keys_values(kv), mask)
    }

    /// The keys and values of `kv [B, K, D]`, each `[B, K, heads × head_dim]`: what an
    /// incremental pass keeps per token instead of projecting the whole history every step.
    pub fn keys_values(&self, kv: &Tensor) -> KeysValues {
        let inner = self.heads * self.head_dim;
        let w = self.in_proj_weight.narrow(0, inner, 2 * inner);
        let b = self.in_proj_bias.narrow(0, inner, 2 * inner);
        KeysValues {
            keys: kv.linear(&w.narrow(0, 0, inner), Some(&b.narrow(0, 0, inner))),
            values: kv.linear(&w.narrow(0, inner, inner), Some(&b.narrow(0, inner, inner))),
        }
    }

    /// Attention of `q [B, Q, D]` over projected keys and values (`[B, K, ·]`), additive mask
    /// `[B, Q, K]` → `[B, Q, D]`.
    pub fn attend(&self, q: &Tensor, kv: &KeysValues, mask: &Tensor) -> Tensor {
        let inner = self.heads * self.head_dim;
        let (bsz, nq) = (q.size()[0], q.size()[1]);
        let nk = kv.keys.size()[1];
        let heads =
            |x: &Tensor, n: i64| x.view([bsz, n, self.heads, self.head_dim]).transpose(1, 2);
        let wq = self.in_proj_weight.narrow(0, 0, inner);
        let bq = self.in_proj_bias.narrow(0, 0, inner);
        let qh = heads(&q.linear(&wq, Some(&bq)), nq);
        let kh = heads(&kv.keys, nk);
        let vh = heads(&kv.values, nk);
        let scores =
            qh.matmul(&kh.transpose(-2, -1)) / (self.head_dim as f64).sqrt() + mask.unsqueeze(1);
        let attn = scores.softmax(-1, Kind::Float);
        let out = attn.matmul(&vh).transpose(1, 2).reshape([bsz, nq, inner]);
        out.apply(&self.out_proj)
    }
}

/// Projected keys and values of a sequence, each `[B, K, heads × head_dim]`
/// ([`Attention::keys_values`]); `narrow` views of a longer cache work as well.
pub struct KeysValues {
    pub keys: Tensor,
    pub values: Tensor,
}

impl KeysValues {
    /// The first `len` positions (views).
    pub fn prefix(&self, len: i64) -> KeysValues {
        KeysValues {
            keys: self.keys.narrow(1, 0, len),
            values: self.values.narrow(1, 0, len),
        }
    }

    /// Writes `other` at positions `at..` (in place).
    pub fn write(&self, at: i64, other: &KeysValues) {
        let n = other.keys.size()[1];
        self.keys.narrow(1, at, n).copy_(&other.keys);
        self.values.narrow(1, at, n).copy_(&other.values);
    }
}

/// PyTorch's post-norm `TransformerEncoderLayer` (ReLU), with queries a subset of the keys.
#[derive(Debug)]
pub struct EncoderLayer {
    pub self_attn: Attention,
    linear1: nn::Linear,
    linear2: nn::Linear,
    norm1: nn::LayerNorm,
    norm2: nn::LayerNorm,
}

impl EncoderLayer {
    pub fn new(p: nn::Path, m: &ModelConfig) -> Self {
        let (d, ff) = (m.d_model, m.transformer_ff);
        EncoderLayer {
            self_attn: Attention::new(&p / "self_attn", d, m.embed_size, m.heads),
            linear1: nn::linear(&p / "linear1", d, ff, Default::default()),
            linear2: nn::linear(&p / "linear2", ff, d, Default::default()),
            norm1: nn::layer_norm(&p / "norm1", vec![d], Default::default()),
            norm2: nn::layer_norm(&p / "norm2", vec![d], Default::default()),
        }
    }

    pub fn forward(&self, q: &Tensor, kv: &Tensor, mask: &Tensor) -> Tensor {
        self.forward_projected(q, &self.self_attn.keys_values(kv), mask)
    }

    /// [`EncoderLayer::forward`] over keys and values already projected by `self_attn`.
    pub fn forward_projected(&self, q: &Tensor, kv: &KeysValues, mask: &Tensor) -> Tensor {
        let h = (q + self.self_attn.attend(q, kv, mask)).apply(&self.norm1);
        (&h + h.apply(&self.linear1).relu().apply(&self.linear2)).apply(&self.norm2)
    }
}

/// PyTorch's post-norm `TransformerDecoderLayer` (ReLU), with queries a subset of the targets.
#[derive(Debug)]
pub struct DecoderLayer {
    pub self_attn: Attention,
    pub multihead_attn: Attention,
    linear1: nn::Linear,
    linear2: nn::Linear,
    norm1: nn::LayerNorm,
    norm2: nn::LayerNorm,
    norm3: nn::LayerNorm,
}

impl DecoderLayer {
    pub fn new(p: nn::Path, m: &ModelConfig) -> Self {
        let (d, ff) = (m.d_model, m.transformer_ff);
        DecoderLayer {
            self_attn: Attention::new(&p / "self_attn", d, m.embed_size, m.heads),
            multihead_attn: Attention::new(&p / "multihead_attn", d, m.embed_size, m.heads),
            linear1: nn::linear(&p / "linear1", d, ff, Default::default()),
            linear2: nn::linear(&p / "linear2", ff, d, Default::default()),
            norm1: nn::layer_norm(&p / "norm1", vec![d], Default::default()),
            norm2: nn::layer_norm(&p / "norm2", vec![d], Default::default()),
            norm3: nn::layer_norm(&p / "norm3", vec![d], Default::default()),
        }
    }

    pub fn forward(&self, q: &Tensor, tgt: &Tensor, memory: &Tensor, mask: &Tensor) -> Tensor {
        let tgt = self.self_attn.keys_values(tgt);
        let memory = self.multihead_attn.keys_values(memory);
        self.forward_projected(q, &tgt, &memory, mask)
    }

    /// [`DecoderLayer::forward`] over the targets' keys and values projected by `self_attn`
    /// and the memory's projected by `multihead_attn`.
    pub fn forward_projected(
        &self,
        q: &Tensor,
        tgt: &KeysValues,
        memory: &KeysValues,
        mask: &Tensor,
    ) -> Tensor {
        let h = (q + self.self_attn.attend(q, tgt, mask)).apply(&self.norm1);
        let h = (&h + self.multihead_attn.attend(&h, memory, mask)).apply(&self.norm2);
        (&h + h.apply(&self.linear1).relu().apply(&self.linear2)).apply(&self.norm3)
    }
}

/// Sinusoidal encoding of the episode step, `[..] → [.., E]`.
pub fn step_encoding(t: &Tensor, e: i64) -> Tensor {
    let half = (e + 1) / 2;
    let freq = (Tensor::arange(half, (Kind::Float, t.device()))
        * (-(10000f64.ln()) * 2.0 / e as f64))
        .exp();
    let ang = t.to_kind(Kind::Float).unsqueeze(-1) * freq;
    Tensor::cat(&[ang.sin().unsqueeze(-1), ang.cos().unsqueeze(-1)], -1)
        .flatten(-2, -1)
        .narrow(-1, 0, e)
}

/// Additive attention mask: key k is visible from query q iff k ≤ q, q − k ≤ window and both
/// belong to the same episode. `qpos [Q]`, `kpos [K]` positions; `qep [B, Q]`, `kep [B, K]`.
pub fn history_mask(
    qpos: &Tensor,
    kpos: &Tensor,
    qep: &Tensor,
    kep: &Tensor,
    window: i64,
) -> Tensor {
    let diff = qpos.unsqueeze(1) - kpos.unsqueeze(0); // [Q, K]
    let time_ok = diff.ge(0).logical_and(&diff.le(window));
    let same = qep.unsqueeze(2).eq_tensor(&kep.unsqueeze(1)); // [B, Q, K]
    let ok = same.logical_and(&time_ok.unsqueeze(0));
    Tensor::zeros(ok.size(), (Kind::Float, qpos.device()))
        .masked_fill(&ok.logical_not(), f64::NEG_INFINITY)
}

/// What one agent carries, as the network sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AgentKind {
    pub depth: bool,
    pub audio: bool,
    pub instruction: bool,
}

impl AgentKind {
    /// The kind of an agent with these sensors.
    pub fn of(sensors: crona_sim::sensors::SensorSet) -> AgentKind {
        use crona_sim::sensors::Sensor;
        AgentKind {
            depth: sensors.has(Sensor::Depth),
            audio: sensors.has(Sensor::Audio),
            instruction: sensors.has(Sensor::Instruction),
        }
    }
}

/// One agent's network: encoders, belief predictor, fusion, history transformer, policy head.
#[derive(Debug)]
pub struct AgentNet {
    pub kind: AgentKind,
    pub depth: Option<DepthEncoder>,
    pub audio: Option<AudioEncoder>,
    pub belief: Option<BeliefPredictor>,
    pose: nn::Linear,
    action: nn::Linear,
    instruction: Option<nn::Linear>,
    fuse1: nn::Linear,
    fuse2: nn::Linear,
    pub encoder: EncoderLayer,
    pub decoder: DecoderLayer,
    policy: nn::Linear,
    pub belief_dim: i64,
    pub embed: i64,
}

/// One step's (or a sequence's, flattened) inputs of one agent.
pub struct AgentObs<'a> {
    /// `[B, R, R]`
    pub depth: Option<&'a Tensor>,
    /// `[B, 2, 65, 26]`
    pub audio: Option<&'a Tensor>,
    /// `[B, 384]`
    pub instruction: Option<&'a Tensor>,
    /// `[B, 5]`
    pub pose: &'a Tensor,
    /// `[B]` previous action (int64, `NUM_ACTIONS` for none).
    pub prev_action: &'a Tensor,
}

impl AgentNet {
    pub fn new(p: nn::Path, kind: AgentKind, m: &ModelConfig) -> Self {
        let e = m.d_model;
        let depth = kind.depth.then(|| DepthEncoder::new(&p / "depth", m));
        let audio = kind.audio.then(|| AudioEncoder::new(&p / "audio", m));
        let with_belief = kind.audio && (m.location_belief || m.category_belief);
        let belief = with_belief.then(|| BeliefPredictor::new(&p / "belief", m));
        let belief_dim = if kind.audio {
            2 * m.location_belief as i64 + NUM_CATEGORIES * m.category_belief as i64
        } else {
            0
        };
        let instruction = kind.instruction.then(|| {
            nn::linear(
                &p / "instruction",
                INSTRUCTION_DIM,
                m.instruction_out,
                Default::default(),
            )
        });
        let d_in = depth.as_ref().map_or(0, |_| m.depth_out)
            + audio.as_ref().map_or(0, |a| a.out)
            + instruction.as_ref().map_or(0, |_| m.instruction_out)
            + m.pose_out
            + m.action_out;
        AgentNet {
            kind,
            depth,
            audio,
            belief,
            pose: nn::linear(&p / "pose", POSE_FEATURES, m.pose_out, Default::default()),
            action: nn::linear(&p / "action", NUM_ACTIONS, m.action_out, Default::default()),
            instruction,
            fuse1: nn::linear(&p / "fuse1", d_in, e, Default::default()),
            fuse2: nn::linear(&p / "fuse2", e, e, Default::default()),
            encoder: EncoderLayer::new(&p / "encoder", m),
            decoder: DecoderLayer::new(&p / "decoder", m),
            // Small initial logits: a near-uniform first policy (the usual PPO practice).
            policy: nn::linear(
                &p / "policy",
                e + belief_dim,
                NUM_ACTIONS,
                nn::LinearConfig {
                    ws_init: nn::Init::Uniform {
                        lo: -m.policy_init_scale / ((e + belief_dim) as f64).sqrt(),
                        up: m.policy_init_scale / ((e + belief_dim) as f64).sqrt(),
                    },
                    bs_init: Some(nn::Init::Const(0.0)),
                    bias: true,
                },
            ),
            belief_dim,
            embed: e,
        }
    }

    /// Observation embedding z_o `[B, d_model]` (before the step encoding).
    pub fn embed_obs(&self, o: &AgentObs<'_>) -> Tensor {
        let mut parts = Vec::new();
        if let (Some(enc), Some(d)) = (&self.depth, o.depth) {
            parts.push(enc.forward(d));
        }
        if let (Some(enc), Some(a)) = (&self.audio, o.audio) {
            parts.push(enc.forward(a));
        }
        if let (Some(l), Some(i)) = (&self.instruction, o.instruction) {
            parts.push(i.apply(l).relu());
        }
        parts.push(o.pose.apply(&self.pose).relu());
        // One-hot previous action; index NUM_ACTIONS (none) gives the zero vector.
        let onehot = o
            .prev_action
            .onehot(NUM_ACTIONS + 1)
            .narrow(-1, 0, NUM_ACTIONS)
            .to_kind(Kind::Float);
        parts.push(onehot.apply(&self.action).relu());
        Tensor::cat(&parts, -1)
            .apply(&self.fuse1)
            .relu()
            .apply(&self.fuse2)
    }

    /// Policy logits from the history embedding and the belief.
    pub fn logits(&self, zh: &Tensor, belief: Option<&Tensor>) -> Tensor {
        match belief {
            Some(b) if self.belief_dim > 0 => Tensor::cat(&[zh, b], -1).apply(&self.policy),
            _ => zh.apply(&self.policy),
        }
    }
}

/// Centralized critic head on the joint history embedding, the beliefs and the state: one
/// Linear(·, 1) (`hidden` 0, the paper's size), or Linear(·, hidden)+ReLU+Linear(hidden, 1).
#[derive(Debug)]
pub struct Critic {
    l1: nn::Linear,
    l2: Option<nn::Linear>,
}

impl Critic {
    pub fn new(p: nn::Path, d_in: i64, hidden: i64) -> Self {
        if hidden == 0 {
            return Critic {
                l1: nn::linear(&p / "l1", d_in, 1, Default::default()),
                l2: None,
            };
        }
        Critic {
            l1: nn::linear(&p / "l1", d_in, hidden, Default::default()),
            l2: Some(nn::linear(&p / "l2", hidden, 1, Default::default())),
        }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        match &self.l2 {
            Some(l2) => x.apply(&self.l1).relu().apply(l2),
            None => x.apply(&self.l1),
        }
        .squeeze_dim(-1)
    }
}

/// Width of the critic's state features for `agents` agents: per agent (x, y, cos θ, sin θ),
/// per target slot (x, y, one-hot category, found, mask), progress.
pub fn state_dim(agents: i64) -> i64 {
    agents * 4 + 3 * (2 + NUM_CATEGORIES + 2) + 1
}

/// The whole team: one net per distinct agent (shared when `share_agents`) and the critic.
#[derive(Debug)]
pub struct TeamNet {
    pub nets: Vec<AgentNet>,
    /// Agent → index into `nets`.
    pub agent_net: Vec<usize>,
    pub critic: Critic,
    pub critic_state: bool,
    pub config: ModelConfig,
}

impl TeamNet {
    /// Builds the team's nets under `root` (critic in optimizer group 1).
    pub fn new(root: &nn::Path, kinds: &[AgentKind], m: &ModelConfig) -> Self {
        let mut nets: Vec<AgentNet> = Vec::new();
        let mut agent_net = Vec::new();
        for (a, &k) in kinds.iter().enumerate() {
            if m.share_agents
                && let Some(i) = nets.iter().position(|n| n.kind == k)
            {
                agent_net.push(i);
                continue;
            }
            agent_net.push(nets.len());
            nets.push(AgentNet::new(root / format!("agent{a}"), k, m));
        }
        let n = kinds.len() as i64;
        let belief: i64 = agent_net.iter().map(|&i| nets[i].belief_dim).sum();
        let d_in = n * m.d_model + belief + if m.critic_state { state_dim(n) } else { 0 };
        let critic = Critic::new(root.set_group(1) / "critic", d_in, m.critic_hidden);
        TeamNet {
            nets,
            agent_net,
            critic,
            critic_state: m.critic_state,
            config: m.clone(),
        }
    }

    pub fn agent(&self, a: usize) -> &AgentNet {
        &self.nets[self.agent_net[a]]
    }

    /// Value from per-agent history embeddings, beliefs and state features.
    pub fn value(&self, zh: &[Tensor], beliefs: &[Option<Tensor>], state: &Tensor) -> Tensor {
        let mut parts: Vec<Tensor> = Vec::new();
        for (a, z) in zh.iter().enumerate() {
            parts.push(z.shallow_clone());
            if let Some(b) = &beliefs[a]
                && self.agent(a).belief_dim > 0
            {
                parts.push(b.shallow_clone());
            }
        }
        if self.critic_state {
            parts.push(state.shallow_clone());
        }
        self.critic.forward(&Tensor::cat(&parts, -1))
    }
}

/// Runs one agent's history transformer over a whole sequence: `tokens [B, L, D]` (step
/// encoding added), queries the last `T` positions. Returns `z_h [B, T, D]`.
pub fn history_sequence(
    net: &AgentNet,
    tokens: &Tensor,
    ep: &Tensor,
    t: i64,
    window: i64,
) -> Tensor {
    let l = tokens.size()[1];
    let dev = tokens.device();
    let pos = Tensor::arange(l, (Kind::Int64, dev));
    let full = history_mask(&pos, &pos, ep, ep, window);
    let enc = net.encoder.forward(tokens, tokens, &full);
    let q = tokens.narrow(1, l - t, t);
    let qmask = full.narrow(1, l - t, t);
    net.decoder.forward(&q, tokens, &enc, &qmask)
}
