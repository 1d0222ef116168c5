//! The greedy loop of any symmetric pairwise merge cost (Salmond's, Williams'): the
//! cached [`CostTable`] of Runnalls' reducer, with the cost as a closure. After a merge
//! only the merged component's row is recomputed.

use super::options::ReduceOptions;
use super::table::CostTable;
use super::work::Work;
use crate::error::Result;

/// A symmetric pair cost of labels `i < j` of the current components.
pub(super) type PairCost<'a> = dyn FnMut(&mut Work, usize, usize) -> Result<f64> + 'a;

/// Merges the cheapest pair (ties: the smallest `i`, then `j`) until at most
/// `options.max_components` are left or the cheapest costs more than the threshold.
pub(super) fn greedy(work: &mut Work, options: &ReduceOptions, cost: &mut PairCost<'_>) -> Result<()> {
    let n = work.len();
    if n <= options.max_components {
        return Ok(());
    }
    let mut table = CostTable::default();
    table.activate(n);
    table.reserve_costs();
    // The table's payloads are Runnalls' merged `ln det`s; these costs leave none.
    let zeros = vec![0.0; n];
    let mut row = vec![0.0; n];
    for c in 0..n - 1 {
        for k in c + 1..n {
            row[k] = cost(work, c, k)?;
        }
        table.set_row(c, &row[c + 1..n], &zeros[c + 1..n]);
    }
    table.rescan_all();
    while table.active_count > options.max_components {
        let Some((i, j, c, _)) = table.cheapest() else { break };
        if options.threshold.is_some_and(|t| c > t) {
            break;
        }
        work.merge(i, j, c);
        table.remove(j);
        let labels = work.labels();
        row.clear();
        for &k in &labels {
            row.push(if k == i { 0.0 } else { cost(work, i.min(k), i.max(k))? });
        }
        table.merged(i, j, &labels, &row, &zeros[..labels.len()]);
    }
    Ok(())
}
