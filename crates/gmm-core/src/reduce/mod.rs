//! Mixture reduction: Runnalls' greedy Kullback–Leibler-bound reduction (the method:
//! [`Reducer`]) and the field's other standard reducers, by name ([`Method`],
//! [`reduce_by`]).
//!
//! One file per concept, so that the methods sit beside the greedy one and share its
//! machinery:
//! - `options`: what every method takes and returns ([`ReduceOptions`], [`Merge`],
//!   [`Reduction`]);
//! - `greedy`: Runnalls' greedy loop, the [`Reducer`] workspace and [`reduce()`];
//! - `table`: the cached table of pair costs with each row's best partner, for any
//!   pairwise merge cost;
//! - `columns` and `lanes`: the lane-blocked copy of the components a cost row reads,
//!   and the side-by-side arithmetic on it;
//! - `cost`: Runnalls' pair cost `B(i, j)`, its lane kernel and [`runnalls_cost`];
//! - `range`: the common-range projection and regularisation for singular covariances;
//! - `reference` (tests only): the brute-force reducer the cached one is held to;
//! - `method`: [`Method`] and [`reduce_by`], which runs any of them;
//! - `work`: the other methods' components by label, their merge, overlaps and
//!   Mahalanobis distances; `pairwise`: the greedy loop on the cost table for any
//!   symmetric pair cost; `partition`: the merge of a whole partition;
//! - one file per method: `west`, `salmond`, `williams`, `min_ise`, `cowa`, `gmrc`,
//!   `brute`, `gmphd`.

mod brute;
mod columns;
mod cost;
mod cowa;
mod gmphd;
mod gmrc;
mod greedy;
mod lanes;
mod method;
mod min_ise;
mod options;
mod pairwise;
mod partition;
mod range;
#[cfg(test)]
mod reference;
mod salmond;
mod table;
mod west;
mod williams;
mod work;

pub use brute::BRUTE_FORCE_MAX;
pub use cost::runnalls_cost;
pub use gmphd::{GmPhdOptions, gm_phd_reduce};
pub use gmrc::GMRC_MAX_ITERATIONS;
pub use greedy::{RUNNALLS_TIE, Reducer, reduce};
pub use method::{Method, reduce_by, reduce_flat_by};
pub use options::{Merge, ReduceOptions, Reduction};
pub use range::{COST_REGULARISATION, RANGE_RTOL};
