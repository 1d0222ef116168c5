//! Trials: the rows of a log grouped by trial, checked for the process fit.

use crate::error::GmrError;

/// The fewest rows a trial needs for the process fit (a lag-2 autocorrelation needs 3).
pub const MIN_TRIAL_ROWS: usize = 3;

/// One row of a log: the trial it belongs to, where it came from (a file line, named in
/// errors), its time and its input.
#[derive(Debug, Clone, Copy)]
pub struct TrialRow<'a> {
    /// The trial's label (the log's `trial` column, as written).
    pub trial: &'a str,
    /// The row's line in its file (1-based), for error messages.
    pub line: usize,
    /// Time since the trial's reference event, s.
    pub t: f64,
    /// The input `u` (one entry per input).
    pub u: &'a [f64],
}

/// Rows grouped by trial (in the order trials first appear), each trial's times strictly
/// increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct Trials {
    inputs: usize,
    labels: Vec<String>,
    /// Row offsets: trial `j` is rows `starts[j]..starts[j + 1]`.
    starts: Vec<usize>,
    times: Vec<f64>,
    values: Vec<f64>,
    lines: Vec<usize>,
}

/// One trial's rows.
#[derive(Debug, Clone, Copy)]
pub struct Trial<'a> {
    /// Its label.
    pub label: &'a str,
    /// Its times, strictly increasing.
    pub times: &'a [f64],
    /// Its inputs, row-major `len x m`.
    pub inputs: &'a [f64],
    /// The rows' lines.
    pub lines: &'a [usize],
}

impl Trial<'_> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether the trial has no rows (never, for a checked [`Trials`]).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
}

impl Trials {
    /// Groups rows of `m` inputs by trial. Errors name the trial and line: a NaN or
    /// infinite time or input, a wrong number of inputs, a time not after the previous
    /// one of the same trial, a trial with fewer than [`MIN_TRIAL_ROWS`] rows.
    pub fn new<'a>(m: usize, rows: impl IntoIterator<Item = TrialRow<'a>>) -> Result<Self, GmrError> {
        if m == 0 {
            return Err(GmrError::TooLittleData("no input columns".into()));
        }
        let mut order: Vec<String> = Vec::new();
        let mut grouped: Vec<Vec<TrialRow<'a>>> = Vec::new();
        for row in rows {
            let bad = |reason: String| GmrError::BadTrial { trial: row.trial.to_string(), line: row.line, reason };
            if row.u.len() != m {
                return Err(bad(format!("{} inputs, expected {m}", row.u.len())));
            }
            if !row.t.is_finite() {
                return Err(bad(format!("time {} is not finite", row.t)));
            }
            if let Some(i) = row.u.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!("input {i} is not finite: {}", row.u[i])));
            }
            let j = match order.iter().position(|l| l == row.trial) {
                Some(j) => j,
                None => {
                    order.push(row.trial.to_string());
                    grouped.push(Vec::new());
                    order.len() - 1
                }
            };
            if let Some(prev) = grouped[j].last()
                && !(row.t > prev.t)
            {
                return Err(bad(format!(
                    "time {} is not after the trial's previous time {} (line {}): times must increase within a trial",
                    row.t, prev.t, prev.line
                )));
            }
            grouped[j].push(row);
        }
        let mut out = Trials {
            inputs: m,
            labels: order,
            starts: vec![0],
            times: Vec::new(),
            values: Vec::new(),
            lines: Vec::new(),
        };
        for (label, rows) in out.labels.iter().zip(&grouped) {
            if rows.len() < MIN_TRIAL_ROWS {
                return Err(GmrError::BadTrial {
                    trial: label.clone(),
                    line: rows[0].line,
                    reason: format!("{} rows; the input process needs at least {MIN_TRIAL_ROWS}", rows.len()),
                });
            }
            for r in rows {
                out.times.push(r.t);
                out.values.extend_from_slice(r.u);
                out.lines.push(r.line);
            }
            out.starts.push(out.times.len());
        }
        Ok(out)
    }

    /// The number of trials.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are no trials.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The number of inputs.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The number of rows over all trials.
    pub fn rows(&self) -> usize {
        self.times.len()
    }

    /// Trial `j`.
    pub fn trial(&self, j: usize) -> Trial<'_> {
        let (a, b) = (self.starts[j], self.starts[j + 1]);
        Trial {
            label: &self.labels[j],
            times: &self.times[a..b],
            inputs: &self.values[a * self.inputs..b * self.inputs],
            lines: &self.lines[a..b],
        }
    }

    /// Every trial, in order.
    pub fn iter(&self) -> impl Iterator<Item = Trial<'_>> {
        (0..self.len()).map(|j| self.trial(j))
    }

    /// The smallest and largest time over all trials.
    pub fn time_range(&self) -> (f64, f64) {
        self.times.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| (lo.min(t), hi.max(t)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row<'a>(trial: &'a str, line: usize, t: f64, u: &'a [f64]) -> TrialRow<'a> {
        TrialRow { trial, line, t, u }
    }

    #[test]
    fn rows_group_by_trial_in_order_of_appearance() {
        let u = [0.0, 1.0];
        let rows = [
            row("b", 2, 0.0, &u[..1]),
            row("a", 3, 0.0, &u[1..]),
            row("b", 4, 0.1, &u[..1]),
            row("a", 5, 0.1, &u[1..]),
            row("b", 6, 0.2, &u[..1]),
            row("a", 7, 0.2, &u[1..]),
        ];
        let t = Trials::new(1, rows).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.trial(0).label, "b");
        assert_eq!(t.trial(1).lines, &[3, 5, 7]);
        assert_eq!(t.trial(1).inputs, &[1.0, 1.0, 1.0]);
        assert_eq!(t.time_range(), (0.0, 0.2));
    }

    #[test]
    fn bad_rows_name_the_trial_and_line() {
        let u = [0.0];
        let e = Trials::new(1, [row("7", 2, 0.0, &u), row("7", 3, 0.0, &u)]).unwrap_err();
        assert!(e.to_string().starts_with("trial 7, line 3: time 0 is not after"), "{e}");
        let nan = [f64::NAN];
        let e = Trials::new(1, [row("x", 9, 0.0, &nan)]).unwrap_err();
        assert_eq!(e.to_string(), "trial x, line 9: input 0 is not finite: NaN");
        let e = Trials::new(1, [row("s", 4, 0.0, &u), row("s", 5, 1.0, &u)]).unwrap_err();
        assert_eq!(e.to_string(), "trial s, line 4: 2 rows; the input process needs at least 3");
    }
}
