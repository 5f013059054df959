//! The trainer's defaults against the paper's numbers in `docs/paper-numbers.toml` (each with
//! its tex line): PPO and model hyper-parameters, the budget, Table 2a's model sizes, the
//! Single-Agent's capacity and the paper's rotation into the agent frame. The simulator's
//! sections of the same file are checked by server/sim/tests/paper.rs.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use crona_train::config::{PAPER_ENV_STEPS, TrainConfig};
use crona_train::model::{self, AUDIO_SHAPE, INSTRUCTION_DIM, NUM_ACTIONS, POSE_FEATURES};
use crona_train::size::{self, PAPER_TABLE_2A};
use toml::Value;

fn paper() -> toml::Table {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/paper-numbers.toml");
    std::fs::read_to_string(&path)
        .expect("docs/paper-numbers.toml")
        .parse()
        .expect("docs/paper-numbers.toml parses")
}

fn f(v: &Value) -> f64 {
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("{v} is a number"))
}

fn i(v: &Value) -> i64 {
    v.as_integer()
        .unwrap_or_else(|| panic!("{v} is an integer"))
}

fn ints(v: &Value) -> Vec<i64> {
    v.as_array().expect("an array").iter().map(i).collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(f).collect()
}

fn config_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

#[test]
fn ppo_defaults_are_the_papers_hyper_parameters() {
    let p = paper();
    let t = p["ppo"].as_table().expect("[ppo]");
    let d = TrainConfig::default();
    let (ppo, m) = (&d.ppo, &d.model);
    assert_eq!(ppo.actor_lr, f(&t["actor_lr"]));
    assert_eq!(ppo.critic_lr, f(&t["critic_lr"]));
    assert_eq!(ppo.adam_eps, f(&t["adam_eps"]));
    assert_eq!(ppo.epochs as i64, i(&t["epochs"]));
    assert_eq!(ppo.minibatches as i64, i(&t["minibatches"]));
    assert_eq!(ppo.rollout_steps as i64, i(&t["rollout_steps"]));
    assert_eq!(ppo.clip, f(&t["clip"]));
    assert_eq!(ppo.value_clip, f(&t["value_clip"]));
    assert_eq!(ppo.mu, f(&t["mu"]));
    assert_eq!(m.belief_alpha, f(&t["belief_alpha"]));
    assert_eq!(ppo.entropy, f(&t["entropy"]));
    assert_eq!(ppo.gamma, f(&t["gamma"]));
    assert_eq!(ppo.gae_lambda, f(&t["gae_lambda"]));
    assert_eq!(ppo.max_grad_norm, f(&t["max_grad_norm"]));
    assert_eq!(m.cache_len, i(&t["cache_len"]));
    assert_eq!(
        ppo.normalize_advantage,
        t["normalize_advantage"].as_bool().expect("bool")
    );
}

#[test]
fn model_defaults_are_the_papers_architecture() {
    let p = paper();
    let t = p["model"].as_table().expect("[model]");
    let m = TrainConfig::default().model;
    // "Vision encoder hidden size 128": the depth ResNet's last stage (Linear(128·8·8, 64)).
    assert_eq!(m.resnet_channels[3], i(&t["vision_hidden"]));
    assert_eq!(m.audio_hidden, i(&t["audio_hidden"]));
    assert_eq!(m.d_model, i(&t["transformer_hidden"]));
    assert_eq!(m.heads, i(&t["heads"]));
    assert_eq!(i(&t["encoder_layers"]), 1, "one TransformerEncoderLayer");
    assert_eq!(i(&t["decoder_layers"]), 1, "one TransformerDecoderLayer");
    assert_eq!(INSTRUCTION_DIM, i(&p["sensors"]["instruction_dim"]));
    assert_eq!(m.instruction_out, i(&t["instruction_out"]));
    assert_eq!(POSE_FEATURES, i(&t["pose_in"]));
    assert_eq!(m.pose_out, i(&t["pose_out"]));
    assert_eq!(m.action_out, i(&t["action_out"]));
    assert_eq!(NUM_ACTIONS, i(&p["task"]["actions"]));
    assert_eq!(m.depth_input, i(&t["depth_input"]));
    assert_eq!(m.resnet_channels.to_vec(), ints(&t["resnet_channels"]));
    assert_eq!(m.depth_out, i(&t["depth_out"]));
    assert_eq!(model::depth_fc_in(&m), i(&t["depth_fc_in"]));
    assert_eq!(m.audio_channels.to_vec(), ints(&t["audio_channels"]));
    assert_eq!(model::AUDIO_KERNELS.to_vec(), ints(&t["audio_kernels"]));
    assert_eq!(model::AUDIO_STRIDES.to_vec(), ints(&t["audio_strides"]));
    assert_eq!(model::belief_fc_in(&m), i(&t["belief_fc_in"]));
    assert_eq!(
        AUDIO_SHAPE,
        [2, 65, 26],
        "the spectrogram the 4608 features come from"
    );
    assert_eq!(m.embed_size, i(&t["embed_size"]));
    // Every Table 2a embedding size builds a network.
    for e in ints(&t["embed_sizes"]) {
        let mut cfg = TrainConfig::default();
        cfg.model.embed_size = e;
        cfg.validate()
            .expect("a Table 2a embedding size is a valid config");
        size::model_size(&cfg).expect("builds");
    }
}

#[test]
fn the_default_budget_is_the_papers_500k_env_steps() {
    let p = paper();
    let t = p["budget"].as_table().expect("[budget]");
    let d = TrainConfig::default();
    assert_eq!(PAPER_ENV_STEPS, i(&t["env_steps"]) as u64);
    let b = d.budget();
    // 500 k env steps rounded up to whole updates of num_envs × 150 steps.
    let per_update = (d.env.num_envs * d.ppo.rollout_steps) as u64;
    assert_eq!(b.updates, PAPER_ENV_STEPS.div_ceil(per_update));
    assert_eq!(b.env_steps, b.updates * per_update);
    assert!(b.env_steps >= PAPER_ENV_STEPS && b.env_steps - PAPER_ENV_STEPS < per_update);
    assert_eq!(
        b.optimizer_steps,
        b.updates * (d.ppo.epochs * d.ppo.minibatches) as u64
    );
    // The table's 8000 updates are one knob away, and the budget says what they cost.
    let mut u = d.clone();
    u.run.updates = Some(i(&t["updates"]) as u64);
    u.validate().expect("run.updates alone is valid");
    assert_eq!(u.budget().updates, 8000);
    assert_eq!(u.budget().env_steps, 8000 * per_update);
    // Both at once is refused, with what to do.
    u.run.total_steps = Some(PAPER_ENV_STEPS);
    let e = u.validate().expect_err("both budgets").to_string();
    assert!(e.contains("not both"), "{e}");
}

#[test]
fn table_2a_sizes_match_the_paper() {
    let p = paper();
    let t = p["table2a"].as_table().expect("[table2a]");
    let tolerance = f(&t["tolerance"]);
    let sizes = ints(&t["embed_sizes"]);
    for (method, key) in [("crona", "crona_mib"), ("avla-collab", "avla_mib")] {
        let want = floats(&t[key]);
        let table = PAPER_TABLE_2A
            .iter()
            .find(|(m, _)| *m == method)
            .expect("in the code's table");
        for (k, &e) in sizes.iter().enumerate() {
            assert_eq!(
                table.1[k],
                (e, want[k]),
                "{method} e{e}: code's copy of Table 2a"
            );
            let path = config_dir().join(format!("ablation-embedding/ranch-{method}-e{e}.toml"));
            let cfg = TrainConfig::load(&path).expect("the Table 2a config");
            let got = size::model_size(&cfg).expect("size").mib();
            let ratio = got / want[k];
            assert!(
                (ratio - 1.0).abs() <= tolerance,
                "{method} e{e}: {got:.2} MiB against the paper's {:.2} (ratio {ratio:.3})",
                want[k]
            );
            assert_eq!(
                size::paper_size_mib(&crona_train::eval::method_name(&cfg), e),
                Some(want[k])
            );
        }
    }
}

#[test]
fn the_single_agent_is_a_large_monolithic_model() {
    // "a large monolithic model takes all available modalities as input" (tex 333): at least
    // the capacity of a two-agent full-modality team's encoders, on every scene's config.
    for scene in ["studio", "corridor", "apartment", "ranch", "maze"] {
        let load = |m: &str| {
            TrainConfig::load(&config_dir().join(format!("main/{scene}-{m}.toml"))).expect("config")
        };
        let single = size::model_size(&load("single")).expect("size");
        let avla = size::model_size(&load("avla-collab")).expect("size");
        assert_eq!(single.agents, 1);
        for part in [
            "vision encoder",
            "audio encoder",
            "belief predictor",
            "fusion",
            "history transformer",
        ] {
            assert!(
                single.component(part) >= avla.component(part),
                "{scene}: Single-Agent's {part} has {} parameters, the AVLA team's {}",
                single.component(part),
                avla.component(part)
            );
        }
    }
}

#[test]
fn belief_rotation_is_the_papers_agent_frame() {
    // T(θ)(g − p), T = [[cos θ, sin θ], [−sin θ, cos θ]] (tex 178): a goal 1 m ahead along the
    // heading reads (1, 0), one on the left (0, 1), whatever the heading.
    use tch::Tensor;
    let pi = std::f32::consts::PI;
    for (theta, goal, want) in [
        (pi / 2.0, [2.0f32, 4.0], [1.0f32, 0.0]),
        (0.0, [3.0, 3.0], [1.0, 0.0]),
        (0.0, [2.0, 4.0], [0.0, 1.0]),
        (pi, [1.0, 3.0], [1.0, 0.0]),
        (-pi / 2.0, [3.0, 3.0], [0.0, 1.0]),
    ] {
        let got = model::to_agent_frame(
            &Tensor::from_slice(&goal).view([1, 2]),
            &Tensor::from_slice(&[2.0f32, 3.0]).view([1, 2]),
            &Tensor::from_slice(&[theta]),
        );
        let got: Vec<f32> = Vec::try_from(got.view([-1])).expect("floats");
        for k in 0..2 {
            assert!(
                (got[k] - want[k]).abs() < 1e-6,
                "θ {theta}: {got:?} != {want:?}"
            );
        }
    }
}
