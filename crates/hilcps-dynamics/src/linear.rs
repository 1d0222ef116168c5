//! Discrete linear systems `x' = A x + B u`, input boxes and axis-aligned regions.

use crate::error::{DynamicsError, Result};
use rand::{Rng, RngExt};

/// A discrete-time linear system `x_{k+1} = A x_k + B u_k` with `n` states and `m` inputs.
///
/// `A` (`n x n`) and `B` (`n x m`) are stored row-major and validated on construction:
/// `n >= 1`, `m >= 1`, the right number of entries, every entry finite. The matrices are
/// already discrete for some step `dt` (the system itself does not know `dt`).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    n: usize,
    m: usize,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl LinearSystem {
    /// A system from row-major `A` (`n x n`) and `B` (`n x m`).
    ///
    /// Errors name `A` or `B` ([`DynamicsError::Shape`], [`DynamicsError::NonFinite`]).
    pub fn new(n: usize, m: usize, a: Vec<f64>, b: Vec<f64>) -> Result<Self> {
        Self::with_names(n, m, a, b, "A", "B")
    }

    /// As [`LinearSystem::new`], naming the matrices in errors as given (`system.A`).
    pub(crate) fn with_names(n: usize, m: usize, a: Vec<f64>, b: Vec<f64>, an: &str, bn: &str) -> Result<Self> {
        if n == 0 {
            return Err(DynamicsError::Shape {
                field: an.into(),
                expected: "at least 1 state".into(),
                found: "0".into(),
            });
        }
        if m == 0 {
            return Err(DynamicsError::Shape {
                field: bn.into(),
                expected: "at least 1 input".into(),
                found: "0".into(),
            });
        }
        if a.len() != n * n {
            return Err(DynamicsError::Shape {
                field: an.into(),
                expected: format!("{n} x {n} = {} entries", n * n),
                found: format!("{} entries", a.len()),
            });
        }
        if b.len() != n * m {
            return Err(DynamicsError::Shape {
                field: bn.into(),
                expected: format!("{n} x {m} = {} entries", n * m),
                found: format!("{} entries", b.len()),
            });
        }
        check_finite_matrix(&a, n, an)?;
        check_finite_matrix(&b, m, bn)?;
        Ok(LinearSystem { n, m, a, b })
    }

    /// A system from matrices given as rows (as in a JSON file): `A` must be square and
    /// `B` must have as many rows as `A`, all of one length.
    pub fn from_rows(a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<Self> {
        Self::from_rows_named(a, b, "A", "B")
    }

    pub(crate) fn from_rows_named(a: &[Vec<f64>], b: &[Vec<f64>], an: &str, bn: &str) -> Result<Self> {
        let n = a.len();
        if n == 0 {
            return Err(DynamicsError::Shape {
                field: an.into(),
                expected: "at least 1 row".into(),
                found: "0 rows".into(),
            });
        }
        for (r, row) in a.iter().enumerate() {
            if row.len() != n {
                return Err(DynamicsError::Shape {
                    field: an.into(),
                    expected: format!("a square matrix ({n} x {n}, since it has {n} rows)"),
                    found: format!("row {r} with {} entries", row.len()),
                });
            }
        }
        if b.len() != n {
            return Err(DynamicsError::Shape {
                field: bn.into(),
                expected: format!("{n} rows (one per state, as {an})"),
                found: format!("{} rows", b.len()),
            });
        }
        let m = b[0].len();
        for (r, row) in b.iter().enumerate() {
            if row.len() != m || m == 0 {
                return Err(DynamicsError::Shape {
                    field: bn.into(),
                    expected: format!("rows of one non-zero length ({m}, as row 0)"),
                    found: format!("row {r} with {} entries", row.len()),
                });
            }
        }
        Self::with_names(n, m, a.concat(), b.concat(), an, bn)
    }

    /// The number of states `n`.
    pub fn state_dim(&self) -> usize {
        self.n
    }

    /// The number of inputs `m`.
    pub fn input_dim(&self) -> usize {
        self.m
    }

    /// `A`, row-major `n x n`.
    pub fn a(&self) -> &[f64] {
        &self.a
    }

    /// `B`, row-major `n x m`.
    pub fn b(&self) -> &[f64] {
        &self.b
    }

    /// `A` as rows.
    pub fn a_rows(&self) -> Vec<Vec<f64>> {
        self.a.chunks_exact(self.n).map(<[f64]>::to_vec).collect()
    }

    /// `B` as rows.
    pub fn b_rows(&self) -> Vec<Vec<f64>> {
        self.b.chunks_exact(self.m).map(<[f64]>::to_vec).collect()
    }

    /// One step into a caller-owned buffer: `out = A x + B u`.
    ///
    /// # Panics
    /// When a slice has the wrong length (`x`, `out`: `n`; `u`: `m`).
    pub fn step_into(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        assert!(x.len() == n && u.len() == m && out.len() == n, "step_into: wrong slice lengths");
        for i in 0..n {
            let mut acc = 0.0;
            let ar = &self.a[i * n..(i + 1) * n];
            for j in 0..n {
                acc += ar[j] * x[j];
            }
            let br = &self.b[i * m..(i + 1) * m];
            for j in 0..m {
                acc += br[j] * u[j];
            }
            out[i] = acc;
        }
    }

    /// One step: `A x + B u`.
    ///
    /// # Panics
    /// When `x` does not have `n` entries or `u` does not have `m`.
    pub fn step(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n];
        self.step_into(x, u, &mut out);
        out
    }

    /// The trajectory from `x0` under `inputs` (`K x m`, row-major, one row a step):
    /// `(K + 1) x n` states, `x0` first.
    pub fn simulate(&self, x0: &[f64], inputs: &[f64]) -> Result<Vec<f64>> {
        self.check_state(x0, "x0")?;
        if !inputs.len().is_multiple_of(self.m) {
            return Err(DynamicsError::Shape {
                field: "inputs".into(),
                expected: format!("a multiple of {} entries (K x m)", self.m),
                found: format!("{} entries", inputs.len()),
            });
        }
        let k = inputs.len() / self.m;
        let n = self.n;
        let mut traj = vec![0.0; (k + 1) * n];
        traj[..n].copy_from_slice(x0);
        for (s, u) in inputs.chunks_exact(self.m).enumerate() {
            let (done, rest) = traj.split_at_mut((s + 1) * n);
            self.step_into(&done[s * n..], u, &mut rest[..n]);
        }
        Ok(traj)
    }

    /// Advances `N` states (`N x n`, row-major) one step in place, state `i` under input
    /// row `i` of `inputs` (`N x m`): [`LinearSystem::step_into`] on each (a
    /// convenience for tests and small batches; the Monte-Carlo loop of `reach-predict`
    /// steps with `A`'s and `B`'s non-zeros only).
    pub fn step_batch(&self, states: &mut [f64], inputs: &[f64]) -> Result<()> {
        let count = self.batch_count(states)?;
        if inputs.len() != count * self.m {
            return Err(DynamicsError::Shape {
                field: "inputs".into(),
                expected: format!("{count} x {} = {} entries", self.m, count * self.m),
                found: format!("{} entries", inputs.len()),
            });
        }
        let mut tmp = vec![0.0; self.n];
        for (x, u) in states.chunks_exact_mut(self.n).zip(inputs.chunks_exact(self.m)) {
            self.step_into(x, u, &mut tmp);
            x.copy_from_slice(&tmp);
        }
        Ok(())
    }

    /// Simulates a batch of `N` states (`N x n`) for `K` steps; `inputs` is `K x N x m`
    /// (step-major: all `N` inputs of step 0 first). Returns the `(K + 1) x N x n` states,
    /// the initial batch first. Equal, bit for bit, to simulating each state on its own.
    pub fn simulate_batch(&self, x0s: &[f64], inputs: &[f64], steps: usize) -> Result<Vec<f64>> {
        let count = self.batch_count(x0s)?;
        let per_step = count * self.m;
        if inputs.len() != steps * per_step {
            return Err(DynamicsError::Shape {
                field: "inputs".into(),
                expected: format!("{steps} x {count} x {} = {} entries", self.m, steps * per_step),
                found: format!("{} entries", inputs.len()),
            });
        }
        let block = count * self.n;
        let mut out = Vec::with_capacity((steps + 1) * block);
        out.extend_from_slice(x0s);
        let mut cur = x0s.to_vec();
        for k in 0..steps {
            self.step_batch(&mut cur, &inputs[k * per_step..(k + 1) * per_step])?;
            out.extend_from_slice(&cur);
        }
        Ok(out)
    }

    fn batch_count(&self, states: &[f64]) -> Result<usize> {
        if !states.len().is_multiple_of(self.n) {
            return Err(DynamicsError::Shape {
                field: "states".into(),
                expected: format!("a multiple of {} entries (N x n)", self.n),
                found: format!("{} entries", states.len()),
            });
        }
        Ok(states.len() / self.n)
    }

    fn check_state(&self, x: &[f64], field: &str) -> Result<()> {
        if x.len() != self.n {
            return Err(DynamicsError::Shape {
                field: field.into(),
                expected: format!("{} entries", self.n),
                found: format!("{} entries", x.len()),
            });
        }
        Ok(())
    }
}

fn check_finite_matrix(v: &[f64], cols: usize, field: &str) -> Result<()> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite {
            field: field.into(),
            index: format!("row {}, column {}", i / cols, i % cols),
        });
    }
    Ok(())
}

pub(crate) fn check_finite_vec(v: &[f64], field: &str) -> Result<()> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite { field: field.into(), index: format!("entry {i}") });
    }
    Ok(())
}

fn check_lower_upper(lower: &[f64], upper: &[f64], expected_len: usize, field: &str) -> Result<()> {
    for (name, v) in [("lower", lower), ("upper", upper)] {
        if v.len() != expected_len {
            return Err(DynamicsError::Shape {
                field: format!("{field}.{name}"),
                expected: format!("{expected_len} entries"),
                found: format!("{} entries", v.len()),
            });
        }
        check_finite_vec(v, &format!("{field}.{name}"))?;
    }
    if let Some(i) = (0..expected_len).find(|&i| !(lower[i] <= upper[i])) {
        return Err(DynamicsError::InvalidValue {
            field: field.into(),
            reason: format!("lower[{i}] = {} is above upper[{i}] = {}", lower[i], upper[i]),
        });
    }
    Ok(())
}

/// A box of inputs `lower <= u <= upper` (per component, finite, `lower <= upper`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InputBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl InputBounds {
    /// A box from its corners.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        Self::named(lower, upper, "input_bounds")
    }

    pub(crate) fn named(lower: Vec<f64>, upper: Vec<f64>, field: &str) -> Result<Self> {
        if lower.is_empty() {
            return Err(DynamicsError::Shape {
                field: format!("{field}.lower"),
                expected: "at least 1 entry".into(),
                found: "0".into(),
            });
        }
        check_lower_upper(&lower, &upper, lower.len(), field)?;
        Ok(InputBounds { lower, upper })
    }

    /// The paper's bounds (Table 1): `alpha` in `[-0.5, 0.5]`, `T` in `[-1.7, 1.7]`.
    pub fn paper() -> Self {
        InputBounds { lower: vec![-0.5, -1.7], upper: vec![0.5, 1.7] }
    }

    /// The number of inputs.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The lower corner.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// The upper corner.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Whether `u` lies in the box (bounds included).
    pub fn contains(&self, u: &[f64]) -> bool {
        u.len() == self.dim() && u.iter().zip(&self.lower).zip(&self.upper).all(|((x, l), h)| l <= x && x <= h)
    }

    /// Clamps `u` into the box in place (a NaN entry becomes the lower bound).
    pub fn clamp(&self, u: &mut [f64]) {
        for ((x, l), h) in u.iter_mut().zip(&self.lower).zip(&self.upper) {
            *x = if x.is_nan() { *l } else { x.clamp(*l, *h) };
        }
    }

    /// An input drawn uniformly from the box into `out`: `lower + (upper - lower) U`,
    /// `U = rng.random::<f64>()` in `[0, 1)`, one draw per component in order.
    pub fn sample_uniform_into<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f64]) {
        for ((x, l), h) in out.iter_mut().zip(&self.lower).zip(&self.upper) {
            *x = l + (h - l) * rng.random::<f64>();
        }
    }
}

/// The obstacle, touch pad and danger zone are [`BoxRegion`]s of gmm-core (the type
/// its box probabilities take), with finite corners in a scenario file.
pub use gmm_core::BoxRegion;

/// A box from a scenario field: finite corners, `lower <= upper`, distinct dimensions;
/// errors name `field`.
pub(crate) fn named_box(dims: Vec<usize>, lower: Vec<f64>, upper: Vec<f64>, field: &str) -> Result<BoxRegion> {
    if dims.is_empty() {
        return Err(DynamicsError::Shape {
            field: format!("{field}.dims"),
            expected: "at least 1 dimension".into(),
            found: "0".into(),
        });
    }
    check_lower_upper(&lower, &upper, dims.len(), field)?;
    BoxRegion::new(dims, lower, upper)
        .map_err(|e| DynamicsError::InvalidValue { field: format!("{field}.dims"), reason: e.to_string() })
}

/// Checks that a box's dimensions exist in an `n`-state system.
pub(crate) fn check_box_dims(b: &BoxRegion, n: usize, field: &str) -> Result<()> {
    if let Some(d) = b.dims().iter().find(|&&d| d >= n) {
        return Err(DynamicsError::InvalidValue {
            field: format!("{field}.dims"),
            reason: format!("dimension {d} is out of range for a {n}-state system"),
        });
    }
    Ok(())
}
