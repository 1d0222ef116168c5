//! Mixture reduction: Runnalls' greedy Kullback–Leibler-bound reduction (the method:
//! [`Reducer`]).
//!
//! One file per concept, so that further methods (West, Salmond, Williams, COWA, GMRC,
//! brute force) can sit beside the greedy one and share its machinery:
//! - `options`: what every method takes and returns ([`ReduceOptions`], [`Merge`],
//!   [`Reduction`]);
//! - `greedy`: Runnalls' greedy loop, the [`Reducer`] workspace and [`reduce()`];
//! - `table`: the cached table of pair costs with each row's best partner, for any
//!   pairwise merge cost;
//! - `columns` and `lanes`: the lane-blocked copy of the components a cost row reads,
//!   and the side-by-side arithmetic on it;
//! - `cost`: Runnalls' pair cost `B(i, j)`, its lane kernel and [`runnalls_cost`];
//! - `range`: the common-range projection and regularisation for singular covariances;
//! - `reference` (tests only): the brute-force reducer the cached one is held to.

mod columns;
mod cost;
mod greedy;
mod lanes;
mod options;
mod range;
#[cfg(test)]
mod reference;
mod table;

pub use cost::runnalls_cost;
pub use greedy::{Reducer, reduce};
pub use options::{Merge, ReduceOptions, Reduction};
pub use range::{COST_REGULARISATION, RANGE_RTOL};
