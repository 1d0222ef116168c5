//! Properties of conditioning: textbook formulas, weights, commutation with marginals.

use gmm_core::{Gaussian, Mixture};
use gmr::Conditioner;
use proptest::prelude::*;

fn spd(g: &[f64], d: usize) -> Vec<f64> {
    let mut c = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            c[i * d + j] = (0..d).map(|k| g[i * d + k] * g[j * d + k]).sum::<f64>() / d as f64;
        }
        c[i * d + i] += 0.1;
    }
    c
}

fn mixture(d: usize) -> impl Strategy<Value = Mixture> {
    (1usize..5).prop_flat_map(move |k| {
        (
            prop::collection::vec(0.1f64..1.0, k),
            prop::collection::vec(prop::collection::vec(-2.0f64..2.0, d), k),
            prop::collection::vec(prop::collection::vec(-1.0f64..1.0, d * d), k),
        )
            .prop_map(move |(w, m, g)| {
                let comps = m.into_iter().zip(g).map(|(m, g)| Gaussian::new(m, spd(&g, d)).unwrap()).collect();
                Mixture::normalised(w, comps).unwrap()
            })
    })
}

proptest! {
    #[test]
    fn weights_sum_to_one_anywhere(m in mixture(3), t in -1e4f64..1e4) {
        let c = Conditioner::new(&m, &[0]).unwrap().condition_flat(&[t]).unwrap();
        let s: f64 = c.weights.iter().sum();
        prop_assert!((s - 1.0).abs() < 1e-12);
        prop_assert!(c.weights.iter().chain(&c.means).all(|v| v.is_finite()));
    }

    #[test]
    fn single_gaussian_matches_the_textbook_formula(m in mixture(3), x in prop::collection::vec(-3.0f64..3.0, 2)) {
        // Condition component 0 alone on dims [2, 0]; compare with S_yx S_xx^-1 written out for 2x2.
        let g = &m.components()[0];
        let single = Mixture::single(g.clone());
        let c = Conditioner::new(&single, &[2, 0]).unwrap().condition(&x).unwrap();
        let s = |i, j| g.cov_entry(i, j);
        let (a, b, d) = (s(2, 2), s(2, 0), s(0, 0));
        let det = a * d - b * b;
        let inv = [d / det, -b / det, -b / det, a / det];
        let syx = [s(1, 2), s(1, 0)];
        let k = [syx[0] * inv[0] + syx[1] * inv[2], syx[0] * inv[1] + syx[1] * inv[3]];
        let dx = [x[0] - g.mean()[2], x[1] - g.mean()[0]];
        let mean = g.mean()[1] + k[0] * dx[0] + k[1] * dx[1];
        let var = s(1, 1) - (k[0] * syx[0] + k[1] * syx[1]);
        let got = &c.components()[0];
        prop_assert!((got.mean()[0] - mean).abs() < 1e-10 * mean.abs().max(1.0));
        prop_assert!((got.covariance()[0] - var).abs() < 1e-10 * var.abs().max(1.0));
    }

    #[test]
    fn conditioning_commutes_with_marginalising_the_outputs(m in mixture(4), x in -2.0f64..2.0) {
        // Marginalising output dims after conditioning = conditioning the marginal.
        let full = Conditioner::new(&m, &[0]).unwrap().condition(&[x]).unwrap().marginal(&[0, 2]).unwrap();
        let marg = Conditioner::new(&m.marginal(&[0, 1, 3]).unwrap(), &[0]).unwrap().condition(&[x]).unwrap();
        for (a, b) in full.weights().iter().zip(marg.weights()) {
            prop_assert!((a - b).abs() < 1e-12);
        }
        for (ga, gb) in full.components().iter().zip(marg.components()) {
            for (u, v) in ga.mean().iter().zip(gb.mean()).chain(ga.covariance().iter().zip(gb.covariance())) {
                prop_assert!((u - v).abs() < 1e-10 * u.abs().max(1.0));
            }
        }
    }

    #[test]
    fn moments_match_the_mixture_moments(m in mixture(3), t in -3.0f64..3.0) {
        let gmr = Conditioner::new(&m, &[1]).unwrap();
        let c = gmr.condition_flat(&[t]).unwrap();
        let (mean, cov) = gmr.moments(&c);
        let mix = gmr.to_mixture(&c).unwrap();
        for (a, b) in mean.iter().zip(mix.mean()).chain(cov.iter().zip(mix.covariance())) {
            prop_assert!((a - b).abs() < 1e-12 * a.abs().max(1.0));
        }
    }

    #[test]
    fn batches_equal_single_calls(m in mixture(3), ts in prop::collection::vec(-5.0f64..5.0, 1..40)) {
        let gmr = Conditioner::new(&m, &[0]).unwrap();
        let many = gmr.condition_many(&ts).unwrap();
        for (t, c) in ts.iter().zip(&many) {
            prop_assert_eq!(c, &gmr.condition_flat(&[*t]).unwrap());
        }
    }
}

#[test]
fn errors_for_bad_dimensions_and_values() {
    let m = Mixture::single(Gaussian::new(vec![0.0, 0.0], vec![1.0, 0.5, 0.5, 1.0]).unwrap());
    assert!(matches!(Conditioner::new(&m, &[2]), Err(gmr::GmrError::DimensionOutOfRange { .. })));
    assert!(matches!(Conditioner::new(&m, &[0, 1]), Err(gmr::GmrError::NoOutput { .. })));
    assert!(matches!(Conditioner::new(&m, &[0, 0]), Err(gmr::GmrError::RepeatedDimension(0))));
    assert!(matches!(Conditioner::new(&m, &[]), Err(gmr::GmrError::NothingGiven)));
    let c = Conditioner::new(&m, &[0]).unwrap();
    let e = c.condition(&[f64::NAN]).unwrap_err();
    assert!(matches!(e, gmr::GmrError::NonFinite { index: 0, value } if value.is_nan()), "{e:?}");
    assert_eq!(e.to_string(), "entry 0 of the conditioning value is not finite: NaN");
    let e = c.condition(&[1.0, 2.0]).unwrap_err();
    assert_eq!(e, gmr::GmrError::WrongLength { expected: 1, found: 2 });
    assert_eq!(e.to_string(), "conditioning value has 2 entries, expected 1");
    // The second entry of a two-dimensional value, and its value, are named.
    let m3 = Mixture::single(Gaussian::new(vec![0.0; 3], vec![1.0, 0.2, 0.1, 0.2, 1.0, 0.3, 0.1, 0.3, 1.0]).unwrap());
    let c2 = Conditioner::new(&m3, &[2, 0]).unwrap();
    let e = c2.condition(&[0.5, f64::NEG_INFINITY]).unwrap_err();
    assert_eq!(e, gmr::GmrError::NonFinite { index: 1, value: f64::NEG_INFINITY });
    assert_eq!(e.to_string(), "entry 1 of the conditioning value is not finite: -inf");
    // A batch must be a whole number of values: the constraint, not an invented length.
    let e = c2.condition_many(&[0.5, 1.0, 2.0]).unwrap_err();
    assert_eq!(e, gmr::GmrError::BatchLength { given: 2, found: 3 });
    assert_eq!(
        e.to_string(),
        "a batch of conditioning values has 3 entries, not a multiple of the 2 conditioning dimensions"
    );
    assert_eq!(c2.condition_many(&[0.5, 1.0, 2.0, 3.0]).unwrap().len(), 2);
    let singular = Mixture::single(Gaussian::new(vec![0.0, 0.0], vec![0.0, 0.0, 0.0, 1.0]).unwrap());
    assert!(matches!(Conditioner::new(&singular, &[0]), Err(gmr::GmrError::SingularGiven { component: 0 })));
}

#[test]
fn clamping_holds_the_value_inside_the_data_range() {
    let m = Mixture::single(Gaussian::new(vec![1.0, 0.5], vec![1.0, 0.3, 0.3, 0.2]).unwrap());
    let c = Conditioner::new(&m, &[0]).unwrap().with_clamp(&[0.0, -1.0], &[4.48, 1.0]).unwrap();
    let far = c.condition(&[100.0]).unwrap();
    let edge = c.condition(&[4.48]).unwrap();
    assert_eq!(far, edge);
    let e = Conditioner::new(&m, &[0]).unwrap().with_clamp(&[1.0, 0.0], &[0.0, 1.0]).unwrap_err();
    assert_eq!(e, gmr::GmrError::InvalidClamp("dimension 0: [1, 0]".into()));
    let e = Conditioner::new(&m, &[0]).unwrap().with_clamp(&[0.0], &[1.0, 1.0]).unwrap_err();
    assert_eq!(e, gmr::GmrError::InvalidClamp("expected 2 entries per bound, got 1 and 2".into()));
}

#[test]
fn far_from_the_data_the_slowest_decaying_component_wins() {
    // Two components in t: the wider one dominates far away; naive exp would be 0/0.
    let a = Gaussian::new(vec![0.0, 1.0], vec![0.01, 0.0, 0.0, 1.0]).unwrap();
    let b = Gaussian::new(vec![1.0, -1.0], vec![0.04, 0.0, 0.0, 1.0]).unwrap();
    let m = Mixture::new(vec![0.5, 0.5], vec![a, b]).unwrap();
    let c = Conditioner::new(&m, &[0]).unwrap().condition(&[100.0]).unwrap();
    assert_eq!(c.weights()[1], 1.0);
    assert_eq!(c.weights()[0], 0.0);
}
