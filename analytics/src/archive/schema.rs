//! The archive's tables as data: name, version, meaning, and each column's unit and description. The Arrow
//! schema of a written file carries these as field metadata (`unit`, `description`) and the table's
//! version as file metadata (`sitetwin.table`, `sitetwin.schema_version`); `docs/tables.md` is rendered
//! from them and pinned by a test, so a change to a table is always deliberate.

use arrow_array::RecordBatch;
use arrow_schema::{ArrowError, Field, Schema};
use std::collections::HashMap;
use std::sync::Arc;

/// One column's documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// Column name (a contract).
    pub name: &'static str,
    /// Unit (`m`, `m2`, `m3`, `m2/s`, `%`, `ns`, or empty).
    pub unit: &'static str,
    /// What it holds.
    pub description: &'static str,
}

/// A table's documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Table {
    /// Table name: the first directory under the archive root.
    pub name: &'static str,
    /// Schema version; bumped on any change of columns.
    pub version: u32,
    /// What one row is.
    pub description: &'static str,
    /// Columns in file order.
    pub columns: &'static [Column],
}

/// Shorthand for the column lists.
pub(crate) const fn col(
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Column {
    Column {
        name,
        unit,
        description,
    }
}

impl Table {
    /// `batch` with each field's `unit` and `description` metadata and the table's schema metadata;
    /// an error when the batch's columns are not exactly the documented ones.
    pub fn annotate(&self, batch: RecordBatch) -> Result<RecordBatch, ArrowError> {
        let schema = batch.schema();
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        let documented: Vec<&str> = self.columns.iter().map(|c| c.name).collect();
        if names != documented {
            return Err(ArrowError::SchemaError(format!(
                "table {} v{}: columns {names:?} differ from the documented {documented:?}",
                self.name, self.version
            )));
        }
        let fields: Vec<Field> = schema
            .fields()
            .iter()
            .zip(self.columns)
            .map(|(f, c)| {
                let mut meta =
                    HashMap::from([("description".to_string(), c.description.to_string())]);
                if !c.unit.is_empty() {
                    meta.insert("unit".into(), c.unit.into());
                }
                f.as_ref().clone().with_metadata(meta)
            })
            .collect();
        let meta = HashMap::from([
            ("sitetwin.table".to_string(), self.name.to_string()),
            (
                "sitetwin.schema_version".to_string(),
                self.version.to_string(),
            ),
        ]);
        batch.with_schema(Arc::new(Schema::new_with_metadata(fields, meta)))
    }

    /// The table's section of `docs/tables.md`; `empty` is an empty batch of the table, for the types.
    pub fn markdown(&self, empty: &RecordBatch) -> String {
        let mut s = format!(
            "## `{}` (schema version {})\n\n{}\n\n| column | type | unit | meaning |\n|---|---|---|---|\n",
            self.name, self.version, self.description
        );
        for (c, f) in self.columns.iter().zip(empty.schema().fields()) {
            let ty = format!("{}", f.data_type());
            s.push_str(&format!(
                "| `{}` | {} | {} | {} |\n",
                c.name, ty, c.unit, c.description
            ));
        }
        s
    }
}
