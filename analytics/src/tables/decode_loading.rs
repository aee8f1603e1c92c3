//! The loading tables' rows decoded from archived batches ([`FromBatch`]), the inverse of their
//! `TableRows::batch`.

use super::{PitCellRow, TruckLoadRow, TruckVolumeRow};
use crate::archive::read::{Columns, FromBatch, ReadError};
use arrow_array::{Array, Float64Array, ListArray, RecordBatch};
use std::path::Path;

fn value(a: &Float64Array, i: usize) -> f64 {
    match a.is_null(i) {
        true => f64::NAN,
        false => a.value(i),
    }
}

impl FromBatch for TruckVolumeRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let (time, truck) = (c.time("time")?, c.utf8("truck_id")?);
        c.no_nulls("time", time)?;
        c.no_nulls("truck_id", truck)?;
        let settled = c.f64("settled_m3")?;
        let (v, o, u, k) = (
            c.f64("volume_m3")?,
            c.f64("observed_share")?,
            c.f64("unfilled_share")?,
            c.f64("confidence")?,
        );
        Ok((0..batch.num_rows())
            .map(|i| TruckVolumeRow {
                time_ns: time.value(i),
                truck_id: truck.value(i).to_string(),
                volume_m3: value(v, i),
                settled_m3: value(settled, i),
                observed_share: value(o, i),
                unfilled_share: value(u, i),
                confidence: value(k, i),
            })
            .collect())
    }
}

impl FromBatch for PitCellRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let time = c.time("time")?;
        c.no_nulls("time", time)?;
        let (x, y, z) = (c.f64("x_m")?, c.f64("y_m")?, c.f64("z_lowest_m")?);
        Ok((0..batch.num_rows())
            .map(|i| PitCellRow {
                time_ns: time.value(i),
                x_m: value(x, i),
                y_m: value(y, i),
                z_lowest_m: value(z, i),
            })
            .collect())
    }
}

impl FromBatch for TruckLoadRow {
    fn from_batch(batch: &RecordBatch, path: &Path) -> Result<Vec<Self>, ReadError> {
        let c = Columns::new(batch, path);
        let (time, arrived) = (c.time("time")?, c.time("arrived")?);
        let (completed, departed) = (c.time("completed")?, c.time("departed")?);
        let (site, truck) = (c.utf8("site_id")?, c.utf8("truck_id")?);
        for (name, a) in [
            ("time", time as &dyn Array),
            ("arrived", arrived),
            ("site_id", site),
            ("truck_id", truck),
        ] {
            c.no_nulls(name, a)?;
        }
        let passes = c.u64("passes")?;
        let (v, cap, comp, conf) = (
            c.f64("final_volume_m3")?,
            c.f64("capacity_m3")?,
            c.f64("completion")?,
            c.f64("confidence")?,
        );
        let cycles = batch
            .column_by_name("cycle_times_s")
            .and_then(|a| a.as_any().downcast_ref::<ListArray>())
            .ok_or_else(|| ReadError::Column {
                path: path.to_path_buf(),
                column: "cycle_times_s".into(),
                reason: "missing or not a list".into(),
            })?;
        let cycle_times = |i: usize| -> Vec<f64> {
            let values = cycles.value(i);
            values
                .as_any()
                .downcast_ref::<Float64Array>()
                .map(|a| (0..a.len()).map(|j| value(a, j)).collect())
                .unwrap_or_default()
        };
        let opt = |a: &arrow_array::TimestampNanosecondArray, i: usize| {
            (!a.is_null(i)).then(|| a.value(i))
        };
        Ok((0..batch.num_rows())
            .map(|i| TruckLoadRow {
                time_ns: time.value(i),
                site_id: site.value(i).to_string(),
                truck_id: truck.value(i).to_string(),
                arrived_ns: arrived.value(i),
                completed_ns: opt(completed, i),
                departed_ns: opt(departed, i),
                passes: passes.value(i),
                final_volume_m3: value(v, i),
                capacity_m3: value(cap, i),
                completion: value(comp, i),
                confidence: value(conf, i),
                cycle_times_s: cycle_times(i),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::archive::TableRows;

    #[test]
    fn a_truck_load_row_with_cycles_and_a_missing_departure_reads_back_as_written(
    ) -> Result<(), Box<dyn std::error::Error>> {
        let rows = vec![
            TruckLoadRow {
                time_ns: 5_000,
                site_id: "s".into(),
                truck_id: "truck1".into(),
                arrived_ns: 1_000,
                completed_ns: Some(4_000),
                departed_ns: Some(5_000),
                passes: 3,
                final_volume_m3: 5.4,
                capacity_m3: 6.0,
                completion: 0.9,
                confidence: 0.93,
                cycle_times_s: vec![30.5, 28.0, 31.25],
            },
            TruckLoadRow {
                time_ns: 9_000,
                site_id: "s".into(),
                truck_id: "truck2".into(),
                arrived_ns: 6_000,
                completed_ns: None,
                departed_ns: None,
                passes: 0,
                final_volume_m3: 0.0,
                capacity_m3: 6.0,
                completion: 0.0,
                confidence: 0.0,
                cycle_times_s: vec![],
            },
        ];
        let batch = TruckLoadRow::batch(&rows)?;
        let back = TruckLoadRow::from_batch(&batch, Path::new("mem"))?;
        assert_eq!(back, rows);
        Ok(())
    }
}
