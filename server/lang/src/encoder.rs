//! The all-MiniLM-L6-v2 sentence encoder (feature `encoder`): candle's BERT on the CPU, inference
//! only, computing what sentence-transformers computes for this model (its `modules.json`:
//! Transformer → mean Pooling → Normalize).
//!
//! 1. WordPiece tokenisation with `tokenizer.json` (lower-casing BERT normaliser), `[CLS] … [SEP]`,
//!    truncated to `max_seq_length` word pieces from `sentence_bert_config.json` (256 for this
//!    model; `tokenizer.json` itself says 128, which sentence-transformers overrides, so we do
//!    too). A batch is padded to its longest text.
//! 2. Six BERT layers (384 wide, 12 heads, GELU feed-forward 1536).
//! 3. Mean of the last hidden states over the tokens whose attention mask is 1.
//! 4. L2 normalisation (as `torch.nn.functional.normalize`, with ε = 1e-12).

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use crate::error::{LangError, Result};
use crate::model_dir;
use crate::table::{EMBEDDING_DIM, Embedding};

/// Texts per forward pass: bounds the padded batch's memory; instructions are short.
const CHUNK: usize = 64;

/// A loaded all-MiniLM-L6-v2 encoder. Immutable after loading, so it can be shared across
/// threads.
pub struct Encoder {
    model: BertModel,
    tokenizer: Tokenizer,
    device: Device,
    dir: PathBuf,
    max_seq_length: usize,
}

impl std::fmt::Debug for Encoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Encoder")
            .field("dir", &self.dir)
            .field("max_seq_length", &self.max_seq_length)
            .finish_non_exhaustive()
    }
}

impl Encoder {
    /// Loads the model found by [`model_dir::locate`] (`$CRONA_MINILM_DIR`, else the project's
    /// `.venv`); the error says how to install it when it is missing.
    pub fn from_env() -> Result<Self> {
        Encoder::load(&model_dir::locate()?)
    }

    /// Loads the model from a directory holding `model.safetensors`, `tokenizer.json`,
    /// `config.json` and (optionally) `sentence_bert_config.json` and `1_Pooling/config.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let dir = model_dir::check(dir)?;
        let device = Device::Cpu;

        let config: Config = read_json(&dir.join("config.json"))?;
        let max_seq_length = max_seq_length(&dir)?;
        check_pooling(&dir)?;

        let weights_path = dir.join("model.safetensors");
        let weights = std::fs::read(&weights_path).map_err(|source| LangError::Io {
            path: weights_path.clone(),
            source,
        })?;
        let vb = VarBuilder::from_buffered_safetensors(weights, DType::F32, &device)
            .map_err(|e| load_error(&weights_path, e))?;
        let model = BertModel::load(vb, &config).map_err(|e| load_error(&weights_path, e))?;

        let tokenizer_path = dir.join("tokenizer.json");
        let mut tokenizer =
            Tokenizer::from_file(&tokenizer_path).map_err(|e| load_error(&tokenizer_path, e))?;
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: max_seq_length,
                ..TruncationParams::default()
            }))
            .map_err(|e| load_error(&tokenizer_path, e))?;
        let padding = PaddingParams {
            strategy: PaddingStrategy::BatchLongest,
            ..tokenizer.get_padding().cloned().unwrap_or_default()
        };
        tokenizer.with_padding(Some(padding));

        Ok(Encoder {
            model,
            tokenizer,
            device,
            dir,
            max_seq_length,
        })
    }

    /// The model directory this encoder was loaded from.
    pub fn model_dir(&self) -> &Path {
        &self.dir
    }

    /// Word pieces kept per text (including `[CLS]` and `[SEP]`); longer texts are truncated.
    pub fn max_seq_length(&self) -> usize {
        self.max_seq_length
    }

    /// Embeds one text.
    pub fn encode(&self, text: &str) -> Result<Embedding> {
        let mut out = self.encode_batch(&[text])?;
        out.pop()
            .ok_or_else(|| LangError::Encode("empty result for one text".to_owned()))
    }

    /// Embeds several texts (in chunks, each padded to its longest text); results are in input
    /// order.
    pub fn encode_batch<S: AsRef<str>>(&self, texts: &[S]) -> Result<Vec<Embedding>> {
        let mut out = Vec::with_capacity(texts.len());
        for chunk in texts.chunks(CHUNK) {
            out.extend(self.encode_chunk(chunk)?);
        }
        Ok(out)
    }

    fn encode_chunk<S: AsRef<str>>(&self, texts: &[S]) -> Result<Vec<Embedding>> {
        let inputs: Vec<&str> = texts.iter().map(AsRef::as_ref).collect();
        let encodings = self
            .tokenizer
            .encode_batch(inputs, true)
            .map_err(|e| LangError::Encode(e.to_string()))?;
        let batch = encodings.len();
        let len = encodings.first().map_or(0, |e| e.len());
        let mut ids = Vec::with_capacity(batch * len);
        let mut type_ids = Vec::with_capacity(batch * len);
        let mut mask = Vec::with_capacity(batch * len);
        for e in &encodings {
            ids.extend_from_slice(e.get_ids());
            type_ids.extend_from_slice(e.get_type_ids());
            mask.extend_from_slice(e.get_attention_mask());
        }
        let pooled = self
            .forward(ids, type_ids, mask, (batch, len))
            .map_err(encode_error)?;
        Ok(pooled.into_iter().map(normalise).collect())
    }

    /// BERT forward pass and masked mean pooling; returns `batch` un-normalised rows.
    fn forward(
        &self,
        ids: Vec<u32>,
        type_ids: Vec<u32>,
        mask: Vec<u32>,
        shape: (usize, usize),
    ) -> candle_core::Result<Vec<Vec<f32>>> {
        let ids = Tensor::from_vec(ids, shape, &self.device)?;
        let type_ids = Tensor::from_vec(type_ids, shape, &self.device)?;
        let mask = Tensor::from_vec(mask, shape, &self.device)?;
        let hidden = self.model.forward(&ids, &type_ids, Some(&mask))?; // (batch, len, 384)
        let mask = mask.to_dtype(DType::F32)?.unsqueeze(2)?; // (batch, len, 1)
        let summed = hidden.broadcast_mul(&mask)?.sum(1)?; // (batch, 384)
        // sentence-transformers clamps the token count at 1e-9; a text always has [CLS] [SEP].
        let counts = mask.sum(1)?.clamp(1e-9, f32::MAX)?; // (batch, 1)
        summed.broadcast_div(&counts)?.to_vec2::<f32>()
    }
}

/// `x / max(‖x‖, 1e-12)`, as sentence-transformers' Normalize module.
fn normalise(v: Vec<f32>) -> Embedding {
    let mut out = [0f32; EMBEDDING_DIM];
    for (o, x) in out.iter_mut().zip(&v) {
        *o = *x;
    }
    let norm = out.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    for x in &mut out {
        *x /= norm;
    }
    out
}

fn max_seq_length(dir: &Path) -> Result<usize> {
    let path = dir.join("sentence_bert_config.json");
    if !path.is_file() {
        // all-MiniLM-L6-v2's published value, for a directory without the file.
        return Ok(256);
    }
    let v: serde_json::Value = read_json(&path)?;
    v.get("max_seq_length")
        .and_then(serde_json::Value::as_u64)
        .and_then(|n| usize::try_from(n).ok())
        .ok_or_else(|| load_error(&path, "no integer max_seq_length"))
}

/// Refuses a model whose pooling is not plain mean pooling: this encoder only implements that.
fn check_pooling(dir: &Path) -> Result<()> {
    let path = dir.join("1_Pooling").join("config.json");
    if !path.is_file() {
        return Ok(());
    }
    let v: serde_json::Value = read_json(&path)?;
    let flag = |k: &str| {
        v.get(k)
            .and_then(serde_json::Value::as_bool)
            .unwrap_or(false)
    };
    let others = [
        "pooling_mode_cls_token",
        "pooling_mode_max_tokens",
        "pooling_mode_mean_sqrt_len_tokens",
    ];
    if flag("pooling_mode_mean_tokens") && !others.iter().any(|k| flag(k)) {
        Ok(())
    } else {
        Err(load_error(&path, "only mean-token pooling is supported"))
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|source| LangError::Io {
        path: path.to_owned(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| load_error(path, e))
}

fn load_error(path: &Path, e: impl std::fmt::Display) -> LangError {
    LangError::ModelLoad {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

fn encode_error(e: candle_core::Error) -> LangError {
    LangError::Encode(e.to_string())
}
