//! Schedule CSV: the header-driven activity table, and the simulator's pour schedule
//! (`column_id,lift,planned_day,planned_date,lift_m,top_m`).

use super::{ScheduleError, ScheduledActivity, POUR_SCHEDULE_HEADER};
use crate::csv::{self, Table};
use crate::utc::parse_datetime_ns;
use std::collections::HashMap;

/// A row's cells by column name, with its line for errors.
struct Row<'a> {
    line: usize,
    cells: &'a [String],
    index: &'a HashMap<&'a str, usize>,
}

impl Row<'_> {
    fn bad(&self, field: &str, reason: impl Into<String>) -> ScheduleError {
        ScheduleError::BadRow {
            line: self.line,
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The non-empty cell of `column`, if the header has it.
    fn get(&self, column: &str) -> Option<&str> {
        let cell = self.cells.get(*self.index.get(column)?)?;
        (!cell.is_empty()).then_some(cell.as_str())
    }

    fn required(&self, column: &str) -> Result<&str, ScheduleError> {
        self.get(column).ok_or_else(|| self.bad(column, "empty"))
    }

    fn time_ns(&self, column: &str) -> Result<i64, ScheduleError> {
        parse_datetime_ns(self.required(column)?).map_err(|e| self.bad(column, e.to_string()))
    }

    fn metres(&self, column: &str) -> Result<Option<f64>, ScheduleError> {
        let Some(text) = self.get(column) else {
            return Ok(None);
        };
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.bad(column, format!("`{text}` is not a number"))),
        }
    }
}

fn rows<'a>(table: &'a Table, index: &'a HashMap<&'a str, usize>) -> impl Iterator<Item = Row<'a>> {
    table.rows.iter().map(move |(line, cells)| Row {
        line: *line,
        cells,
        index,
    })
}

/// Reads either CSV layout, told apart by the header.
pub(super) fn read_schedule_csv(text: &str) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    let table = csv::parse(text).map_err(|e| ScheduleError::Syntax {
        line: e.line,
        reason: e.reason,
    })?;
    let index: HashMap<&str, usize> = table
        .header
        .iter()
        .enumerate()
        .map(|(k, h)| (h.as_str(), k))
        .collect();
    let pour_header: Vec<String> = POUR_SCHEDULE_HEADER.split(',').map(String::from).collect();
    match table.header.starts_with(&pour_header) {
        true => pours(&table, &index),
        false => activities(&table, &index),
    }
}

/// The header-driven layout.
fn activities(
    table: &Table,
    index: &HashMap<&str, usize>,
) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    let missing = |column: &str| ScheduleError::MissingColumn {
        column: column.into(),
    };
    if !index.contains_key("element_id") && !index.contains_key("global_id") {
        return Err(missing("element_id or global_id"));
    }
    for column in ["planned_start", "planned_finish"] {
        if !index.contains_key(column) {
            return Err(missing(column));
        }
    }
    let mut out = Vec::with_capacity(table.rows.len());
    for (k, row) in rows(table, index).enumerate() {
        let element = row
            .get("element_id")
            .or(row.get("global_id"))
            .ok_or_else(|| row.bad("element_id", "neither element_id nor global_id given"))?;
        let activity = ScheduledActivity {
            activity_id: row
                .get("activity_id")
                .map_or_else(|| (k + 1).to_string(), str::to_owned),
            name: row.get("name").unwrap_or_default().to_owned(),
            element: element.to_owned(),
            planned_start_ns: row.time_ns("planned_start")?,
            planned_finish_ns: row.time_ns("planned_finish")?,
            planned_height_m: row.metres("planned_height_m")?,
        };
        if activity.planned_finish_ns < activity.planned_start_ns {
            return Err(row.bad("planned_finish", "before planned_start"));
        }
        out.push(activity);
    }
    Ok(out)
}

/// The simulator's pour schedule: one activity per pour, planned as an instant on its date (a pour
/// raises the column by its lift at once), reaching `top_m`.
fn pours(
    table: &Table,
    index: &HashMap<&str, usize>,
) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    let mut parsed = Vec::with_capacity(table.rows.len());
    for row in rows(table, index) {
        let column = row.required("column_id")?.to_owned();
        let lift_text = row.required("lift")?;
        let lift: u32 = lift_text
            .parse()
            .map_err(|_| row.bad("lift", format!("`{lift_text}` is not a lift number")))?;
        let finish_ns = row.time_ns("planned_date")?;
        let top_m = row
            .metres("top_m")?
            .ok_or_else(|| row.bad("top_m", "empty"))?;
        parsed.push((column, lift, finish_ns, top_m));
    }
    let activities = parsed
        .iter()
        .map(|(column, lift, finish_ns, top_m)| ScheduledActivity {
            activity_id: format!("{column}/{lift}"),
            name: format!("Pour {column} lift {lift}"),
            element: column.clone(),
            planned_start_ns: *finish_ns,
            planned_finish_ns: *finish_ns,
            planned_height_m: Some(*top_m),
        });
    Ok(activities.collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: i64 = 3_600_000_000_000;
    /// 2026-01-03T00:00:00Z.
    const JAN3: i64 = 1_767_398_400_000_000_000;

    #[test]
    fn offsets_date_only_and_optional_columns() {
        let text =
            "name,activity_id,element_id,global_id,planned_start,planned_finish,planned_height_m\n\
                    Pour CA1,A-10,CA1,,2026-01-03T08:00:00Z,2026-01-03T12:00:00+02:00,1.2\n\
                    Pour by guid,,,2O2Fr$t4X7Zf8NOew3FLOH,2026-01-03 08:00,2026-01-04,\n";
        let plan = read_schedule_csv(text).expect("reads");
        assert_eq!(plan.len(), 2);
        assert_eq!(
            plan[0],
            ScheduledActivity {
                activity_id: "A-10".into(),
                name: "Pour CA1".into(),
                element: "CA1".into(),
                planned_start_ns: JAN3 + 8 * H,
                planned_finish_ns: JAN3 + 10 * H,
                planned_height_m: Some(1.2),
            }
        );
        assert_eq!(plan[1].element, "2O2Fr$t4X7Zf8NOew3FLOH");
        assert_eq!(plan[1].activity_id, "2");
        assert_eq!(
            (plan[1].planned_start_ns, plan[1].planned_finish_ns),
            (JAN3 + 8 * H, JAN3 + 24 * H)
        );
        assert_eq!(plan[1].planned_height_m, None);
    }

    #[test]
    fn bad_rows_and_headers_are_named() {
        let head = "element_id,planned_start,planned_finish\n";
        let row_error = |body: &str| match read_schedule_csv(&format!("{head}{body}")) {
            Err(ScheduleError::BadRow { line, field, .. }) => (line, field),
            other => panic!("{other:?}"),
        };
        assert_eq!(
            row_error("C1,2026-01-03,2026-01-04\nC2,2026-01-32,2026-02-01\n"),
            (3, "planned_start".into())
        );
        assert_eq!(
            row_error("C1,2026-01-05,2026-01-04\n"),
            (2, "planned_finish".into())
        );
        assert_eq!(
            row_error(",2026-01-03,2026-01-04\n"),
            (2, "element_id".into())
        );
        assert!(matches!(
            read_schedule_csv("element_id,planned_start\nC1,2026-01-03\n"),
            Err(ScheduleError::MissingColumn { column }) if column == "planned_finish"
        ));
        assert!(matches!(
            read_schedule_csv("id,planned_start,planned_finish\n"),
            Err(ScheduleError::MissingColumn { .. })
        ));
    }

    #[test]
    fn the_simulators_pour_schedule_is_recognised() {
        let text = "column_id,lift,planned_day,planned_date,lift_m,top_m\n\
                    C1,1,2,2026-01-03T00:00:00Z,1.2,1.2\n\
                    C1,2,4,2026-01-05T00:00:00Z,1.2,2.4\n\
                    C2,1,3,2026-01-04T00:00:00Z,1.5,1.5\n\
                    C1,3,6,2026-01-07T00:00:00Z,1.2,3.6\n";
        let plan = read_schedule_csv(text).expect("reads");
        let spans: Vec<_> = plan
            .iter()
            .map(|a| {
                (
                    a.element.as_str(),
                    (a.planned_start_ns - JAN3) / H,
                    (a.planned_finish_ns - JAN3) / H,
                    a.planned_height_m,
                )
            })
            .collect();
        assert_eq!(
            spans,
            [
                ("C1", 0, 0, Some(1.2)),
                ("C1", 48, 48, Some(2.4)),
                ("C2", 24, 24, Some(1.5)),
                ("C1", 96, 96, Some(3.6)),
            ]
        );
        assert_eq!(
            (plan[1].activity_id.as_str(), plan[1].name.as_str()),
            ("C1/2", "Pour C1 lift 2")
        );
        let bad = text.replace("C2,1,3", "C2,x,3");
        assert!(matches!(
            read_schedule_csv(&bad),
            Err(ScheduleError::BadRow { line: 4, .. })
        ));
    }
}
