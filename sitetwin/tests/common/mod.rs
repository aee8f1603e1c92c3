//! What the CLI tests share: running the `sitetwin` binary as a user would.

use std::process::{Command, Output};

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
