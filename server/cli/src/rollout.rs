//! `crona rollout` (in-process) and `crona client rollout` (remote): the conformance kit's
//! rollout (`crona_sim::env::rollout`; defined in schemas/README.md, "Conformance kit"). Plays
//! the seeded action stream, prints the spec and one SHA-256 over every batch; `--golden FILE`
//! plays every rollout of a golden file and compares; `--write-golden FILE` (in-process only)
//! recomputes a golden file's digests, the one way the goldens change.

use std::path::{Path, PathBuf};

use clap::Args;
use crona_sim::env::rollout::{Digest, GoldenFile, GoldenRollout, KIT_VERSION, rollout_traced};
use crona_sim::env::{EnvConfig, EnvSpec, SimVecEnv, TensorSpec, VecEnv};
use crona_sim::task::METRIC_NAMES;

/// What to roll out, and how to report it (shared by `crona rollout` and `crona client rollout`).
#[derive(Debug, Clone, Args)]
pub struct RolloutOptions {
    /// Benchmark scene (any case).
    #[arg(long, default_value = "studio")]
    scene: String,
    /// Team preset or per-agent sensors.
    #[arg(long, default_value = "crona")]
    team: String,
    /// Envs in all.
    #[arg(long, default_value_t = 4)]
    envs: usize,
    /// Seed of the reset and of the action stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Steps after the reset.
    #[arg(long, default_value_t = 64)]
    steps: usize,
    /// Episode horizon in steps (default: the scene's); a short one makes episodes end.
    #[arg(long)]
    horizon: Option<u32>,
    /// Give the env the centralized-training state group (digested too).
    #[arg(long)]
    state: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Also print each batch's own SHA-256 (batch 0 is the reset's): where two clients part.
    #[arg(long)]
    trace: bool,
    /// Play every rollout of this golden file (schemas/conformance/golden.json) and compare
    /// digests; exit status 1 on any mismatch. The other rollout flags are then unused.
    #[arg(long, value_name = "FILE")]
    golden: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct RolloutArgs {
    #[command(flatten)]
    options: RolloutOptions,
    /// Recompute every digest of this golden file in process and rewrite it (the rollouts it
    /// lists stay; add one with an empty "sha256" to have it filled). Goldens change only so.
    #[arg(long, value_name = "FILE", conflicts_with = "golden")]
    write_golden: Option<PathBuf>,
}

/// Makes the env a rollout runs on.
pub type Maker<'a> = dyn FnMut(&EnvConfig) -> anyhow::Result<Box<dyn VecEnv>> + 'a;

/// `crona rollout`.
pub fn run(args: RolloutArgs) -> anyhow::Result<()> {
    let mut make = |config: &EnvConfig| -> anyhow::Result<Box<dyn VecEnv>> {
        Ok(Box::new(SimVecEnv::new(config)?))
    };
    match &args.write_golden {
        Some(path) => write_golden(path, &mut make),
        None => play(&args.options, "in-process", &mut make),
    }
}

/// Plays what `options` ask for on envs from `make`: one rollout, or a golden file's.
pub fn play(options: &RolloutOptions, backend: &str, make: &mut Maker<'_>) -> anyhow::Result<()> {
    match &options.golden {
        Some(path) => check_golden(path, options.json, backend, make),
        None => one(options, backend, make),
    }
}

fn entry(options: &RolloutOptions) -> GoldenRollout {
    GoldenRollout {
        scene: options.scene.clone(),
        team: options.team.clone(),
        envs: options.envs,
        seed: options.seed,
        steps: options.steps,
        horizon: options.horizon,
        state: options.state,
        scene_hash: String::new(),
        digest: Digest::default(),
    }
}

/// Plays one rollout; the spec it ran on and its digest.
fn roll(
    entry: &GoldenRollout,
    trace: bool,
    make: &mut Maker<'_>,
) -> anyhow::Result<(EnvSpec, Digest)> {
    anyhow::ensure!(entry.envs > 0, "--envs must be > 0");
    let mut env = make(&entry.config()?)?;
    let digest = rollout_traced(env.as_mut(), entry.seed, entry.steps, trace)?;
    Ok((env.spec().clone(), digest))
}

fn tensor_json(t: &TensorSpec) -> serde_json::Value {
    serde_json::json!({"name": t.name, "dtype": t.dtype.name(), "shape": t.shape, "agents": t.agents})
}

fn tensor_line(t: &TensorSpec) -> String {
    let agents = t
        .agents
        .as_ref()
        .map_or(String::new(), |a| format!(" agents {a:?}"));
    format!("{} {} {:?}{agents}", t.name, t.dtype.name(), t.shape)
}

fn one(options: &RolloutOptions, backend: &str, make: &mut Maker<'_>) -> anyhow::Result<()> {
    let e = entry(options);
    let (spec, d) = roll(&e, options.trace, make)?;
    if options.json {
        let mut out = serde_json::json!({
            "kit_version": KIT_VERSION, "backend": backend, "scene": spec.scene, "team": e.team,
            "envs": e.envs, "seed": e.seed, "steps": e.steps, "horizon": spec.horizon,
            "state": e.state, "scene_hash": spec.scene_hash,
            "spec": {
                "num_agents": spec.num_agents,
                "observations": spec.observations.iter().map(tensor_json).collect::<Vec<_>>(),
                "state": spec.state.iter().map(tensor_json).collect::<Vec<_>>(),
                "metrics": METRIC_NAMES,
            },
        });
        if let (Some(o), serde_json::Value::Object(digest)) =
            (out.as_object_mut(), serde_json::to_value(&d)?)
        {
            o.extend(digest);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "rollout ({backend}): {} {}, {} envs × {} agents, seed {}, {} steps, horizon {} (scene {})",
        spec.scene, e.team, e.envs, spec.num_agents, e.seed, e.steps, spec.horizon, spec.scene_hash
    );
    let list = |ts: &[TensorSpec]| match ts {
        [] => "none".to_string(),
        _ => ts.iter().map(tensor_line).collect::<Vec<_>>().join("; "),
    };
    println!("  observations: {}", list(&spec.observations));
    println!("  state: {}", list(&spec.state));
    println!("  metrics: {}", METRIC_NAMES.join(", "));
    for (i, h) in d.batch_sha256.iter().enumerate() {
        println!("  batch {i:>4} {h}");
    }
    println!(
        "{} batches, {} bytes; episodes ended: {} terminated, {} truncated",
        d.batches, d.bytes, d.terminated, d.truncated
    );
    println!("sha256 {}", d.sha256);
    Ok(())
}

fn read_golden(path: &Path) -> anyhow::Result<GoldenFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    GoldenFile::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn check_golden(
    path: &Path,
    json: bool,
    backend: &str,
    make: &mut Maker<'_>,
) -> anyhow::Result<()> {
    let file = read_golden(path)?;
    let mut failed = 0usize;
    let mut rows = Vec::new();
    for g in &file.rollouts {
        let (spec, d) = roll(g, false, make)?;
        let ok = d.sha256 == g.digest.sha256;
        failed += usize::from(!ok);
        if json {
            rows.push(serde_json::json!({"rollout": g.label(), "ok": ok,
                "expected": g.digest.sha256, "got": d.sha256}));
            continue;
        }
        if ok {
            println!("ok    {}  {}", g.label(), d.sha256);
        } else {
            println!("FAIL  {}", g.label());
            println!("      expected {}", g.digest.sha256);
            println!("      got      {}", d.sha256);
            if !g.scene_hash.is_empty() && g.scene_hash != spec.scene_hash {
                println!(
                    "      the scene changed: golden made on {}, this is {}",
                    g.scene_hash, spec.scene_hash
                );
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    if failed > 0 {
        eprintln!(
            "{failed} of {} rollouts differ from {} ({backend}); `crona rollout --trace` with the \
             rollout's flags prints each batch's digest to find where",
            file.rollouts.len(),
            path.display()
        );
        return Err(super::Exit(1).into());
    }
    if !json {
        println!("all {} rollouts match ({backend})", file.rollouts.len());
    }
    Ok(())
}

fn write_golden(path: &Path, make: &mut Maker<'_>) -> anyhow::Result<()> {
    let mut file = read_golden(path)?;
    for g in &mut file.rollouts {
        let (spec, d) = roll(g, false, make)?;
        let changed = d.sha256 != g.digest.sha256;
        println!(
            "{}  {}  {}",
            if changed { "new " } else { "same" },
            g.label(),
            d.sha256
        );
        if d.terminated == 0 || d.truncated == 0 {
            eprintln!(
                "warning: {} ends {} episodes by termination and {} by truncation; a golden \
                 should have both (more steps, a shorter horizon or another seed)",
                g.label(),
                d.terminated,
                d.truncated
            );
        }
        g.scene_hash = spec.scene_hash;
        g.digest = d;
    }
    std::fs::write(path, file.to_text())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}
