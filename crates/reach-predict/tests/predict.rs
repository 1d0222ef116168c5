//! The analytic prediction against independent references: a scalar two-step case
//! written out by hand, and the closed-form moment recursion (exact even with reduction).

use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::{LinearSystem, TimeGrid};
use reach_predict::{HumanModel, PredictError, PredictParams, Predictor, ValidPredictParams};

/// A joint model over [t, u] with two components.
fn scalar_model() -> Mixture {
    let a = Gaussian::new(vec![0.2, 1.0], vec![0.5, 0.1, 0.1, 0.3]).unwrap();
    let b = Gaussian::new(vec![1.5, -0.5], vec![0.8, -0.2, -0.2, 0.4]).unwrap();
    Mixture::new(vec![0.6, 0.4], vec![a, b]).unwrap()
}

fn config(steps: usize, cap: usize) -> ValidPredictParams {
    PredictParams {
        grid: TimeGrid::new(0.1, 0.5, steps).unwrap(),
        max_components: cap,
        danger_zone: None,
        reduction: Default::default(),
    }
    .check()
    .unwrap()
}

/// The scalar conditional of component (pi, mt, vt, mu, vu, c) at t, by the textbook
/// formulas: weight ∝ pi N(t; mt, vt), mean mu + c / vt (t - mt), var vu - c^2 / vt.
fn scalar_conditional(model: &Mixture, t: f64) -> Vec<(f64, f64, f64)> {
    let raw: Vec<(f64, f64, f64)> = model
        .weights()
        .iter()
        .zip(model.components())
        .map(|(pi, g)| {
            let (mt, mu) = (g.mean()[0], g.mean()[1]);
            let (vt, c, vu) = (g.cov_entry(0, 0), g.cov_entry(0, 1), g.cov_entry(1, 1));
            let dens = (-(t - mt) * (t - mt) / (2.0 * vt)).exp() / (2.0 * std::f64::consts::PI * vt).sqrt();
            (pi * dens, mu + c / vt * (t - mt), vu - c * c / vt)
        })
        .collect();
    let total: f64 = raw.iter().map(|r| r.0).sum();
    raw.into_iter().map(|(w, m, v)| (w / total, m, v)).collect()
}

#[test]
fn two_unreduced_steps_equal_the_hand_written_convolution() {
    let (a, b) = (0.9, 0.3);
    let model = scalar_model();
    let x0 = Mixture::single(Gaussian::new(vec![2.0], vec![0.25]).unwrap());
    let sys = LinearSystem::new(1, 1, vec![a], vec![b]).unwrap();
    let human = HumanModel::new(&model, 0, 1).unwrap();
    let steps = Predictor::new(&sys, &human, &config(2, 100), &x0).unwrap().predict().unwrap();
    // By hand: x1 = a x0 + b u0, x2 = a x1 + b u1; components (i1, (i0)) ordered i1 * 2 + i0.
    let (u0, u1) = (scalar_conditional(&model, 0.1), scalar_conditional(&model, 0.6));
    let mut want = Vec::new();
    for &(w1, m1, v1) in &u1 {
        for &(w0, m0, v0) in &u0 {
            let mean = a * (a * 2.0 + b * m0) + b * m1;
            let var = a * a * (a * a * 0.25 + b * b * v0) + b * b * v1;
            want.push((w1 * w0, mean, var));
        }
    }
    let got = &steps[2].mixture;
    assert_eq!(got.len(), 4);
    for (k, (w, m, v)) in want.into_iter().enumerate() {
        let g = &got.components()[k];
        assert!((got.weights()[k] - w).abs() < 1e-14, "weight {k}");
        assert!((g.mean()[0] - m).abs() < 1e-13, "mean {k}");
        assert!((g.covariance()[0] - v).abs() < 1e-13, "var {k}");
    }
    assert!((steps[2].t - 1.1).abs() < 1e-15);
}

/// Products of negligible weight (an input component the model gives `e^-240` of the
/// other's weight at the step's time) are left out when a reduction follows, and only
/// then; what is left is the rest of the products to the bit, and what Runnalls'
/// reduction of every product makes of them.
#[test]
fn products_of_negligible_weight_are_left_out_when_a_reduction_follows() {
    let a = Gaussian::new(vec![0.2, 1.0], vec![0.5, 0.1, 0.1, 0.3]).unwrap();
    let far = Gaussian::new(vec![5.0, -0.5], vec![0.05, 0.0, 0.0, 0.4]).unwrap();
    let model = Mixture::new(vec![0.6, 0.4], vec![a, far]).unwrap();
    let x0 = Mixture::new(
        vec![0.3, 0.7],
        vec![Gaussian::new(vec![2.0], vec![0.25]).unwrap(), Gaussian::new(vec![-1.0], vec![0.5]).unwrap()],
    )
    .unwrap();
    let sys = LinearSystem::new(1, 1, vec![0.9], vec![0.3]).unwrap();
    let human = HumanModel::new(&model, 0, 1).unwrap();
    let step1 = |cap: usize| Predictor::new(&sys, &human, &config(1, cap), &x0).unwrap().predict().unwrap()[1].clone();
    // Without a reduction every product stays, the far component's two among them.
    let all = step1(100).mixture;
    assert_eq!(all.len(), 4);
    let heaviest = all.weights().iter().fold(0.0f64, |m, &w| m.max(w));
    let negligible: Vec<bool> = all.weights().iter().map(|&w| w + heaviest == heaviest).collect();
    assert_eq!(negligible, [false, false, true, true], "{:?}", all.weights());
    assert!(all.weights()[2] > 0.0);
    // With one (4 products, cap 3) they go, and no reduction is left to make.
    let kept = step1(3).mixture;
    assert_eq!(kept.len(), 2);
    assert_eq!(kept.weights(), &all.weights()[..2]);
    assert_eq!(kept.components(), &all.components()[..2]);
    // Runnalls' reduction of all four to two absorbs the two negligible ones.
    let reduced = all.reduce(2).unwrap();
    assert_eq!(reduced.weights(), kept.weights());
    let nise = gmm_core::normalised_ise(&reduced, &kept).unwrap();
    assert!(nise < 1e-15, "NISE {nise}");
    // Another method sees every product: West's reduction of the four to three.
    let west = PredictParams { reduction: gmm_core::Method::West, ..config(1, 3).params().clone() }.check().unwrap();
    let by_west = Predictor::new(&sys, &human, &west, &x0).unwrap().predict().unwrap()[1].mixture.clone();
    assert_eq!(by_west.len(), 3);
}

/// A 3-state, 2-input system with a 3-D [t, u1, u2] model, for the moment recursion.
fn system_3d() -> (LinearSystem, Mixture) {
    let a = vec![1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, -0.2, 0.7];
    let b = vec![0.0, 0.0, 0.05, 0.0, 0.0, 0.1];
    let c1 = Gaussian::new(vec![0.5, 0.1, -0.2], vec![0.3, 0.02, 0.01, 0.02, 0.04, 0.005, 0.01, 0.005, 0.09]).unwrap();
    let c2 = Gaussian::new(vec![2.0, -0.3, 0.4], vec![0.5, -0.03, 0.02, -0.03, 0.05, 0.0, 0.02, 0.0, 0.08]).unwrap();
    let c3 = Gaussian::new(vec![3.5, 0.2, 0.0], vec![0.4, 0.0, -0.04, 0.0, 0.02, 0.001, -0.04, 0.001, 0.1]).unwrap();
    let model = Mixture::new(vec![0.3, 0.4, 0.3], vec![c1, c2, c3]).unwrap();
    (LinearSystem::new(3, 2, a, b).unwrap(), model)
}

fn moment_recursion_holds(x0: Mixture, cap: usize) {
    let (sys, model) = system_3d();
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let grid = TimeGrid::new(0.0, 0.04, 60).unwrap();
    let cfg =
        PredictParams { grid, max_components: cap, danger_zone: None, reduction: Default::default() }.check().unwrap();
    let gmr = gmr::Conditioner::new(&model, &[0]).unwrap();
    let steps = Predictor::new(&sys, &human, &cfg, &x0).unwrap().predict().unwrap();
    let (mut mean, mut cov) = (x0.mean(), x0.covariance());
    for (k, step) in steps.iter().enumerate() {
        assert!(step.mixture.len() <= cap.max(x0.len()));
        let (m, c) = (step.mixture.mean(), step.mixture.covariance());
        for (x, y) in m.iter().zip(&mean).chain(c.iter().zip(&cov)) {
            assert!((x - y).abs() < 1e-10 * y.abs().max(1.0), "step {k}: {x} vs {y}");
        }
        // Closed form: mean' = A mean + B E[u], cov' = A cov A^T + B Cov[u] B^T.
        let cond = gmr.condition_flat(&[grid.time(k)]).unwrap();
        let (um, uc) = gmr.moments(&cond);
        let (n, mm) = (3, 2);
        let mut nm = vec![0.0; n];
        let mut nc = vec![0.0; n * n];
        for r in 0..n {
            nm[r] = (0..n).map(|q| sys.a()[r * n + q] * mean[q]).sum::<f64>()
                + (0..mm).map(|q| sys.b()[r * mm + q] * um[q]).sum::<f64>();
            for s in 0..n {
                let mut acc = 0.0;
                for p in 0..n {
                    for q in 0..n {
                        acc += sys.a()[r * n + p] * cov[p * n + q] * sys.a()[s * n + q];
                    }
                }
                for p in 0..mm {
                    for q in 0..mm {
                        acc += sys.b()[r * mm + p] * uc[p * mm + q] * sys.b()[s * mm + q];
                    }
                }
                nc[r * n + s] = acc;
            }
        }
        mean = nm;
        cov = nc;
    }
}

#[test]
fn moments_follow_the_closed_form_recursion_with_reduction() {
    let a = Gaussian::new(vec![0.0, 1.0, 0.0], vec![0.2, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.05]).unwrap();
    let b = Gaussian::new(vec![1.0, 0.0, 0.3], vec![0.1, 0.02, 0.0, 0.02, 0.2, 0.0, 0.0, 0.0, 0.05]).unwrap();
    moment_recursion_holds(Mixture::new(vec![0.5, 0.5], vec![a, b]).unwrap(), 4);
}

#[test]
fn a_point_mass_start_works_and_keeps_exact_moments() {
    moment_recursion_holds(Mixture::single(Gaussian::point_mass(vec![1.0, -1.0, 0.5]).unwrap()), 5);
}

#[test]
fn the_same_input_gives_the_same_bits() {
    let (sys, model) = system_3d();
    let x0 = Mixture::single(Gaussian::point_mass(vec![0.0; 3]).unwrap());
    let run = || {
        let human = HumanModel::new(&model, 0, 2).unwrap();
        Predictor::new(&sys, &human, &config(30, 6), &x0).unwrap().predict().unwrap()
    };
    assert_eq!(run(), run());
}

/// A second run of the same predictor starts again from the initial state: it used to
/// continue from where the first stopped while reporting k = 0.
#[test]
fn every_run_starts_from_the_initial_state() {
    let (sys, model) = system_3d();
    let x0 = Mixture::single(Gaussian::point_mass(vec![0.5; 3]).unwrap());
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let mut p = Predictor::new(&sys, &human, &config(12, 6), &x0).unwrap();
    let first = p.predict().unwrap();
    let mut seen = Vec::new();
    p.run(|v| {
        seen.push((v.k, v.weights.to_vec(), v.means.to_vec()));
        Ok(())
    })
    .unwrap();
    assert_eq!(first.len(), seen.len());
    for (step, (k, w, m)) in first.iter().zip(&seen) {
        assert_eq!(step.k, *k);
        assert_eq!(step.mixture.weights(), &w[..]);
        assert_eq!(step.mixture.flat_means(), *m);
    }
    assert_eq!(p.predict().unwrap(), first);
}

#[test]
fn mismatched_shapes_are_errors() {
    let (sys, model) = system_3d();
    let x0 = Mixture::single(Gaussian::point_mass(vec![0.0; 2]).unwrap());
    let human = HumanModel::new(&model, 0, 2).unwrap();
    let e = Predictor::new(&sys, &human, &config(3, 4), &x0).unwrap_err();
    assert_eq!(e, PredictError::Shape("the initial state has 2 dimensions, the system 3".into()));
    let e = HumanModel::new(&model, 0, 3).unwrap_err();
    assert!(matches!(&e, PredictError::Shape(s) if s.contains("3 inputs (+1 for time expected)")), "{e}");
    let grid = TimeGrid::new(0.0, 0.5, 3).unwrap();
    let e = PredictParams { grid, max_components: 0, danger_zone: None, reduction: Default::default() }
        .check()
        .unwrap_err();
    assert_eq!(e, PredictError::Config("max_components must be at least 1".into()));
    let bad_grid = PredictParams {
        grid: TimeGrid { dt: -1.0, ..grid },
        max_components: 4,
        danger_zone: None,
        reduction: Default::default(),
    };
    assert!(matches!(bad_grid.check(), Err(PredictError::Dynamics(_))));
    let zone = gmm_core::BoxRegion::new(vec![0, 5], vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let far = PredictParams { grid, max_components: 4, danger_zone: Some(zone), reduction: Default::default() }
        .check()
        .unwrap();
    let x0 = Mixture::single(Gaussian::point_mass(vec![0.0; 3]).unwrap());
    let e = Predictor::new(&sys, &human, &far, &x0).unwrap_err();
    assert!(matches!(&e, PredictError::Config(s) if s.starts_with("danger zone")), "{e}");
}
