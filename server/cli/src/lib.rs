//! crona-cli: the `crona` command-line tool — argument parsing, progress and printing of each
//! subcommand over the crates that do the work (crona-server for `crona serve`, crona-client
//! for `crona client`, crona-sim, crona-eval, ...). The binary is `src/main.rs`: [`main`].

mod audio;
mod bench;
mod bench_remote;
mod client;
mod demo;
mod episodes;
mod eval;
mod eval_remote;
mod instructions;
mod leaderboard;
mod net;
mod prepare;
mod rollout;
mod scenes;
mod serve;
mod train;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// crona: the cross-modal multi-agent navigation benchmark.
#[derive(Debug, Parser)]
#[command(name = "crona", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Host environments over Zenoh (local by default: tcp/127.0.0.1:7447, scouting off).
    Serve(serve::ServeArgs),
    /// Run a Zenoh router that joins servers and clients on many hosts into one fabric.
    Router(serve::RouterArgs),
    /// Look at a fabric's servers and drive remote envs.
    #[command(subcommand)]
    Client(client::ClientCommand),
    /// Benchmark scenes: list, stats, render, depth views, generation.
    #[command(subcommand)]
    Scenes(scenes::ScenesCommand),
    /// Episode sets: generation and statistics.
    #[command(subcommand)]
    Episodes(episodes::EpisodesCommand),
    /// Instructions: the benchmark's texts and their embeddings.
    #[command(subcommand)]
    Instructions(instructions::InstructionsCommand),
    /// Roll out a random and a shortest-path policy on val episodes; print metrics; draw one.
    Demo(demo::DemoArgs),
    /// The benchmark's sounds and binaural renders.
    #[command(subcommand)]
    Audio(audio::AudioCommand),
    /// Train CRONA or a baseline (runs crona-train: `crona train --config F [--backend local|remote] [--seed S] [--device cpu|cuda]`).
    #[command(disable_help_flag = true)]
    Train {
        /// Passed to `crona-train train` as they are (`crona train --help` shows its options).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Draw training curves (runs crona-train: `crona plot RUN_DIR... --out F.png`).
    #[command(disable_help_flag = true)]
    Plot {
        /// Passed to `crona-train plot` as they are (`crona plot --help` shows its options).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Evaluate checkpoints on the benchmark's fixed evaluation episodes and store the results
    /// (a checkpoint runs through crona-train: `crona eval --checkpoint DIR [--seeds 0,1,2]
    /// [--scenes S,...|all] [--store PATH]`; any program through evaluation sessions:
    /// `crona eval --remote-policy CMD`).
    Eval(eval::EvalArgs),
    /// The conformance kit: play the seeded action stream in process, print the spec and one
    /// SHA-256 over every batch (`--golden FILE` compares a golden file, `--write-golden FILE`
    /// rewrites one; schemas/README.md, "Conformance kit").
    Rollout(rollout::RolloutArgs),
    /// Throughput benchmarks.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Results: the leaderboard as a table (`--scene`, `--json`, `--marl-eval OUT.json`), or
    /// served as a page (`crona leaderboard serve`).
    Leaderboard(leaderboard::LeaderboardArgs),
}

/// The `crona` program: parses the command line, runs it and turns the outcome into the exit
/// status.
pub fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let args = Cli::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<Exit>() {
            // A program we ran (crona-train) failed and has said why already.
            Some(Exit(code)) => ExitCode::from(*code),
            None => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

/// `crona ... | head` closes stdout early; `println!` then panics ("failed printing to
/// stdout: Broken pipe"). The reader wants no more output, so stop quietly and successfully,
/// as `cat` and `grep` do; every other panic keeps the default report.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(a) => serve::serve(a),
        Command::Router(a) => serve::router(a),
        Command::Client(c) => client::run(c),
        Command::Scenes(c) => scenes::run(c),
        Command::Episodes(c) => episodes::run(c),
        Command::Instructions(c) => instructions::run(c),
        Command::Demo(a) => demo::run(a),
        Command::Audio(c) => audio::run(c),
        Command::Bench(c) => bench::run(c),
        Command::Rollout(a) => rollout::run(a),
        Command::Leaderboard(a) => leaderboard::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Train { args } => train::hand_over("train", &args),
        Command::Plot { args } => train::hand_over("plot", &args),
    }
}

/// The exit status to end with, when what failed has already said why on stderr.
#[derive(Debug)]
pub(crate) struct Exit(pub u8);

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "exit status {}", self.0)
    }
}

impl std::error::Error for Exit {}

/// Whether an error comes from writing to a closed stdout (`crona ... | head`).
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Refuses a picture path that does not end in `.png`: crona writes PNG only, and PNG data
/// under another name (`x.jpg`) misleads every viewer that trusts the extension.
pub(crate) fn require_png(path: &std::path::Path, flag: &str) -> anyhow::Result<()> {
    let ext = path.extension().and_then(|e| e.to_str());
    if ext.is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return create_parent(path);
    }
    anyhow::bail!(
        "{flag} {}: crona writes PNG pictures only; give a file name ending in .png (e.g. {})",
        path.display(),
        path.with_extension("png").display()
    )
}

/// Creates the folder an output file goes into (`--out out/x.png` in a fresh checkout).
pub(crate) fn create_parent(path: &std::path::Path) -> anyhow::Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display())),
        _ => Ok(()),
    }
}
