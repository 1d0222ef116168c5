//! The cached table of pair costs of a greedy pairwise reduction: every active pair's
//! cost (and the by-product of its evaluation a merge can reuse) with each row's best
//! partner, so that the cheapest pair is found without rescanning the whole table and
//! a merge recomputes one row. Nothing here depends on which cost it is.

/// "No label": an empty position or a row without a partner.
pub(super) const NONE: usize = usize::MAX;

/// Pair costs by *label* and the best partner of each row.
#[derive(Debug, Clone, Default)]
pub(super) struct CostTable {
    /// Pair costs `(i, j)`, `i < j`, at `i n + j` (row `i` contiguous for rescans);
    /// `NaN` once `j` is merged away.
    costs: Vec<f64>,
    /// What the evaluation of each cost leaves for its merge (Runnalls: the merged
    /// `ln det`), same layout.
    payloads: Vec<f64>,
    /// Each row's least cost and its partner; for a *stale* row, a lower bound on its
    /// least cost (the partner is then out of date).
    best_cost: Vec<f64>,
    best_j: Vec<usize>,
    /// Rows whose best partner was lost or became dearer, left to be rescanned when
    /// their lower bound is the cheapest of the table (most never are).
    stale: Vec<bool>,
    pub(super) active: Vec<bool>,
    pub(super) active_count: usize,
}

impl CostTable {
    /// Labels `0..n` all active; costs not yet set.
    pub(super) fn activate(&mut self, n: usize) {
        self.active.clear();
        self.active.resize(n, true);
        self.active_count = n;
        self.best_cost.resize(n, f64::INFINITY);
        self.best_j.resize(n, NONE);
        self.stale.clear();
        self.stale.resize(n, false);
    }

    /// Room for the costs of `n` labels (as [`CostTable::activate`]d).
    pub(super) fn reserve_costs(&mut self) {
        let n = self.active.len();
        self.costs.resize(n * n, f64::NAN);
        self.payloads.resize(n * n, f64::NAN);
    }

    #[inline(always)]
    fn index(&self, i: usize, j: usize) -> usize {
        debug_assert!(i < j);
        i * self.active.len() + j
    }

    /// Sets the costs `(c, c + 1..n)` of row `c`, and their payloads.
    pub(super) fn set_row(&mut self, c: usize, costs: &[f64], payloads: &[f64]) {
        let n = self.active.len();
        self.costs[c * n + c + 1..(c + 1) * n].copy_from_slice(costs);
        self.payloads[c * n + c + 1..(c + 1) * n].copy_from_slice(payloads);
    }

    /// Every row's best partner (after the whole table is set).
    pub(super) fn rescan_all(&mut self) {
        for i in 0..self.active.len() {
            self.rescan_row(i);
        }
    }

    /// Best partner `j > i` of row `i` among the active components: the cheapest, the
    /// smallest `j` on ties; merged-away partners hold `NaN` and never win, and an
    /// infinite cost (a failed factorisation) wins only when nothing finite is left.
    /// A row without a partner gets `NaN` (and [`NONE`]), so [`CostTable::cheapest`]
    /// skips it.
    fn rescan_row(&mut self, i: usize) {
        let n = self.active.len();
        let row = &self.costs[i * n + i + 1..(i + 1) * n];
        match first_min(row) {
            Some((o, c)) => (self.best_cost[i], self.best_j[i]) = (c, i + 1 + o),
            None => (self.best_cost[i], self.best_j[i]) = (f64::NAN, NONE),
        }
        self.stale[i] = false;
    }

    /// The globally cheapest pair `(i, j, cost, payload)`: the smallest cost, the
    /// smallest `i` on ties, then the smallest `j` (each row's best partner is its
    /// smallest `j` among its cheapest). Merged-away rows and rows without a partner
    /// hold `NaN` and are skipped. A stale row found cheapest is rescanned and the
    /// search repeated: its bound is at most its least cost, so no row it hides can
    /// have been the cheapest, and on a tie of bound and cost the smaller row wins
    /// either way.
    pub(super) fn cheapest(&mut self) -> Option<(usize, usize, f64, f64)> {
        self.cheapest_within(0.0)
    }

    /// The pair [`CostTable::cheapest`] would take if every cost within `tie` of the
    /// least counted as equal: among the pairs of cost at most `least + tie`, the
    /// smallest `i`, then the smallest `j`, with that pair's own cost. With `tie = 0`
    /// this is [`CostTable::cheapest`], bit for bit. Found in two steps: the least
    /// cost (a stale row found there is rescanned, so it is a true least), then the
    /// first row whose best is within the window (rescanned first if stale: a stale
    /// row's bound above the window keeps its costs above it too) and that row's first
    /// partner within it.
    pub(super) fn cheapest_within(&mut self, tie: f64) -> Option<(usize, usize, f64, f64)> {
        loop {
            let (i0, least) = first_min(&self.best_cost)?;
            if self.stale[i0] {
                self.rescan_row(i0);
                continue;
            }
            let limit = least + tie;
            // `i0` is within the window, so only the rows before it need looking at (no
            // `NaN` is at most `limit`); likewise the partners before the row's best.
            let i = self.best_cost[..i0].iter().position(|&c| c <= limit).unwrap_or(i0);
            if self.stale[i] {
                self.rescan_row(i);
                continue;
            }
            let n = self.active.len();
            let best = self.best_j[i];
            let before = &self.costs[i * n + i + 1..i * n + best];
            let j = i + 1 + before.iter().position(|&c| c <= limit).unwrap_or(best - i - 1);
            let at = self.index(i, j);
            return Some((i, j, self.costs[at], self.payloads[at]));
        }
    }

    /// Marks label `j` merged away.
    pub(super) fn remove(&mut self, j: usize) {
        self.active[j] = false;
        (self.best_cost[j], self.best_j[j]) = (f64::NAN, NONE);
        self.active_count -= 1;
    }

    /// After `j` was merged into a component whose costs did not change (see
    /// `Reducer::apply_merge`): clears `j`'s costs, and the rows whose best partner was
    /// `j` keep that cost as a bound (stale), as in [`CostTable::merged`].
    pub(super) fn absorbed(&mut self, j: usize) {
        let n = self.active.len();
        for k in 0..j {
            self.costs[k * n + j] = f64::NAN;
            if self.best_j[k] == j {
                self.stale[k] = true;
            }
        }
    }

    /// After `j` was merged into `i`: clears `j`'s costs, sets `i`'s new costs (`costs`
    /// and `payloads` by position, `labels` the label at each position, `i` among them)
    /// and repairs the best partners, all in one pass over the active components.
    pub(super) fn merged(&mut self, i: usize, j: usize, labels: &[usize], costs: &[f64], payloads: &[f64]) {
        let n = self.active.len();
        for k in 0..j {
            self.costs[k * n + j] = f64::NAN;
        }
        // Row `i`'s best, found on the way: the least cost, the smallest label on ties
        // (positions are not in label order), `+inf` only when nothing is finite.
        let (mut bi_cost, mut bi_j) = (f64::INFINITY, NONE);
        for ((&k, &c), &payload) in labels.iter().zip(costs).zip(payloads) {
            if k == i {
                continue;
            }
            if k > i {
                self.costs[i * n + k] = c;
                self.payloads[i * n + k] = payload;
                if c < bi_cost || (c == bi_cost && k < bi_j) {
                    (bi_cost, bi_j) = (c, k);
                }
                // Row `k` holds no cost of `i`'s; only losing its best partner matters,
                // and the lost cost bounds what is left from below.
                if self.best_j[k] == j {
                    self.stale[k] = true;
                }
                continue;
            }
            self.costs[k * n + i] = c;
            self.payloads[k * n + i] = payload;
            let (bj, bc) = (self.best_j[k], self.best_cost[k]);
            if self.stale[k] {
                // Below the row's bound, `i`'s new cost is its least; otherwise the
                // bound still holds (the other costs are unchanged).
                if c < bc {
                    (self.best_cost[k], self.best_j[k], self.stale[k]) = (c, i, false);
                }
            } else if bj == i || bj == j {
                // Every other partner costs at least `bc`, and more if its label is
                // smaller than the best's; so a new cost of `i` of at most `bc` is the
                // row's best (it also wins the ties: `i < j`, and no partner below the
                // old best's label had its cost). Otherwise `bc` bounds the row.
                if c <= bc {
                    (self.best_cost[k], self.best_j[k]) = (c, i);
                } else {
                    self.stale[k] = true;
                }
            } else if bj == NONE || c < bc || (c == bc && i < bj) {
                (self.best_cost[k], self.best_j[k]) = (c, i);
            }
        }
        if bi_j == NONE {
            bi_cost = f64::NAN;
        }
        (self.best_cost[i], self.best_j[i], self.stale[i]) = (bi_cost, bi_j, false);
    }
}

/// The first position of the least value of `v` that is not `NaN` (`+inf` counts), and
/// that value; `None` when every value is `NaN`. The minimum is found eight lanes at a
/// time (a compare and a select each, which vectorise), then its first position.
#[inline]
fn first_min(v: &[f64]) -> Option<(usize, f64)> {
    const W: usize = 8;
    let mut acc = [f64::INFINITY; W];
    let chunks = v.chunks_exact(W);
    let mut least = chunks.remainder().iter().fold(f64::INFINITY, |m, &c| if c < m { c } else { m });
    for chunk in chunks {
        for (a, &c) in acc.iter_mut().zip(chunk) {
            *a = if c < *a { c } else { *a };
        }
    }
    for a in acc {
        least = if a < least { a } else { least };
    }
    // `least` is `+inf` when nothing finite is left: the first `+inf` then wins.
    v.iter().position(|&c| c == least).map(|o| (o, least))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table of four labels with the given pair costs `(i, j, cost)`.
    fn table(costs: &[(usize, usize, f64)]) -> CostTable {
        let mut t = CostTable::default();
        t.activate(4);
        t.reserve_costs();
        for c in 0..3 {
            let row: Vec<f64> = (c + 1..4)
                .map(|k| costs.iter().find(|&&(i, j, _)| (i, j) == (c, k)).map_or(100.0, |&(_, _, v)| v))
                .collect();
            t.set_row(c, &row, &vec![0.0; row.len()]);
        }
        t.rescan_all();
        t
    }

    #[test]
    fn the_tie_window_takes_the_first_pair_within_it() {
        let costs = [(0, 1, 1.0 + 5e-12), (0, 2, 1.0 + 1e-12), (1, 2, 1.0), (2, 3, 1.0 + 2e-12)];
        // Without a window: the least, (1, 2).
        assert_eq!(table(&costs).cheapest().map(|c| (c.0, c.1, c.2)), Some((1, 2, 1.0)));
        assert_eq!(table(&costs).cheapest_within(1e-13).map(|c| (c.0, c.1)), Some((1, 2)));
        // With one: the smallest row within it, and that row's first partner within it
        // (not the row's least), with its own cost.
        assert_eq!(table(&costs).cheapest_within(1e-11).map(|c| (c.0, c.1, c.2)), Some((0, 1, 1.0 + 5e-12)));
        assert_eq!(table(&costs).cheapest_within(3e-12).map(|c| (c.0, c.1)), Some((0, 2)));
        // A stale row is rescanned before it can win: label 2 merged into 1 (the merged
        // 1 costing as much with 0 as before, 50 with 3) leaves row 0 stale, its best
        // partner gone, with the bound 1 + 1e-12; it wins with its true least.
        for tie in [0.0, 1e-13, 1e-11] {
            let mut t = table(&costs);
            t.remove(2);
            t.merged(1, 2, &[0, 1, 3], &[1.0 + 5e-12, 0.0, 50.0], &[0.0; 3]);
            assert_eq!(t.cheapest_within(tie).map(|c| (c.0, c.1, c.2)), Some((0, 1, 1.0 + 5e-12)), "{tie}");
        }
    }

    #[test]
    fn first_min_takes_the_first_least_number_and_skips_nan() {
        let nan = f64::NAN;
        assert_eq!(first_min(&[]), None);
        assert_eq!(first_min(&[nan, nan]), None);
        assert_eq!(first_min(&[nan, f64::INFINITY, 2.0, f64::INFINITY]), Some((2, 2.0)));
        assert_eq!(first_min(&[nan, f64::INFINITY, nan, f64::INFINITY]), Some((1, f64::INFINITY)));
        // Ties: the first position, in the eight-lane body and in the remainder alike.
        let mut v: Vec<f64> = (0..19).map(|k| 10.0 - (k % 7) as f64).collect();
        assert_eq!(first_min(&v), Some((6, 4.0)));
        v[17] = -1.0;
        v[3] = -1.0;
        assert_eq!(first_min(&v), Some((3, -1.0)));
        v[3] = nan;
        assert_eq!(first_min(&v), Some((17, -1.0)));
    }
}
