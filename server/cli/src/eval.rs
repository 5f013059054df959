//! `crona eval`: evaluate policies on the benchmark's fixed evaluation episodes and store the
//! results. A crona-train checkpoint is evaluated by the `crona-train eval` binary (libtorch
//! stays out of the `crona` build); its JSON (submission + one record per scene) is read back
//! and every record goes into the result store.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use crona_eval::leaderboard::team_name;
use crona_eval::store::{self, Store};
use crona_eval::{EvalRecord, PolicyMode, Submission};
use crona_sim::task::METRIC_NAMES;
use serde::Deserialize;

use super::train::find_trainer;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// crona-train run directory (config.toml + checkpoint.safetensors); with --seeds it may
    /// contain `{seed}`, replaced by each seed.
    #[arg(
        long,
        required_unless_present = "remote_policy",
        conflicts_with = "remote_policy"
    )]
    checkpoint: Option<String>,
    /// A policy program (run with `sh -c`) that evaluates through evaluation sessions on
    /// $CRONA_CONNECT, in any language (e.g. `python my_policy.py` calling
    /// crona.eval.evaluate(..., backend="remote")); crona starts a private evaluation server
    /// that records every episode into the store. The program's environment:
    /// CRONA_CONNECT (the server's endpoint), CRONA_EVAL_SCENES (--scenes, default `all`),
    /// CRONA_EVAL_TEAM (--team, when given), CRONA_EVAL_MODE (--mode),
    /// CRONA_EVAL_METHOD (--method, when given), CRONA_EVAL_ENVS (--envs, when given) and
    /// CRONA_EVAL_SEED (with --seeds the program runs once per seed, with that seed).
    #[arg(long, value_name = "CMD")]
    remote_policy: Option<String>,
    /// Training seeds, comma-separated: evaluates the checkpoint of each (`{seed}` in
    /// --checkpoint), or runs --remote-policy once per seed with $CRONA_EVAL_SEED.
    #[arg(long, value_delimiter = ',')]
    seeds: Vec<u64>,
    /// Comma-separated benchmark scenes, or `all` (default: each run config's scene).
    #[arg(long)]
    scenes: Option<String>,
    /// deterministic (argmax) or sampled.
    #[arg(long, default_value = "deterministic")]
    mode: PolicyMode,
    /// Parallel envs per scene (default: min(16, the scene's episodes)).
    #[arg(long)]
    envs: Option<usize>,
    /// Result store (default: $CRONA_STORE, else ~/.local/share/crona/results.sqlite).
    #[arg(long)]
    store: Option<PathBuf>,
    /// Method name on the leaderboard (default: the run config's name without the scene).
    #[arg(long)]
    method: Option<String>,
    /// The team for --remote-policy ($CRONA_EVAL_TEAM: a preset single, vla, ala, avla,
    /// crona, or per-agent sensors); a checkpoint is evaluated with the team it was trained
    /// with.
    #[arg(long, conflicts_with = "checkpoint")]
    team: Option<String>,
    /// cpu, cuda or cuda:N (for crona-train; a --remote-policy program picks its own).
    #[arg(long, default_value = "cpu", conflicts_with = "remote_policy")]
    device: String,
}

/// Where an evaluated policy comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
enum PolicySource {
    /// A crona-train run directory, evaluated by `crona-train eval`.
    Checkpoint {
        dir: PathBuf,
        /// The seed it was asked for with --seeds.
        seed: Option<u64>,
    },
    // `--remote-policy CMD` is not a source here: the program makes its own evaluation
    // sessions, recorded by the server that `eval_remote` starts.
}

impl PolicySource {
    fn describe(&self) -> String {
        match self {
            PolicySource::Checkpoint { dir, .. } => dir.display().to_string(),
        }
    }
}

/// What `crona-train eval` writes.
#[derive(Debug, Deserialize)]
struct EvalOutput {
    submission: Submission,
    records: Vec<EvalRecord>,
}

/// The sources --checkpoint and --seeds name.
fn sources(args: &EvalArgs) -> Result<Vec<PolicySource>> {
    let Some(checkpoint) = args.checkpoint.as_deref() else {
        bail!(
            "give --checkpoint DIR (a crona-train run) or --remote-policy CMD (a policy program)"
        );
    };
    let templated = checkpoint.contains("{seed}");
    if args.seeds.is_empty() {
        if templated {
            bail!("--checkpoint {checkpoint} contains {{seed}}: give the seeds with --seeds 0,1,2");
        }
        return Ok(vec![PolicySource::Checkpoint {
            dir: PathBuf::from(checkpoint),
            seed: None,
        }]);
    }
    if !templated && args.seeds.len() > 1 {
        bail!(
            "--seeds {} with one --checkpoint {}: write {{seed}} where the seed goes in the run directory (e.g. runs/crona-s{{seed}})",
            args.seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(","),
            checkpoint
        );
    }
    Ok(args
        .seeds
        .iter()
        .map(|&s| PolicySource::Checkpoint {
            dir: PathBuf::from(checkpoint.replace("{seed}", &s.to_string())),
            seed: Some(s),
        })
        .collect())
}

/// Evaluates one source into a submission and its records.
fn evaluate(source: &PolicySource, args: &EvalArgs, scratch: &Path) -> Result<EvalOutput> {
    match source {
        PolicySource::Checkpoint { dir, seed } => {
            let out = run_trainer_eval(dir, args, scratch)?;
            if let (Some(want), Some(got)) = (seed, out.submission.seed)
                && *want != got
            {
                eprintln!(
                    "crona eval: warning: {} was trained with seed {got}, not {want} (its run state's seed is stored)",
                    dir.display()
                );
            }
            Ok(out)
        }
    }
}

/// Runs `crona-train eval --checkpoint DIR ... --out JSON` and reads the JSON back.
fn run_trainer_eval(dir: &Path, args: &EvalArgs, scratch: &Path) -> Result<EvalOutput> {
    let Some(trainer) = find_trainer() else {
        bail!(
            "`crona eval` of a checkpoint runs the crona-train binary (it needs libtorch, so the default crona build leaves it out), \
             and none was found (looked at $CRONA_TRAIN_BIN, beside this executable, target/release (scripts/build-train), PATH). \
             Build it with `scripts/build-train`"
        );
    };
    let json = scratch.join("eval.json");
    let _ = std::fs::remove_file(&json);
    let mut cmd = Command::new(&trainer);
    cmd.arg("eval")
        .arg("--checkpoint")
        .arg(dir)
        .args(["--mode", args.mode.name(), "--device", &args.device])
        .arg("--out")
        .arg(&json);
    if let Some(s) = &args.scenes {
        cmd.args(["--scenes", s]);
    }
    if let Some(n) = args.envs {
        cmd.args(["--envs", &n.to_string()]);
    }
    if let Some(m) = &args.method {
        cmd.args(["--method", m]);
    }
    let status = cmd
        .status()
        .with_context(|| format!("running {}", trainer.display()))?;
    super::train::exit_of(status, "crona-train eval")?;
    let text = std::fs::read_to_string(&json)
        .with_context(|| format!("reading {} (written by crona-train eval)", json.display()))?;
    let _ = std::fs::remove_file(&json);
    let out: EvalOutput = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not the output of crona-train eval (is crona-train older than this crona?)",
            json.display()
        )
    })?;
    if out.records.is_empty() {
        bail!("crona-train eval of {} returned no records", dir.display());
    }
    Ok(out)
}

/// The mean of metric `name` over a record's episodes.
fn mean(record: &EvalRecord, name: &str) -> f64 {
    let k = METRIC_NAMES
        .iter()
        .position(|m| *m == name)
        .unwrap_or_default();
    record.means()[k]
}

pub fn run(args: EvalArgs) -> Result<()> {
    if args.envs == Some(0) {
        bail!("--envs must be at least 1");
    }
    let store_path = args.store.clone().unwrap_or_else(store::default_path);
    if let Some(command) = &args.remote_policy {
        let mut env = vec![
            (
                "CRONA_EVAL_SCENES",
                args.scenes.clone().unwrap_or_else(|| "all".into()),
            ),
            ("CRONA_EVAL_MODE", args.mode.name().to_string()),
        ];
        if let Some(team) = &args.team {
            crona_sim::sensors::parse_team(team).map_err(|e| anyhow::anyhow!("--team: {e}"))?;
            env.push(("CRONA_EVAL_TEAM", team.clone()));
        }
        if let Some(m) = &args.method {
            env.push(("CRONA_EVAL_METHOD", m.clone()));
        }
        if let Some(n) = args.envs {
            env.push(("CRONA_EVAL_ENVS", n.to_string()));
        }
        return super::eval_remote::run(command, &env, &args.seeds, &store_path);
    }
    let sources = sources(&args)?;
    let mut store = Store::open(&store_path)?;
    let scratch = std::env::temp_dir().join(format!("crona-eval-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).with_context(|| format!("creating {}", scratch.display()))?;
    let result = (|| -> Result<()> {
        for source in &sources {
            let out = evaluate(source, &args, &scratch)
                .with_context(|| format!("evaluating {}", source.describe()))?;
            let s = &out.submission;
            for record in &out.records {
                let stored = store.insert(s, record).with_context(|| {
                    format!(
                        "storing the {} evaluation of {}",
                        record.scene,
                        source.describe()
                    )
                })?;
                println!(
                    "{:<16} seed {:<4} {:<10} team {:<6} succ {:5.1} %  spl {:.3}  {:>4} episodes  {}  (#{})",
                    s.method,
                    s.seed.map_or_else(|| "-".to_string(), |x| x.to_string()),
                    record.scene,
                    team_name(&record.agent_sensors),
                    100.0 * mean(record, "succ"),
                    mean(record, "spl"),
                    record.episodes.len(),
                    record.policy_mode,
                    stored.id,
                );
                if let Some(old) = &stored.replaced {
                    println!("  {old} (evaluation {} takes its place)", stored.id);
                }
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    result?;
    eprintln!("stored in {}", store_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(checkpoint: &str, seeds: &[u64]) -> EvalArgs {
        EvalArgs {
            checkpoint: Some(checkpoint.into()),
            remote_policy: None,
            seeds: seeds.to_vec(),
            scenes: None,
            mode: PolicyMode::Deterministic,
            envs: None,
            store: None,
            method: None,
            team: None,
            device: "cpu".into(),
        }
    }

    #[test]
    fn seeds_expand_the_checkpoint_template() {
        let s = sources(&args("runs/crona-s{seed}", &[0, 2])).expect("two seeds");
        assert_eq!(
            s,
            vec![
                PolicySource::Checkpoint {
                    dir: "runs/crona-s0".into(),
                    seed: Some(0)
                },
                PolicySource::Checkpoint {
                    dir: "runs/crona-s2".into(),
                    seed: Some(2)
                },
            ]
        );
        let one = sources(&args("runs/x", &[])).expect("one run");
        assert_eq!(
            one,
            vec![PolicySource::Checkpoint {
                dir: "runs/x".into(),
                seed: None
            }]
        );
        let err = sources(&args("runs/crona-s{seed}", &[])).expect_err("a template needs seeds");
        assert!(err.to_string().contains("--seeds"), "{err}");
        let err = sources(&args("runs/x", &[0, 1])).expect_err("seeds need a template");
        assert!(err.to_string().contains("{seed}"), "{err}");
    }
}
