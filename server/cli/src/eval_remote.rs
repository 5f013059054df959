//! `crona eval --remote-policy CMD`: a submission is a program that acts. crona starts a
//! private server whose evaluation sessions write to the result store, runs CMD with
//! `$CRONA_CONNECT` pointing at it (plus the `$CRONA_EVAL_*` variables `crona eval --help`
//! lists; with `--seeds`, once per seed with `$CRONA_EVAL_SEED`), and reports what the server
//! recorded. The program evaluates through the ordinary step API in any
//! language (`crona.eval.evaluate(..., backend="remote")` in Python); the server, not the
//! program, records the episodes.

use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, bail};
use crona_eval::leaderboard::team_name;
use crona_eval::{EvalRecord, Inserted, Submission};
use crona_server::{ResultSink, RunningServer, ServerConfig};

use super::serve::StoreSink;

/// The store, plus a list of what was recorded during this run.
struct Recording {
    store: StoreSink,
    seen: Mutex<Vec<(Submission, EvalRecord, Inserted)>>,
}

impl ResultSink for Recording {
    fn record(&self, submission: &Submission, record: &EvalRecord) -> Result<i64, String> {
        let stored = self.store.insert(submission, record)?;
        let id = stored.id;
        if let Ok(mut seen) = self.seen.lock() {
            seen.push((submission.clone(), record.clone(), stored));
        }
        Ok(id)
    }
}

/// Runs the policy program `command` (through `sh -c`) against a private evaluation server,
/// with `env` set, once per seed of `seeds` (`$CRONA_EVAL_SEED`), or once without a seed.
pub fn run(command: &str, env: &[(&str, String)], seeds: &[u64], store: &Path) -> Result<()> {
    let recording = Arc::new(Recording {
        store: StoreSink::open(store)?,
        seen: Mutex::new(Vec::new()),
    });
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free loopback port for the evaluation server")?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut config = ServerConfig::local();
    config.id = format!("eval-{}", std::process::id());
    config.net.listen = vec![endpoint.clone()];
    config.results = Some(recording.clone());
    let mut server = RunningServer::start(config).context("starting the evaluation server")?;
    let runs: Vec<Option<u64>> = if seeds.is_empty() {
        vec![None]
    } else {
        seeds.iter().copied().map(Some).collect()
    };
    let mut status = None;
    for seed in runs {
        let before = recording.seen.lock().map(|s| s.len()).unwrap_or_default();
        let mut child = Command::new("sh");
        child
            .arg("-c")
            .arg(command)
            .env("CRONA_CONNECT", &endpoint)
            .env_remove("CRONA_EVAL_SEED");
        for (k, v) in env {
            child.env(k, v);
        }
        let vars: Vec<String> = env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let seed_var = seed
            .map(|s| format!(" CRONA_EVAL_SEED={s}"))
            .unwrap_or_default();
        if let Some(s) = seed {
            child.env("CRONA_EVAL_SEED", s.to_string());
        }
        eprintln!(
            "crona eval: evaluation server {} on {endpoint}; running `{command}` with CRONA_CONNECT={endpoint} {}{seed_var}",
            server.id(),
            vars.join(" ")
        );
        let done = child
            .status()
            .with_context(|| format!("running the policy program `{command}`"))?;
        if let Some(want) = seed
            && let Ok(seen) = recording.seen.lock()
        {
            for (submission, _, _) in &seen[before..] {
                if submission.seed != Some(want) {
                    eprintln!(
                        "crona eval: warning: the program ran with CRONA_EVAL_SEED={want} but recorded {} seed {}; pass it on (crona.eval.evaluate(..., training_seed=int(os.environ[\"CRONA_EVAL_SEED\"]))) or one seed's evaluation replaces another's",
                        submission.method,
                        submission
                            .seed
                            .map_or_else(|| "none".to_string(), |s| s.to_string())
                    );
                }
            }
        }
        if !done.success() {
            status = Some(done);
            break;
        }
    }
    server.stop();
    let seen = recording.seen.lock().map(|s| s.clone()).unwrap_or_default();
    for (submission, record, stored) in &seen {
        let means = record.means();
        println!(
            "{:<20} seed {:<4} {:<10} team {:<6} succ {:>5.1} %  spl {:.3}  {} episodes  (evaluation {})",
            submission.method,
            submission
                .seed
                .map(|s| s.to_string())
                .unwrap_or_else(|| "-".into()),
            record.scene,
            team_name(&record.agent_sensors),
            100.0 * means[0],
            means[5],
            record.episodes.len(),
            stored.id
        );
        if let Some(old) = &stored.replaced {
            println!("  {old} (evaluation {} takes its place)", stored.id);
        }
    }
    if let Some(status) = status {
        bail!(
            "the policy program `{command}` failed ({status}); {} evaluation(s) were recorded before",
            seen.len()
        );
    }
    if seen.is_empty() {
        bail!(
            "the policy program `{command}` finished without completing an evaluation session; it must make evaluation sessions on $CRONA_CONNECT (e.g. crona.eval.evaluate(policy, backend=\"remote\"))"
        );
    }
    eprintln!(
        "crona eval: {} evaluation(s) stored in {}",
        seen.len(),
        store.display()
    );
    Ok(())
}
