//! `machine_poses` and `site_cloud_points`: where each machine was and what the site looked like, thinned,
//! so the archive replays as a scene (`sitetwin export mcap`) without the recording.

use super::{f64s, nullable_f64, time_column, utf8};
use crate::archive::read::{Columns, FromBatch, ReadError};
use crate::archive::schema::col;
use crate::archive::{Table, TableRows};
use arrow_array::{Array, RecordBatch};
use arrow_schema::ArrowError;
use std::path::Path;
use std::sync::Arc;

/// `machine_poses`.
pub const MACHINE_POSES: Table = Table {
    name: "machine_poses",
    version: 1,
    description: "Each machine's pose in the site frame as its edge agent estimated it, at most one row per source per `[trace] pose_interval_s` of capture time.",
    columns: &[
        col("time", "", "time of the estimate"),
        col("site_id", "", "site name"),
        col("source", "", "the edge source that published the pose"),
        col("x_m", "m", "site_from_machine translation, site frame"),
        col("y_m", "m", "site_from_machine translation, site frame"),
        col("z_m", "m", "site_from_machine translation, site frame"),
        col("qw", "", "site_from_machine rotation, unit quaternion (w, x, y, z)"),
        col("qx", "", "site_from_machine rotation, unit quaternion"),
        col("qy", "", "site_from_machine rotation, unit quaternion"),
        col("qz", "", "site_from_machine rotation, unit quaternion"),
    ],
};

/// `site_cloud_points`.
pub const SITE_CLOUD_POINTS: Table = Table {
    name: "site_cloud_points",
    version: 1,
    description: "Points of the hub's registered clouds (site frame), one row per point: at most one frame per source per `[trace] cloud_interval_s` of capture time, each thinned evenly to `[trace] cloud_max_points`.",
    columns: &[
        col("time", "", "capture time of the frame the point belongs to"),
        col("site_id", "", "site name"),
        col("source", "", "the edge source whose frame it is"),
        col("x_m", "m", "site frame"),
        col("y_m", "m", "site frame"),
        col("z_m", "m", "site frame"),
        col("intensity", "", "the sensor's intensity (null when the source has none)"),
    ],
};

/// One `machine_poses` row.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    /// Time of the estimate, ns since the Unix epoch.
    pub time_ns: i64,
    /// Site name.
    pub site: Arc<str>,
    /// Edge source.
    pub source: Arc<str>,
    /// Translation, site frame, m.
    pub xyz_m: [f64; 3],
    /// Rotation as a unit quaternion `[w, x, y, z]`.
    pub wxyz: [f64; 4],
}

/// One `site_cloud_points` row.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudPointRow {
    /// Capture time of its frame, ns since the Unix epoch.
    pub time_ns: i64,
    /// Site name.
    pub site: Arc<str>,
    /// Edge source.
    pub source: Arc<str>,
    /// Position, site frame, m.
    pub xyz_m: [f64; 3],
    /// Intensity, NaN when the source has none.
    pub intensity: f32,
}

impl TableRows for PoseRow {
    const TABLE: &'static Table = &MACHINE_POSES;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let xyz = |k: usize| f64s(rows.iter().map(move |r| r.xyz_m[k]));
        let q = |k: usize| f64s(rows.iter().map(move |r| r.wxyz[k]));
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| &*r.site))),
            ("source", utf8(rows.iter().map(|r| &*r.source))),
            ("x_m", xyz(0)),
            ("y_m", xyz(1)),
            ("z_m", xyz(2)),
            ("qw", q(0)),
            ("qx", q(1)),
            ("qy", q(2)),
            ("qz", q(3)),
        ])
    }
}

impl TableRows for CloudPointRow {
    const TABLE: &'static Table = &SITE_CLOUD_POINTS;

    fn time_ns(&self) -> i64 {
        self.time_ns
    }

    fn batch(rows: &[Self]) -> Result<RecordBatch, ArrowError> {
        let xyz = |k: usize| f64s(rows.iter().map(move |r| r.xyz_m[k]));
        RecordBatch::try_from_iter([
            ("time", time_column(rows.iter().map(|r| r.time_ns))),
            ("site_id", utf8(rows.iter().map(|r| &*r.site))),
            ("source", utf8(rows.iter().map(|r| &*r.source))),
            ("x_m", xyz(0)),
            ("y_m", xyz(1)),
            ("z_m", xyz(2)),
            (
                "intensity",
                nullable_f64(rows.iter().map(|r| f64::from(r.intensity))),
            ),
        ])
    }
}

/// The named text column, without nulls.
fn text<'a>(c: &Columns<'a>, name: &str) -> Result<&'a arrow_array::StringArray, ReadError> {
    let a = c.utf8(name)?;
    c.no_nulls(name, a)?;
    Ok(a)
}

/// The named float column, without nulls.
fn float<'a>(c: &Columns<'a>, name: &str) -> Result<&'a arrow_array::Float64Array, ReadError> {
    let a = c.f64(name)?;
    c.no_nulls(name, a)?;
    Ok(a)
}

impl FromBatch for PoseRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let time = c.time("time")?;
        c.no_nulls("time", time)?;
        let (site, source) = (text(&c, "site_id")?, text(&c, "source")?);
        let xyz = [float(&c, "x_m")?, float(&c, "y_m")?, float(&c, "z_m")?];
        let q = [
            float(&c, "qw")?,
            float(&c, "qx")?,
            float(&c, "qy")?,
            float(&c, "qz")?,
        ];
        Ok((0..batch.num_rows())
            .map(|i| PoseRow {
                time_ns: time.value(i),
                site: site.value(i).into(),
                source: source.value(i).into(),
                xyz_m: xyz.map(|a| a.value(i)),
                wxyz: q.map(|a| a.value(i)),
            })
            .collect())
    }
}

impl FromBatch for CloudPointRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let time = c.time("time")?;
        c.no_nulls("time", time)?;
        let (site, source) = (text(&c, "site_id")?, text(&c, "source")?);
        let xyz = [float(&c, "x_m")?, float(&c, "y_m")?, float(&c, "z_m")?];
        let intensity = c.f64("intensity")?;
        // Consecutive rows share their site and source: one allocation per run, not per point.
        let mut names: Option<(usize, Arc<str>, Arc<str>)> = None;
        Ok((0..batch.num_rows())
            .map(|i| {
                let (site, source) = match &names {
                    Some((k, s, src))
                        if site.value(*k) == site.value(i)
                            && source.value(*k) == source.value(i) =>
                    {
                        (Arc::clone(s), Arc::clone(src))
                    }
                    _ => {
                        let (s, src): (Arc<str>, Arc<str>) =
                            (site.value(i).into(), source.value(i).into());
                        names = Some((i, Arc::clone(&s), Arc::clone(&src)));
                        (s, src)
                    }
                };
                CloudPointRow {
                    time_ns: time.value(i),
                    site,
                    source,
                    xyz_m: xyz.map(|a| a.value(i)),
                    intensity: if intensity.is_null(i) {
                        f32::NAN
                    } else {
                        intensity.value(i) as f32
                    },
                }
            })
            .collect())
    }
}
