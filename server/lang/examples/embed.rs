//! Prints sentence embeddings as JSON lines, one object per text:
//! `{"text": ..., "embedding": [384 floats]}` (what `crona instructions embed --json` prints).
//!
//! ```text
//! cargo run -p crona-lang --features encoder --example embed -- "Find the sink." "Look for the bed."
//! printf 'Find the sink.\n' | cargo run -p crona-lang --features encoder --example embed
//! cargo run -p crona-lang --features encoder --example embed -- --benchmark   # encoder, all benchmark texts
//! cargo run -p crona-lang --features encoder --example embed -- --table       # the committed table's rows
//! ```
//! With no arguments the texts are read from stdin, one per line. Texts are encoded one at a
//! time (no padding), as the CLI does. The repository's `tests/parity/lang/test_st_parity.py`
//! compares this output with sentence-transformers.

use std::io::{BufRead, Write};

use anyhow::Context;
use crona_lang::{Embedding, EmbeddingTable, Encoder, benchmark_texts};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = std::io::stdout();
    let mut out = out.lock();
    if args == ["--table"] {
        let table = EmbeddingTable::benchmark();
        for i in 0..table.len() {
            let (text, embedding) = table.entry(i).context("row in range")?;
            print_line(&mut out, text, embedding)?;
        }
        return Ok(());
    }
    let texts = match args.as_slice() {
        [flag] if flag == "--benchmark" => benchmark_texts(),
        [] => std::io::stdin()
            .lock()
            .lines()
            .collect::<Result<_, _>>()
            .context("reading stdin")?,
        _ => args,
    };
    let encoder = Encoder::from_env()?;
    for text in &texts {
        print_line(&mut out, text, &encoder.encode(text)?)?;
    }
    Ok(())
}

fn print_line(out: &mut impl Write, text: &str, embedding: &Embedding) -> anyhow::Result<()> {
    // Serialising the f32s directly prints their shortest round-trip form.
    let text = serde_json::to_string(text)?;
    let embedding = serde_json::to_string(embedding.as_slice())?;
    writeln!(out, "{{\"text\":{text},\"embedding\":{embedding}}}")?;
    Ok(())
}
