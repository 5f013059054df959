//! `crona eval --remote-policy CMD`: a submission is a program that acts. crona starts a
//! private server whose evaluation sessions write to the result store, runs CMD with
//! `$CRONA_CONNECT` pointing at it (plus `$CRONA_EVAL_SCENES` and `$CRONA_EVAL_METHOD`), and
//! reports what the server recorded. The program evaluates through the ordinary step API in any
//! language (`crona.eval.evaluate(..., backend="remote")` in Python); the server, not the
//! program, records the episodes.

use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, bail};
use crona_eval::leaderboard::team_name;
use crona_eval::{EvalRecord, Inserted, Submission};
use crona_server::server::{ResultSink, RunningServer, ServerConfig};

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

/// Runs the policy program `command` (through `sh -c`) against a private evaluation server.
pub fn run(command: &str, method: Option<&str>, scenes: &str, store: &Path) -> Result<()> {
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
    eprintln!(
        "crona eval: evaluation server {} on {endpoint}; running `{command}` with CRONA_CONNECT={endpoint}",
        server.id()
    );
    let mut child = Command::new("sh");
    child
        .arg("-c")
        .arg(command)
        .env("CRONA_CONNECT", &endpoint)
        .env("CRONA_EVAL_SCENES", scenes);
    if let Some(m) = method {
        child.env("CRONA_EVAL_METHOD", m);
    }
    let status = child
        .status()
        .with_context(|| format!("running the policy program `{command}`"))?;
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
    if !status.success() {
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
