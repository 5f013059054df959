//! Embeds texts with the Rust encoder and prints one JSON object per line:
//! `{"text": ..., "embedding": [384 floats]}` (what `crona instructions embed --json` prints).
//!
//! ```text
//! cargo run -p crona-lang --features encoder --example embed -- "Find the sink." "Look for the bed."
//! printf 'Find the sink.\n' | cargo run -p crona-lang --features encoder --example embed
//! ```
//! With no arguments the texts are read from stdin, one per line. Texts are encoded one at a
//! time (no padding), as the CLI does.

use std::io::BufRead;

use anyhow::Context;
use crona_lang::Encoder;

fn main() -> anyhow::Result<()> {
    let mut texts: Vec<String> = std::env::args().skip(1).collect();
    if texts.is_empty() {
        for line in std::io::stdin().lock().lines() {
            texts.push(line.context("reading stdin")?);
        }
    }
    let encoder = Encoder::from_env()?;
    for text in texts {
        let embedding = encoder.encode(&text)?;
        // Serialising the f32s directly prints their shortest round-trip form.
        let text_json = serde_json::to_string(&text)?;
        let embedding_json = serde_json::to_string(&embedding.as_slice())?;
        println!("{{\"text\":{text_json},\"embedding\":{embedding_json}}}");
    }
    Ok(())
}
