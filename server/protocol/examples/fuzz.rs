//! The long fuzz run of crona-protocol's decoders (see `tests/fuzzing`): per request type and
//! client reply path, inputs run, distinct outcomes, crashes, hangs, oracle and memory
//! failures, the slowest input, the largest heap growth of one input, peak RSS and wall time.
//!
//! ```text
//! cargo run --release -p crona-protocol --example fuzz -- --inputs 1000000 --seed 1
//! cargo run --release -p crona-protocol --example fuzz -- --kind step --seed 1 --index 4711
//! ```
//!
//! Options: `--inputs N` per kind (default 1 000 000), `--seed S` (default 1), `--kind K`
//! (repeatable; info, make, reset, step, close, render, step_reply, make_reply; default all),
//! `--index I` (run and print that one input of each kind), `--hang-ms T` (default 1000),
//! `--progress-s P` (default 10). Exits 1 when any input failed.
#![allow(clippy::unwrap_used)]

#[path = "../tests/fuzzing/mod.rs"]
mod fuzzing;

use std::time::{Duration, Instant};

use fuzzing::{Kind, Options};

fn main() {
    let mut opts = Options {
        inputs: 1_000_000,
        progress: Some(Duration::from_secs(10)),
        kinds: Vec::new(),
        ..Options::default()
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{arg} needs {what}"));
        match arg.as_str() {
            "--inputs" => opts.inputs = value("a count").parse().expect("--inputs N"),
            "--seed" => opts.seed = value("a seed").parse().expect("--seed S"),
            "--index" => opts.only = Some(value("an index").parse().expect("--index I")),
            "--hang-ms" => {
                opts.hang = Duration::from_millis(value("ms").parse().expect("--hang-ms T"));
            }
            "--progress-s" => {
                opts.progress = Some(Duration::from_secs(
                    value("seconds").parse().expect("--progress-s P"),
                ));
            }
            "--kind" => {
                let name = value("a kind");
                opts.kinds.push(Kind::from_name(&name).unwrap_or_else(|| {
                    let all: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
                    panic!("--kind {name}: one of {}", all.join(", "))
                }));
            }
            "-h" | "--help" => {
                println!(
                    "fuzz [--inputs N] [--seed S] [--kind K]... [--index I] [--hang-ms T] [--progress-s P]"
                );
                return;
            }
            other => panic!("unknown option {other} (see --help)"),
        }
    }
    if opts.kinds.is_empty() {
        opts.kinds = Kind::ALL.to_vec();
    }
    if let Some(index) = opts.only {
        let fx = fuzzing::Fixture::new();
        for &kind in &opts.kinds {
            let input = fuzzing::make_input(kind, opts.seed, index, &fx, opts.max_len);
            println!(
                "{} seed {} index {index}: {} {:?}, {} bytes\n  {}",
                kind.name(),
                opts.seed,
                input.mutant.class.name(),
                input.mutant.ops,
                input.mutant.bytes.len(),
                fuzzing::mutate::hex(&input.mutant.bytes)
            );
        }
        opts.keep = 1;
    }
    let start = Instant::now();
    eprintln!(
        "fuzz: seed {}, {} inputs per kind, kinds {:?}, hang threshold {:?}",
        opts.seed,
        opts.inputs,
        opts.kinds.iter().map(|k| k.name()).collect::<Vec<_>>(),
        opts.hang
    );
    let mut failed = 0;
    let reports = fuzzing::run_with(&opts, &mut |r| {
        println!("{r}");
        failed += r.failed();
    });
    let total: u64 = reports.iter().map(|r| r.inputs).sum();
    println!(
        "total: {total} inputs, {failed} failures, {:.1} s, process peak RSS {} KiB",
        start.elapsed().as_secs_f64(),
        fuzzing::peak_rss_kb().unwrap_or(0)
    );
    if failed > 0 {
        std::process::exit(1);
    }
}
