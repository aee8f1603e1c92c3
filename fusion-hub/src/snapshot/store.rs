//! The snapshot directory: numbered files written atomically, the newest `keep` kept, the newest good one
//! restored.
//!
//! Files are `map-<n>.snap` with `n` a 20-digit counter (so names sort as numbers), one above the highest
//! ever seen in the directory. A file is written as `.map-<n>.snap.tmp`, synced, renamed and the directory
//! synced, so a reader never sees a partial snapshot; temporaries left by a crash are deleted on open. A file
//! that fails to restore (corrupt, or of another grid) is renamed `map-<n>.snap.rejected`: kept for a
//! post-mortem, never read again, never counted against `keep`.

use super::format::{self, SnapshotMeta};
use super::SnapshotError;
use sitetwin_core::elevation::{ElevationMap, FusionConfig};
use sitetwin_core::grid::GridSpec;
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

const PREFIX: &str = "map-";
const SUFFIX: &str = ".snap";
const REJECTED: &str = ".rejected";

/// One snapshot directory.
#[derive(Debug)]
pub struct SnapshotStore {
    dir: PathBuf,
    keep: usize,
    next: u64,
}

/// What [`SnapshotStore::restore`] found.
#[derive(Debug)]
pub struct Restored {
    /// The newest snapshot that read and fit, with its file and times.
    pub map: Option<(ElevationMap, PathBuf, SnapshotMeta)>,
    /// Every newer snapshot that did not, newest first (each renamed `.rejected`).
    pub errors: Vec<SnapshotError>,
}

fn io<'a>(op: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> SnapshotError + 'a {
    move |source| SnapshotError::Io {
        op,
        path: path.to_path_buf(),
        source,
    }
}

/// The counter of a snapshot file name (`.rejected` ones too, so a number is never reused).
fn number(name: &str) -> Option<u64> {
    let rest = name.strip_prefix(PREFIX)?;
    let digits = rest
        .strip_suffix(SUFFIX)
        .or_else(|| rest.strip_suffix(".snap.rejected"))?;
    digits.parse().ok()
}

impl SnapshotStore {
    /// Opens (creating) `dir`, deletes temporaries a crash left, and finds the next file number.
    pub fn open(dir: &Path, keep: usize) -> Result<Self, SnapshotError> {
        fs::create_dir_all(dir).map_err(io("create directory", dir))?;
        let mut next = 0;
        for entry in fs::read_dir(dir).map_err(io("list", dir))? {
            let entry = entry.map_err(io("list", dir))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(&format!(".{PREFIX}")) && name.ends_with(".tmp") {
                let path = entry.path();
                tracing::warn!(path = %path.display(), "deleting a snapshot left half-written");
                fs::remove_file(&path).map_err(io("delete", &path))?;
            } else if let Some(n) = number(&name) {
                next = next.max(n + 1);
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            keep: keep.max(1),
            next,
        })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Readable-named snapshots (not `.rejected`), newest first.
    pub fn list(&self) -> Result<Vec<PathBuf>, SnapshotError> {
        let mut found: Vec<(u64, PathBuf)> = Vec::new();
        for entry in fs::read_dir(&self.dir).map_err(io("list", &self.dir))? {
            let entry = entry.map_err(io("list", &self.dir))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.ends_with(SUFFIX) {
                if let Some(n) = number(&name) {
                    found.push((n, entry.path()));
                }
            }
        }
        found.sort_unstable_by_key(|f| std::cmp::Reverse(f.0));
        Ok(found.into_iter().map(|(_, p)| p).collect())
    }

    /// Writes `bytes` (a whole snapshot file) atomically as the next number, then deletes all but the
    /// newest `keep`. Returns the new file.
    pub fn write(&mut self, bytes: &[u8]) -> Result<PathBuf, SnapshotError> {
        fs::create_dir_all(&self.dir).map_err(io("create directory", &self.dir))?;
        let name = format!("{PREFIX}{:020}{SUFFIX}", self.next);
        let path = self.dir.join(&name);
        let tmp = self.dir.join(format!(".{name}.tmp"));
        let written = File::create(&tmp)
            .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
            .map_err(io("write", &tmp));
        if let Err(e) = written {
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
        fs::rename(&tmp, &path).map_err(io("rename", &path))?;
        if let Ok(d) = File::open(&self.dir) {
            let _ = d.sync_all();
        }
        self.next += 1;
        for old in self.list()?.into_iter().skip(self.keep) {
            fs::remove_file(&old).map_err(io("delete", &old))?;
        }
        Ok(path)
    }

    /// The newest snapshot that reads and fits `spec`, as a map fused on with `config`. Every newer file
    /// that fails is returned as an error and renamed `.rejected`, so the next save does not push the
    /// good one out.
    pub fn restore(&self, spec: GridSpec, config: &FusionConfig) -> Restored {
        let mut out = Restored {
            map: None,
            errors: Vec::new(),
        };
        let files = match self.list() {
            Ok(files) => files,
            Err(e) => {
                out.errors.push(e);
                return out;
            }
        };
        for path in files {
            match read(&path, spec, config) {
                Ok((map, meta)) => {
                    out.map = Some((map, path, meta));
                    break;
                }
                Err(e) => {
                    let mut aside = path.clone().into_os_string();
                    aside.push(REJECTED);
                    if let Err(rename) = fs::rename(&path, &aside) {
                        tracing::warn!(path = %path.display(), "cannot set a bad snapshot aside: {rename}");
                    }
                    out.errors.push(e);
                }
            }
        }
        out
    }
}

/// Reads one snapshot file into a map.
pub fn read(
    path: &Path,
    spec: GridSpec,
    config: &FusionConfig,
) -> Result<(ElevationMap, SnapshotMeta), SnapshotError> {
    let bytes = fs::read(path).map_err(io("read", path))?;
    let (snapshot, meta) = format::decode(&bytes).map_err(|source| SnapshotError::Format {
        path: path.to_path_buf(),
        source,
    })?;
    let map = ElevationMap::from_snapshot(spec, config, &snapshot).map_err(|source| {
        SnapshotError::Map {
            path: path.to_path_buf(),
            source,
        }
    })?;
    Ok((map, meta))
}
