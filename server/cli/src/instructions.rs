//! `crona instructions list|embed`.

use clap::Subcommand;
use crona_lang::{Embedder, Modality, benchmark_scene, enumerate};

#[derive(Debug, Subcommand)]
pub enum InstructionsCommand {
    /// Every instruction the benchmark can emit (per scene and modality).
    List {
        /// Only this scene.
        #[arg(long)]
        scene: Option<String>,
    },
    /// Embed a text with all-MiniLM-L6-v2 (the committed table, or the encoder for new texts).
    Embed {
        /// The text.
        text: String,
        /// Print {"text": ..., "embedding": [384 floats]}.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: InstructionsCommand) -> anyhow::Result<()> {
    match command {
        InstructionsCommand::List { scene } => {
            let scenes: Vec<&str> = match &scene {
                Some(s) => vec![s.as_str()],
                None => crona_lang::BENCHMARK_SCENES
                    .iter()
                    .map(|s| s.name)
                    .collect(),
            };
            for name in scenes {
                let spec = benchmark_scene(name).ok_or_else(|| {
                    let known: Vec<&str> = crona_lang::BENCHMARK_SCENES
                        .iter()
                        .map(|s| s.name)
                        .collect();
                    anyhow::anyhow!("unknown scene `{name}`; known: {}", known.join(", "))
                })?;
                for modality in [Modality::Audio, Modality::Vision, Modality::AudioVision] {
                    for instruction in enumerate(&spec.targets(), modality) {
                        println!("{}\t{modality:?}\t{}", spec.name, instruction.text);
                    }
                }
            }
            Ok(())
        }
        InstructionsCommand::Embed { text, json } => {
            let embedding = Embedder::new().embed(&text)?;
            if json {
                println!(
                    "{}",
                    serde_json::json!({"text": text, "embedding": embedding.to_vec()})
                );
            } else {
                let norm: f32 = embedding.iter().map(|v| v * v).sum::<f32>().sqrt();
                println!("{text}");
                println!(
                    "  384-d, |e| = {norm:.6}, first values {:?}",
                    &embedding[..6]
                );
            }
            Ok(())
        }
    }
}
