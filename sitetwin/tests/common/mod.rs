//! What the CLI tests share: running the `sitetwin` binary as a user would, and the Python of the test venv.
#![allow(dead_code)] // each test file uses some of these

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The test venv's Python (`$SITETWIN_VENV`, default `~/.cache/sitetwin/venv`, which `scripts/test`
/// installs); panics with what to run when it is missing.
pub fn venv_python() -> PathBuf {
    let venv = std::env::var_os("SITETWIN_VENV").map_or_else(
        || Path::new(&std::env::var_os("HOME").unwrap_or_default()).join(".cache/sitetwin/venv"),
        PathBuf::from,
    );
    let python = venv.join("bin/python");
    assert!(
        python.exists(),
        "{} missing: run scripts/test, which installs tests/python/requirements.txt there",
        python.display()
    );
    python
}

/// Runs `sitetwin <args>` and returns its exit status and output.
pub fn sitetwin(args: &[&str]) -> Output {
    match Command::new(env!("CARGO_BIN_EXE_sitetwin"))
        .args(args)
        .output()
    {
        Ok(out) => out,
        Err(e) => panic!("cannot run sitetwin: {e}"),
    }
}
