//! Encoder tests (feature `encoder`; need the model: run `scripts/venv` or set
//! `CRONA_MINILM_DIR`). They fail, saying what to do, when the model is missing.
#![cfg(feature = "encoder")]

use std::sync::LazyLock;

use crona_lang::{EMBEDDING_DIM, Embedder, EmbeddingTable, Encoder, LangError, benchmark_texts};

static ENCODER: LazyLock<Encoder> = LazyLock::new(|| match Encoder::from_env() {
    Ok(e) => e,
    Err(e) => panic!("{e}"),
});

fn norm(v: &[f32]) -> f32 {
    v.iter().map(|x| x * x).sum::<f32>().sqrt()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn committed_table_is_the_encoders_output() {
    let table = EmbeddingTable::benchmark();
    let texts: Vec<&str> = table.texts().collect();
    assert_eq!(
        texts,
        benchmark_texts(),
        "table is stale: rerun the embed_table example"
    );
    for (text, got) in texts
        .iter()
        .zip(ENCODER.encode_batch(&texts).expect("encodes"))
    {
        let want = table.get(text).expect("in table");
        let d = max_abs_diff(want, &got);
        assert!(d <= 1e-5, "{text:?}: max |Δ| = {d}");
    }
}

#[test]
fn embeddings_are_unit_norm_and_384_wide() {
    let texts = [
        "",
        "Find the sink.",
        "an entirely unrelated sentence about the weather",
    ];
    for (t, v) in texts
        .iter()
        .zip(ENCODER.encode_batch(&texts).expect("encodes"))
    {
        assert_eq!(v.len(), EMBEDDING_DIM);
        assert!((norm(&v) - 1.0).abs() < 1e-5, "{t:?}: norm {}", norm(&v));
    }
    let e = ENCODER.encode("Find the sink.").expect("encodes");
    assert!((norm(&e) - 1.0).abs() < 1e-5);
}

#[test]
fn batching_and_padding_do_not_change_results() {
    let texts = [
        "Find the sink.",
        "Listen for the sound of dripping water and use it to find the sink.",
    ];
    let batch = ENCODER.encode_batch(&texts).expect("encodes");
    for (t, b) in texts.iter().zip(&batch) {
        let single = ENCODER.encode(t).expect("encodes");
        assert!(max_abs_diff(&single, b) < 1e-5, "{t:?}");
    }
    assert!(
        ENCODER
            .encode_batch::<&str>(&[])
            .expect("empty batch")
            .is_empty()
    );
}

#[test]
fn texts_are_truncated_at_256_word_pieces() {
    assert_eq!(ENCODER.max_seq_length(), 256);
    let filler = "the sink is here ".repeat(80); // 320 word pieces
    let a = ENCODER
        .encode(&format!("{filler} and a bed"))
        .expect("encodes");
    let b = ENCODER
        .encode(&format!("{filler} and a dragging chair"))
        .expect("encodes");
    assert!(
        max_abs_diff(&a, &b) == 0.0,
        "text after piece 256 must be ignored"
    );
    let c = ENCODER
        .encode(&format!("a dragging chair and {filler}"))
        .expect("encodes");
    assert!(
        max_abs_diff(&a, &c) > 1e-3,
        "text before piece 256 must count"
    );
}

#[test]
fn similar_instructions_are_closer_than_unrelated_ones() {
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>();
    let sink = ENCODER
        .encode("Please find the sink in the environment.")
        .expect("encodes");
    let sink2 = ENCODER
        .encode("Look for the sink in the scene.")
        .expect("encodes");
    let other = ENCODER
        .encode("Stock prices fell sharply on Tuesday.")
        .expect("encodes");
    assert!(dot(&sink, &sink2) > dot(&sink, &other) + 0.2);
}

#[test]
fn embedder_uses_the_table_then_the_encoder() {
    let embedder = Embedder::new();
    let text = "Can you hear where the bed is?";
    assert!(embedder.in_table(text));
    let from_table = embedder.embed(text).expect("in table");
    assert_eq!(
        &from_table,
        EmbeddingTable::benchmark().get(text).expect("in table")
    );
    let outside = "Find the lamp next to the window.";
    assert!(!embedder.in_table(outside));
    let encoded = embedder.embed(outside).expect("encoder fallback");
    assert!(max_abs_diff(&encoded, &ENCODER.encode(outside).expect("encodes")) < 1e-6);
}

#[test]
fn missing_model_dir_is_a_clear_error() {
    let err = Encoder::load(std::path::Path::new("/nonexistent/minilm")).expect_err("no model");
    assert!(matches!(err, LangError::IncompleteModelDir { .. }), "{err}");
    assert!(err.to_string().contains("scripts/venv"), "{err}");
}
