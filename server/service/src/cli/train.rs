//! `crona train` and `crona plot`: hand over to the `crona-train` binary (baselines/crona-train,
//! built on libtorch), so the default `crona` build needs no torch.

use std::path::PathBuf;
use std::process::Command;

/// Where `crona-train` may be: `$CRONA_TRAIN_BIN`, beside this executable, the crate's own
/// release build in this checkout, then `PATH`.
pub(crate) fn find_trainer() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CRONA_TRAIN_BIN") {
        return Some(PathBuf::from(p));
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join("crona-train")));
    let checkout = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../baselines/crona-train/target/release/crona-train");
    let on_path = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("crona-train"))
            .find(|p| p.is_file())
    });
    [beside, Some(checkout), on_path]
        .into_iter()
        .flatten()
        .find(|p| p.is_file())
}

/// Runs `crona-train SUBCOMMAND ARGS...` and returns its exit status as ours.
pub fn hand_over(subcommand: &str, args: &[String]) -> anyhow::Result<()> {
    let Some(trainer) = find_trainer() else {
        anyhow::bail!(
            "`crona {subcommand}` runs the crona-train binary (it needs libtorch, so the default crona build leaves it out), \
             and none was found (looked at $CRONA_TRAIN_BIN, beside this executable, baselines/crona-train/target/release, PATH). \
             Build it with `scripts/build-train` (creates the venv with torch==2.11.0 and runs cargo build --release in baselines/crona-train)"
        );
    };
    let status = Command::new(&trainer)
        .arg(subcommand)
        .args(args)
        .status()
        .map_err(|e| anyhow::anyhow!("running {}: {e}", trainer.display()))?;
    if status.success() {
        Ok(())
    } else {
        anyhow::bail!("{} {subcommand} failed ({status})", trainer.display())
    }
}
