//! A small CSV reader for header-driven tables (column lists, schedules): one record per
//! line, fields split at commas, `"quoted, fields"` with `""` for a quote, cells trimmed.
//! Blank lines and lines starting with `#` are skipped.

/// A table: its header (lower-cased, trimmed) and its records with their 1-based lines.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Table {
    /// Column names, lower-cased.
    pub header: Vec<String>,
    /// `(line, cells)` per record.
    pub rows: Vec<(usize, Vec<String>)>,
}

/// A malformed line: its 1-based number and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CsvSyntax {
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Splits one line into trimmed cells.
fn cells(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cell = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cell.push('"');
            }
            (true, '"') => quoted = false,
            (false, '"') if cell.trim().is_empty() => {
                cell.clear();
                quoted = true;
            }
            (false, ',') => out.push(std::mem::take(&mut cell).trim().to_owned()),
            _ => cell.push(c),
        }
    }
    if quoted {
        return Err("unterminated quoted field".into());
    }
    out.push(cell.trim().to_owned());
    Ok(out)
}

/// Parses `text`: the first non-blank line is the header; every record must have as many
/// cells as the header (a record may omit trailing empty cells).
pub(crate) fn parse(text: &str) -> Result<Table, CsvSyntax> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim_start_matches('\u{feff}')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((line, first)) = lines.next() else {
        return Err(CsvSyntax {
            line: 1,
            reason: "no header".into(),
        });
    };
    let syntax = |line, reason| CsvSyntax { line, reason };
    let header: Vec<String> = cells(first)
        .map_err(|r| syntax(line, r))?
        .into_iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let mut rows = Vec::new();
    for (line, text) in lines {
        let mut row = cells(text).map_err(|r| syntax(line, r))?;
        if row.len() > header.len() {
            let reason = format!("{} cells, the header has {}", row.len(), header.len());
            return Err(syntax(line, reason));
        }
        row.resize(header.len(), String::new());
        rows.push((line, row));
    }
    Ok(Table { header, rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_blank_lines_and_short_rows() {
        let t = parse("\u{feff}A, b ,c\n\n# note\n1,\"x, \"\"y\"\"\", 3\n4\n").expect("parses");
        assert_eq!(t.header, ["a", "b", "c"]);
        assert_eq!(
            t.rows[0],
            (4, vec!["1".into(), "x, \"y\"".into(), "3".into()])
        );
        assert_eq!(
            t.rows[1],
            (5, vec!["4".into(), String::new(), String::new()])
        );
        assert_eq!(parse("a\n1,2\n").map_err(|e| e.line), Err(2));
        assert_eq!(parse("a\n\"1\n").map_err(|e| e.line), Err(2));
        assert_eq!(parse("  \n").map_err(|e| e.line), Err(1));
    }
}
