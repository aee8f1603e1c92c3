//! Point-cloud files as a source: one LAS/LAZ, PLY or PCD file, or a directory of them played in
//! name order, one frame per file at `input.files_frame_hz`.
//!
//! LAS/LAZ coordinates come back in metres relative to the file's origin (feet are converted when
//! the CRS says so); the CRS the header names is logged once per file. A file that does not read
//! is counted and skipped. With `input.files_site_pose` every frame carries that pose, after the file's
//! own origin (`world = origin + xyz`, see `sitetwin_formats::LoadedCloud`), as its `site_from_machine`,
//! so the hub fuses it like a posed sensor's; without it the origin is dropped and the frame has no pose.

use super::{InputStats, Source, SourceError, SourceFrame};
use crate::input::InputConfig;
use sitetwin_formats::{read_cloud, Format, LoadedCloud};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

/// Point-cloud files played as frames.
pub struct FileSource {
    files: Vec<PathBuf>,
    period_ns: i64,
    start_ns: i64,
    site_from_file: Option<sitetwin_core::Iso3>,
}

/// Metres per unit of a CRS's linear unit, as `LoadedCloud::units` names it.
pub fn metres_per_unit(units: Option<&str>) -> f64 {
    match units {
        Some("international feet") => 0.3048,
        Some("US survey feet") => 1200.0 / 3937.0,
        _ => 1.0,
    }
}

impl FileSource {
    /// The files of `config.path`: the file itself, or the directory's readable point-cloud
    /// files sorted by name.
    ///
    /// # Errors
    /// [`SourceError::File`] when the path cannot be listed or holds no point-cloud file.
    pub fn open(config: &InputConfig) -> Result<Self, SourceError> {
        let path = &config.path;
        let error = |reason: String| SourceError::File {
            path: path.display().to_string(),
            reason,
        };
        let files = match path.is_dir() {
            false => vec![path.clone()],
            true => {
                let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                    .map_err(|e| error(e.to_string()))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| Format::from_path(p).is_some())
                    .collect();
                files.sort();
                files
            }
        };
        if files.is_empty() || !files[0].exists() {
            return Err(error("no .las, .laz, .ply or .pcd file there".into()));
        }
        let start_ns = match config.files_start_unix_ns {
            0 => sitetwin_bus::unix_now_ns(),
            t => t,
        };
        Ok(Self {
            files,
            period_ns: (1e9 / config.files_frame_hz) as i64,
            start_ns,
            site_from_file: config.files_site_pose.map(|p| p.site_from_file()),
        })
    }

    fn frame(
        path: &Path,
        stamp_ns: i64,
        site_from_file: Option<sitetwin_core::Iso3>,
    ) -> Result<SourceFrame, sitetwin_formats::FormatError> {
        let LoadedCloud {
            mut cloud,
            crs,
            units,
            origin,
            damage,
            ..
        } = read_cloud(path)?;
        if let Some(damage) = damage {
            tracing::warn!(
                file = %path.display(),
                "damaged file: {} points lost in {} corrupt chunks; the rest is used",
                damage.points_lost,
                damage.lost_chunks.len()
            );
        }
        let scale = metres_per_unit(units.as_deref());
        if scale != 1.0 {
            let s = scale as f32;
            cloud.xyz.iter_mut().flatten().for_each(|v| *v *= s);
        }
        // The points are `world = origin + xyz` (LAS keeps f32 precise so): the frame's pose on the site
        // takes the origin in.
        let site_from_machine = site_from_file.map(|site_from_file| {
            let [x, y, z] = origin.map(|v| v * scale);
            site_from_file * sitetwin_core::Iso3::translation(x, y, z)
        });
        if let Some(crs) = crs {
            let head: String = crs.chars().take(120).collect();
            tracing::info!(
                file = %path.display(),
                units = units.as_deref().unwrap_or("unstated"),
                origin = ?origin,
                "CRS: {head}"
            );
        }
        Ok(SourceFrame {
            stamp_ns,
            frame_id: path
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
            site_from_machine,
            cloud,
            ..SourceFrame::default()
        })
    }
}

impl Source for FileSource {
    fn produce(
        &mut self,
        stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError> {
        for (k, path) in self.files.iter().enumerate() {
            let stamp_ns = self.start_ns + k as i64 * self.period_ns;
            match Self::frame(path, stamp_ns, self.site_from_file) {
                Ok(frame) => {
                    stats.frames.fetch_add(1, Ordering::Relaxed);
                    if frame.site_from_machine.is_none() {
                        stats.frames_without_pose.fetch_add(1, Ordering::Relaxed);
                    }
                    if !sink(frame) {
                        break;
                    }
                }
                Err(e) => stats.count_error(&format!("{}", path.display()), &e),
            }
        }
        Ok(())
    }

    fn len_hint(&self) -> Option<u64> {
        Some(self.files.len() as u64)
    }
}
