//! The active components by position, laid out for the lane kernels.

use super::lanes::{LANES, MAX_FIXED, MAX_PACKED};
use super::table::NONE;

/// The active cost-space components by *position*, in blocks of [`LANES`] positions:
/// within a block, entry `e` (the `r` mean coordinates, then the packed weighted
/// covariance) of its `LANES` components is contiguous, so one block is one lane group
/// of the kernel and each entry one vector load, where a pair list would gather it
/// value by value.
/// Positions `0..len` hold the active components; the last one moves into the place of
/// a component merged away, so a row of costs covers exactly the active components.
#[derive(Debug, Clone, Default)]
pub(super) struct Columns {
    data: Vec<f64>,
    /// Weights by position; zero in the padding, so padded lanes stay finite.
    pub(super) weights: Vec<f64>,
    /// Own terms `w ln det(S + delta I)` by position, and the `ln det`s behind them.
    pub(super) own: Vec<f64>,
    pub(super) log_dets: Vec<f64>,
    /// Positions allocated (a whole number of blocks).
    pub(super) stride: usize,
    pub(super) entries: usize,
    pub(super) len: usize,
    pub(super) label: Vec<usize>,
    pub(super) pos: Vec<usize>,
}

impl Columns {
    /// Room for `n` components of `entries` values. Old values stay in place (they are
    /// finite), so nothing is zero-filled but the padding's weights.
    pub(super) fn reset(&mut self, n: usize, entries: usize) {
        self.stride = n.div_ceil(LANES) * LANES;
        self.entries = entries;
        self.len = n;
        // Room for the largest fixed cost space from the start, so that a later
        // reduction of as many components in a space of higher rank (a propagated point
        // mass gains rank step by step) does not allocate.
        let room = entries.max(MAX_FIXED + MAX_PACKED) * self.stride;
        self.data.reserve(room.saturating_sub(self.data.len()));
        self.data.resize(entries * self.stride, 0.0);
        for v in [&mut self.weights, &mut self.own, &mut self.log_dets] {
            v.resize(self.stride, 0.0);
            v[n..].fill(0.0);
        }
        self.label.clear();
        self.label.extend(0..n);
        self.label.resize(self.stride, NONE);
        self.pos.clear();
        self.pos.extend(0..n);
    }

    /// Writes label `k`'s weight and entries (mean, then packed weighted covariance) in
    /// its place.
    pub(super) fn put(&mut self, k: usize, weight: f64, mean: &[f64], cov: &[f64]) {
        let p = self.pos[k];
        self.weights[p] = weight;
        let base = self.index(p, 0);
        let (mean_part, cov_part) = self.data[base..].split_at_mut(mean.len() * LANES);
        for (slot, &v) in mean_part.iter_mut().step_by(LANES).zip(mean) {
            *slot = v;
        }
        for (slot, &v) in cov_part.iter_mut().step_by(LANES).zip(cov) {
            *slot = v;
        }
    }

    #[inline(always)]
    fn index(&self, p: usize, e: usize) -> usize {
        (p / LANES * self.entries + e) * LANES + p % LANES
    }

    /// Entries of the block of positions `g * LANES..(g + 1) * LANES`.
    #[inline(always)]
    pub(super) fn block(&self, g: usize) -> &[f64] {
        let len = self.entries * LANES;
        &self.data[g * len..(g + 1) * len]
    }

    /// Drops label `k`; the component at the last position takes its place.
    pub(super) fn remove(&mut self, k: usize) {
        let (p, last) = (self.pos[k], self.len - 1);
        if p != last {
            let (to, from) = (self.index(p, 0), self.index(last, 0));
            for e in 0..self.entries {
                self.data[to + e * LANES] = self.data[from + e * LANES];
            }
            self.weights[p] = self.weights[last];
            self.own[p] = self.own[last];
            self.log_dets[p] = self.log_dets[last];
            let moved = self.label[last];
            self.label[p] = moved;
            self.pos[moved] = p;
        }
        self.weights[last] = 0.0;
        self.label[last] = NONE;
        self.len = last;
    }
}
