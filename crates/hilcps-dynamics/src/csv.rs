//! The one CSV reader of the workspace: comma-separated fields, surrounding spaces
//! trimmed, blank lines skipped, a header row naming the columns. Errors name the line
//! (1-based, the header is line 1) and the column ([`DynamicsError::Csv`]); callers add
//! the file's name.

use crate::error::{DynamicsError, Result};

/// A parsed table: the header's names and each data row's fields, borrowed from the
/// text, with the row's line number.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable<'a> {
    header: Vec<&'a str>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

fn fields(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

impl<'a> CsvTable<'a> {
    /// A table whose first non-blank line is the header. Every row must have as many
    /// fields as the header.
    pub fn parse(text: &'a str) -> Result<Self> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, header) =
            lines.next().ok_or(DynamicsError::Csv { line: 1, message: "the file is empty (no header row)".into() })?;
        Self::from_lines(fields(header), lines)
    }

    /// A table whose header row is optional: when every field of the first non-blank
    /// line is a number, it is data and the columns are named `column 1`, `column 2`,
    /// ... (as errors name them).
    pub fn parse_optional_header(text: &'a str) -> Result<(Self, bool)> {
        let first = text.lines().find(|l| !l.trim().is_empty());
        let numeric = first.is_some_and(|l| fields(l).iter().all(|f| f.parse::<f64>().is_ok()));
        if !numeric {
            return Ok((Self::parse(text)?, true));
        }
        let width = fields(first.expect("checked")).len();
        let lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let mut t = Self::from_lines(vec![""; width], lines)?;
        t.header.clear();
        Ok((t, false))
    }

    fn from_lines(header: Vec<&'a str>, lines: impl Iterator<Item = (usize, &'a str)>) -> Result<Self> {
        let mut rows = Vec::new();
        for (i, line) in lines {
            let f = fields(line);
            if f.len() != header.len() {
                return Err(DynamicsError::Csv {
                    line: i + 1,
                    message: format!("{} fields, the header has {}", f.len(), header.len()),
                });
            }
            rows.push((i + 1, f));
        }
        Ok(CsvTable { header, rows })
    }

    /// The header's names (empty for a table read without one).
    pub fn header(&self) -> &[&'a str] {
        &self.header
    }

    /// The number of columns.
    pub fn width(&self) -> usize {
        self.rows.first().map_or(self.header.len(), |r| r.1.len())
    }

    /// The number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The line of each data row.
    pub fn lines(&self) -> impl Iterator<Item = usize> + '_ {
        self.rows.iter().map(|r| r.0)
    }

    /// The name errors give column `c`.
    fn name(&self, c: usize) -> String {
        match self.header.get(c) {
            Some(h) => (*h).to_string(),
            None => format!("column {}", c + 1),
        }
    }

    /// The index of the column called `name`.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.header.iter().position(|h| *h == name).ok_or_else(|| DynamicsError::Csv {
            line: 1,
            message: format!("no column named {name:?} (the header has {})", self.header.join(", ")),
        })
    }

    /// Column `c`'s fields as text.
    pub fn text(&self, c: usize) -> Vec<&'a str> {
        self.rows.iter().map(|r| r.1[c]).collect()
    }

    /// Column `c` as finite numbers; an error names the line and column of the first
    /// field that is not one.
    pub fn numbers(&self, c: usize) -> Result<Vec<f64>> {
        self.rows
            .iter()
            .map(|(line, f)| {
                f[c].parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| DynamicsError::Csv {
                    line: *line,
                    message: format!("column {}: {:?} is not a finite number", self.name(c), f[c]),
                })
            })
            .collect()
    }

    /// Column `c` as whole numbers `>= 0`.
    pub fn counts(&self, c: usize) -> Result<Vec<usize>> {
        self.rows
            .iter()
            .map(|(line, f)| {
                f[c].parse::<usize>().map_err(|e| DynamicsError::Csv {
                    line: *line,
                    message: format!("column {}: {:?} is not a whole number: {e}", self.name(c), f[c]),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_by_name_and_errors_that_name_line_and_column() {
        let t = CsvTable::parse("trial,t,alpha\n0,0.0,0.5\n\n0, 0.1 ,-0.5\n").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.lines().collect::<Vec<_>>(), vec![2, 4]);
        assert_eq!(t.numbers(t.column("alpha").unwrap()).unwrap(), vec![0.5, -0.5]);
        assert_eq!(t.text(0), vec!["0", "0"]);
        let e = CsvTable::parse("a,b\n1,2\n3,x\n").unwrap().numbers(1).unwrap_err();
        assert_eq!(e.to_string(), "line 3: column b: \"x\" is not a finite number");
        let e = CsvTable::parse("a,b\n1,2\n3\n").unwrap_err();
        assert_eq!(e.to_string(), "line 3: 1 fields, the header has 2");
        let e = CsvTable::parse("a,b\n1,NaN\n").unwrap().numbers(1).unwrap_err();
        assert_eq!(e.to_string(), "line 2: column b: \"NaN\" is not a finite number");
        let e = CsvTable::parse("a,b\n1,2\n").unwrap().column("c").unwrap_err();
        assert_eq!(e.to_string(), "line 1: no column named \"c\" (the header has a, b)");
        assert_eq!(CsvTable::parse("").unwrap_err().to_string(), "line 1: the file is empty (no header row)");
        let e = CsvTable::parse("k\n-1\n").unwrap().counts(0).unwrap_err();
        assert!(e.to_string().starts_with("line 2: column k: \"-1\" is not a whole number"), "{e}");
    }

    #[test]
    fn a_header_is_optional_where_asked() {
        let (t, header) = CsvTable::parse_optional_header("1,2\n3,4\n").unwrap();
        assert!(!header);
        assert_eq!(t.numbers(1).unwrap(), vec![2.0, 4.0]);
        assert_eq!(t.width(), 2);
        let e = CsvTable::parse_optional_header("1,2\n3,y\n").unwrap().0.numbers(1).unwrap_err();
        assert_eq!(e.to_string(), "line 2: column column 2: \"y\" is not a finite number");
        let (t, header) = CsvTable::parse_optional_header("t,u\n1,2\n").unwrap();
        assert!(header);
        assert_eq!(t.header(), &["t", "u"]);
    }
}
