//! Column lists for sites without a BIM export: the same [`IfcColumnSpec`]s as the IFC reader
//! returns, from a CSV table or a JSON array, and [`read_columns_file`] choosing the reader by
//! extension (`.ifc`, `.csv`, `.json`).
//!
//! Both layouts use the keys `id,global_id,shape,x_m,y_m,z_m,width_m,depth_m,diameter_m,height_m,yaw_deg`:
//! `shape` is `rect` (needs `width_m`, `depth_m`) or `round` (needs `diameter_m`); cells that do
//! not apply may be empty (JSON: absent or `null`); `global_id` is optional (derived from the id
//! as the IFC writer derives it); `yaw_deg` is optional (0), the heading of the width axis.
//!
//! ```
//! use sitetwin_formats::columns::{read_column_list, ColumnListKind};
//!
//! let csv = "id,global_id,shape,x_m,y_m,z_m,width_m,depth_m,diameter_m,height_m,yaw_deg\n\
//!            C1,,rect,10,5,100.2,0.4,0.6,,3.2,15\n\
//!            R1,,round,14,5,100.2,,,0.5,3.2,\n";
//! let columns = read_column_list(csv, ColumnListKind::Csv)?;
//! assert_eq!(columns[0].yaw_rad, 15f64.to_radians());
//! assert_eq!(columns[1].global_id, columns[1].derived_global_id());
//! # Ok::<(), sitetwin_formats::columns::ColumnListError>(())
//! ```

use crate::ifc::{is_ifc_guid, read_ifc_columns, ColumnShape, IfcColumnSpec, IfcError};
use serde_json::value::RawValue;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// The layout of a column list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnListKind {
    /// A CSV table with a header row.
    Csv,
    /// A JSON array of objects.
    Json,
}

/// What is wrong with a column list, and where.
#[derive(Debug, thiserror::Error)]
pub enum ColumnListError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The extension is not `.ifc`, `.csv` or `.json`.
    #[error("unknown column-list extension of {} (expected .ifc, .csv or .json)", path.display())]
    UnknownExtension {
        /// The path.
        path: PathBuf,
    },
    /// The text is not CSV or JSON of the expected shape.
    #[error("line {line}: {reason}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// What the parser expected.
        reason: String,
    },
    /// A column (CSV header) or key every row needs is missing.
    #[error("line {line}: no `{field}`")]
    Missing {
        /// 1-based line of the row (the header for a CSV column).
        line: usize,
        /// The column or key.
        field: String,
    },
    /// A row holds a value that is not what its field needs.
    #[error("line {line}, `{field}`: {reason}")]
    BadValue {
        /// 1-based line of the row.
        line: usize,
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// An IFC file's error.
    #[error(transparent)]
    Ifc(#[from] IfcError),
}

/// One cell of a row, as text or (JSON) number.
enum Cell {
    Text(String),
    Num(f64),
}

/// One row: its 1-based line and its non-empty cells by key.
struct Row {
    line: usize,
    cells: HashMap<String, Cell>,
}

impl Row {
    fn bad(&self, field: &str, reason: impl Into<String>) -> ColumnListError {
        ColumnListError::BadValue {
            line: self.line,
            field: field.into(),
            reason: reason.into(),
        }
    }

    fn text(&self, key: &str) -> Result<Option<String>, ColumnListError> {
        match self.cells.get(key) {
            None => Ok(None),
            Some(Cell::Text(t)) => Ok(Some(t.clone())),
            Some(Cell::Num(_)) => Err(self.bad(key, "a number, expected text")),
        }
    }

    fn num(&self, key: &str) -> Result<Option<f64>, ColumnListError> {
        let v = match self.cells.get(key) {
            None => return Ok(None),
            Some(Cell::Num(v)) => *v,
            Some(Cell::Text(t)) => t
                .parse::<f64>()
                .map_err(|_| self.bad(key, format!("`{t}` is not a number")))?,
        };
        match v.is_finite() {
            true => Ok(Some(v)),
            false => Err(self.bad(key, "not finite")),
        }
    }

    fn required<T>(&self, key: &str, v: Option<T>) -> Result<T, ColumnListError> {
        v.ok_or_else(|| ColumnListError::Missing {
            line: self.line,
            field: key.into(),
        })
    }

    fn positive(&self, key: &str) -> Result<f64, ColumnListError> {
        let v = self.required(key, self.num(key)?)?;
        match v > 0.0 {
            true => Ok(v),
            false => Err(self.bad(key, format!("{v} is not positive"))),
        }
    }

    fn column(&self) -> Result<IfcColumnSpec, ColumnListError> {
        let id = self.required("id", self.text("id")?)?;
        let shape = match self.required("shape", self.text("shape")?)?.as_str() {
            "rect" => ColumnShape::Rect {
                width_m: self.positive("width_m")?,
                depth_m: self.positive("depth_m")?,
            },
            "round" => ColumnShape::Round {
                diameter_m: self.positive("diameter_m")?,
            },
            other => return Err(self.bad("shape", format!("`{other}`, expected rect or round"))),
        };
        let xyz = ["x_m", "y_m", "z_m"].map(|k| self.num(k).and_then(|v| self.required(k, v)));
        let [x, y, z] = xyz;
        let yaw_deg = self.num("yaw_deg")?.unwrap_or(0.0);
        let global_id = self.text("global_id")?.unwrap_or_default();
        if !global_id.is_empty() && !is_ifc_guid(&global_id) {
            return Err(self.bad("global_id", "not 22 characters of IFC base-64"));
        }
        let spec = IfcColumnSpec {
            id,
            global_id,
            shape,
            base_m: [x?, y?, z?],
            height_m: self.positive("height_m")?,
            yaw_rad: wrap_rad(yaw_deg.to_radians()),
        };
        Ok(spec.with_derived_global_id())
    }
}

/// `a` in (−π, π] (unchanged, to the bit, when it already is).
fn wrap_rad(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    if a > -pi && a <= pi {
        return a;
    }
    let w = (a + pi).rem_euclid(2.0 * pi) - pi;
    if w <= -pi {
        w + 2.0 * pi
    } else {
        w
    }
}

fn csv_rows(text: &str) -> Result<Vec<Row>, ColumnListError> {
    let table = crate::csv::parse(text).map_err(|e| ColumnListError::Syntax {
        line: e.line,
        reason: e.reason,
    })?;
    let rows = table.rows.into_iter().map(|(line, cells)| Row {
        line,
        cells: table
            .header
            .iter()
            .zip(cells)
            .filter(|(_, c)| !c.is_empty())
            .map(|(h, c)| (h.clone(), Cell::Text(c)))
            .collect(),
    });
    Ok(rows.collect())
}

/// 1-based line of byte `offset` of `text`.
fn line_of(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

fn json_rows(text: &str) -> Result<Vec<Row>, ColumnListError> {
    let syntax = |e: serde_json::Error| ColumnListError::Syntax {
        line: e.line(),
        reason: e.to_string(),
    };
    let items: Vec<&RawValue> = serde_json::from_str(text).map_err(syntax)?;
    let mut rows = Vec::with_capacity(items.len());
    for raw in items {
        let offset = (raw.get().as_ptr() as usize).saturating_sub(text.as_ptr() as usize);
        let line = line_of(text, offset);
        let object: serde_json::Map<String, serde_json::Value> = serde_json::from_str(raw.get())
            .map_err(|e| ColumnListError::Syntax {
                line,
                reason: format!("not an object: {e}"),
            })?;
        let mut cells = HashMap::new();
        for (key, value) in object {
            let cell = match value {
                serde_json::Value::Null => continue,
                serde_json::Value::String(s) if s.trim().is_empty() => continue,
                serde_json::Value::String(s) => Cell::Text(s.trim().to_owned()),
                serde_json::Value::Number(n) => Cell::Num(n.as_f64().unwrap_or(f64::NAN)),
                other => {
                    return Err(ColumnListError::BadValue {
                        line,
                        field: key,
                        reason: format!("{other} is not a string or number"),
                    })
                }
            };
            cells.insert(key.to_ascii_lowercase(), cell);
        }
        rows.push(Row { line, cells });
    }
    Ok(rows)
}

/// Reads a column list in `kind`'s layout (see the module docs), in row order, GlobalIds
/// filled in.
///
/// # Errors
/// [`ColumnListError::Syntax`] for malformed CSV or JSON, [`ColumnListError::Missing`] and
/// [`ColumnListError::BadValue`] naming the line and field of a bad row (also for an id or a
/// GlobalId used twice).
pub fn read_column_list(
    text: &str,
    kind: ColumnListKind,
) -> Result<Vec<IfcColumnSpec>, ColumnListError> {
    let rows = match kind {
        ColumnListKind::Csv => csv_rows(text)?,
        ColumnListKind::Json => json_rows(text)?,
    };
    let (mut ids, mut guids) = (HashSet::new(), HashSet::new());
    let mut out = Vec::with_capacity(rows.len());
    for row in rows {
        let c = row.column()?;
        if !ids.insert(c.id.clone()) {
            return Err(row.bad("id", format!("`{}` is used twice", c.id)));
        }
        if !guids.insert(c.global_id.clone()) {
            return Err(row.bad("global_id", format!("`{}` is used twice", c.global_id)));
        }
        out.push(c);
    }
    Ok(out)
}

/// Reads the columns of `path`: IFC (`.ifc`), CSV (`.csv`) or JSON (`.json`), any case.
///
/// # Errors
/// [`ColumnListError::UnknownExtension`], [`ColumnListError::Io`], and the reader's errors
/// ([`ColumnListError::Ifc`] for IFC files).
pub fn read_columns_file(path: &Path) -> Result<Vec<IfcColumnSpec>, ColumnListError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let read = || {
        std::fs::read_to_string(path).map_err(|source| ColumnListError::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    match ext.as_deref() {
        Some("ifc") => Ok(read_ifc_columns(&read()?)?),
        Some("csv") => read_column_list(&read()?, ColumnListKind::Csv),
        Some("json") => read_column_list(&read()?, ColumnListKind::Json),
        _ => Err(ColumnListError::UnknownExtension {
            path: path.to_path_buf(),
        }),
    }
}

#[cfg(test)]
mod tests;
