//! Construction schedules: planned activities on the site's elements (columns), read from a CSV
//! table or a Microsoft Project XML (MSPDI) export.
//!
//! Concepts:
//! - A [`ScheduledActivity`] is one planned piece of work on one element: its id (a task UID or
//!   a row's), name, the element as the schedule names it (a column's Name/Tag or its IFC
//!   GlobalId), planned start and finish in ns since the Unix epoch (UTC), and optionally the
//!   height the element should reach.
//! - CSV ([`ScheduleKind::Csv`]) is header-driven: `element_id` (or `global_id`),
//!   `planned_start`, `planned_finish`, optional `planned_height_m`, `activity_id`, `name`.
//!   Dates are RFC 3339 / ISO 8601 ([`crate::utc::parse_datetime_ns`]). The pour schedule the
//!   simulator's recorder writes (`column_id,lift,planned_day,planned_date,lift_m,top_m`) is
//!   recognised by its header: one activity per pour, planned as an instant on its date,
//!   reaching `top_m`.
//! - MSPDI ([`ScheduleKind::MsProjectXml`], [`read_ms_project_xml`]): every non-summary
//!   `Project/Tasks/Task` linked to an element. The link is the `Value` of the task's
//!   `ExtendedAttribute` with the configured `FieldID` ([`MsProjectOptions`]; by default any
//!   whose value is an IFC GlobalId), else the task name ([`element_from_task_name`]). Times
//!   without an offset are taken as UTC.
//!
//! ```
//! use sitetwin_formats::schedule::{read_schedule, ScheduleKind};
//!
//! let csv = "element_id,planned_start,planned_finish,planned_height_m\n\
//!            CA1,2026-01-03T08:00:00Z,2026-01-03T16:00:00+02:00,1.2\n\
//!            CA2,2026-01-04,2026-01-05,\n";
//! let plan = read_schedule(csv, ScheduleKind::Csv)?;
//! assert_eq!(plan[0].element, "CA1");
//! assert_eq!(plan[0].planned_finish_ns - plan[0].planned_start_ns, 6 * 3_600_000_000_000);
//! assert_eq!((plan[1].planned_height_m, plan[1].activity_id.as_str()), (None, "2"));
//! # Ok::<(), sitetwin_formats::schedule::ScheduleError>(())
//! ```

mod csv;
mod mspdi;

pub use mspdi::read_ms_project_xml;

use crate::ifc::is_ifc_guid;
use std::path::{Path, PathBuf};

/// The header of the pour schedule the simulator's recorder writes
/// (`designs/columns_schedule.csv`), which the CSV reader recognises.
pub const POUR_SCHEDULE_HEADER: &str = "column_id,lift,planned_day,planned_date,lift_m,top_m";

/// One planned activity on one element.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledActivity {
    /// The task's UID (MSPDI), the `activity_id` cell, or the 1-based data row (CSV).
    pub activity_id: String,
    /// The task or activity name (may be empty).
    pub name: String,
    /// The element as the schedule names it: a column's Name/Tag or its IFC GlobalId.
    pub element: String,
    /// Planned start, ns since the Unix epoch (UTC).
    pub planned_start_ns: i64,
    /// Planned finish, ns since the Unix epoch (UTC), not before the start.
    pub planned_finish_ns: i64,
    /// The height the element should have reached at the finish, metres, if the schedule says.
    pub planned_height_m: Option<f64>,
}

/// The layout of a schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleKind {
    /// A CSV table with a header (either layout of the module docs).
    Csv,
    /// Microsoft Project XML (MSPDI, namespace `http://schemas.microsoft.com/project`).
    MsProjectXml,
}

/// Which MSPDI extended attributes link a task to an element and give its planned height.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MsProjectOptions {
    /// The `FieldID` (e.g. `188743731`, Text1) whose `Value` names the element; `None`: any
    /// extended attribute whose value is an IFC GlobalId.
    pub element_field_id: Option<String>,
    /// The `FieldID` whose `Value` is the planned height in metres; `None`: no height.
    pub height_field_id: Option<String>,
}

/// What is wrong with a schedule, and where.
#[derive(Debug, thiserror::Error)]
pub enum ScheduleError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The extension is not `.csv` or `.xml`.
    #[error("unknown schedule extension of {} (expected .csv or .xml)", path.display())]
    UnknownExtension {
        /// The path.
        path: PathBuf,
    },
    /// Malformed CSV or XML.
    #[error("line {line}: {reason}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// What the parser expected.
        reason: String,
    },
    /// The CSV header lacks a column every row needs.
    #[error("the header has no `{column}` column")]
    MissingColumn {
        /// The column, e.g. `planned_start` or `element_id or global_id`.
        column: String,
    },
    /// A CSV row holds a missing or bad value.
    #[error("line {line}, `{field}`: {reason}")]
    BadRow {
        /// 1-based line of the row.
        line: usize,
        /// The column.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// An MSPDI task holds a missing or bad value.
    #[error("task {task} (UID {uid}, line {line}): {reason}")]
    BadTask {
        /// 1-based position of the task among `Tasks`.
        task: usize,
        /// Its UID, as written.
        uid: String,
        /// 1-based line where the task ends.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// The element a task name names, by the convention: the text in the last `[…]` of the name
/// when there is one (a GlobalId such as `[2O2Fr$t4X7Zf8NOew3FLOH]`, or a tag such as
/// `[CA1]`), else the word after the word `column` (any case): `Column CA1 lift 2` → `CA1`.
/// `None` when the name follows neither.
pub fn element_from_task_name(name: &str) -> Option<String> {
    if let Some(open) = name.rfind('[') {
        let inside = name[open + 1..]
            .split(']')
            .next()
            .unwrap_or_default()
            .trim();
        if !inside.is_empty() && name[open..].contains(']') {
            return Some(inside.to_owned());
        }
    }
    let words: Vec<&str> = name.split_whitespace().collect();
    let at = words
        .iter()
        .position(|w| w.eq_ignore_ascii_case("column"))?;
    let tag = words
        .get(at + 1)?
        .trim_matches(|c: char| matches!(c, ',' | ';' | ':' | '.'));
    (!tag.is_empty()).then(|| tag.to_owned())
}

/// Whether `text` looks like an IFC GlobalId (22 characters of IFC base-64).
pub fn looks_like_global_id(text: &str) -> bool {
    is_ifc_guid(text.trim())
}

/// Reads a schedule in `kind`'s layout (MSPDI with the default [`MsProjectOptions`]), in the
/// file's order.
///
/// # Errors
/// [`ScheduleError::Syntax`], [`ScheduleError::MissingColumn`], [`ScheduleError::BadRow`] and
/// [`ScheduleError::BadTask`] naming the line, column or task.
pub fn read_schedule(
    text: &str,
    kind: ScheduleKind,
) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    match kind {
        ScheduleKind::Csv => csv::read_schedule_csv(text),
        ScheduleKind::MsProjectXml => read_ms_project_xml(text, &MsProjectOptions::default()),
    }
}

/// Reads the schedule at `path`: `.csv` or `.xml` (MSPDI), any case.
///
/// # Errors
/// [`ScheduleError::UnknownExtension`], [`ScheduleError::Io`], and [`read_schedule`]'s.
pub fn read_schedule_file(path: &Path) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let kind = match ext.as_deref() {
        Some("csv") => ScheduleKind::Csv,
        Some("xml") => ScheduleKind::MsProjectXml,
        _ => {
            return Err(ScheduleError::UnknownExtension {
                path: path.to_path_buf(),
            })
        }
    };
    let text = std::fs::read_to_string(path).map_err(|source| ScheduleError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_schedule(&text, kind)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_name_convention() {
        let guid = "2O2Fr$t4X7Zf8NOew3FLOH";
        let named = |n: &str| element_from_task_name(n);
        assert_eq!(
            named(&format!("Pour column CA1 [{guid}]")).as_deref(),
            Some(guid)
        );
        assert_eq!(named("Column CA1 lift 2").as_deref(), Some("CA1"));
        assert_eq!(
            named("Formwork, column B-7: strike").as_deref(),
            Some("B-7")
        );
        assert_eq!(named("Pour [CA2] lift 1").as_deref(), Some("CA2"));
        assert_eq!(named("Site setup"), None);
        assert_eq!(named("Pour column"), None);
        assert_eq!(named("Pour [ ] column K1").as_deref(), Some("K1"));
        assert!(looks_like_global_id(guid) && !looks_like_global_id("CA1"));
    }

    #[test]
    fn files_by_extension() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("plan.CSV");
        let csv = "global_id,planned_start,planned_finish\n2O2Fr$t4X7Zf8NOew3FLOH,2026-01-03,2026-01-04\n";
        std::fs::write(&path, csv).expect("writes");
        let plan = read_schedule_file(&path).expect("reads");
        assert_eq!(plan[0].element, "2O2Fr$t4X7Zf8NOew3FLOH");
        assert!(matches!(
            read_schedule_file(Path::new("plan.mpp")),
            Err(ScheduleError::UnknownExtension { .. })
        ));
        assert!(matches!(
            read_schedule_file(&dir.path().join("none.xml")),
            Err(ScheduleError::Io { .. })
        ));
    }
}
