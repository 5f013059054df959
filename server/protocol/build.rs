//! Compiles schemas/crona/v1/*.proto with protox (a protobuf compiler in Rust: no system
//! protoc) and generates the prost types.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let schemas = manifest.join("../../schemas");
    let v1 = schemas.join("crona/v1");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&v1)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "proto"))
        .collect();
    files.sort();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    println!("cargo:rerun-if-changed={}", v1.display());
    let descriptors = protox::compile(&files, [&schemas])?;
    prost_build::Config::new()
        // Tensor data and images are views into the received buffer, not copies.
        .bytes([".crona.v1.Tensor.data", ".crona.v1.Image.png"])
        .compile_fds(descriptors)?;
    Ok(())
}
