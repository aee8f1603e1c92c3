//! Row types of the archived tables, their Arrow batches and their documentation ([`ALL`]). Column names
//! are a public contract (docs/tables.md); change them only with a schema version bump.

mod columns;
mod decode;
mod decode_loading;
mod grading;
mod loading;
mod notifications;
mod service;
mod trace;

pub use columns::{ColumnProgressRow, COLUMN_PROGRESS};
pub use grading::{
    GradingCellRow, GradingRow, SurfaceCellRow, GRADING_CELLS, GRADING_PRODUCTIVITY, SURFACE_CELLS,
};
pub use loading::{
    LoadingEventRow, PitCellRow, TruckLoadRow, TruckVolumeRow, LOADING_EVENTS, PIT_CELLS,
    TRUCK_LOADS, TRUCK_VOLUMES,
};
pub use notifications::{NotificationRow, NOTIFICATIONS};
pub use service::{state_name, CoverageRow, PipelineRow, MAP_COVERAGE, PIPELINE_STATS};
pub use trace::{CloudPointRow, PoseRow, MACHINE_POSES, SITE_CLOUD_POINTS};

use crate::archive::{Table, TableRows};
use arrow_array::{
    ArrayRef, Float64Array, RecordBatch, StringArray, TimestampNanosecondArray, UInt64Array,
};
use arrow_schema::ArrowError;
use std::sync::Arc;

pub(crate) fn time_column(ns: impl IntoIterator<Item = i64>) -> ArrayRef {
    Arc::new(TimestampNanosecondArray::from_iter_values(ns).with_timezone("UTC"))
}

pub(crate) fn utf8<'a>(values: impl IntoIterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(values))
}

pub(crate) fn u64s(values: impl IntoIterator<Item = u64>) -> ArrayRef {
    Arc::new(UInt64Array::from_iter_values(values))
}

pub(crate) fn nullable_f64(values: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter(
        values.into_iter().map(|v| v.is_finite().then_some(v)),
    ))
}

pub(crate) fn nullable_time(ns: impl IntoIterator<Item = Option<i64>>) -> ArrayRef {
    Arc::new(TimestampNanosecondArray::from_iter(ns).with_timezone("UTC"))
}

pub(crate) fn f64s(values: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(values))
}

/// Every archived table with an empty batch of it (for the column types), in docs order.
pub fn all() -> Result<Vec<(&'static Table, RecordBatch)>, ArrowError> {
    fn entry<R: TableRows>() -> Result<(&'static Table, RecordBatch), ArrowError> {
        Ok((R::TABLE, R::TABLE.annotate(R::batch(&[])?)?))
    }
    Ok(vec![
        entry::<GradingRow>()?,
        entry::<GradingCellRow>()?,
        entry::<SurfaceCellRow>()?,
        entry::<LoadingEventRow>()?,
        entry::<TruckLoadRow>()?,
        entry::<TruckVolumeRow>()?,
        entry::<PitCellRow>()?,
        entry::<ColumnProgressRow>()?,
        entry::<CoverageRow>()?,
        entry::<PipelineRow>()?,
        entry::<NotificationRow>()?,
        entry::<PoseRow>()?,
        entry::<CloudPointRow>()?,
    ])
}
