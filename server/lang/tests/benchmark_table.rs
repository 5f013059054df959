//! The committed table holds exactly the texts the sampler can emit for the benchmark scenes.

use std::collections::BTreeSet;

use crona_lang::{
    BENCHMARK_SCENES, EMBEDDING_DIM, EmbeddingTable, MODEL_ID, Modality, benchmark_texts,
    enumerate, sample,
};

#[test]
fn table_covers_every_benchmark_instruction() {
    let table = EmbeddingTable::benchmark();
    for scene in &BENCHMARK_SCENES {
        let targets = scene.targets();
        for modality in Modality::ALL {
            for i in enumerate(&targets, modality) {
                assert!(
                    table.get(&i.text).is_some(),
                    "{}: {:?} missing",
                    scene.name,
                    i.text
                );
            }
            for seed in 0..200 {
                for agent in 0..3 {
                    let i = sample(&targets, modality, seed, agent);
                    let v = i
                        .embedding()
                        .expect("sampled benchmark text is in the table");
                    assert_eq!(v.len(), EMBEDDING_DIM);
                }
            }
        }
    }
}

#[test]
fn table_holds_nothing_else() {
    let table = EmbeddingTable::benchmark();
    let texts: BTreeSet<&str> = table.texts().collect();
    let want = benchmark_texts();
    assert_eq!(texts.len(), want.len());
    assert!(want.iter().all(|t| texts.contains(t.as_str())));
    // 1-, 1-, 2-, 2-, 3-target scenes: 24 + 24 + 28 + 28 + 32 texts, less the 8 single-target
    // texts the picture (Studio, Ranch) and the table (Ranch, Maze) share.
    assert_eq!(table.len(), 24 + 24 + 28 + 28 + 32 - 8);
    assert_eq!(table.model(), MODEL_ID);
}

#[test]
fn table_vectors_are_unit_norm() {
    let table = EmbeddingTable::benchmark();
    for i in 0..table.len() {
        let (text, v) = table.entry(i).expect("row in range");
        let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "{text:?}: norm {norm}");
    }
}
