//! Shared harness for the workspace integration tests: start `sitetwin` subcommands as OS processes,
//! wait for conditions with timeouts (never bare sleeps), read Parquet output with arrow-rs, and cut a TCP
//! link on purpose ([`CutProxy`]).

mod proxy;

pub use proxy::CutProxy;

use anyhow::{bail, Context};
use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Path of the `sitetwin` binary built for this test run.
///
/// `SITETWIN_BIN` wins; otherwise the binary next to the test executable's `deps/` folder.
pub fn sitetwin_bin() -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os("SITETWIN_BIN") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe()?;
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .context("test executable has no parent directory")?;
    let bin = dir.join(format!("sitetwin{}", std::env::consts::EXE_SUFFIX));
    if !bin.exists() {
        bail!(
            "{} not found: build it first (cargo build -p sitetwin) or set SITETWIN_BIN",
            bin.display()
        );
    }
    Ok(bin)
}

/// `tests/data/real/<file>`: the real point-cloud files the repository ships (provenance and licences in
/// `tests/data/real/README.md`).
///
/// # Errors
///
/// When the file is missing, with a message naming the file and the folder.
pub fn real_data(file: &str) -> anyhow::Result<PathBuf> {
    let path = manifest_dir().join("../tests/data/real").join(file);
    if !path.exists() {
        bail!(
            "real test file {} is missing: it ships in tests/data/real (see its README)",
            path.display()
        );
    }
    Ok(path)
}

/// A free TCP port on loopback (bound and released; the race is acceptable in tests).
pub fn free_port() -> anyhow::Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(l.local_addr()?.port())
}

/// A child process that is killed when dropped; its output goes to `<dir>/<name>.log`.
pub struct Service {
    name: String,
    child: Child,
    log: PathBuf,
}

impl Service {
    /// Starts `sitetwin <args>`.
    pub fn start(name: &str, dir: &Path, args: &[&str]) -> anyhow::Result<Self> {
        Self::start_in(name, dir, Path::new("."), args)
    }

    /// Starts `sitetwin <args>` in the working directory `cwd` (where a config's relative paths point).
    pub fn start_in(name: &str, dir: &Path, cwd: &Path, args: &[&str]) -> anyhow::Result<Self> {
        let log = dir.join(format!("{name}.log"));
        let out = File::create(&log)?;
        let child = Command::new(sitetwin_bin()?)
            .current_dir(cwd)
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out)
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        Ok(Self {
            name: name.to_string(),
            child,
            log,
        })
    }

    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) -> anyhow::Result<()> {
        let status = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status()?;
        anyhow::ensure!(status.success(), "kill -TERM {} failed", self.pid());
        Ok(())
    }

    /// Waits for exit up to `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> anyhow::Result<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            if Instant::now() > deadline {
                bail!(
                    "{} did not exit within {timeout:?}; log:\n{}",
                    self.name,
                    self.log_text()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for a successful exit.
    pub fn wait_success(&mut self, timeout: Duration) -> anyhow::Result<()> {
        let status = self.wait(timeout)?;
        anyhow::ensure!(
            status.success(),
            "{} exited with {status}; log:\n{}",
            self.name,
            self.log_text()
        );
        Ok(())
    }

    /// What the process printed so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Polls `condition` every 50 ms until it returns `Some`, or fails after `timeout`.
pub fn wait_for<T>(
    what: &str,
    timeout: Duration,
    mut condition: impl FnMut() -> Option<T>,
) -> anyhow::Result<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = condition() {
            return Ok(v);
        }
        if Instant::now() > deadline {
            bail!("timed out after {timeout:?} waiting for {what}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Reads every record batch of one Parquet file.
pub fn read_parquet(path: &Path) -> anyhow::Result<Vec<RecordBatch>> {
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)?.build()?;
    Ok(reader.collect::<Result<Vec<_>, _>>()?)
}

/// Reads every `*.parquet` file of a folder (sorted by name), skipping hidden temporaries.
pub fn read_parquet_dir(dir: &Path) -> anyhow::Result<Vec<RecordBatch>> {
    let mut files = parquet_files(dir)?;
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    let mut out = Vec::new();
    for f in files {
        out.extend(read_parquet(&f)?);
    }
    Ok(out)
}

/// Every `.parquet` file under `dir`, at any depth (an archive table's Hive partitions), unsorted.
pub fn parquet_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).with_context(|| format!("listing {}", d.display()))? {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "parquet") {
                files.push(path);
            }
        }
    }
    Ok(files)
}

/// A column of a batch as a typed array.
pub fn column<'a, A: 'static>(batch: &'a RecordBatch, name: &str) -> anyhow::Result<&'a A> {
    batch
        .column_by_name(name)
        .with_context(|| format!("no column {name}"))?
        .as_any()
        .downcast_ref::<A>()
        .with_context(|| {
            format!(
                "column {name} has type {:?}",
                batch
                    .schema()
                    .field_with_name(name)
                    .map(|f| f.data_type().clone())
            )
        })
}

/// The package's folder: Cargo's `CARGO_MANIFEST_DIR` of the running test (every workspace member sits one
/// level under the root), else the one this crate was compiled in. A target directory shared by checkouts
/// at other paths keeps a library compiled in another checkout, whose compile-time path may be gone.
fn manifest_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
}
