//! Where the real test files are: `tests/data/real/` at the repository root (provenance and licences in its
//! README). Compiled into the unit tests (`#[cfg(test)]` in `lib.rs`) and, by path, into the integration tests,
//! so the crate has one helper.

use std::path::{Path, PathBuf};

/// `tests/data/real/<file>`; panics naming the file and the folder when it is missing.
pub fn real_data(file: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    assert!(
        path.exists(),
        "real test file {} is missing: it ships in tests/data/real (see its README)",
        path.display()
    );
    path
}
