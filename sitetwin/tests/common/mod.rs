//! What the CLI tests share: running the `sitetwin` binary as a user would, and the Python of the test venv.
#![allow(dead_code)] // each test file uses some of these

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `tests/python/<script> <dir> <args…>` in the test venv (a third-party writer) and returns the JSON
/// it left in `dir/<json_name>`; panics with the script's stderr when it fails.
pub fn run_python_writer(
    script: &str,
    dir: &Path,
    args: &[String],
    json_name: &str,
) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/python")
        .join(script);
    let out = Command::new(venv_python())
        .arg(&path)
        .arg(dir)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {script}: {e}"));
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join(json_name))
        .unwrap_or_else(|e| panic!("{script} left no {json_name}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{json_name}: {e}"))
}

/// Runs `tests/python/<script> <args…>` in the test venv (a third-party writer) and returns its
/// stdout; panics with the script's stderr when it fails.
pub fn run_python_script(script: &str, args: &[String]) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/python")
        .join(script);
    let out = Command::new(venv_python())
        .arg(&path)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {script}: {e}"));
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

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

/// The `sitetwin` binary: `$SITETWIN_BIN` when set (as the multi-process harness of `tests/` takes it: a
/// target directory shared by several checkouts may hold another's build at `CARGO_BIN_EXE_sitetwin`), else
/// the one Cargo built for these tests.
pub fn sitetwin_bin() -> PathBuf {
    std::env::var_os("SITETWIN_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_sitetwin")),
        PathBuf::from,
    )
}

/// Runs `sitetwin <args>` and returns its exit status and output.
pub fn sitetwin(args: &[&str]) -> Output {
    // Tests run demos and replays in parallel: each router on a free port, not the default 7447.
    let run = Command::new(sitetwin_bin())
        .args(args)
        .env("SITETWIN_LISTEN", "tcp/127.0.0.1:0")
        .output();
    match run {
        Ok(out) => out,
        Err(e) => panic!("cannot run sitetwin: {e}"),
    }
}

/// Replays the recording a third-party writer left in `dir` (`dir/bag`, `dir/site.toml`) into
/// `dir/archive` and returns the `--json` summary; panics with stderr when the replay fails.
pub fn replay_recording(dir: &Path) -> serde_json::Value {
    let path = |name: &str| dir.join(name).display().to_string();
    let (bag, site, archive) = (path("bag"), path("site.toml"), path("archive"));
    let out = sitetwin(&["replay", &bag, "--site", &site, "--out", &archive, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("summary JSON")
}
