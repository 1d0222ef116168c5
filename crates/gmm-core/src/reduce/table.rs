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
    best_cost: Vec<f64>,
    best_j: Vec<usize>,
    pub(super) active: Vec<bool>,
    pub(super) active_count: usize,
}

impl CostTable {
    /// Labels `0..n` all active; costs not yet set.
    pub(super) fn activate(&mut self, n: usize) {
        self.active.clear();
        self.active.resize(n, true);
        self.active_count = n;
    }

    /// Room for the costs of `n` labels (as [`CostTable::activate`]d).
    pub(super) fn reserve_costs(&mut self) {
        let n = self.active.len();
        self.costs.resize(n * n, f64::NAN);
        self.payloads.resize(n * n, f64::NAN);
        self.best_cost.resize(n, f64::INFINITY);
        self.best_j.resize(n, NONE);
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

    /// Sets the cost of the pair of labels `k` and `i` (in either order).
    #[inline(always)]
    pub(super) fn set(&mut self, k: usize, i: usize, cost: f64, payload: f64) {
        let at = if k < i { self.index(k, i) } else { self.index(i, k) };
        self.costs[at] = cost;
        self.payloads[at] = payload;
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
    fn rescan_row(&mut self, i: usize) {
        let n = self.active.len();
        let (mut bc, mut bj) = (f64::INFINITY, NONE);
        for (o, &c) in self.costs[i * n + i + 1..(i + 1) * n].iter().enumerate() {
            if c < bc || (bj == NONE && c == f64::INFINITY) {
                bc = c;
                bj = i + 1 + o;
            }
        }
        self.best_cost[i] = bc;
        self.best_j[i] = bj;
    }

    /// The globally cheapest pair `(i, j, cost, payload)`: the smallest cost, the
    /// smallest `i` on ties, then the smallest `j`.
    pub(super) fn cheapest(&self) -> Option<(usize, usize, f64, f64)> {
        let mut best: Option<usize> = None;
        for i in 0..self.active.len() {
            if self.active[i] && self.best_j[i] != NONE && best.is_none_or(|b| self.best_cost[i] < self.best_cost[b]) {
                best = Some(i);
            }
        }
        let i = best?;
        let j = self.best_j[i];
        Some((i, j, self.best_cost[i], self.payloads[self.index(i, j)]))
    }

    /// Marks label `j` merged away.
    pub(super) fn remove(&mut self, j: usize) {
        self.active[j] = false;
        self.active_count -= 1;
    }

    /// After `j` was merged into `i` and row `i` was set again: clears `j`'s costs and
    /// repairs the best partners.
    pub(super) fn repair_after_merge(&mut self, i: usize, j: usize) {
        let n = self.active.len();
        for k in 0..j {
            self.costs[k * n + j] = f64::NAN;
        }
        for k in 0..n {
            if !self.active[k] {
                continue;
            }
            let bj = self.best_j[k];
            if k == i || bj == i || bj == j {
                self.rescan_row(k);
            } else if k < i {
                let c = self.costs[self.index(k, i)];
                if c < self.best_cost[k] || (c == self.best_cost[k] && i < bj) {
                    self.best_cost[k] = c;
                    self.best_j[k] = i;
                }
            }
        }
    }
}
