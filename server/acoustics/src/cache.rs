//! On-disk cache of responses and the batch build of many (source, receiver) pairs.
//!
//! One file per (scene, source, receiver list, parameters): `<dir>/<key hex>.crir`, holding
//! the responses of every receiver of that source. The key is a blake3 hash of the
//! caller-supplied scene content hash, the source, all receivers, every
//! [`PropagationParams`] field and [`PROPAGATION_MODEL_VERSION`], so a change of any of them
//! misses the cache instead of returning stale audio. File layout (little-endian):
//! magic `CRONAIR\0`, u32 format version, 32-byte key, u64 payload length, 32-byte blake3 of
//! the payload, payload = postcard encoding of `Vec<Response>`. Files are written to a temporary
//! name and renamed, so a crashed build never leaves a half file under a valid name.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use crate::error::{AcousticsError, Result, io_error};
use crate::propagate::response::Response;
use crate::propagate::{PropagationParams, SourceTrace};
use crate::scene::AcousticScene;

/// Version of the propagation model; part of every cache key (bump when results change).
pub const PROPAGATION_MODEL_VERSION: u32 = 2;
/// Version of the cache file layout.
pub const CACHE_FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"CRONAIR\0";
const HEADER_LEN: usize = 8 + 4 + 32 + 8 + 32;

/// A cache key (blake3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey(pub [u8; 32]);

impl CacheKey {
    /// The key of one source's responses at `receivers_m` in a scene with content hash
    /// `scene_hash`.
    pub fn new(
        scene_hash: &[u8; 32],
        source_m: [f32; 3],
        receivers_m: &[[f32; 3]],
        params: &PropagationParams,
    ) -> Self {
        let mut h = blake3::Hasher::new();
        h.update(b"crona-acoustics response cache");
        h.update(&PROPAGATION_MODEL_VERSION.to_le_bytes());
        h.update(scene_hash);
        for v in source_m {
            h.update(&v.to_le_bytes());
        }
        h.update(&(receivers_m.len() as u64).to_le_bytes());
        for r in receivers_m {
            for v in r {
                h.update(&v.to_le_bytes());
            }
        }
        // postcard of a plain struct is deterministic.
        h.update(&postcard::to_stdvec(params).unwrap_or_default());
        CacheKey(*h.finalize().as_bytes())
    }

    /// Lower-case hex.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// A folder of cached responses.
#[derive(Clone, Debug)]
pub struct ResponseCache {
    dir: PathBuf,
}

impl ResponseCache {
    /// A cache in `dir` (created if missing).
    pub fn new(dir: impl Into<PathBuf>) -> Result<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir).map_err(io_error(&dir))?;
        Ok(ResponseCache { dir })
    }

    /// The file a key lives in.
    pub fn path_for(&self, key: &CacheKey) -> PathBuf {
        self.dir.join(format!("{}.crir", key.to_hex()))
    }

    /// The cached responses of `key`; `Ok(None)` when absent, an error when the file exists but
    /// is not a valid cache file for this key.
    pub fn load(&self, key: &CacheKey) -> Result<Option<Vec<Response>>> {
        let path = self.path_for(key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(AcousticsError::Io { path, source: e }),
        };
        decode(&bytes, key)
            .map(Some)
            .map_err(|reason| AcousticsError::CorruptCache { path, reason })
    }

    /// Stores responses under `key` (atomically: temporary file, then rename).
    pub fn store(&self, key: &CacheKey, responses: &[Response]) -> Result<()> {
        let path = self.path_for(key);
        let payload = postcard::to_stdvec(responses).map_err(|e| AcousticsError::CorruptCache {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&CACHE_FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&key.0);
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(blake3::hash(&payload).as_bytes());
        bytes.extend_from_slice(&payload);
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        std::fs::write(&tmp, &bytes).map_err(io_error(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(io_error(&path))
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

fn decode(bytes: &[u8], key: &CacheKey) -> std::result::Result<Vec<Response>, String> {
    if bytes.len() < HEADER_LEN || &bytes[..8] != MAGIC {
        return Err("not a crona response cache file (bad magic or too short)".into());
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version != CACHE_FORMAT_VERSION {
        return Err(format!(
            "format version {version}; this build reads {CACHE_FORMAT_VERSION}"
        ));
    }
    if bytes[12..44] != key.0 {
        return Err("key in the file differs from its name".into());
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[44..52]);
    let payload = &bytes[HEADER_LEN..];
    if u64::from_le_bytes(len) != payload.len() as u64 {
        return Err("truncated payload".into());
    }
    if blake3::hash(payload).as_bytes() != &bytes[52..84] {
        return Err("payload checksum mismatch".into());
    }
    postcard::from_bytes(payload).map_err(|e| e.to_string())
}

/// Responses for every (source, receiver) pair, `[source][receiver]`, loading what the cache
/// has and tracing (and storing) the rest. Sources run one after another, receivers in
/// parallel; with `progress` an indicatif bar counts pairs on stderr.
pub fn build_responses(
    scene: &AcousticScene,
    scene_hash: &[u8; 32],
    sources_m: &[[f32; 3]],
    receivers_m: &[[f32; 3]],
    params: &PropagationParams,
    cache: Option<&ResponseCache>,
    progress: bool,
) -> Result<Vec<Vec<Response>>> {
    params.validate()?;
    let bar = ProgressBar::with_draw_target(
        Some((sources_m.len() * receivers_m.len()) as u64),
        if progress {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} pairs, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("acoustics");
    let mut out = Vec::with_capacity(sources_m.len());
    for &source in sources_m {
        let key = CacheKey::new(scene_hash, source, receivers_m, params);
        if let Some(cached) = cache.map(|c| c.load(&key)).transpose()?.flatten() {
            bar.inc(receivers_m.len() as u64);
            out.push(cached);
            continue;
        }
        let trace = SourceTrace::new(scene, source, params)?;
        let responses: Vec<Response> = receivers_m
            .par_iter()
            .map(|&r| {
                let response = trace.response_at(scene, r);
                bar.inc(1);
                response
            })
            .collect::<Result<_>>()?;
        if let Some(c) = cache {
            c.store(&key, &responses)?;
        }
        out.push(responses);
    }
    bar.finish_and_clear();
    Ok(out)
}
