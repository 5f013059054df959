//! `crona train` and `crona plot`: hand over to the `crona-train` binary (baselines/crona-train,
//! built on libtorch by `scripts/build-train`), so the default `crona` build needs no torch.

use std::path::PathBuf;
use std::process::Command;

/// Where `crona-train` may be: `$CRONA_TRAIN_BIN`, beside this executable, the workspace's
/// release build in this checkout (`scripts/build-train`), then `PATH`.
pub(crate) fn find_trainer() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CRONA_TRAIN_BIN") {
        return Some(PathBuf::from(p));
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join("crona-train")));
    let checkout =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/release/crona-train");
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
    if subcommand == "plot" {
        for pair in args.windows(2) {
            if pair[0] == "--out" {
                super::require_png(std::path::Path::new(&pair[1]), "--out")?;
            }
        }
        for a in args {
            if let Some(v) = a.strip_prefix("--out=") {
                super::require_png(std::path::Path::new(v), "--out")?;
            }
        }
    }
    let Some(trainer) = find_trainer() else {
        anyhow::bail!(
            "`crona {subcommand}` runs the crona-train binary (it needs libtorch, so the default crona build leaves it out), \
             and none was found (looked at $CRONA_TRAIN_BIN, beside this executable, target/release (scripts/build-train), PATH). \
             Build it with `scripts/build-train` (creates the venv with torch==2.11.0 and runs cargo build --release in baselines/crona-train)"
        );
    };
    let status = Command::new(&trainer)
        .arg(subcommand)
        .args(args)
        .status()
        .map_err(|e| anyhow::anyhow!("running {}: {e}", trainer.display()))?;
    exit_of(status, &format!("crona-train {subcommand}"))
}

/// Ok on success; otherwise the child's exit status as ours, quietly: crona-train has
/// printed its own error already, and a second line naming its absolute path only repeats
/// it. A child killed by a signal is said once.
pub(crate) fn exit_of(status: std::process::ExitStatus, what: &str) -> anyhow::Result<()> {
    if status.success() {
        return Ok(());
    }
    match status.code() {
        Some(code) => {
            Err(super::Exit(u8::try_from(code).ok().filter(|&c| c != 0).unwrap_or(1)).into())
        }
        None => anyhow::bail!("{what} was stopped ({status})"),
    }
}
