//! Property tests of merging and reduction: the identities Runnalls' method rests on.
//! (The cached reducer against the brute-force one: `src/reduce/reference.rs`.)

use gmm_core::{Gaussian, Mixture, ReduceOptions, merge_pair, reduce, runnalls_cost};
use proptest::prelude::*;

mod common;
use common::{components, moments, spd};

fn assert_close(a: &[f64], b: &[f64], tol: f64) {
    let scale = a.iter().chain(b).fold(1.0f64, |m, v| m.max(v.abs()));
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol * scale, "{x} vs {y}");
    }
}

fn log_det(g: &Gaussian) -> f64 {
    g.log_det().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn merge_pair_preserves_moments((w, c) in components(2..3, 3)) {
        let before = moments(&w, &c);
        let (wm, gm) = merge_pair(w[0], &c[0], w[1], &c[1]).unwrap();
        let after = moments(&[wm], &[gm]);
        prop_assert!((before.0 - after.0).abs() < 1e-12);
        assert_close(&before.1, &after.1, 1e-12);
        assert_close(&before.2, &after.2, 1e-12);
    }

    #[test]
    fn reduction_preserves_moments_and_count((w, c) in components(2..14, 4), target in 1usize..6) {
        let before = moments(&w, &c);
        let r = reduce(&w, &c, &ReduceOptions::new(target)).unwrap();
        prop_assert_eq!(r.components.len(), target.min(c.len()));
        let after = moments(&r.weights, &r.components);
        prop_assert!((before.0 - after.0).abs() < 1e-12 * before.0);
        assert_close(&before.1, &after.1, 1e-11);
        assert_close(&before.2, &after.2, 1e-11);
    }

    #[test]
    fn cost_is_symmetric_nonnegative_and_zero_for_twins((w, c) in components(2..3, 3)) {
        let bij = runnalls_cost(w[0], &c[0], w[1], &c[1]).unwrap();
        let bji = runnalls_cost(w[1], &c[1], w[0], &c[0]).unwrap();
        prop_assert!(bij >= -1e-12, "B = {bij}");
        prop_assert!((bij - bji).abs() <= 1e-12 * bij.abs().max(1.0));
        let twin = runnalls_cost(w[0], &c[0], w[1], &c[0]).unwrap();
        prop_assert!(twin.abs() < 1e-12);
    }

    #[test]
    fn the_reducers_cost_is_runnalls_textbook_cost(
        d in 1usize..11,
        seed in prop::collection::vec(-1.5f64..1.5, 2 * 100 + 20),
        wi in 1e-6f64..2.0,
        wj in 1e-6f64..2.0,
    ) {
        // The reducer evaluates `B` from weighted covariances with fused multiply-adds
        // (8 lanes up to 8 dimensions, one pair at a time above): its cost of a lone pair
        // must be the textbook one, up to rounding and the `1e-12` regularisation.
        let gauss = |o: usize| {
            let mean = seed[o..o + d].iter().map(|v| 2.0 * v).collect();
            Gaussian::new(mean, spd(&seed[o + 10..o + 10 + d * d], d, 0.05)).unwrap()
        };
        let (gi, gj) = (gauss(0), gauss(110));
        let want = runnalls_cost(wi, &gi, wj, &gj).unwrap();
        let got = reduce(&[wi, wj], &[gi, gj], &ReduceOptions::new(1)).unwrap().merges[0].cost;
        let scale = (wi + wj) * (1.0 + want.abs() / (wi + wj));
        prop_assert!((got - want).abs() <= 1e-10 * scale, "d = {d}: {got} vs {want}");
    }

    #[test]
    fn cost_is_affine_invariant_and_linear_in_weight(
        (w, c) in components(2..3, 3),
        a in prop::collection::vec(-2.0f64..2.0, 9),
        b in prop::collection::vec(-5.0f64..5.0, 3),
        scale in 0.01f64..100.0,
    ) {
        // Keep A safely invertible: add a multiple of the identity.
        let mut a = a;
        for i in 0..3 { a[i * 3 + i] += 4.0; }
        let base = runnalls_cost(w[0], &c[0], w[1], &c[1]).unwrap();
        let (ai, aj) = (c[0].affine(&a, &b).unwrap(), c[1].affine(&a, &b).unwrap());
        let moved = runnalls_cost(w[0], &ai, w[1], &aj).unwrap();
        prop_assert!((base - moved).abs() <= 1e-9 * base.abs().max(1.0), "{base} vs {moved}");
        let scaled = runnalls_cost(scale * w[0], &c[0], scale * w[1], &c[1]).unwrap();
        prop_assert!((scaled - scale * base).abs() <= 1e-10 * (scale * base).abs().max(1.0));
    }

    #[test]
    fn costs_telescope_along_a_greedy_reduction((w, c) in components(3..12, 3), target in 1usize..4) {
        let r = reduce(&w, &c, &ReduceOptions::new(target)).unwrap();
        let sum: f64 = r.merges.iter().map(|m| m.cost).sum();
        let after: f64 = r.weights.iter().zip(&r.components).map(|(w, g)| w * log_det(g)).sum();
        let before: f64 = w.iter().zip(&c).map(|(w, g)| w * log_det(g)).sum();
        let want = 0.5 * (after - before);
        prop_assert!((sum - want).abs() <= 1e-8 * want.abs().max(1.0), "{sum} vs {want}");
    }

    #[test]
    fn each_merge_is_the_cheapest_pair((w, c) in components(3..10, 2)) {
        // Replay the merges and check each against an exhaustive search with the
        // exact public cost (no projection: these components are all definite).
        let r = reduce(&w, &c, &ReduceOptions::new(1)).unwrap();
        let mut alive: Vec<Option<(f64, Gaussian)>> = w.iter().copied().zip(c.iter().cloned()).map(Some).collect();
        for m in &r.merges {
            let mut best = f64::INFINITY;
            for i in 0..alive.len() {
                for j in i + 1..alive.len() {
                    if let (Some((wi, gi)), Some((wj, gj))) = (&alive[i], &alive[j]) {
                        best = best.min(runnalls_cost(*wi, gi, *wj, gj).unwrap());
                    }
                }
            }
            prop_assert!(m.cost <= best + 1e-9 * best.abs().max(1.0), "merged at {} but {} was available", m.cost, best);
            let (wi, gi) = alive[m.i].take().unwrap();
            let (wj, gj) = alive[m.j].take().unwrap();
            alive[m.i] = Some(merge_pair(wi, &gi, wj, &gj).unwrap());
        }
    }

    #[test]
    fn threshold_stops_early((w, c) in components(4..10, 2), t in 0.0f64..0.5) {
        let r = reduce(&w, &c, &ReduceOptions::new(1).with_threshold(t)).unwrap();
        prop_assert!(r.merges.iter().all(|m| m.cost <= t));
        if r.components.len() > 1 {
            // The merge that was refused would have cost more than the threshold.
            let next = reduce(&r.weights, &r.components, &ReduceOptions::new(r.components.len() - 1)).unwrap();
            prop_assert!(next.merges[0].cost > t - 1e-9 * t.max(1.0));
        }
    }

    #[test]
    fn json_and_postcard_round_trip_exactly((w, c) in components(1..6, 3)) {
        let m = Mixture::normalised(w, c).unwrap();
        let json = m.to_json_string();
        prop_assert_eq!(&Mixture::from_json_str(&json).unwrap(), &m);
        prop_assert_eq!(&Mixture::from_postcard(&m.to_postcard()).unwrap(), &m);
    }
}

#[test]
fn point_mass_start_reduces_without_nan() {
    // A state known exactly, pushed through a chain of integrators with a 1-D input of
    // several components: covariances have rank 1, 2, 3 and the cost must stay finite.
    let d = 3;
    let a = [1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, 0.0, 1.0];
    let x0 = Mixture::single(Gaussian::point_mass(vec![0.0; d]).unwrap());
    let inputs: Vec<Gaussian> = [-1.0, 0.0, 1.5]
        .iter()
        .zip([0.2, 0.5, 0.1])
        .map(|(m, v)| Gaussian::new(vec![0.0, 0.0, *m], vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, v]).unwrap())
        .collect();
    let u = Mixture::new(vec![0.3, 0.5, 0.2], inputs).unwrap();
    let mut x = x0;
    for step in 0..4 {
        x = x.affine(&a, &[0.0; 3]).unwrap().convolve(&u).unwrap();
        let before = (x.mean(), x.covariance());
        let r = x.reduce_with(&ReduceOptions::new(4)).unwrap();
        assert!(r.merges.iter().all(|m| m.cost.is_finite() && m.cost >= -1e-9), "step {step}: {:?}", r.merges);
        x = r.into_mixture();
        assert_close(&before.0, &x.mean(), 1e-12);
        assert_close(&before.1, &x.covariance(), 1e-12);
        assert!(x.len() <= 4);
    }
}

#[test]
fn identical_point_masses_merge_at_zero_cost() {
    let p = Gaussian::point_mass(vec![1.0, 2.0]).unwrap();
    let q = Gaussian::point_mass(vec![5.0, 2.0]).unwrap();
    let r = reduce(&[0.25, 0.25, 0.5], &[p.clone(), q, p], &ReduceOptions::new(2)).unwrap();
    assert_eq!((r.merges[0].i, r.merges[0].j), (0, 2));
    assert!(r.merges[0].cost.abs() < 1e-9);
}
