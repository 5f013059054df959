//! Text → embedding: the committed table first, the encoder for anything else.

#[cfg(feature = "encoder")]
use std::sync::OnceLock;

#[cfg(feature = "encoder")]
use crate::encoder::Encoder;
use crate::error::{LangError, Result};
use crate::table::{Embedding, EmbeddingTable};

/// Embeds any text: a benchmark instruction comes from [`EmbeddingTable::benchmark`] (no model
/// needed); any other text needs the `encoder` feature, and the model is loaded on the first such
/// text (from [`crate::model_dir::locate`], unless one was given with `Embedder::with_encoder`).
/// Without the feature, or when the model cannot be loaded, such a text is a
/// [`LangError::NotInTable`] whose message says why.
#[derive(Debug)]
pub struct Embedder {
    table: &'static EmbeddingTable,
    #[cfg(feature = "encoder")]
    encoder: OnceLock<std::result::Result<Encoder, String>>,
}

impl Default for Embedder {
    fn default() -> Self {
        Embedder::new()
    }
}

impl Embedder {
    /// An embedder over the benchmark table; the encoder is loaded lazily.
    pub fn new() -> Self {
        Embedder {
            table: EmbeddingTable::benchmark(),
            #[cfg(feature = "encoder")]
            encoder: OnceLock::new(),
        }
    }

    /// An embedder over the benchmark table that uses `encoder` for other texts.
    #[cfg(feature = "encoder")]
    pub fn with_encoder(encoder: Encoder) -> Self {
        let cell = OnceLock::new();
        let _ = cell.set(Ok(encoder));
        Embedder {
            table: EmbeddingTable::benchmark(),
            encoder: cell,
        }
    }

    /// The embedding of `text`.
    pub fn embed(&self, text: &str) -> Result<Embedding> {
        if let Some(v) = self.table.get(text) {
            return Ok(*v);
        }
        self.encode(text)
    }

    /// Whether `text` is in the table (so [`Embedder::embed`] needs no model).
    pub fn in_table(&self, text: &str) -> bool {
        self.table.get(text).is_some()
    }

    #[cfg(feature = "encoder")]
    fn encode(&self, text: &str) -> Result<Embedding> {
        match self
            .encoder
            .get_or_init(|| Encoder::from_env().map_err(|e| e.to_string()))
        {
            Ok(encoder) => encoder.encode(text),
            Err(reason) => Err(LangError::NotInTable {
                text: text.to_owned(),
                reason: reason.clone(),
            }),
        }
    }

    #[cfg(not(feature = "encoder"))]
    fn encode(&self, text: &str) -> Result<Embedding> {
        Err(LangError::NotInTable {
            text: text.to_owned(),
            reason: "crona-lang was built without its `encoder` feature; rebuild with \
                     `--features encoder` (or `crona-lang/encoder`)"
                .to_owned(),
        })
    }
}

#[cfg(all(test, not(feature = "encoder")))]
mod tests {
    use super::*;

    #[test]
    fn text_outside_the_table_needs_the_encoder() {
        let err = Embedder::new()
            .embed("Find the lamp.")
            .expect_err("not in the table");
        assert!(matches!(err, LangError::NotInTable { .. }));
        assert!(err.to_string().contains("encoder"), "{err}");
    }
}
