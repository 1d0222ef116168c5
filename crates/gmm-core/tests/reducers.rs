//! The reduction methods other than Runnalls' against their published definitions,
//! brute force, and the moment identities (Runnalls' own: `properties.rs`).

use gmm_core::{
    Gaussian, GmPhdOptions, GmmError, Method, Mixture, ReduceOptions, Reduction, gm_phd_reduce, ise, merge_pair,
    merge_set, reduce, reduce_by,
};
use proptest::prelude::*;

mod common;
use common::{components, moments};

/// 1-D components from `(weight, mean, variance)`.
fn comps1(spec: &[(f64, f64, f64)]) -> (Vec<f64>, Vec<Gaussian>) {
    let w = spec.iter().map(|s| s.0).collect();
    let g = spec.iter().map(|s| Gaussian::new(vec![s.1], vec![s.2]).unwrap()).collect();
    (w, g)
}

/// The mixture of weighted components of any total, scaled to total 1, and the scale.
fn normalised(w: &[f64], g: &[Gaussian]) -> (Mixture, f64) {
    let t: f64 = w.iter().sum();
    (Mixture::normalised(w.to_vec(), g.to_vec()).unwrap(), t)
}

/// `int (f - g)^2` for weighted components of any totals (ise.rs on the normalised
/// mixtures: for equal totals `t`, `ISE(t f, t g) = t^2 ISE(f, g)`).
fn ise_of(w: &[f64], g: &[Gaussian], r: &Reduction) -> f64 {
    let (f, t) = normalised(w, g);
    let (h, t2) = normalised(&r.weights, &r.components);
    assert!((t - t2).abs() <= 1e-12 * t, "totals {t} and {t2}");
    t * t * ise(&f, &h).unwrap()
}

fn test_mix() -> (Vec<f64>, Vec<Gaussian>) {
    comps1(&[(0.2, 0.0, 0.3), (0.1, 0.4, 0.1), (0.3, 1.5, 0.2), (0.15, 1.7, 0.05), (0.25, 3.0, 0.4)])
}

#[test]
fn runnalls_by_name_is_reduce_bit_for_bit() {
    let (w, g) = test_mix();
    let opts = ReduceOptions::new(2);
    assert_eq!(reduce_by(Method::Runnalls, &w, &g, &opts).unwrap(), reduce(&w, &g, &opts).unwrap());
    assert_eq!(Method::default(), Method::Runnalls);
}

#[test]
fn names_round_trip_and_unknown_names_are_errors() {
    for m in Method::ALL {
        assert_eq!(m.name().parse::<Method>().unwrap(), m);
    }
    let e = "kmeans".parse::<Method>().unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid argument: unknown reduction method \"kmeans\" (known: runnalls, west, salmond, williams, min-ise, cowa, gmrc, brute-force, gmphd)"
    );
}

#[cfg(feature = "serde")]
#[test]
fn the_serde_names_are_the_names() {
    for m in Method::ALL {
        let v = serde_json::to_value(m).unwrap();
        assert_eq!(v, serde_json::json!(m.name()));
        assert_eq!(serde_json::from_value::<Method>(v).unwrap(), m);
    }
}

#[test]
fn west_merges_the_lightest_with_its_nearest_under_its_own_covariance() {
    // The lightest (w 0.05 at 1.0, variance 0.01) is nearer 2.0 than 0.0 in distance
    // but the weight factor w_i w_j / (w_i + w_j) and the metric decide.
    let (w, g) = comps1(&[(0.5, 0.0, 1.0), (0.05, 1.0, 0.01), (0.1, 1.9, 1.0), (0.35, 5.0, 1.0)]);
    let r = reduce_by(Method::West, &w, &g, &ReduceOptions::new(3)).unwrap();
    let cost = |j: usize| w[1] * w[j] / (w[1] + w[j]) * (1.0 - g[j].mean()[0]).powi(2) / 0.01;
    let (c0, c2, c3) = (cost(0), cost(2), cost(3));
    assert!(c2 < c0 && c2 < c3, "{c0} {c2} {c3}");
    assert_eq!((r.merges[0].i, r.merges[0].j), (1, 2));
    assert!((r.merges[0].cost - c2).abs() <= 1e-15 * c2);
}

#[test]
fn salmond_merges_the_pair_of_least_weighted_distance_in_the_total_covariance() {
    let (w, g) = test_mix();
    let p = normalised(&w, &g).0.covariance()[0];
    let mut best = (f64::INFINITY, 0, 0);
    for i in 0..w.len() {
        for j in i + 1..w.len() {
            let c = w[i] * w[j] / (w[i] + w[j]) * (g[i].mean()[0] - g[j].mean()[0]).powi(2) / p;
            if c < best.0 {
                best = (c, i, j);
            }
        }
    }
    let r = reduce_by(Method::Salmond, &w, &g, &ReduceOptions::new(4)).unwrap();
    assert_eq!((r.merges[0].i, r.merges[0].j), (best.1, best.2));
    assert!((r.merges[0].cost - best.0).abs() <= 1e-14 * best.0);
}

/// The ISE between the pair `(i, j)` and its merge, by ise.rs.
fn pair_ise(w: &[f64], g: &[Gaussian], i: usize, j: usize) -> f64 {
    let (wm, gm) = merge_pair(w[i], &g[i], w[j], &g[j]).unwrap();
    let pair = Mixture::normalised(vec![w[i], w[j]], vec![g[i].clone(), g[j].clone()]).unwrap();
    wm * wm * ise(&pair, &Mixture::single(gm)).unwrap()
}

#[test]
fn williams_cost_is_the_ise_of_the_pair_replacement() {
    let (w, g) = test_mix();
    let mut best = (f64::INFINITY, 0, 0);
    for i in 0..w.len() {
        for j in i + 1..w.len() {
            let c = pair_ise(&w, &g, i, j);
            if c < best.0 {
                best = (c, i, j);
            }
        }
    }
    let r = reduce_by(Method::Williams, &w, &g, &ReduceOptions::new(4)).unwrap();
    assert_eq!((r.merges[0].i, r.merges[0].j), (best.1, best.2));
    assert!((r.merges[0].cost - best.0).abs() <= 1e-12 * best.0, "{} vs {}", r.merges[0].cost, best.0);
    // The pair's ISE is the whole mixture's change: the rest cancels.
    let whole = ise_of(&w, &g, &r);
    assert!((whole - best.0).abs() <= 1e-12 * best.0, "{whole} vs {}", best.0);
}

#[test]
fn min_ise_costs_are_the_exact_increases_and_the_first_is_the_least() {
    let (w, g) = test_mix();
    // Every candidate first merge's ISE by ise.rs.
    let mut best = (f64::INFINITY, 0, 0);
    for i in 0..w.len() {
        for j in i + 1..w.len() {
            let (mut wr, mut gr) = (w.clone(), g.clone());
            let (wm, gm) = merge_pair(w[i], &g[i], w[j], &g[j]).unwrap();
            (wr[i], gr[i]) = (wm, gm);
            wr.remove(j);
            gr.remove(j);
            let r = Reduction { weights: wr, components: gr, labels: vec![], merges: vec![] };
            let c = ise_of(&w, &g, &r);
            if c < best.0 {
                best = (c, i, j);
            }
        }
    }
    let r = reduce_by(Method::MinIse, &w, &g, &ReduceOptions::new(2)).unwrap();
    assert_eq!((r.merges[0].i, r.merges[0].j), (best.1, best.2));
    assert!((r.merges[0].cost - best.0).abs() <= 1e-12 * best.0);
    // The increases add up to the final ISE.
    let total: f64 = r.merges.iter().map(|m| m.cost).sum();
    let whole = ise_of(&w, &g, &r);
    assert!((total - whole).abs() <= 1e-12 * whole, "{total} vs {whole}");
}

#[test]
fn cowa_weights_are_ise_optimal_and_beat_min_ise_after_its_merge() {
    let (w, g) = test_mix();
    let n = w.len();
    let cowa = reduce_by(Method::Cowa, &w, &g, &ReduceOptions::new(n - 1)).unwrap();
    let min_ise = reduce_by(Method::MinIse, &w, &g, &ReduceOptions::new(n - 1)).unwrap();
    // Same first merge, then re-weighting can only lower the ISE.
    assert_eq!(cowa.merges[0], min_ise.merges[0]);
    let (ic, im) = (ise_of(&w, &g, &cowa), ise_of(&w, &g, &min_ise));
    assert!(ic < im, "{ic} vs {im}");
    // Optimality of COWA's weights at the target 2: no mass moved between two
    // components (keeping the total and the signs) lowers the ISE.
    let r = reduce_by(Method::Cowa, &w, &g, &ReduceOptions::new(2)).unwrap();
    let base = ise_of(&w, &g, &r);
    assert!(r.weights.iter().all(|&v| v >= 0.0));
    for p in 0..r.weights.len() {
        for q in 0..r.weights.len() {
            if p == q {
                continue;
            }
            let eps = 1e-4 * r.weights[p];
            let mut moved = r.clone();
            moved.weights[p] -= eps;
            moved.weights[q] += eps;
            assert!(ise_of(&w, &g, &moved) >= base, "moving {eps} from {p} to {q}");
        }
    }
}

/// `KL(a || b)` of two 1-D Gaussians.
fn kl1(a: &Gaussian, b: &Gaussian) -> f64 {
    let (ma, va, mb, vb) = (a.mean()[0], a.covariance()[0], b.mean()[0], b.covariance()[0]);
    0.5 * (va / vb + (ma - mb).powi(2) / vb - 1.0 + (vb / va).ln())
}

/// GMRC's objective `sum_i w_i KL(f_i || g_c(i))` of a partition-merging reduction.
fn kmeans_objective(w: &[f64], g: &[Gaussian], r: &Reduction) -> f64 {
    let mut owner: Vec<usize> = (0..w.len()).collect();
    for m in &r.merges {
        owner.iter_mut().filter(|o| **o == m.j).for_each(|o| *o = m.i);
    }
    let centre = |i: usize| &r.components[r.labels.iter().position(|&l| l == owner[i]).unwrap()];
    (0..w.len()).map(|i| w[i] * kl1(&g[i], centre(i))).sum()
}

/// A 1-D mixture of `n` components drawn from `seed` (the Crouse et al. set-up).
fn random_1d(seed: u64, n: usize) -> (Vec<f64>, Vec<Gaussian>) {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let spec: Vec<(f64, f64, f64)> = (0..n)
        .map(|_| (rng.random_range(0.05..1.0), rng.random_range(0.0..3.0), rng.random_range(0.005..0.2)))
        .collect();
    comps1(&spec)
}

#[test]
fn gmrc_ends_at_a_kmeans_fixed_point_and_improves_on_runnalls() {
    let opts = ReduceOptions::new(4);
    let mut improved = 0;
    for seed in 0..40 {
        let (w, g) = random_1d(seed, 10);
        let gmrc = reduce_by(Method::Gmrc, &w, &g, &opts).unwrap();
        let runnalls = reduce(&w, &g, &opts).unwrap();
        let (og, or) = (kmeans_objective(&w, &g, &gmrc), kmeans_objective(&w, &g, &runnalls));
        // Each k-means step lowers the objective from Runnalls' partition (equal
        // partitions differ by the rounding of the merge order).
        assert!(og <= or * (1.0 + 1e-12), "seed {seed}: {og} vs {or}");
        improved += usize::from(og < or * (1.0 - 1e-9));
        // Fixed point: every member is at least as near its own cluster as any other,
        // and its recorded cost is that divergence.
        for m in &gmrc.merges {
            let own = gmrc.labels.iter().position(|&l| l == m.i).unwrap();
            let d_own = kl1(&g[m.j], &gmrc.components[own]);
            assert!((m.cost - d_own).abs() <= 1e-12 * d_own.max(1.0));
            for c in &gmrc.components {
                assert!(kl1(&g[m.j], c) >= d_own - 1e-12 * d_own.max(1.0));
            }
        }
    }
    assert!(improved > 0, "k-means never moved a component");
}

/// Every partition of `0..n` into at most `k` blocks (restricted growth strings).
fn partitions(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = vec![];
    let mut a = vec![0usize; n];
    fn rec(e: usize, blocks: usize, k: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if e == a.len() {
            out.push(a.clone());
            return;
        }
        for b in 0..=blocks.min(k - 1) {
            a[e] = b;
            rec(e + 1, blocks.max(b + 1), k, a, out);
        }
    }
    rec(0, 0, k, &mut a, &mut out);
    out
}

#[test]
fn brute_force_is_the_least_ise_over_every_partition() {
    let (w, g) = test_mix();
    let k = 2;
    let mut least = f64::INFINITY;
    for p in partitions(w.len(), k) {
        let blocks = p.iter().max().unwrap() + 1;
        let (mut wr, mut gr) = (vec![], vec![]);
        for b in 0..blocks {
            let idx: Vec<usize> = (0..w.len()).filter(|&i| p[i] == b).collect();
            let (t, m) = merge_set(
                &idx.iter().map(|&i| w[i]).collect::<Vec<_>>(),
                &idx.iter().map(|&i| g[i].clone()).collect::<Vec<_>>(),
            )
            .unwrap();
            wr.push(t);
            gr.push(m);
        }
        let r = Reduction { weights: wr, components: gr, labels: vec![], merges: vec![] };
        least = least.min(ise_of(&w, &g, &r));
    }
    let bf = reduce_by(Method::BruteForce, &w, &g, &ReduceOptions::new(k)).unwrap();
    let got = ise_of(&w, &g, &bf);
    assert!((got - least).abs() <= 1e-12 * least, "{got} vs {least}");
    assert!((bf.merges[0].cost - got).abs() <= 1e-12 * got);
}

#[test]
fn brute_force_refuses_too_many_components() {
    let spec: Vec<(f64, f64, f64)> = (0..13).map(|k| (1.0, k as f64, 1.0)).collect();
    let (w, g) = comps1(&spec);
    let e = reduce_by(Method::BruteForce, &w, &g, &ReduceOptions::new(3)).unwrap_err();
    assert_eq!(e, GmmError::TooManyComponents { method: "brute-force", found: 13, max: 12 });
    assert_eq!(e.to_string(), "the brute-force reduction takes at most 12 components, not 13");
    // Nothing to reduce is no enumeration: the components come back as they are.
    let r = reduce_by(Method::BruteForce, &w, &g, &ReduceOptions::new(13)).unwrap();
    assert_eq!((r.components, r.merges.len()), (g, 0));
}

#[test]
fn thresholds_are_refused_where_a_method_has_no_merge_cost() {
    let (w, g) = test_mix();
    for m in [Method::Gmrc, Method::BruteForce, Method::GmPhd] {
        let e = reduce_by(m, &w, &g, &ReduceOptions::new(2).with_threshold(0.1)).unwrap_err();
        assert!(e.to_string().contains("takes no merge-cost threshold"), "{e}");
    }
}

#[test]
fn gm_phd_prunes_merges_in_the_candidates_metric_and_caps_keeping_the_intensity() {
    // An intensity of total 2.1: component 2 is pruned; 0 is the heaviest; 1 is within
    // U = 4 of it in 1's own metric (variance 4: (3 - 0)^2 / 4 = 2.25) though not in
    // 0's (9 / 1); 3 is far in every metric, 4 is near 3.
    let (w, g) = comps1(&[(1.0, 0.0, 1.0), (0.5, 3.0, 4.0), (1e-6, 0.1, 1.0), (0.3, 20.0, 1.0), (0.3, 21.0, 1.0)]);
    let opts = GmPhdOptions::new(5);
    let r = gm_phd_reduce(&w, &g, &opts).unwrap();
    assert_eq!(r.labels, vec![0, 3]);
    assert_eq!(r.weights, vec![1.5, 0.6]);
    let (_, m01) = merge_set(&w[..2], &g[..2]).unwrap();
    assert_eq!(r.components[0], m01);
    assert_eq!(r.merges[0].i, 0);
    assert_eq!(r.merges[0].j, 1);
    assert_eq!(r.merges[0].cost, 2.25);
    // The cap keeps the heaviest.
    let r = gm_phd_reduce(&w, &g, &GmPhdOptions { max_components: 1, ..opts }).unwrap();
    assert_eq!(r.weights, vec![1.5]);
    // Bad thresholds name the field.
    let e = gm_phd_reduce(&w, &g, &GmPhdOptions { truncation: f64::NAN, ..opts }).unwrap_err();
    assert_eq!(e.to_string(), "invalid argument: truncation must be a finite number >= 0, not NaN");
    let e = gm_phd_reduce(&w, &g, &GmPhdOptions { merge_threshold: -1.0, ..opts }).unwrap_err();
    assert_eq!(e.to_string(), "invalid argument: merge_threshold must be a finite number >= 0, not -1");
    let e = gm_phd_reduce(&w, &g, &GmPhdOptions { max_components: 0, ..opts }).unwrap_err();
    assert_eq!(e.to_string(), "invalid argument: max_components must be at least 1");
    // Everything pruned: an empty intensity.
    let r = gm_phd_reduce(&w, &g, &GmPhdOptions { truncation: 10.0, ..opts }).unwrap();
    assert!(r.weights.is_empty());
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = a.iter().chain(b).fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

const MERGING: [Method; 7] = [
    Method::Runnalls,
    Method::West,
    Method::Salmond,
    Method::Williams,
    Method::MinIse,
    Method::Gmrc,
    Method::BruteForce,
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    #[test]
    fn merging_methods_preserve_moments_and_the_count((w, c) in components(2..9, 3), target in 1usize..5) {
        let before = moments(&w, &c);
        for m in MERGING {
            prop_assert!(m.merges_partition());
            let r = reduce_by(m, &w, &c, &ReduceOptions::new(target)).unwrap();
            prop_assert!(r.components.len() <= target.min(c.len()), "{m}: {}", r.components.len());
            prop_assert!(!r.components.is_empty());
            let after = moments(&r.weights, &r.components);
            prop_assert!((before.0 - after.0).abs() < 1e-12 * before.0, "{m}");
            prop_assert!(close(&before.1, &after.1, 1e-11), "{m}: mean");
            prop_assert!(close(&before.2, &after.2, 1e-11), "{m}: covariance");
            // Same input, same bits.
            prop_assert_eq!(&r, &reduce_by(m, &w, &c, &ReduceOptions::new(target)).unwrap());
        }
        // COWA keeps the total weight (not the other moments) and the count.
        let r = reduce_by(Method::Cowa, &w, &c, &ReduceOptions::new(target)).unwrap();
        prop_assert!(r.components.len() <= target.min(c.len()));
        let total: f64 = r.weights.iter().sum();
        prop_assert!((before.0 - total).abs() < 1e-12 * before.0);
    }

    #[test]
    fn brute_force_bounds_every_partition_merging_method((w, c) in components(2..8, 2), target in 1usize..5) {
        let bf = reduce_by(Method::BruteForce, &w, &c, &ReduceOptions::new(target)).unwrap();
        let best = ise_of(&w, &c, &bf);
        // Rounding only: the same partition merged in another order.
        let tol = 1e-12 * normalised(&w, &c).1.powi(2) * 10.0;
        for m in MERGING {
            let r = reduce_by(m, &w, &c, &ReduceOptions::new(target)).unwrap();
            let other = ise_of(&w, &c, &r);
            prop_assert!(best <= other + tol, "{m}: {other} < brute force {best}");
        }
    }

    #[test]
    fn gm_phd_keeps_each_clusters_moments_and_the_unpruned_mass((w, c) in components(2..12, 2), u in 0.0f64..10.0) {
        let opts = GmPhdOptions { truncation: 0.1, merge_threshold: u, max_components: 100 };
        let r = gm_phd_reduce(&w, &c, &opts).unwrap();
        let kept: f64 = w.iter().filter(|&&x| x > 0.1).sum();
        let total: f64 = r.weights.iter().sum();
        prop_assert!((kept - total).abs() <= 1e-12 * kept.max(1.0));
        let kept_idx: Vec<usize> = (0..w.len()).filter(|&i| w[i] > 0.1).collect();
        if !kept_idx.is_empty() {
            let before = moments(&kept_idx.iter().map(|&i| w[i]).collect::<Vec<_>>(), &kept_idx.iter().map(|&i| c[i].clone()).collect::<Vec<_>>());
            let after = moments(&r.weights, &r.components);
            prop_assert!(close(&before.1, &after.1, 1e-11));
            prop_assert!(close(&before.2, &after.2, 1e-11));
        }
    }
}

#[test]
fn singular_covariances_give_finite_costs_and_keep_the_moments() {
    // Propagated point masses: 2-D components confined to the line y = x (rank 1),
    // and an exact point mass, as a prediction's first steps hold.
    let line = |m: f64, v: f64| Gaussian::new(vec![m, m], vec![v, v, v, v]).unwrap();
    let g = vec![
        line(0.0, 0.1),
        line(0.2, 0.05),
        line(1.0, 0.2),
        Gaussian::point_mass(vec![1.1, 1.1]).unwrap(),
        line(3.0, 0.1),
    ];
    let w = vec![0.2, 0.2, 0.3, 0.1, 0.2];
    let before = moments(&w, &g);
    for m in Method::ALL {
        let r = reduce_by(m, &w, &g, &ReduceOptions::new(2)).unwrap_or_else(|e| panic!("{m}: {e}"));
        assert!(r.merges.iter().all(|x| x.cost.is_finite()), "{m}: {:?}", r.merges);
        assert!(r.weights.iter().all(|x| x.is_finite() && *x >= 0.0), "{m}");
        if m.merges_partition() {
            let after = moments(&r.weights, &r.components);
            assert!(close(&before.1, &after.1, 1e-12) && close(&before.2, &after.2, 1e-12), "{m}");
        }
    }
}

#[test]
fn a_threshold_below_the_cheapest_cost_stops_the_greedy_methods() {
    let (w, g) = test_mix();
    for m in [Method::Runnalls, Method::West, Method::Salmond, Method::Williams, Method::MinIse, Method::Cowa] {
        let full = reduce_by(m, &w, &g, &ReduceOptions::new(2)).unwrap();
        let first = full.merges[0].cost;
        // Just below the first merge's cost: nothing merges; at it: at least that merge.
        let none = reduce_by(m, &w, &g, &ReduceOptions::new(2).with_threshold(first * (1.0 - 1e-9))).unwrap();
        assert!(none.merges.is_empty(), "{m}");
        assert_eq!(none.weights, w, "{m}");
        let some = reduce_by(m, &w, &g, &ReduceOptions::new(2).with_threshold(first)).unwrap();
        assert_eq!(some.merges[0], full.merges[0], "{m}");
    }
}
