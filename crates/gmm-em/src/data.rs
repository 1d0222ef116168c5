//! The training data: validated once, stored once, column by column.

use crate::error::{EmError, Result};

/// An `n x d` data set stored column-major (each column contiguous), with per-column
/// summaries computed once.
///
/// Column-major storage is what makes the E-step vectorise: the kernel reads a block of
/// consecutive samples of one coordinate as one contiguous run. The data is never copied
/// again: standardisation is applied on the fly to each block as it is loaded.
#[derive(Debug, Clone)]
pub struct Dataset {
    n: usize,
    d: usize,
    columns: Vec<f64>,
    mean: Vec<f64>,
    variance: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
}

impl Dataset {
    /// From row-major samples: `rows.len()` must be a multiple of `d`.
    ///
    /// Errors: `d == 0` or no rows ([`EmError::Shape`]); a NaN or infinity
    /// ([`EmError::NonFinite`], naming the row and column).
    pub fn from_rows(rows: &[f64], d: usize) -> Result<Self> {
        if d == 0 {
            return Err(EmError::Shape("a data set needs at least one column".into()));
        }
        if !rows.len().is_multiple_of(d) {
            return Err(EmError::Shape(format!("{} values are not a whole number of rows of {d}", rows.len())));
        }
        let n = rows.len() / d;
        if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
            return Err(EmError::NonFinite { row: i / d, column: i % d, value: rows[i] });
        }
        let mut columns = vec![0.0; n * d];
        for (i, row) in rows.chunks_exact(d).enumerate() {
            for (j, v) in row.iter().enumerate() {
                columns[j * n + i] = *v;
            }
        }
        Self::from_column_major(columns, n, d)
    }

    /// From columns (each of the same length).
    pub fn from_columns(columns: &[Vec<f64>]) -> Result<Self> {
        let d = columns.len();
        if d == 0 {
            return Err(EmError::Shape("a data set needs at least one column".into()));
        }
        let n = columns[0].len();
        for (j, c) in columns.iter().enumerate() {
            if c.len() != n {
                return Err(EmError::Shape(format!("column {j} has {} values, column 0 has {n}", c.len())));
            }
        }
        // Report the first bad value in row order, as a row-major reader would.
        for i in 0..n {
            for (j, c) in columns.iter().enumerate() {
                if !c[i].is_finite() {
                    return Err(EmError::NonFinite { row: i, column: j, value: c[i] });
                }
            }
        }
        Self::from_column_major(columns.concat(), n, d)
    }

    fn from_column_major(columns: Vec<f64>, n: usize, d: usize) -> Result<Self> {
        if n == 0 {
            return Err(EmError::Shape("a data set needs at least one row".into()));
        }
        let mut mean = vec![0.0; d];
        let mut variance = vec![0.0; d];
        let mut min = vec![0.0; d];
        let mut max = vec![0.0; d];
        for j in 0..d {
            let c = &columns[j * n..(j + 1) * n];
            // Two passes: the variance of a column far from the origin must not cancel.
            let m = c.iter().sum::<f64>() / n as f64;
            let v = c.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n as f64;
            mean[j] = m;
            variance[j] = v;
            min[j] = c.iter().copied().fold(f64::INFINITY, f64::min);
            max[j] = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        }
        Ok(Dataset { n, d, columns, mean, variance, min, max })
    }

    /// Number of samples `n`.
    pub fn n_samples(&self) -> usize {
        self.n
    }

    /// Number of columns `d`.
    pub fn dim(&self) -> usize {
        self.d
    }

    /// Column `j` (length `n`).
    pub fn column(&self, j: usize) -> &[f64] {
        &self.columns[j * self.n..(j + 1) * self.n]
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.columns[j * self.n + i]
    }

    /// Column means.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Column variances (population, divided by `n`).
    pub fn variance(&self) -> &[f64] {
        &self.variance
    }

    /// Column minima.
    pub fn min(&self) -> &[f64] {
        &self.min
    }

    /// Column maxima.
    pub fn max(&self) -> &[f64] {
        &self.max
    }

    /// The number of distinct rows, counted up to `limit` (at most `limit` is
    /// returned, and the scan stops there: for usual data after `limit` rows). `-0.0`
    /// and `0.0` are the same value.
    pub fn distinct_rows(&self, limit: usize) -> usize {
        let mut seen: std::collections::HashSet<Vec<u64>> = std::collections::HashSet::new();
        for i in 0..self.n {
            if seen.len() >= limit {
                break;
            }
            seen.insert((0..self.d).map(|j| (self.get(i, j) + 0.0).to_bits()).collect());
        }
        seen.len().min(limit)
    }

    /// The first column whose values are all equal, if any.
    pub fn constant_column(&self) -> Option<usize> {
        (0..self.d).find(|&j| self.min[j] == self.max[j])
    }

    /// All of the columns, column-major.
    pub(crate) fn raw(&self) -> &[f64] {
        &self.columns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_names_row_and_column() {
        let e = Dataset::from_rows(&[1.0, 2.0, 3.0, f64::NAN], 2).unwrap_err();
        assert!(matches!(e, EmError::NonFinite { row: 1, column: 1, .. }), "{e}");
        let e = Dataset::from_columns(&[vec![1.0, f64::INFINITY], vec![0.0, 0.0]]).unwrap_err();
        assert!(matches!(e, EmError::NonFinite { row: 1, column: 0, .. }), "{e}");
    }

    #[test]
    fn shapes_and_summaries() {
        let shape = |r: Result<Dataset>| match r {
            Err(EmError::Shape(m)) => m,
            other => panic!("expected a shape error, got {other:?}"),
        };
        assert_eq!(shape(Dataset::from_rows(&[1.0, 2.0, 3.0], 2)), "3 values are not a whole number of rows of 2");
        assert_eq!(shape(Dataset::from_rows(&[], 2)), "a data set needs at least one row");
        assert_eq!(shape(Dataset::from_rows(&[1.0], 0)), "a data set needs at least one column");
        assert_eq!(shape(Dataset::from_columns(&[vec![1.0], vec![]])), "column 1 has 0 values, column 0 has 1");
        let ds = Dataset::from_rows(&[1.0, 10.0, 3.0, 10.0], 2).unwrap();
        assert_eq!(ds.n_samples(), 2);
        assert_eq!(ds.column(0), &[1.0, 3.0]);
        assert_eq!(ds.mean(), &[2.0, 10.0]);
        assert_eq!(ds.variance(), &[1.0, 0.0]);
        assert_eq!(ds.min(), &[1.0, 10.0]);
        assert_eq!(ds.max(), &[3.0, 10.0]);
        assert_eq!(ds.constant_column(), Some(1));
        let rows = Dataset::from_rows(&[0.0, 1.0, -0.0, 1.0, 2.0, 1.0, 0.0, 1.0], 2).unwrap();
        assert_eq!(rows.distinct_rows(10), 2);
        assert_eq!(rows.distinct_rows(1), 1);
    }
}
