//! The grading tables' rows decoded from archived batches ([`FromBatch`]), the inverse of their
//! `TableRows::batch`: columns by name with the documented types, nulls only where the table allows them.

use super::{GradingCellRow, GradingRow, SurfaceCellRow};
use crate::archive::read::{Columns, FromBatch, ReadError};
use arrow_array::{Array, RecordBatch};
use std::path::Path;

/// The `status` values of `grading_cells`, as the rows hold them.
const STATUSES: [&str; 4] = ["valid", "invalid", "unobserved", "stale"];

impl FromBatch for SurfaceCellRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let (time, last) = (c.time("time")?, c.time("last_observed")?);
        let (x, y, z, sigma) = (
            c.f64("x_m")?,
            c.f64("y_m")?,
            c.f64("z_m")?,
            c.f64("sigma_m")?,
        );
        let points = c.u64("points")?;
        c.no_nulls("time", time)?;
        c.no_nulls("last_observed", last)?;
        c.no_nulls("x_m", x)?;
        c.no_nulls("y_m", y)?;
        c.no_nulls("points", points)?;
        Ok((0..batch.num_rows())
            .map(|i| SurfaceCellRow {
                time_ns: time.value(i),
                x_m: x.value(i),
                y_m: y.value(i),
                z_m: if z.is_null(i) { f64::NAN } else { z.value(i) },
                sigma_m: if sigma.is_null(i) {
                    f64::NAN
                } else {
                    sigma.value(i)
                },
                points: points.value(i),
                last_observed_ns: last.value(i),
            })
            .collect())
    }
}

impl FromBatch for GradingRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let time = c.time("time")?;
        c.no_nulls("time", time)?;
        let text = |name: &str| {
            let a = c.utf8(name)?;
            c.no_nulls(name, a)?;
            Ok::<_, ReadError>(a)
        };
        let (site, design, machine) = (text("site_id")?, text("design_id")?, text("machine_id")?);
        let names = [
            "interval_s",
            "area_gained_m2",
            "area_lost_m2",
            "productivity_m2_per_s",
            "graded_area_m2",
            "design_area_m2",
            "percent_complete",
            "cut_remaining_m3",
            "fill_remaining_m3",
        ];
        let mut values = Vec::with_capacity(names.len());
        for name in names {
            values.push(c.f64(name)?);
        }
        let v = |k: usize, i: usize| match values[k].is_null(i) {
            true => f64::NAN,
            false => values[k].value(i),
        };
        Ok((0..batch.num_rows())
            .map(|i| GradingRow {
                time_ns: time.value(i),
                site_id: site.value(i).to_string(),
                design_id: design.value(i).to_string(),
                machine_id: machine.value(i).to_string(),
                interval_s: v(0, i),
                area_gained_m2: v(1, i),
                area_lost_m2: v(2, i),
                productivity_m2_per_s: v(3, i),
                graded_area_m2: v(4, i),
                design_area_m2: v(5, i),
                percent_complete: v(6, i),
                cut_remaining_m3: v(7, i),
                fill_remaining_m3: v(8, i),
            })
            .collect())
    }
}

impl FromBatch for GradingCellRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let (time, last) = (c.time("time")?, c.time("last_observed")?);
        let (design, status) = (c.utf8("design_id")?, c.utf8("status")?);
        let (x, y) = (c.f64("x_m")?, c.f64("y_m")?);
        let (z_design, z_actual) = (c.f64("z_design_m")?, c.f64("z_actual_m")?);
        for (name, a) in [
            ("time", time as &dyn Array),
            ("design_id", design),
            ("status", status),
            ("x_m", x),
            ("y_m", y),
            ("z_design_m", z_design),
        ] {
            c.no_nulls(name, a)?;
        }
        let mut rows = Vec::with_capacity(batch.num_rows());
        for i in 0..batch.num_rows() {
            let text = status.value(i);
            let Some(&status) = STATUSES.iter().find(|s| **s == text) else {
                return Err(ReadError::Column {
                    path: path.to_path_buf(),
                    column: "status".into(),
                    reason: format!(
                        "row {i}: unknown status {text:?} (expected one of {STATUSES:?})"
                    ),
                });
            };
            rows.push(GradingCellRow {
                time_ns: time.value(i),
                design_id: design.value(i).to_string(),
                x_m: x.value(i),
                y_m: y.value(i),
                z_design_m: z_design.value(i),
                z_actual_m: if z_actual.is_null(i) {
                    f64::NAN
                } else {
                    z_actual.value(i)
                },
                status,
                last_observed_ns: (!last.is_null(i)).then(|| last.value(i)),
            });
        }
        Ok(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::archive::read::{list_parts, read_rows, read_table, rows_at, sites, times_in};
    use crate::archive::Archive;

    type TestResult = Result<(), Box<dyn std::error::Error>>;

    fn surface(time_ns: i64, x_m: f64) -> SurfaceCellRow {
        SurfaceCellRow {
            time_ns,
            x_m,
            y_m: -2.5,
            z_m: 1.25,
            sigma_m: 0.01,
            points: 7,
            last_observed_ns: time_ns - 5,
        }
    }

    #[test]
    fn written_grading_tables_read_back_equal_by_site_and_time() -> TestResult {
        let dir = tempfile::tempdir()?;
        let day_ns = 86_400_000_000_000;
        let a = vec![surface(day_ns - 1, 0.05), surface(day_ns - 1, 0.15)];
        let b = vec![surface(day_ns + 1, 0.05)];
        let mut s1 = Archive::open(dir.path(), "s1")?;
        s1.write(&a)?;
        s1.write(&b)?;
        Archive::open(dir.path(), "s2")?.write(&[surface(3, 9.0)])?;
        let cells = vec![
            GradingCellRow {
                time_ns: 10,
                design_id: "pad".into(),
                x_m: 1.0,
                y_m: 2.0,
                z_design_m: 0.5,
                z_actual_m: 0.6,
                status: "invalid",
                last_observed_ns: Some(9),
            },
            GradingCellRow {
                time_ns: 10,
                design_id: "pad".into(),
                x_m: 1.1,
                y_m: 2.0,
                z_design_m: 0.5,
                z_actual_m: f64::NAN,
                status: "unobserved",
                last_observed_ns: None,
            },
        ];
        s1.write(&cells)?;
        let productivity = GradingRow {
            time_ns: 5,
            site_id: "s1".into(),
            design_id: "pad".into(),
            machine_id: "ex1".into(),
            interval_s: 5.0,
            area_gained_m2: 0.02,
            area_lost_m2: 0.01,
            productivity_m2_per_s: 0.002,
            graded_area_m2: 0.01,
            design_area_m2: 8.0,
            percent_complete: 0.125,
            cut_remaining_m3: 1.5,
            fill_remaining_m3: 0.25,
        };
        s1.write(std::slice::from_ref(&productivity))?;

        assert_eq!(sites(dir.path(), "surface_cells")?, vec!["s1", "s2"]);
        let back: Vec<SurfaceCellRow> = read_rows(dir.path(), Some("s1"))?;
        assert_eq!(back, [a.clone(), b.clone()].concat());
        assert_eq!(read_rows::<SurfaceCellRow>(dir.path(), None)?.len(), 4);
        assert_eq!(
            read_table(dir.path(), "surface_cells", Some("s2"))?.len(),
            1
        );
        let parts = list_parts(dir.path(), "surface_cells", Some("s1"))?;
        assert_eq!(parts.len(), 2);
        let times = times_in(&parts)?;
        assert_eq!(
            times.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
            [day_ns - 1, day_ns + 1]
        );
        assert_eq!(rows_at::<SurfaceCellRow>(&times[0].1, day_ns - 1)?, a);

        let cells_back: Vec<GradingCellRow> = read_rows(dir.path(), Some("s1"))?;
        assert_eq!(cells_back[0], cells[0]);
        assert!(cells_back[1].z_actual_m.is_nan() && cells_back[1].last_observed_ns.is_none());
        assert_eq!(
            read_rows::<GradingRow>(dir.path(), None)?,
            vec![productivity]
        );
        Ok(())
    }

    #[test]
    fn missing_tables_sites_and_bad_files_are_named() -> TestResult {
        let dir = tempfile::tempdir()?;
        let err = read_rows::<SurfaceCellRow>(dir.path(), None).err();
        assert!(matches!(err, Some(ReadError::NoTable { .. })), "{err:?}");
        Archive::open(dir.path(), "s1")?.write(&[surface(1, 0.0)])?;
        let err = read_rows::<SurfaceCellRow>(dir.path(), Some("s9")).err();
        assert!(
            matches!(&err, Some(ReadError::NoSite { available, .. }) if available == &["s1"]),
            "{err:?}"
        );
        let bad = dir
            .path()
            .join("surface_cells/site=s1/date=1970-01-01/part-9.parquet");
        std::fs::write(&bad, b"not parquet")?;
        std::fs::write(bad.with_file_name(".part-8.parquet.tmp"), b"half")?;
        let err = read_rows::<SurfaceCellRow>(dir.path(), Some("s1")).err();
        assert!(
            matches!(&err, Some(ReadError::Parquet { path, .. }) if path == &bad),
            "{err:?}"
        );
        // A grading_cells reader on a surface_cells file names the first missing column.
        let good = &list_parts(dir.path(), "surface_cells", None)?[0].path;
        let batches = crate::archive::read::read_part(good, None)?;
        let err = GradingCellRow::from_batch(&batches[0], good).err();
        assert!(
            matches!(&err, Some(ReadError::Column { column, .. }) if column == "design_id"),
            "{err:?}"
        );
        Ok(())
    }
}
