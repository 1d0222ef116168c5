//! The brute-force reference reducer and the property tests that hold the cached
//! reducer to it (compiled for tests only).

use super::cost::{WeightedPair, cost_of, merged_log_det_dyn, merged_log_det_lanes, strides, weight_terms};
use super::lanes::{Lanes, fixed};
use super::options::flatten;
use super::*;
use crate::error::Result;
use crate::gaussian::Gaussian;
use proptest::prelude::*;

/// Reference reduction that recomputes every pair cost before every merge: `O(n^3)`
/// cost evaluations. Same costs, same tie-break, no cache: the oracle the cached
/// [`reduce`] is checked against, bit for bit.
///
/// Test-only (`cfg(test)`), not API: it exists to check the cache, and nothing else
/// needs an `O(n^3)` reducer. The property tests that compare the two live in this
/// file because an integration test cannot see `cfg(test)` items; no benchmark uses it.
fn reduce_reference(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Reduction> {
    let (mut w, mut means, mut covs) = flatten(weights, components, options)?;
    let mut r = Reducer::new(components[0].dim());
    let n = w.len();
    r.prepare(&w, &means, &covs);
    while r.table.active_count > options.max_components {
        // Every active pair's cost, in (i, j) order; then the first within the tie
        // window of the least.
        let mut costs: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if r.table.active[i] && r.table.active[j] {
                    costs.push((r.pair_cost(&w, i, j), i, j));
                }
            }
        }
        let Some(least) = costs.iter().map(|c| c.0).reduce(|a, b| if b < a { b } else { a }) else { break };
        let Some(&(cost, i, j)) = costs.iter().find(|c| c.0 <= least + r.tie) else { break };
        if options.threshold.is_some_and(|t| cost > t) {
            break;
        }
        let log_det = r.merged_log_det(w[i], w[j], i, j);
        let _ = r.apply_merge(&mut w, &mut means, &mut covs, Merge { i, j, cost }, log_det);
    }
    Ok(r.finish(w, &means, &covs))
}

impl Reducer {
    /// The cost of merging active components `i < j` in the cost space, one pair at a
    /// time (the reference reducer's path; the same bits as a lane of a row).
    fn pair_cost(&mut self, weights: &[f64], i: usize, j: usize) -> f64 {
        let lij = self.merged_log_det(weights[i], weights[j], i, j);
        cost_of(weights[i] + weights[j], lij, self.own[i], self.own[j])
    }

    /// `ln det(S_ij + delta I)` of the cost-space merge of `i` and `j`.
    fn merged_log_det(&mut self, wi: f64, wj: f64, i: usize, j: usize) -> f64 {
        let (r, (ms, cs)) = (self.range.r, strides(self.range.r));
        let (mi, mj) = (&self.cmeans[i * ms..(i + 1) * ms], &self.cmeans[j * ms..(j + 1) * ms]);
        let (si, sj) = (&self.ccovs[i * cs..(i + 1) * cs], &self.ccovs[j * cs..(j + 1) * cs]);
        macro_rules! one {
            ($r:literal, $p:literal) => {{
                // All eight lanes compute this one pair; lane 0 is taken.
                let simd = pulp::Scalar512b;
                let load = |e: usize| Lanes::splat(simd, if e < $r { mj[e] } else { sj[e - $r] });
                let terms = weight_terms(Lanes::splat(simd, wi), Lanes::splat(simd, wj));
                merged_log_det_lanes::<_, $r, $p>(terms, fixed(mi), fixed(si), load).to_array()[0]
            }};
        }
        match r {
            1 => one!(1, 1),
            2 => one!(2, 3),
            3 => one!(3, 6),
            4 => one!(4, 10),
            5 => one!(5, 15),
            6 => one!(6, 21),
            7 => one!(7, 28),
            8 => one!(8, 36),
            _ => merged_log_det_dyn(WeightedPair { r, wi, wj, mi, mj, si, sj }, &mut self.scratch_c),
        }
    }
}

/// The cached reducer's and the brute-force reducer's results for the same input.
fn both(w: &[f64], c: &[Gaussian], opts: &ReduceOptions) -> (Reduction, Reduction) {
    (reduce(w, c, opts).unwrap(), reduce_reference(w, c, opts).unwrap())
}

/// A random SPD covariance `G G^T / d + eps I` from entries `g` (d x d).
fn spd(g: &[f64], d: usize, eps: f64) -> Vec<f64> {
    let mut c = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            c[i * d + j] = (0..d).map(|k| g[i * d + k] * g[j * d + k]).sum::<f64>() / d as f64;
        }
        c[i * d + i] += eps;
    }
    c
}

/// Strategy: `n` weighted components of dimension `d` (weights of any positive total).
fn components(n: std::ops::Range<usize>, d: usize) -> impl Strategy<Value = (Vec<f64>, Vec<Gaussian>)> {
    n.prop_flat_map(move |n| {
        (
            prop::collection::vec(0.05f64..2.0, n),
            prop::collection::vec(prop::collection::vec(-3.0f64..3.0, d), n),
            prop::collection::vec(prop::collection::vec(-1.5f64..1.5, d * d), n),
        )
    })
    .prop_map(move |(w, means, gs)| {
        let comps = means.into_iter().zip(gs).map(|(m, g)| Gaussian::new(m, spd(&g, d, 0.05)).unwrap()).collect();
        (w, comps)
    })
}

/// A merge of a component of negligible weight leaves its partner's bits alone, and
/// the cached reducer keeps that partner's costs: it must say so (the path is taken),
/// and still give the brute-force reducer's result.
#[test]
fn negligible_components_are_absorbed_without_recomputing_costs() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let d = 4;
    let comps: Vec<Gaussian> = (0..32)
        .map(|_| {
            let m: Vec<f64> = (0..d).map(|_| 3.0 * next()).collect();
            let g: Vec<f64> = (0..d * d).map(|_| next()).collect();
            Gaussian::new(m, spd(&g, d, 0.05)).unwrap()
        })
        .collect();
    // Input components the model no longer expects: a whole lane group of them (labels
    // 8..16, so that rows absorb a group and a group absorbs their rows) and a few
    // more among the rest.
    let negligible = |k: usize| (8..16).contains(&k) || (k >= 24 && k % 5 == 4);
    let w: Vec<f64> =
        (0..32).map(|k| if negligible(k) { 1e-40 * (1.0 + next().abs()) } else { 0.5 + next().abs() }).collect();
    let opts = ReduceOptions::new(10);
    let (mut fw, mut fm, mut fc) = flatten(&w, &comps, &opts).unwrap();
    let mut r = Reducer::new(d);
    r.reduce_flat(&mut fw, &mut fm, &mut fc, &opts).unwrap();
    assert!(r.absorbed >= 8, "{} of {} merges absorbed", r.absorbed, r.merges().len());
    let (fast, slow) = both(&w, &comps, &opts);
    assert_eq!(fast, slow);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn cached_reducer_matches_brute_force((w, c) in components(2..16, 3), target in 1usize..8) {
        let opts = ReduceOptions::new(target);
        let (fast, slow) = both(&w, &c, &opts);
        prop_assert_eq!(fast, slow);
    }

    #[test]
    fn cached_reducer_matches_brute_force_in_6d_over_several_lane_blocks((w, c) in components(17..34, 6), target in 1usize..12) {
        // Rows span several lane blocks and the column layout is compacted after every
        // merge; the result must still be the brute-force reducer's, bit for bit.
        let opts = ReduceOptions::new(target);
        let (fast, slow) = both(&w, &c, &opts);
        prop_assert_eq!(fast, slow);
    }

    #[test]
    fn cached_reducer_matches_brute_force_in_8d_and_above_the_fixed_kernels(
        (w, c) in components(9..24, 8),
        (w10, c10) in components(3..12, 10),
        target in 1usize..8,
    ) {
        // Eight dimensions: the largest fixed-size kernel; ten: the one-pair path.
        for (w, c) in [(w, c), (w10, c10)] {
            let opts = ReduceOptions::new(target.min(c.len() - 1));
            let (fast, slow) = both(&w, &c, &opts);
            prop_assert_eq!(fast, slow);
        }
    }

    #[test]
    fn cached_reducer_matches_brute_force_with_twins_and_zero_weights(
        (w, c) in components(6..30, 4),
        twins in prop::collection::vec((0usize..30, 0usize..30), 1..8),
        zeros in prop::collection::vec(0usize..30, 0..4),
        target in 1usize..6,
    ) {
        // Copies of components tie exactly (cost zero), and a zero weight merges at
        // cost zero into anything: the tie-break and the cached rows that lose their
        // best partner (stale rows) are exercised on every step.
        let (mut w, mut c) = (w, c);
        for (a, b) in twins {
            let (a, b) = (a % c.len(), b % c.len());
            c[b] = c[a].clone();
            w[b] = w[a];
        }
        for z in zeros {
            let z = z % w.len();
            w[z] = 0.0;
        }
        prop_assume!(w.iter().sum::<f64>() > 0.0);
        let opts = ReduceOptions::new(target);
        let (fast, slow) = both(&w, &c, &opts);
        prop_assert_eq!(fast, slow);
    }

    #[test]
    fn cached_reducer_matches_brute_force_with_negligible_weights(
        (w, c) in components(12..30, 6),
        small in prop::collection::vec(0usize..30, 1..12),
        scale in prop::sample::select(vec![1e-20, 1e-40, 1e-150]),
        target in 1usize..10,
    ) {
        // A propagated mixture holds components of negligible weight (an input
        // component the pilot model no longer expects): merged into a heavier one,
        // such a component changes none of its bits, its costs are kept (not
        // recomputed), and the result is still the brute-force reducer's.
        let mut w = w;
        for k in small {
            let k = k % w.len();
            w[k] *= scale;
        }
        let opts = ReduceOptions::new(target);
        let (fast, slow) = both(&w, &c, &opts);
        prop_assert_eq!(fast, slow);
    }

    #[test]
    fn cached_reducer_matches_brute_force_on_a_subspace((w, c) in components(2..12, 2), target in 1usize..6) {
        // Embed 2-D components in 3-D along a tilted plane: every covariance is singular,
        // so the costs go through the common-range projection.
        let embed = [0.6, 0.0, 0.0, 0.8, 0.8, -0.6];
        let lifted: Vec<Gaussian> = c.iter().map(|g| g.affine(&embed, &[1.0, 2.0, 3.0]).unwrap()).collect();
        prop_assert!(lifted.iter().all(Gaussian::is_singular));
        let opts = ReduceOptions::new(target);
        let (fast, slow) = both(&w, &lifted, &opts);
        prop_assert_eq!(&fast, &slow);
        // The projected costs equal the exact costs of the 2-D originals (pseudo-determinant).
        let flat = reduce(&w, &c, &opts).unwrap();
        prop_assert_eq!(fast.merges.iter().map(|m| (m.i, m.j)).collect::<Vec<_>>(), flat.merges.iter().map(|m| (m.i, m.j)).collect::<Vec<_>>());
        for (a, b) in fast.merges.iter().zip(&flat.merges) {
            prop_assert!((a.cost - b.cost).abs() <= 1e-8 * b.cost.abs().max(1.0), "{} vs {}", a.cost, b.cost);
        }
    }
}
