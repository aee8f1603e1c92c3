//! The ground-truth tables of a recording as Arrow record batches, written as atomic Parquet files
//! under `truth/`. Column names and types are a contract (docs/recording.md): `time` is
//! `timestamp[ns, UTC]` in every table, lengths are metres, angles radians, quaternions `qx qy qz
//! qw` (`site_from_child` or `parent_from_sensor`, scalar last as in ROS).

use super::truth::{ExtrinsicRow, PoseRow, TruthRows};
use anyhow::Context;
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, TimestampNanosecondArray,
};
use arrow_schema::ArrowError;
use sitetwin_analytics::archive::write_parquet_atomic;
use sitetwin_core::Iso3;
use std::path::Path;
use std::sync::Arc;

type Columns = Vec<(&'static str, ArrayRef)>;

fn time(rows: impl IntoIterator<Item = i64>) -> ArrayRef {
    Arc::new(TimestampNanosecondArray::from_iter_values(rows).with_timezone("UTC"))
}

fn utf8<'a>(values: impl IntoIterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(values))
}

fn f64s(values: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(values))
}

/// `prefix` + `x_m y_m z_m qx qy qz qw` of each pose.
fn pose_columns(prefix: &'static [&'static str; 7], poses: &[Iso3]) -> Columns {
    let value = |p: &Iso3, k: usize| {
        let (t, q) = (p.translation.vector, p.rotation);
        [t.x, t.y, t.z, q.i, q.j, q.k, q.w][k]
    };
    (0..7)
        .map(|k| (prefix[k], f64s(poses.iter().map(|p| value(p, k)))))
        .collect()
}

const POSE: [&str; 7] = ["x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"];
const NOMINAL: [&str; 7] = [
    "nominal_x_m",
    "nominal_y_m",
    "nominal_z_m",
    "nominal_qx",
    "nominal_qy",
    "nominal_qz",
    "nominal_qw",
];
const JOINTS: [&str; 4] = ["swing_rad", "boom_rad", "arm_rad", "bucket_rad"];

fn poses(rows: &[PoseRow]) -> Columns {
    let mut c: Columns = vec![
        ("time", time(rows.iter().map(|r| r.time_ns))),
        ("id", utf8(rows.iter().map(|r| r.id.as_str()))),
        ("kind", utf8(rows.iter().map(|r| r.kind))),
        (
            "child_frame_id",
            utf8(rows.iter().map(|r| r.child_frame_id.as_str())),
        ),
    ];
    let isos: Vec<Iso3> = rows.iter().map(|r| r.site_from_child).collect();
    c.extend(pose_columns(&POSE, &isos));
    for (k, name) in JOINTS.into_iter().enumerate() {
        let joint = rows.iter().map(|r| r.joints_rad.map(|q| q[k]));
        c.push((name, Arc::new(Float64Array::from_iter(joint)) as ArrayRef));
    }
    c
}

fn extrinsics(rows: &[ExtrinsicRow]) -> Columns {
    let mut c: Columns = vec![
        ("time", time(rows.iter().map(|r| r.time_ns))),
        ("source", utf8(rows.iter().map(|r| r.source.as_str()))),
        ("kind", utf8(rows.iter().map(|r| r.kind))),
        (
            "parent_frame_id",
            utf8(rows.iter().map(|r| r.parent_frame_id.as_str())),
        ),
        ("frame_id", utf8(rows.iter().map(|r| r.frame_id.as_str()))),
    ];
    let truth: Vec<Iso3> = rows.iter().map(|r| r.true_mount).collect();
    let nominal: Vec<Iso3> = rows.iter().map(|r| r.nominal_mount).collect();
    c.extend(pose_columns(&POSE, &truth));
    c.extend(pose_columns(&NOMINAL, &nominal));
    let error = |r: &ExtrinsicRow| r.true_mount.inverse() * r.nominal_mount;
    let error_m = rows.iter().map(|r| error(r).translation.vector.norm());
    let error_deg = rows.iter().map(|r| error(r).rotation.angle().to_degrees());
    c.push(("error_m", f64s(error_m)));
    c.push(("error_deg", f64s(error_deg)));
    c
}

/// Every table: its file name under `truth/` and its columns.
fn tables(t: &TruthRows) -> Vec<(&'static str, Columns)> {
    let (g, cells, s) = (&t.grading, &t.grading_cells, &t.spheres);
    let value = |rows: &[super::truth::ValueRow], id: &'static str, value: &'static str| {
        vec![
            ("time", time(rows.iter().map(|r| r.time_ns))),
            (id, utf8(rows.iter().map(|r| r.id.as_str()))),
            (value, f64s(rows.iter().map(|r| r.value))),
        ]
    };
    let xyz = |k: usize, rows: &[[f64; 3]]| f64s(rows.iter().map(|p| p[k]));
    let true_m: Vec<[f64; 3]> = s.iter().map(|r| r.true_m).collect();
    let surveyed_m: Vec<[f64; 3]> = s.iter().map(|r| r.surveyed_m).collect();
    vec![
        (
            "grading",
            vec![
                ("time", time(g.iter().map(|r| r.time_ns))),
                ("design_id", utf8(g.iter().map(|r| r.design_id.as_str()))),
                ("graded_area_m2", f64s(g.iter().map(|r| r.graded_area_m2))),
                ("design_area_m2", f64s(g.iter().map(|r| r.design_area_m2))),
            ],
        ),
        (
            "grading_cells",
            vec![
                ("time", time(cells.iter().map(|r| r.time_ns))),
                (
                    "design_id",
                    utf8(cells.iter().map(|r| r.design_id.as_str())),
                ),
                ("x_m", f64s(cells.iter().map(|r| r.xy_m[0]))),
                ("y_m", f64s(cells.iter().map(|r| r.xy_m[1]))),
                (
                    "valid",
                    Arc::new(BooleanArray::from_iter(cells.iter().map(|r| Some(r.valid)))),
                ),
            ],
        ),
        ("loading", value(&t.loading, "truck_id", "volume_m3")),
        ("columns", value(&t.columns, "column_id", "height_m")),
        ("poses", poses(&t.poses)),
        (
            "spheres",
            vec![
                ("time", time(s.iter().map(|r| r.time_ns))),
                ("sphere_id", utf8(s.iter().map(|r| r.id.as_str()))),
                ("x_m", xyz(0, &true_m)),
                ("y_m", xyz(1, &true_m)),
                ("z_m", xyz(2, &true_m)),
                ("surveyed_x_m", xyz(0, &surveyed_m)),
                ("surveyed_y_m", xyz(1, &surveyed_m)),
                ("surveyed_z_m", xyz(2, &surveyed_m)),
                ("radius_m", f64s(s.iter().map(|r| r.radius_m))),
            ],
        ),
        ("extrinsics", extrinsics(&t.extrinsics)),
    ]
}

/// The record batches, by table name (all seven, empty ones with their schema).
pub fn batches(rows: &TruthRows) -> Result<Vec<(&'static str, RecordBatch)>, ArrowError> {
    tables(rows)
        .into_iter()
        .map(|(name, columns)| Ok((name, RecordBatch::try_from_iter(columns)?)))
        .collect()
}

/// Writes `truth/<table>.parquet` under `dir` for every table; returns each table's row count.
pub fn write_truth(dir: &Path, rows: &TruthRows) -> anyhow::Result<Vec<(&'static str, usize)>> {
    let mut counts = Vec::new();
    for (name, batch) in batches(rows).context("building the truth tables")? {
        let path = dir.join("truth").join(format!("{name}.parquet"));
        write_parquet_atomic(&path, &batch)
            .with_context(|| format!("writing {}", path.display()))?;
        counts.push((name, batch.num_rows()));
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_schema::{DataType, TimeUnit};

    #[test]
    fn empty_tables_keep_their_schema_and_time_is_utc_nanoseconds() -> Result<(), ArrowError> {
        let all = batches(&TruthRows::default())?;
        let names: Vec<_> = all.iter().map(|(n, _)| *n).collect();
        let expected = [
            "grading",
            "grading_cells",
            "loading",
            "columns",
            "poses",
            "spheres",
            "extrinsics",
        ];
        assert_eq!(names, expected);
        for (name, batch) in &all {
            assert_eq!(batch.num_rows(), 0, "{name}");
            let time = batch.schema().field(0).clone();
            assert_eq!(time.name(), "time", "{name}");
            let utc = DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into()));
            assert_eq!(time.data_type(), &utc, "{name}");
        }
        let loading = &all[2].1.schema();
        let cols: Vec<_> = loading.fields().iter().map(|f| f.name().clone()).collect();
        assert_eq!(cols, ["time", "truck_id", "volume_m3"]);
        Ok(())
    }
}
