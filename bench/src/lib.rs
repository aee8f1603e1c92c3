//! Criterion benches of sitetwin's inner loops live in `benches/`; run them with
//! `cargo bench -p sitetwin-bench`. Whole-pipeline figures come from `sitetwin bench …`.

use std::path::{Path, PathBuf};

/// `tests/data/real/<file>` of the repository (the real files the benches and tests read; provenance and
/// licences in its README).
///
/// # Errors
///
/// [`std::io::ErrorKind::NotFound`], with a message naming the file and the folder, when the file is missing.
pub fn real_data(file: &str) -> std::io::Result<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    if path.exists() {
        Ok(path)
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "real test file {} is missing: it ships in tests/data/real (see its README)",
                path.display()
            ),
        ))
    }
}
