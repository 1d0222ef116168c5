//! Reading inputs and writing outputs whole or not at all.

use anyhow::{Context, Result};
use gmm_core::Mixture;
use gmr::InputProcess;
use hilcps_dynamics::CsvTable;
use reach_predict::HumanModel;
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
    let text = read_text(path)?;
    let at = |e: hilcps_dynamics::DynamicsError| anyhow::anyhow!("{}: {e}", path.display());
    let (table, _) = CsvTable::parse_optional_header(&text).map_err(at)?;
    if table.width() != width {
        let line = table.lines().next().unwrap_or(1);
        anyhow::bail!("{}: line {line}: expected {width} values, found {}", path.display(), table.width());
    }
    if table.is_empty() {
        anyhow::bail!("{}: no points", path.display());
    }
    let columns: Vec<Vec<f64>> = (0..width).map(|c| table.numbers(c)).collect::<Result<_, _>>().map_err(at)?;
    Ok((0..table.len()).flat_map(|r| columns.iter().map(move |c| c[r])).collect())
}

/// The text of a file, naming it when it cannot be read.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// A fitted model file: the joint mixture over `[t, inputs..]` plus what `hilcps fit`
/// writes beside it (column names, data range, the input process). Postcard files hold
/// the mixture alone.
#[derive(Debug, Clone)]
pub struct ModelFile {
    /// The joint mixture.
    pub mixture: Mixture,
    /// The columns' names (`"columns"`), when present.
    pub columns: Option<Vec<String>>,
    /// The input process (`"input_process"`); a file without one is the paper's
    /// independent model.
    pub process: InputProcess,
}

impl ModelFile {
    /// The human model for a system with `inputs` inputs: time is the column named
    /// `t` (dimension 0 without names), the other dimensions the inputs in order.
    pub fn human(&self, inputs: usize) -> Result<HumanModel> {
        let time = reach_predict::scenario::time_dimension(self.columns.as_deref());
        let human = HumanModel::new(&self.mixture, time, inputs)?;
        Ok(human.with_process(self.process.clone())?)
    }
}

/// Reads a model file (JSON with the mixture and optional `"columns"` and
/// `"input_process"`, or `.postcard`). Errors name the file and the field.
pub fn read_model(path: &Path) -> Result<ModelFile> {
    let mixture = read_mixture(path)?;
    if path.extension().is_some_and(|e| e == "postcard") {
        return Ok(ModelFile { mixture, columns: None, process: InputProcess::Independent });
    }
    let text = read_text(path)?;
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
    let process = match v.get("input_process") {
        None | Some(serde_json::Value::Null) => InputProcess::Independent,
        Some(p) => {
            InputProcess::from_json_value(p).with_context(|| format!("{}: \"input_process\"", path.display()))?
        }
    };
    if let Some(p) = process.latent()
        && p.inputs() + 1 != mixture.dim()
    {
        anyhow::bail!(
            "{}: the input process has {} inputs, the {}-dimensional model {}",
            path.display(),
            p.inputs(),
            mixture.dim(),
            mixture.dim() - 1
        );
    }
    Ok(ModelFile { mixture, columns, process })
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

/// Reads the named columns of a CSV file with a header row (see [`parse_csv_columns`]).
pub fn read_csv_columns(path: &Path, names: &[&str]) -> Result<CsvColumns> {
    let text = read_text(path)?;
    parse_csv_columns(&text, names).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// The named columns of CSV text with a header row, through the workspace's one CSV
/// reader ([`CsvTable`]): errors name the line (the header is line 1) and column.
/// Columns not asked for are not parsed.
pub fn parse_csv_columns(text: &str, names: &[&str]) -> Result<CsvColumns> {
    let table = CsvTable::parse(text)?;
    let columns = names.iter().map(|n| table.numbers(table.column(n)?)).collect::<Result<Vec<_>, _>>()?;
    if table.is_empty() {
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
        assert_eq!(e.to_string(), "line 3: column b: \"x\" is not a finite number");
        let e = parse_csv_columns("a,b\n1,2\n3\n", &["a"]).unwrap_err();
        assert_eq!(e.to_string(), "line 3: 1 fields, the header has 2");
        let e = parse_csv_columns("a,b\n1,NaN\n", &["b"]).unwrap_err();
        assert_eq!(e.to_string(), "line 2: column b: \"NaN\" is not a finite number");
        let e = parse_csv_columns("a,b\n1,2\n", &["c"]).unwrap_err();
        assert_eq!(e.to_string(), "line 1: no column named \"c\" (the header has a, b)");
        let e = parse_csv_columns("a,b\n", &["a"]).unwrap_err();
        assert_eq!(e.to_string(), "no data rows after the header");
    }
}
