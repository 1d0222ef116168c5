//! Reading inputs and writing outputs whole or not at all.

use anyhow::{Context, Result};
use gmm_core::Mixture;
use std::io::Write;
use std::path::Path;

/// Reads a mixture from JSON, or postcard when the file name ends in `.postcard`.
/// Errors name the file.
pub fn read_mixture(path: &Path) -> Result<Mixture> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let parsed = if path.extension().is_some_and(|e| e == "postcard") {
        Mixture::from_postcard(&bytes)
    } else {
        let text = std::str::from_utf8(&bytes).with_context(|| format!("{} is not UTF-8 text", path.display()))?;
        Mixture::from_json_str(text)
    };
    parsed.with_context(|| format!("invalid mixture in {}", path.display()))
}

/// Writes `bytes` to `path` atomically: into a temporary file beside it, then renamed
/// over it, so a reader never sees a half-written file and a failure leaves no file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Writes a mixture as JSON, or postcard when the name ends in `.postcard`.
pub fn write_mixture(path: &Path, m: &Mixture) -> Result<()> {
    if path.extension().is_some_and(|e| e == "postcard") {
        write_atomic(path, &m.to_postcard())
    } else {
        let mut text = m.to_json_string();
        text.push('\n');
        write_atomic(path, text.as_bytes())
    }
}

/// Writes `text` to `path` (atomically), or to standard output when `path` is `None`.
pub fn emit(path: Option<&Path>, text: &str) -> Result<()> {
    match path {
        Some(p) => write_atomic(p, text.as_bytes()),
        None => {
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes()).context("cannot write to standard output")?;
            Ok(())
        }
    }
}

/// Reads a CSV of points, `width` numbers a row, with an optional header row. Errors
/// name the file and line.
pub fn read_points_csv(path: &Path, width: usize) -> Result<Vec<f64>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: std::result::Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Ok(v) if v.len() == width => {
                if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                    anyhow::bail!("{}:{}: value {bad} is not finite", path.display(), n + 1);
                }
                out.extend(v);
            }
            Ok(v) => anyhow::bail!("{}:{}: expected {width} values, found {}", path.display(), n + 1, v.len()),
            // A non-numeric first line is a header.
            Err(_) if n == 0 && out.is_empty() => {}
            Err(e) => anyhow::bail!("{}:{}: {e}", path.display(), n + 1),
        }
    }
    if out.is_empty() {
        anyhow::bail!("{}: no points", path.display());
    }
    Ok(out)
}

/// A fitted model file: the mixture plus, when present, its `"columns"` names (written
/// by `hilcps fit`). Postcard files carry no column names.
pub fn read_model(path: &Path) -> Result<(Mixture, Option<Vec<String>>)> {
    let mixture = read_mixture(path)?;
    if path.extension().is_some_and(|e| e == "postcard") {
        return Ok((mixture, None));
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let columns = match v.get("columns") {
        None => None,
        Some(c) => Some(
            serde_json::from_value::<Vec<String>>(c.clone())
                .with_context(|| format!("{}: \"columns\" must be a list of names", path.display()))?,
        ),
    };
    if let Some(c) = &columns
        && c.len() != mixture.dim()
    {
        anyhow::bail!("{}: {} column names for a {}-dimensional model", path.display(), c.len(), mixture.dim());
    }
    Ok((mixture, columns))
}

/// Reads a scenario file, or the default scenario when `path` is `None`.
pub fn read_scenario(path: Option<&Path>) -> Result<hilcps_dynamics::Scenario> {
    match path {
        None => Ok(hilcps_dynamics::Scenario::paper_default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            hilcps_dynamics::Scenario::from_json_str(&text)
                .with_context(|| format!("invalid scenario in {}", p.display()))
        }
    }
}

/// Columns of a CSV file, chosen by name.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvColumns {
    /// The names asked for, in that order.
    pub names: Vec<String>,
    /// One vector per name, all of the same length (one entry per data row).
    pub columns: Vec<Vec<f64>>,
}

/// Reads the named columns of a CSV file with a header row.
///
/// Fields are separated by commas (surrounding spaces ignored); blank lines are skipped.
/// Errors name the file and, for a bad row, its line number (1-based, the header is
/// line 1): a wrong number of fields, or a value that is not a finite number in one of
/// the requested columns. Columns not asked for are not parsed.
pub fn read_csv_columns(path: &Path, names: &[&str]) -> Result<CsvColumns> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_csv_columns(&text, names).with_context(|| format!("in {}", path.display()))
}

/// [`read_csv_columns`] on text already read.
pub fn parse_csv_columns(text: &str, names: &[&str]) -> Result<CsvColumns> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().context("the file is empty (no header row)")?;
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut idx = Vec::with_capacity(names.len());
    for name in names {
        let i = header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("no column named {name:?} (the header has {})", header.join(", ")))?;
        idx.push(i);
    }
    let mut columns = vec![Vec::new(); names.len()];
    for (n, line) in lines {
        let line_no = n + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            anyhow::bail!("line {line_no}: {} fields, the header has {}", fields.len(), header.len());
        }
        for (c, &i) in idx.iter().enumerate() {
            let v: f64 = fields[i].parse().ok().filter(|v: &f64| v.is_finite()).with_context(|| {
                format!("line {line_no}, column {}: {:?} is not a finite number", names[c], fields[i])
            })?;
            columns[c].push(v);
        }
    }
    if columns.first().is_none_or(Vec::is_empty) {
        anyhow::bail!("no data rows after the header");
    }
    Ok(CsvColumns { names: names.iter().map(|s| s.to_string()).collect(), columns })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_columns_by_name_and_bad_rows() {
        let text = "trial,t,alpha\n0,0.0,0.5\n\n0, 0.1 ,-0.5\n";
        let c = parse_csv_columns(text, &["alpha", "t"]).unwrap();
        assert_eq!(c.columns, vec![vec![0.5, -0.5], vec![0.0, 0.1]]);
        let e = parse_csv_columns("a,b\n1,2\n3,x\n", &["b"]).unwrap_err();
        assert_eq!(e.to_string(), "line 3, column b: \"x\" is not a finite number");
        let e = parse_csv_columns("a,b\n1,2\n3\n", &["a"]).unwrap_err();
        assert_eq!(e.to_string(), "line 3: 1 fields, the header has 2");
        let e = parse_csv_columns("a,b\n1,NaN\n", &["b"]).unwrap_err();
        assert!(e.to_string().starts_with("line 2"), "{e}");
        assert!(parse_csv_columns("a,b\n1,2\n", &["c"]).is_err());
        assert!(parse_csv_columns("a,b\n", &["a"]).is_err());
    }
}
