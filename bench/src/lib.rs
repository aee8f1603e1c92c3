//! Criterion benches of sitetwin's inner loops live in `benches/`; run them with
//! `cargo bench -p sitetwin-bench`. Whole-pipeline figures come from `sitetwin bench …`.

use std::path::PathBuf;

/// `tests/data/real/<file>` of the repository (the real files the benches and tests read; provenance and
/// licences in its README).
///
/// # Errors
///
/// [`std::io::ErrorKind::NotFound`], with a message naming the file and the folder, when the file is missing.
pub fn real_data(file: &str) -> std::io::Result<PathBuf> {
    let path = manifest_dir().join("../tests/data/real").join(file);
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

/// The package's folder: Cargo's `CARGO_MANIFEST_DIR` of the running test (every workspace member sits one
/// level under the root), else the one this crate was compiled in. A target directory shared by checkouts
/// at other paths keeps a library compiled in another checkout, whose compile-time path may be gone.
fn manifest_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
}
