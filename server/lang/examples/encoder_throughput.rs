//! Measures the encoder: model load time and embeddings per second on the benchmark's
//! instructions, one text per call and in batches.
//!
//! ```text
//! cargo run -p crona-lang --release --features encoder --example encoder_throughput [-- ROUNDS]
//! ```

use std::time::Instant;

use crona_lang::{Encoder, benchmark_texts};

fn main() -> anyhow::Result<()> {
    let rounds: usize = std::env::args().nth(1).map_or(Ok(3), |s| s.parse())?;
    let start = Instant::now();
    let encoder = Encoder::from_env()?;
    let load = start.elapsed();
    println!(
        "model load: {:.3} s ({})",
        load.as_secs_f64(),
        encoder.model_dir().display()
    );

    let texts = benchmark_texts();
    let words: usize = texts.iter().map(|t| t.split_whitespace().count()).sum();
    println!(
        "texts: {} benchmark instructions, {:.1} words on average",
        texts.len(),
        words as f64 / texts.len() as f64
    );
    encoder.encode_batch(&texts[..8])?; // warm-up

    let start = Instant::now();
    for _ in 0..rounds {
        for t in &texts {
            encoder.encode(t)?;
        }
    }
    let single = (rounds * texts.len()) as f64 / start.elapsed().as_secs_f64();
    println!("one text per call: {single:.1} embeddings/s");

    let start = Instant::now();
    for _ in 0..rounds {
        encoder.encode_batch(&texts)?;
    }
    let batched = (rounds * texts.len()) as f64 / start.elapsed().as_secs_f64();
    println!("batches of up to 64: {batched:.1} embeddings/s");
    Ok(())
}
