//! The committed embedding table: every benchmark instruction, embedded once by the encoder.
//!
//! # File format (`data/benchmark_embeddings.bin`, all integers little-endian)
//!
//! ```text
//! magic   8 bytes  b"CRLANGT1"
//! dim     u32      384
//! count   u32      number of texts
//! model   u32 length + UTF-8   which model produced the vectors
//! texts   count × (u32 length + UTF-8), sorted, distinct
//! vectors count × dim × f32 (row i is the embedding of text i)
//! ```
//!
//! Regenerate with `cargo run -p crona-lang --release --features encoder --example embed_table`
//! (after `scripts/venv`).

use std::collections::HashMap;
use std::sync::LazyLock;

use crate::error::{LangError, Result};

/// Width of an all-MiniLM-L6-v2 sentence embedding.
pub const EMBEDDING_DIM: usize = 384;

/// A sentence embedding: L2-normalised, [`EMBEDDING_DIM`] floats.
pub type Embedding = [f32; EMBEDDING_DIM];

const MAGIC: &[u8; 8] = b"CRLANGT1";

/// The committed table's bytes.
static BENCHMARK_BYTES: &[u8] = include_bytes!("../data/benchmark_embeddings.bin");

static BENCHMARK: LazyLock<EmbeddingTable> = LazyLock::new(|| {
    EmbeddingTable::from_bytes(BENCHMARK_BYTES).expect(
        "the committed data/benchmark_embeddings.bin is valid (checked by the crate's tests)",
    )
});

/// Texts and their embeddings, looked up by exact text.
#[derive(Clone, Debug, PartialEq)]
pub struct EmbeddingTable {
    model: String,
    texts: Vec<String>,
    vectors: Vec<Embedding>,
    index: HashMap<String, usize>,
}

impl EmbeddingTable {
    /// The committed table of every instruction for [`crate::BENCHMARK_SCENES`] (parsed once).
    pub fn benchmark() -> &'static EmbeddingTable {
        &BENCHMARK
    }

    /// Builds a table; entries are sorted by text. Duplicate texts are an error.
    pub fn new(model: impl Into<String>, mut entries: Vec<(String, Embedding)>) -> Result<Self> {
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        if let Some(w) = entries.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(LangError::InvalidTable(format!(
                "text {:?} appears twice",
                w[0].0
            )));
        }
        let (texts, vectors): (Vec<String>, Vec<Embedding>) = entries.into_iter().unzip();
        let index = texts
            .iter()
            .enumerate()
            .map(|(i, t)| (t.clone(), i))
            .collect();
        Ok(EmbeddingTable {
            model: model.into(),
            texts,
            vectors,
            index,
        })
    }

    /// Parses the file format above.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader { bytes, pos: 0 };
        if r.take(MAGIC.len())? != MAGIC {
            return Err(invalid("bad magic (not a crona-lang embedding table)"));
        }
        let dim = r.u32()? as usize;
        if dim != EMBEDDING_DIM {
            return Err(invalid(format!(
                "dimension {dim}, expected {EMBEDDING_DIM}"
            )));
        }
        let count = r.u32()? as usize;
        let model = r.string()?;
        let texts = (0..count).map(|_| r.string()).collect::<Result<Vec<_>>>()?;
        let mut vectors = Vec::with_capacity(count.min(bytes.len() / (4 * EMBEDDING_DIM) + 1));
        for _ in 0..count {
            let raw = r.take(4 * EMBEDDING_DIM)?;
            let mut v = [0f32; EMBEDDING_DIM];
            for (x, b) in v.iter_mut().zip(raw.chunks_exact(4)) {
                *x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
            vectors.push(v);
        }
        if r.pos != bytes.len() {
            return Err(invalid(format!("{} trailing bytes", bytes.len() - r.pos)));
        }
        EmbeddingTable::new(model, texts.into_iter().zip(vectors).collect())
    }

    /// Serialises to the file format above.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + self.len() * (4 * EMBEDDING_DIM + 64));
        out.extend_from_slice(MAGIC);
        push_u32(&mut out, EMBEDDING_DIM);
        push_u32(&mut out, self.len());
        push_str(&mut out, &self.model);
        for t in &self.texts {
            push_str(&mut out, t);
        }
        for v in &self.vectors {
            for x in v {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out
    }

    /// The embedding of `text`, if the table holds it.
    pub fn get(&self, text: &str) -> Option<&Embedding> {
        self.index_of(text).map(|i| &self.vectors[i])
    }

    /// The embedding of `text`, or [`LangError::NotInTable`] saying how to embed it instead.
    pub fn lookup(&self, text: &str) -> Result<&Embedding> {
        self.get(text).ok_or_else(|| LangError::NotInTable {
            text: text.to_owned(),
            reason: if cfg!(feature = "encoder") {
                "use crona_lang::Embedder, which runs the encoder for texts outside the table"
                    .to_owned()
            } else {
                "crona-lang was built without its `encoder` feature".to_owned()
            },
        })
    }

    /// The row of `text`: texts are sorted, so rows are stable for a given table.
    pub fn index_of(&self, text: &str) -> Option<usize> {
        self.index.get(text).copied()
    }

    /// Row `i`'s text and embedding.
    pub fn entry(&self, i: usize) -> Option<(&str, &Embedding)> {
        Some((self.texts.get(i)?.as_str(), self.vectors.get(i)?))
    }

    /// The texts, sorted.
    pub fn texts(&self) -> impl ExactSizeIterator<Item = &str> {
        self.texts.iter().map(String::as_str)
    }

    /// Which model produced the vectors.
    pub fn model(&self) -> &str {
        &self.model
    }

    /// Number of texts.
    pub fn len(&self) -> usize {
        self.texts.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.texts.is_empty()
    }
}

fn invalid(msg: impl Into<String>) -> LangError {
    LangError::InvalidTable(msg.into())
}

fn push_u32(out: &mut Vec<u8>, n: usize) {
    // Lengths here are texts and row counts, far below 4 GiB.
    out.extend_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes());
}

fn push_str(out: &mut Vec<u8>, s: &str) {
    push_u32(out, s.len());
    out.extend_from_slice(s.as_bytes());
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| invalid(format!("truncated at byte {} (needs {n} more)", self.pos)))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn string(&mut self) -> Result<String> {
        let n = self.u32()? as usize;
        let at = self.pos;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| invalid(format!("text at byte {at} is not UTF-8")))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn unit(i: usize) -> Embedding {
        let mut v = [0.0; EMBEDDING_DIM];
        v[i] = 1.0;
        v
    }

    #[test]
    fn round_trips_and_looks_up() {
        let t = EmbeddingTable::new(
            "test",
            vec![
                ("b".into(), unit(1)),
                ("a".into(), unit(0)),
                ("ü".into(), unit(2)),
            ],
        )
        .unwrap();
        let back = EmbeddingTable::from_bytes(&t.to_bytes()).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.texts().collect::<Vec<_>>(), ["a", "b", "ü"]);
        assert_eq!(back.get("b").unwrap()[1], 1.0);
        assert_eq!(back.index_of("ü"), Some(2));
        assert!(matches!(
            back.lookup("c"),
            Err(LangError::NotInTable { .. })
        ));
        assert_eq!(back.model(), "test");
    }

    #[test]
    fn rejects_bad_bytes() {
        let good = EmbeddingTable::new("m", vec![("a".into(), unit(0))])
            .unwrap()
            .to_bytes();
        for cut in [0, 7, 12, 20, good.len() - 1] {
            assert!(matches!(
                EmbeddingTable::from_bytes(&good[..cut]),
                Err(LangError::InvalidTable(_))
            ));
        }
        let mut trailing = good.clone();
        trailing.push(0);
        assert!(EmbeddingTable::from_bytes(&trailing).is_err());
        let mut magic = good.clone();
        magic[0] = b'X';
        assert!(EmbeddingTable::from_bytes(&magic).is_err());
        let mut dup = EmbeddingTable::new("m", vec![("a".into(), unit(0))]).unwrap();
        dup.texts.push("a".into());
        dup.vectors.push(unit(1));
        assert!(EmbeddingTable::from_bytes(&dup.to_bytes()).is_err());
        // A huge count in a short file is an error, not an allocation failure.
        let mut huge = good;
        huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(EmbeddingTable::from_bytes(&huge).is_err());
    }
}
