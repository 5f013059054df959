//! `crona leaderboard [--store PATH] [--scene S] [--json] [--marl-eval OUT.json] [--mode M]
//! [--protocol-version N]` and `crona leaderboard serve [--store PATH] [--addr HOST:PORT]
//! [--mode M] [--protocol-version N]`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use crona_eval::leaderboard::{self, check_scene};
use crona_eval::store::{self, EvalFilter, Store};
use crona_eval::{
    EvalInput, Leaderboard, LeaderboardOptions, PROTOCOL_VERSION, PolicyMode, export, page,
};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct LeaderboardArgs {
    #[command(subcommand)]
    action: Option<LeaderboardAction>,
    #[command(flatten)]
    show: ShowArgs,
}

#[derive(Debug, Subcommand)]
enum LeaderboardAction {
    /// Serve the leaderboard page (recomputed per request) and its JSON at /api/leaderboard.json.
    Serve(ServeArgs),
}

#[derive(Debug, Args)]
struct ShowArgs {
    /// The result store (default: $CRONA_STORE, else $XDG_DATA_HOME/crona/results.sqlite, else
    /// ~/.local/share/crona/results.sqlite).
    #[arg(long)]
    store: Option<PathBuf>,
    /// One scene's full metrics with CIs over episodes and over seeds.
    #[arg(long)]
    scene: Option<String>,
    /// Print the leaderboard as JSON.
    #[arg(long)]
    json: bool,
    /// Also write the results in marl-eval's raw JSON format to this file.
    #[arg(long, value_name = "OUT.json")]
    marl_eval: Option<PathBuf>,
    /// Only results of this policy mode (default: both, one row each).
    #[arg(long, value_parser = parse_mode)]
    mode: Option<PolicyMode>,
    /// Show the results of this evaluation protocol version (default: the current one). Results
    /// of different versions measured early_stop and dist differently and are never ranked
    /// together.
    #[arg(long, value_name = "N", default_value_t = PROTOCOL_VERSION)]
    protocol_version: u32,
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// The result store (default as for `crona leaderboard`).
    #[arg(long)]
    store: Option<PathBuf>,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8480")]
    addr: String,
    /// Only results of this policy mode.
    #[arg(long, value_parser = parse_mode)]
    mode: Option<PolicyMode>,
    /// Show the results of this evaluation protocol version (default: the current one).
    #[arg(long, value_name = "N", default_value_t = PROTOCOL_VERSION)]
    protocol_version: u32,
}

fn parse_mode(s: &str) -> Result<PolicyMode, String> {
    s.parse()
}

pub fn run(args: LeaderboardArgs) -> anyhow::Result<()> {
    match args.action {
        Some(LeaderboardAction::Serve(a)) => serve(a),
        None => show(args.show),
    }
}

fn load(path: &Path, mode: Option<PolicyMode>) -> anyhow::Result<Vec<EvalInput>> {
    let store = Store::open(path)?;
    let evals = store.evaluations(&EvalFilter {
        policy_mode: mode,
        ..EvalFilter::default()
    })?;
    Ok(evals.into_iter().map(EvalInput::from).collect())
}

fn options(mode: Option<PolicyMode>, protocol_version: u32) -> LeaderboardOptions {
    LeaderboardOptions {
        policy_mode: mode,
        protocol_version: Some(protocol_version),
        ..LeaderboardOptions::default()
    }
}

fn compute(evals: &[EvalInput], options: &LeaderboardOptions) -> anyhow::Result<Leaderboard> {
    Ok(Leaderboard::compute(evals, options)?)
}

fn show(a: ShowArgs) -> anyhow::Result<()> {
    let path = a.store.unwrap_or_else(store::default_path);
    let evals = if path.exists() {
        load(&path, a.mode)?
    } else {
        Vec::new()
    };
    let opts = options(a.mode, a.protocol_version);
    let mut lb = compute(&evals, &opts)?;
    if let Some(scene) = &a.scene {
        let scene = check_scene(scene, Some(&lb))?;
        if a.json {
            let only: Vec<EvalInput> = evals
                .iter()
                .filter(|e| e.record.scene == scene)
                .cloned()
                .collect();
            lb = compute(&only, &opts)?;
        }
    }
    if let Some(out) = &a.marl_eval {
        let json = export::marl_eval_json(&evals, &opts);
        let text = serde_json::to_string_pretty(&json).context("encoding marl-eval JSON")?;
        std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote marl-eval JSON to {}", out.display());
    }
    if a.json {
        emit(&(serde_json::to_string_pretty(&lb).context("encoding the leaderboard")? + "\n"))?;
        if lb.is_empty() {
            eprintln!("(no results in {} yet)", path.display());
        }
        return Ok(());
    }
    if lb.is_empty() {
        if lb.notes.is_empty() {
            return emit(&format!(
                "No results in {} yet: evaluate a policy to add some.\n",
                path.display()
            ));
        }
        return emit(&leaderboard::render_table(&lb));
    }
    match &a.scene {
        Some(scene) => emit(&leaderboard::render_scene(&lb, scene)?),
        None => emit(&leaderboard::render_table(&lb)),
    }
}

/// Writes to stdout; a closed pipe (`| head`) ends quietly.
fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

/// What one request gets: status, content type, body.
fn respond(url: &str, path: &Path, opts: &LeaderboardOptions) -> (u16, &'static str, String) {
    let route = url.split(['?', '#']).next().unwrap_or("/");
    let html = "text/html; charset=utf-8";
    let want_json = match route {
        "/" | "/index.html" => false,
        page::JSON_PATH => true,
        _ => {
            return (
                404,
                "text/plain; charset=utf-8",
                format!(
                    "404 not found: {route}\nthe page is at / and its JSON at {}\n",
                    page::JSON_PATH
                ),
            );
        }
    };
    let result = catch_unwind(AssertUnwindSafe(|| -> anyhow::Result<String> {
        let lb = compute(&load(path, opts.policy_mode)?, opts)?;
        if want_json {
            Ok(serde_json::to_string_pretty(&lb)?)
        } else {
            Ok(page::render_page(&lb, "crona leaderboard"))
        }
    }));
    match result {
        Ok(Ok(body)) if want_json => (200, "application/json", body),
        Ok(Ok(body)) => (200, html, body),
        Ok(Err(e)) => (
            500,
            "text/plain; charset=utf-8",
            format!("500: the leaderboard could not be made: {e:#}\n"),
        ),
        Err(_) => (
            500,
            "text/plain; charset=utf-8",
            "500: internal error while making the leaderboard (see the server's log)\n".into(),
        ),
    }
}

fn serve(a: ServeArgs) -> anyhow::Result<()> {
    let path = a.store.unwrap_or_else(store::default_path);
    let opts = options(a.mode, a.protocol_version);
    // Open once up front: a bad store is an error now, not on every request.
    Store::open(&path)?;
    let server = tiny_http::Server::http(&a.addr)
        .map_err(|e| anyhow::anyhow!("listening on {}: {e}", a.addr))?;
    let shown = server
        .server_addr()
        .to_ip()
        .map_or(a.addr.clone(), |s| s.to_string());
    eprintln!(
        "serving the leaderboard of {} at http://{shown}/ (JSON: http://{shown}{}); Ctrl-C stops",
        path.display(),
        page::JSON_PATH
    );
    for req in server.incoming_requests() {
        let (status, ctype, body) = match req.method() {
            tiny_http::Method::Get | tiny_http::Method::Head => respond(req.url(), &path, &opts),
            m => (
                405,
                "text/plain; charset=utf-8",
                format!("405: {m} not allowed; use GET\n"),
            ),
        };
        if status >= 500 {
            eprintln!("{} {}: {}", status, req.url(), body.trim_end());
        }
        let mut resp = tiny_http::Response::from_string(body).with_status_code(status);
        if let Ok(h) = tiny_http::Header::from_bytes(&b"Content-Type"[..], ctype.as_bytes()) {
            resp.add_header(h);
        }
        if let Ok(h) = tiny_http::Header::from_bytes(&b"Cache-Control"[..], &b"no-store"[..]) {
            resp.add_header(h);
        }
        if let Err(e) = req.respond(resp) {
            eprintln!("replying: {e}");
        }
    }
    Ok(())
}
