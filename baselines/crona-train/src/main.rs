//! `crona-train`: train a crona team, evaluate a checkpoint, or plot training curves.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use crona_train::env::Backend;
use crona_train::{RunOptions, TrainConfig, Trainer};

#[derive(Parser)]
#[command(
    name = "crona-train",
    version,
    about = "Train CRONA and the paper's baselines on crona; plot curves"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Overrides of the config's `[run]` host settings (`crona_train::host`).
#[derive(Args, Clone, Copy, Debug, Default)]
struct HostArgs {
    /// Torch intra-op threads (overrides run.threads; default: the CPUs this process may use).
    #[arg(long)]
    threads: Option<usize>,
    /// Torch inter-op threads (overrides run.interop_threads; default 1).
    #[arg(long)]
    interop_threads: Option<usize>,
    /// Give freed large blocks back to the kernel at once, as glibc does by default
    /// (run.reuse_freed_memory = false).
    #[arg(long)]
    system_malloc: bool,
}

impl HostArgs {
    fn apply(self, run: &mut crona_train::config::RunSection) {
        if let Some(t) = self.threads {
            run.threads = t;
        }
        if let Some(t) = self.interop_threads {
            run.interop_threads = t;
        }
        if self.system_malloc {
            run.reuse_freed_memory = false;
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Train from a config (TOML or JSON; see baselines/configs/).
    Train {
        /// Config file.
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "local")]
        backend: Backend,
        /// Overrides run.seed.
        #[arg(long)]
        seed: Option<u64>,
        /// cpu, cuda or cuda:N.
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Run directory (metrics.jsonl, checkpoint.safetensors, config.toml, state.json).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Resume the run in this directory (its config.toml wins over --config).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// The budget in env steps (summed over envs): overrides run.total_steps and run.updates.
        #[arg(long, conflicts_with = "updates")]
        steps: Option<u64>,
        /// The budget in PPO updates: overrides run.updates and run.total_steps.
        #[arg(long)]
        updates: Option<u64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        host: HostArgs,
    },
    /// Write one real rollout, the weights, losses and gradients (safetensors) and time full
    /// train steps: the input of the PyTorch parity test and benchmark.
    #[command(hide = true)]
    DumpStep {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "cpu")]
        device: String,
        #[arg(long, default_value_t = 0)]
        warmup: usize,
        #[arg(long, default_value_t = 0)]
        iters: usize,
        #[arg(long)]
        seed: Option<u64>,
        #[command(flatten)]
        host: HostArgs,
    },
    /// Time full train steps on a dump-step directory's weights and rollout, and rollouts of
    /// the config's env with those weights; prints one JSON line (times and CPU time).
    #[command(hide = true)]
    TimeSteps {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        dump: PathBuf,
        #[arg(long, default_value = "cpu")]
        device: String,
        #[arg(long, default_value_t = 0)]
        warmup: usize,
        #[arg(long, default_value_t = 1)]
        iters: usize,
        /// Rollouts to time after one untimed one (0: none).
        #[arg(long, default_value_t = 0)]
        rollouts: usize,
        #[command(flatten)]
        host: HostArgs,
    },
    /// Parameter count and fp32 MiB of a config's networks per component and agent, beside the
    /// paper's Table 2a size where the config is one of its cells; and the training budget.
    Info {
        /// Config files (TOML or JSON); none: the defaults.
        #[arg(long, num_args = 1..)]
        config: Vec<PathBuf>,
        /// One JSON object per config instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Success rate, return and SPL of the uniform random policy on a config's env.
    Random {
        #[arg(long)]
        config: PathBuf,
        #[arg(long, default_value_t = 500)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Evaluate a checkpoint on the benchmark's fixed evaluation episodes (every val episode
    /// of each scene once, in order) and write the submission and records as JSON.
    Eval {
        /// Run directory with config.toml and checkpoint.safetensors.
        #[arg(long)]
        checkpoint: PathBuf,
        /// Comma-separated benchmark scenes, or `all` (default: the run config's scene).
        #[arg(long)]
        scenes: Option<String>,
        /// deterministic (argmax) or sampled (drawn from the policy).
        #[arg(long, default_value = "deterministic")]
        mode: crona_eval::PolicyMode,
        /// Parallel envs per scene (default: min(16, the scene's episodes)).
        #[arg(long)]
        envs: Option<usize>,
        /// Seed of torch's RNG for sampled actions.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// cpu, cuda or cuda:N.
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Write the JSON here (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Method name on the leaderboard (default: the config's name without the scene).
        #[arg(long)]
        method: Option<String>,
        /// No progress bar or per-scene summary.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        host: HostArgs,
    },
    /// Plot return and success curves against agent-steps into a PNG. Runs with the same label
    /// and the same `trainer` are one line, averaged over seeds; different trainers are never
    /// merged.
    Plot {
        /// Run directories (label: the config's name, else the directory's name) or
        /// `.jsonl` files (label: the file's name), without a trailing `-sN` seed suffix.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
        /// EMA smoothing weight of the previous value.
        #[arg(long, default_value_t = 0.9)]
        smooth: f64,
        /// Reference line on the success panel, LABEL=VALUE (repeatable), e.g. random=0.08.
        #[arg(long = "reference")]
        references: Vec<crona_train::plot::Reference>,
    },
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Train {
            config,
            backend,
            seed,
            device,
            out,
            resume,
            steps,
            updates,
            quiet,
            host,
        } => {
            let (mut cfg, out, resume) = match resume {
                Some(dir) => (TrainConfig::load(&dir.join("config.toml"))?, dir, true),
                None => {
                    let cfg = match &config {
                        Some(p) => TrainConfig::load(p)?,
                        None => TrainConfig::default(),
                    };
                    let out = out.unwrap_or_else(|| {
                        PathBuf::from("runs").join(format!(
                            "{}-s{}",
                            cfg.name,
                            seed.unwrap_or(cfg.run.seed)
                        ))
                    });
                    (cfg, out, false)
                }
            };
            if let Some(s) = seed {
                cfg.run.seed = s;
            }
            if let Some(s) = steps {
                (cfg.run.total_steps, cfg.run.updates) = (Some(s), None);
            }
            if let Some(u) = updates {
                (cfg.run.total_steps, cfg.run.updates) = (None, Some(u));
            }
            host.apply(&mut cfg.run);
            cfg.validate()?;
            let device = crona_train::parse_device(&device)?;
            crona_train::host::setup(&cfg.run, device);
            let env = crona_train::env::open(&cfg.env, backend, cfg.run.seed)?;
            let seed = cfg.run.seed;
            let mut trainer = Trainer::new(cfg, env, device, seed)?;
            trainer.backend = format!("{backend:?}").to_lowercase();
            eprintln!("crona-train: {} → {}", trainer.config.name, out.display());
            let stats = crona_train::run::run(
                trainer,
                &RunOptions {
                    out: out.clone(),
                    progress: !quiet,
                    resume,
                },
            )?;
            if let Some(last) = stats.last() {
                eprintln!(
                    "done: {} steps, {} episodes, {:.0} s",
                    last.step, last.episodes, last.wall_s
                );
            }
            Ok(())
        }
        Command::DumpStep {
            config,
            out,
            device,
            warmup,
            iters,
            seed,
            host,
        } => {
            let mut cfg = TrainConfig::load(&config)?;
            if let Some(s) = seed {
                cfg.run.seed = s;
            }
            host.apply(&mut cfg.run);
            let device = crona_train::parse_device(&device)?;
            crona_train::host::setup(&cfg.run, device);
            let env = crona_train::env::open(&cfg.env, Backend::Local, cfg.run.seed)?;
            let seed = cfg.run.seed;
            let mut trainer = Trainer::new(cfg, env, device, seed)?;
            let v = crona_train::dump::dump_step(&mut trainer, &out, warmup, iters)?;
            println!(
                "{}",
                serde_json::to_string(&serde_json::json!({
                    "losses": v["losses"], "step_ms_median": v["step_ms_median"], "rollout_s": v["rollout_s"], "rollout_env_s": v["rollout_env_s"]
                }))?
            );
            Ok(())
        }
        Command::TimeSteps {
            config,
            dump,
            device,
            warmup,
            iters,
            rollouts,
            host,
        } => {
            let mut cfg = TrainConfig::load(&config)?;
            host.apply(&mut cfg.run);
            let device = crona_train::parse_device(&device)?;
            let host = crona_train::host::setup(&cfg.run, device);
            let env = crona_train::env::open(&cfg.env, Backend::Local, cfg.run.seed)?;
            let seed = cfg.run.seed;
            let mut trainer = Trainer::new(cfg, env, device, seed)?;
            let timing =
                crona_train::dump::time_steps(&mut trainer, &dump, warmup, iters, rollouts)?;
            println!(
                "{}",
                serde_json::to_string(&serde_json::json!({ "host": host, "timing": timing }))?
            );
            Ok(())
        }
        Command::Info { config, json } => {
            let configs: Vec<(String, TrainConfig)> = if config.is_empty() {
                vec![("defaults".into(), TrainConfig::default())]
            } else {
                config
                    .iter()
                    .map(|p| Ok((p.display().to_string(), TrainConfig::load(p)?)))
                    .collect::<Result<_>>()?
            };
            for (label, cfg) in &configs {
                if json {
                    let mut record = crona_train::size::run_record(cfg)?;
                    record["config"] = label.as_str().into();
                    println!("{record}");
                } else {
                    let size = crona_train::size::model_size(cfg)?;
                    print!("{}", crona_train::size::report(label, cfg, &size));
                }
            }
            Ok(())
        }
        Command::Random {
            config,
            episodes,
            seed,
        } => {
            let cfg = TrainConfig::load(&config)?;
            let r = crona_train::random::random_policy(&cfg, episodes, seed)?;
            println!("{}", serde_json::to_string(&r)?);
            Ok(())
        }
        Command::Eval {
            checkpoint,
            scenes,
            mode,
            envs,
            seed,
            device,
            out,
            method,
            quiet,
            host,
        } => {
            use crona_train::checkpoint::Checkpoint;
            use crona_train::eval::{self, EvalOptions};
            if envs == Some(0) {
                anyhow::bail!("--envs must be at least 1");
            }
            let ckpt = Checkpoint::open(&checkpoint)?;
            let device = crona_train::parse_device(&device)?;
            let mut run = ckpt.config.run.clone();
            host.apply(&mut run);
            crona_train::host::setup(&run, device);
            let opts = EvalOptions {
                scenes: eval::parse_scenes(scenes.as_deref(), &ckpt.config)?,
                mode,
                envs,
                seed,
                device,
                method,
                progress: !quiet,
            };
            let output = eval::evaluate(&ckpt, &opts, |r| {
                if !quiet {
                    let m = r.record.means();
                    eprintln!(
                        "{}: {} episodes, succ {:.1} %, spl {:.3}, {:.1} s",
                        r.record.scene,
                        r.record.episodes.len(),
                        100.0 * m[0],
                        m[5],
                        r.wall_s
                    );
                }
            })?;
            let json = serde_json::to_string_pretty(&output)?;
            match out {
                Some(path) => {
                    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                        std::fs::create_dir_all(dir)?;
                    }
                    std::fs::write(&path, json + "\n")
                        .map_err(|e| anyhow::anyhow!("--out {}: {e}", path.display()))?;
                }
                None => println!("{json}"),
            }
            Ok(())
        }
        Command::Plot {
            runs,
            out,
            smooth,
            references,
        } => crona_train::plot::plot_runs_with(&runs, &out, smooth, &references),
    }
}
