//! How big a config's networks are: parameters per component and agent, as fp32 MiB (the
//! paper's Table 2a "Size" = parameters × 4 / 2²⁰), beside the paper's sizes where the config
//! is one of Table 2a's cells.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::Result;
use tch::{Device, nn};

use crate::config::TrainConfig;
use crate::model::{AgentKind, TeamNet};

/// The paper's Table 2a (tex 584, 590): model size in MiB on Ranch at each embedding size.
pub const PAPER_TABLE_2A: [(&str, [(i64, f64); 4]); 2] = [
    (
        "crona",
        [(60, 27.11), (100, 28.04), (140, 28.98), (180, 29.92)],
    ),
    (
        "avla-collab",
        [(60, 36.95), (100, 37.89), (140, 38.83), (180, 39.76)],
    ),
];

/// The parts a size is reported in, in network order.
pub const COMPONENTS: [&str; 8] = [
    "vision encoder",
    "audio encoder",
    "belief predictor",
    "input encoders",
    "fusion",
    "history transformer",
    "policy head",
    "critic",
];

/// Parameter counts of one config's team.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSize {
    /// (component, agent or None for the critic) → parameters.
    pub parts: BTreeMap<(usize, Option<usize>), u64>,
    pub agents: usize,
    pub total: u64,
}

impl ModelSize {
    /// Parameters of one component summed over agents.
    pub fn component(&self, name: &str) -> u64 {
        let Some(c) = COMPONENTS.iter().position(|&n| n == name) else {
            return 0;
        };
        self.parts
            .iter()
            .filter(|((k, _), _)| *k == c)
            .map(|(_, &p)| p)
            .sum()
    }

    /// fp32 MiB of the whole team.
    pub fn mib(&self) -> f64 {
        crona_eval::params_mib(self.total)
    }
}

/// Which component a parameter belongs to, from its path (`agent1.depth.resnet.stem.weight`).
fn component_of(path: &str) -> (usize, Option<usize>) {
    let mut parts = path.split('.');
    let head = parts.next().unwrap_or_default();
    let agent = head.strip_prefix("agent").and_then(|a| a.parse().ok());
    let part = parts.next().unwrap_or_default();
    let name = match (agent, part) {
        (None, _) => "critic",
        (_, "depth") => "vision encoder",
        (_, "audio") => "audio encoder",
        (_, "belief") => "belief predictor",
        (_, "instruction" | "pose" | "action") => "input encoders",
        (_, "fuse1" | "fuse2") => "fusion",
        (_, "encoder" | "decoder") => "history transformer",
        _ => "policy head",
    };
    let c = COMPONENTS.iter().position(|&n| n == name).unwrap_or(0);
    (c, agent)
}

/// Builds `config`'s networks on the CPU (no env needed) and counts their parameters.
pub fn model_size(config: &TrainConfig) -> Result<ModelSize> {
    let team = crate::env::team(&config.env)?;
    let kinds: Vec<AgentKind> = team.iter().map(|s| AgentKind::of(*s)).collect();
    let vs = nn::VarStore::new(Device::Cpu);
    let _net = TeamNet::new(&vs.root(), &kinds, &config.model);
    let mut parts = BTreeMap::new();
    let mut total = 0;
    for (name, t) in vs.variables() {
        let n = t.numel() as u64;
        *parts.entry(component_of(&name)).or_insert(0) += n;
        total += n;
    }
    Ok(ModelSize {
        parts,
        agents: kinds.len(),
        total,
    })
}

/// What a run directory records of its model and budget (`model.json`): parameters per
/// component, fp32 MiB, the paper's size where it is a Table 2a cell, the planned budget.
pub fn run_record(config: &TrainConfig) -> Result<serde_json::Value> {
    let size = model_size(config)?;
    let method = crate::eval::method_name(config);
    let components: serde_json::Map<String, serde_json::Value> = COMPONENTS
        .iter()
        .map(|&c| (c, size.component(c)))
        .filter(|&(_, params)| params > 0)
        .map(|(c, params)| (c.to_string(), params.into()))
        .collect();
    Ok(serde_json::json!({
        "method": method,
        "params": size.total,
        "mib": size.mib(),
        "paper_mib": paper_size_mib(&method, config.model.embed_size),
        "components": components,
        "budget": config.budget(),
    }))
}

/// The paper's size of a Table 2a cell: the method (config name without the `-eNN`
/// suffix) and the embedding size, when the config is one.
pub fn paper_size_mib(method: &str, embed_size: i64) -> Option<f64> {
    let base = method.split("-e").next().unwrap_or(method);
    PAPER_TABLE_2A
        .iter()
        .find(|(m, _)| *m == base)
        .and_then(|(_, cells)| cells.iter().find(|(e, _)| *e == embed_size))
        .map(|&(_, mib)| mib)
}

/// The `crona-train info` report of one config: a table of components × agents, the total,
/// and the paper's size beside it for a Table 2a cell.
pub fn report(label: &str, config: &TrainConfig, size: &ModelSize) -> String {
    let mut out = String::new();
    let b = config.budget();
    let _ = writeln!(
        out,
        "{label}: team {} on {}, embed_size {}",
        config.env.team, config.env.scene, config.model.embed_size
    );
    let _ = write!(out, "  {:<22}", "component");
    for a in 0..size.agents {
        let _ = write!(out, "{:>12}", format!("agent {a}"));
    }
    let _ = writeln!(out, "{:>12}{:>10}", "team", "MiB");
    for (c, name) in COMPONENTS.iter().enumerate() {
        let total = size.component(name);
        if total == 0 {
            continue;
        }
        let _ = write!(out, "  {name:<22}");
        for a in 0..size.agents {
            let p = size.parts.get(&(c, Some(a))).copied().unwrap_or(0);
            let _ = write!(
                out,
                "{:>12}",
                if p == 0 { "—".into() } else { p.to_string() }
            );
        }
        let _ = writeln!(out, "{total:>12}{:>10.2}", crona_eval::params_mib(total));
    }
    let _ = writeln!(
        out,
        "  {:<22}{:>w$}{:>12}{:>10.2}",
        "total",
        "",
        size.total,
        size.mib(),
        w = 12 * size.agents
    );
    let method = crate::eval::method_name(config);
    if let Some(paper) = paper_size_mib(&method, config.model.embed_size) {
        let _ = writeln!(
            out,
            "  paper (Table 2a): {paper:.2} MiB; crona / paper = {:.3}",
            size.mib() / paper
        );
    }
    let _ = writeln!(
        out,
        "  budget: {} env steps = {} updates × {} envs × {} steps; {} optimizer steps",
        b.env_steps, b.updates, config.env.num_envs, config.ppo.rollout_steps, b.optimizer_steps
    );
    out
}
