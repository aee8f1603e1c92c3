//! Criterion benches of sitetwin's inner loops live in `benches/`; run them with
//! `cargo bench -p sitetwin-bench`. Whole-pipeline figures come from `sitetwin bench …`.

use std::path::{Path, PathBuf};

/// `shared/data/real/<file>` in the nearest ancestor of this crate that has it (`../shared` from the main
/// checkout, higher from a worktree); the plain `../../shared/...` path when none does, so the read fails
/// with that path in its message.
pub fn real_data(file: &str) -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .map(|d| d.join("shared/data/real").join(file))
        .find(|p| p.exists())
        .unwrap_or_else(|| manifest.join("../../shared/data/real").join(file))
}
