//! XYZ / CSV point text, as design software exports gridded design points (\[Molaei\] exported its target
//! surface from 3D-Win "as a point cloud at the grid size").
//!
//! One point per line. The delimiter (comma, semicolon, tab or spaces) is detected from the first data
//! line unless given. A first line that is not numbers is a header: its names pick the columns
//! (`x`/`e`/`east`/`easting`, `y`/`n`/`north`/`northing`, `z`/`h`/`elevation`/`height`, any case);
//! without a header the columns are x, y, z. Empty lines and lines starting with `#` are skipped.

/// What is wrong with a point text file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XyzError {
    /// A value is not a number.
    #[error("XYZ line {line}: `{text}` is not a number ({column})")]
    BadNumber {
        /// 1-based line.
        line: usize,
        /// Which column.
        column: &'static str,
        /// The text found.
        text: String,
    },
    /// A line has fewer columns than the ones read.
    #[error("XYZ line {line}: {found} columns, need column {needed}")]
    MissingColumn {
        /// 1-based line.
        line: usize,
        /// Columns found.
        found: usize,
        /// 1-based column needed.
        needed: usize,
    },
    /// The header names no column for a coordinate.
    #[error("XYZ header (line {line}) has no {axis} column among {names:?}")]
    NoColumn {
        /// 1-based line.
        line: usize,
        /// `x`, `y` or `z`.
        axis: &'static str,
        /// The header's names.
        names: Vec<String>,
    },
    /// No points at all.
    #[error("XYZ file holds no points")]
    Empty,
}

/// The column delimiter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delimiter {
    /// `,`
    Comma,
    /// `;`
    Semicolon,
    /// `\t`
    Tab,
    /// One or more spaces.
    Whitespace,
}

impl Delimiter {
    /// The delimiter a data line uses: the first of tab, semicolon, comma present, else spaces.
    pub fn detect(line: &str) -> Self {
        if line.contains('\t') {
            Delimiter::Tab
        } else if line.contains(';') {
            Delimiter::Semicolon
        } else if line.contains(',') {
            Delimiter::Comma
        } else {
            Delimiter::Whitespace
        }
    }

    fn split(self, line: &str) -> Vec<&str> {
        let fields: Vec<&str> = match self {
            Delimiter::Comma => line.split(',').collect(),
            Delimiter::Semicolon => line.split(';').collect(),
            Delimiter::Tab => line.split('\t').collect(),
            Delimiter::Whitespace => line.split_whitespace().collect(),
        };
        fields.into_iter().map(str::trim).collect()
    }
}

fn column_of(names: &[String], aliases: &[&str]) -> Option<usize> {
    names
        .iter()
        .position(|n| aliases.iter().any(|a| n.eq_ignore_ascii_case(a)))
}

/// Reads points `[x, y, z]` from XYZ/CSV text; `delimiter` `None` detects it.
pub fn read_xyz(text: &str, delimiter: Option<Delimiter>) -> Result<Vec<[f64; 3]>, XyzError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .peekable();
    let Some(&(first_no, first)) = lines.peek() else {
        return Err(XyzError::Empty);
    };
    let mut delim = delimiter.unwrap_or_else(|| Delimiter::detect(first));
    let is_header = delim
        .split(first)
        .iter()
        .any(|f| !f.is_empty() && f.parse::<f64>().is_err());
    let mut columns = [0usize, 1, 2];
    if is_header {
        let names: Vec<String> = delim.split(first).iter().map(|s| s.to_string()).collect();
        let pick = |axis: &'static str, aliases: &[&str]| {
            column_of(&names, aliases).ok_or_else(|| XyzError::NoColumn {
                line: first_no,
                axis,
                names: names.clone(),
            })
        };
        columns = [
            pick("x", &["x", "e", "east", "easting"])?,
            pick("y", &["y", "n", "north", "northing"])?,
            pick("z", &["z", "h", "elevation", "height", "elev"])?,
        ];
        lines.next();
        if delimiter.is_none() {
            if let Some(&(_, data)) = lines.peek() {
                delim = Delimiter::detect(data);
            }
        }
    }
    let mut points = Vec::new();
    for (line, text) in lines {
        let fields = delim.split(text);
        let mut p = [0.0; 3];
        for (k, (&c, axis)) in columns.iter().zip(["x", "y", "z"]).enumerate() {
            let field = fields.get(c).ok_or(XyzError::MissingColumn {
                line,
                found: fields.len(),
                needed: c + 1,
            })?;
            p[k] = field
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| XyzError::BadNumber {
                    line,
                    column: axis,
                    text: field.to_string(),
                })?;
        }
        points.push(p);
    }
    if points.is_empty() {
        return Err(XyzError::Empty);
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delimiters_and_headers_are_detected() -> Result<(), XyzError> {
        let plain = "10.05 -1.95 -0.5\n10.15  -1.95   -0.5\n";
        assert_eq!(
            read_xyz(plain, None)?,
            vec![[10.05, -1.95, -0.5], [10.15, -1.95, -0.5]]
        );
        let csv = "# exported\nNorthing,Easting,Elevation,code\n5.0,1.0,2.0,G\n6.0,1.5,2.5,G\n";
        assert_eq!(read_xyz(csv, None)?, vec![[1.0, 5.0, 2.0], [1.5, 6.0, 2.5]]);
        let semi = "x;y;z\n1,5;2;3\n";
        assert!(matches!(
            read_xyz(semi, None),
            Err(XyzError::BadNumber {
                line: 2,
                column: "x",
                ..
            })
        ));
        assert_eq!(read_xyz("1\t2\t3\n", None)?, vec![[1.0, 2.0, 3.0]]);
        assert_eq!(
            read_xyz("1;2;3\n", Some(Delimiter::Semicolon))?,
            vec![[1.0, 2.0, 3.0]]
        );
        Ok(())
    }

    #[test]
    fn malformed_text_names_the_line() {
        assert_eq!(
            read_xyz("1 2 3\n4 5\n", None),
            Err(XyzError::MissingColumn {
                line: 2,
                found: 2,
                needed: 3
            })
        );
        assert!(matches!(
            read_xyz("1 2 3\n4 5 nan\n", None),
            Err(XyzError::BadNumber { line: 2, .. })
        ));
        assert!(matches!(
            read_xyz("a,b,c\n1,2,3\n", None),
            Err(XyzError::NoColumn { axis: "x", .. })
        ));
        assert_eq!(read_xyz("# only a comment\n\n", None), Err(XyzError::Empty));
    }
}
