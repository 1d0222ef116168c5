//! Behaviour of the EM fit: determinism, bad input, reports, the scale trap.

mod common;

use gmm_em::{CovarianceType, Dataset, Em, EmError, GmmParams, Init, RegCovar, Scaling, n_parameters, select_by_bic};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn bits(f: &gmm_em::FittedGmm) -> Vec<u64> {
    let m = f.mixture();
    let mut v: Vec<u64> = m.weights().iter().map(|w| w.to_bits()).collect();
    for g in m.components() {
        v.extend(g.mean().iter().chain(g.covariance()).map(|x| x.to_bits()));
    }
    v.extend(f.report().history.iter().map(|x| x.to_bits()));
    v.push(f.report().log_likelihood.to_bits());
    v
}

#[test]
fn same_bits_for_one_and_two_threads() {
    // d = 3 takes the fixed-dimension kernel, d = 6 and a diagonal d = 20 the generic
    // one, a full d = 20 faer's matrix products; 50_000 rows are 13 chunks.
    for (d, cov) in [
        (3, CovarianceType::Full),
        (3, CovarianceType::Diagonal),
        (6, CovarianceType::Full),
        (20, CovarianceType::Diagonal),
        (20, CovarianceType::Full),
    ] {
        let truth = common::random_mixture(4, d, 11);
        let data = Dataset::from_rows(&common::sample(&truth, 50_000, 3), d).unwrap();
        let params = GmmParams::new(4).covariance_type(cov).n_init(2).max_iter(20);
        let one = in_pool(1, || params.fit(&data).unwrap());
        let two = in_pool(2, || params.fit(&data).unwrap());
        assert_eq!(bits(&one), bits(&two), "d = {d}, {cov:?}");
        assert!(one.report().n_iter > 1);
    }
}

#[test]
fn recovers_a_known_mixture_and_reports_exactly() {
    let truth = common::random_mixture(3, 3, 5);
    let data = Dataset::from_rows(&common::sample(&truth, 20_000, 1), 3).unwrap();
    let fit = GmmParams::new(3).fit(&data).unwrap();
    let r = fit.report();
    assert!(r.converged && r.warnings.is_empty());
    let truth_score = gmm_em::score(&truth, CovarianceType::Full, &data).unwrap();
    assert!(r.log_likelihood >= truth_score - 1e-3, "{} vs truth {truth_score}", r.log_likelihood);
    // The report's score is the returned parameters' score.
    assert!((fit.score(&data).unwrap() - r.log_likelihood).abs() < 1e-12);
    let n = 20_000f64;
    assert_eq!(r.n_parameters, 3 * 6 + 3 * 3 + 2);
    assert_eq!(r.bic, -2.0 * r.log_likelihood * n + r.n_parameters as f64 * n.ln());
    assert_eq!(r.aic, -2.0 * r.log_likelihood * n + 2.0 * r.n_parameters as f64);
    assert_eq!(n_parameters(3, 3, CovarianceType::Diagonal), 9 + 9 + 2);
    // History: EM never decreases the likelihood (up to rounding).
    for w in r.history.windows(2) {
        assert!(w[1] >= w[0] - 1e-12, "{:?}", r.history);
    }
}

#[test]
fn bic_picks_the_true_number_of_components() {
    let truth = common::random_mixture(3, 2, 8);
    let data = Dataset::from_rows(&common::sample(&truth, 5_000, 2), 2).unwrap();
    let sel = select_by_bic(&GmmParams::new(1).n_init(3), &data, 1..=5).unwrap();
    assert_eq!(sel.best_fit().mixture().len(), 3, "{:?}", sel.table());
    assert_eq!(sel.table().len(), 5);
}

#[test]
fn non_convergence_is_a_warning() {
    let truth = common::random_mixture(3, 2, 8);
    let data = Dataset::from_rows(&common::sample(&truth, 2_000, 2), 2).unwrap();
    let fit = GmmParams::new(3).n_init(1).max_iter(1).tol(0.0).fit(&data).unwrap();
    assert!(!fit.report().converged);
    assert_eq!(fit.report().n_iter, 1);
    assert_eq!(fit.report().warnings.len(), 1, "{:?}", fit.report().warnings);
}

#[test]
fn bad_input() {
    let data = Dataset::from_rows(&[0.0, 1.0, 2.0, 3.0], 2).unwrap();
    assert!(matches!(GmmParams::new(0).fit(&data), Err(EmError::ZeroComponents)));
    assert!(matches!(GmmParams::new(3).fit(&data), Err(EmError::TooFewSamples { n_samples: 2, n_components: 3 })));
    // Each message names the field at fault.
    let invalid = |p: GmmParams| match p.fit(&data) {
        Err(EmError::InvalidParam(m)) => m,
        other => panic!("expected InvalidParam, got {other:?}"),
    };
    assert_eq!(invalid(GmmParams::new(1).tol(f64::NAN)), "tol must be finite and >= 0, got NaN");
    assert_eq!(invalid(GmmParams::new(1).max_iter(0)), "max_iter must be at least 1");
    assert_eq!(invalid(GmmParams::new(1).n_init(0)), "n_init must be at least 1");
    assert_eq!(
        invalid(GmmParams::new(1).reg_covar(RegCovar::Absolute(-1.0))),
        "reg_covar must be finite and >= 0, got -1"
    );
    let e = Dataset::from_rows(&[0.0, 1.0, f64::NEG_INFINITY, 3.0], 2).unwrap_err();
    assert_eq!(e.to_string(), "non-finite value -inf in row 1, column 0");
    let wrong_dim = gmm_core::Mixture::single(gmm_core::Gaussian::new(vec![0.0], vec![1.0]).unwrap());
    let e = GmmParams::new(1).init(Init::Params(wrong_dim)).fit(&data).unwrap_err();
    assert_eq!(e, EmError::InvalidInit("dimension 1 given, the data has 2 columns".into()));
}

#[test]
fn degenerate_data_stays_finite() {
    // All points identical: one component is reg_covar alone, more are an error.
    let same = Dataset::from_rows(&[1.5, -2.0].repeat(100), 2).unwrap();
    for init in [Init::Auto, Init::KMeansPlusPlus, Init::KMeans, Init::RandomFromData] {
        let p = GmmParams::new(1).init(init).covariance_type(CovarianceType::Diagonal);
        assert!(p.fit(&same).unwrap().report().log_likelihood.is_finite());
        let e = p.n_components(3).fit(&same).unwrap_err();
        assert_eq!(e, EmError::TooFewDistinctRows { distinct: 1, n_components: 3 });
    }
    // A constant column: an error for full and tied covariances; for diagonal and
    // spherical ones only centred, regularised in its own units.
    let truth = common::random_mixture(2, 2, 4);
    let mut rows = Vec::new();
    for r in common::sample(&truth, 1_000, 9).chunks_exact(2) {
        rows.extend_from_slice(&[r[0], 7.0, r[1]]);
    }
    let data = Dataset::from_rows(&rows, 3).unwrap();
    for kind in [CovarianceType::Full, CovarianceType::Tied] {
        let e = GmmParams::new(2).covariance_type(kind).fit(&data).unwrap_err();
        assert_eq!(e, EmError::ConstantColumn { column: 1, value: 7.0 });
        assert!(e.to_string().starts_with("column 1 is constant (every value is 7)"), "{e}");
    }
    for (scaling, kind) in [
        (Scaling::Standardise, CovarianceType::Diagonal),
        (Scaling::None, CovarianceType::Diagonal),
        (Scaling::Standardise, CovarianceType::Spherical),
    ] {
        let fit = GmmParams::new(2).scaling(scaling).covariance_type(kind).fit(&data).unwrap();
        assert!(fit.report().log_likelihood.is_finite());
        for g in fit.mixture().components() {
            assert!((g.mean()[1] - 7.0).abs() < 1e-9);
            if kind == CovarianceType::Diagonal {
                assert!((g.cov_entry(1, 1) - 1e-6).abs() < 1e-9, "{}", g.cov_entry(1, 1));
            }
        }
    }
    // Duplicated points among others (collapse onto a point is regularised).
    let mut rows = common::sample(&truth, 500, 2);
    rows.extend([3.0, 3.0].repeat(500));
    let data = Dataset::from_rows(&rows, 2).unwrap();
    let fit = GmmParams::new(3).n_init(3).fit(&data).unwrap();
    assert!(fit.report().log_likelihood.is_finite());
}

#[test]
fn em_steps_are_the_fits_iterations() {
    // `fit` and `Em::step` run one implementation: from the same start, m steps give the
    // fit's history and parameters bit for bit.
    let truth = common::random_mixture(3, 3, 2);
    let data = Dataset::from_rows(&common::sample(&truth, 3_000, 6), 3).unwrap();
    for cov in [CovarianceType::Full, CovarianceType::Diagonal] {
        let params = GmmParams::new(3).covariance_type(cov).init(Init::Params(truth.clone())).tol(0.0).max_iter(5);
        let fit = params.fit(&data).unwrap();
        let mut em = Em::new(&params.check().unwrap(), &data, &truth).unwrap();
        let history: Vec<f64> = (0..5).map(|_| em.step().unwrap()).collect();
        assert_eq!(history, fit.report().history, "{cov:?}");
        assert_eq!(&em.mixture().unwrap(), fit.mixture(), "{cov:?}");
        assert_eq!(em.score(), fit.report().log_likelihood, "{cov:?}");
    }
    let wrong_dim = gmm_core::Mixture::single(gmm_core::Gaussian::new(vec![0.0], vec![1.0]).unwrap());
    let e = Em::new(&GmmParams::new(1).check().unwrap(), &data, &wrong_dim).unwrap_err();
    assert_eq!(e, EmError::InvalidInit("dimension 1 given, the data has 3 columns".into()));
}

#[test]
fn warm_start_from_the_fitted_parameters_stays_put() {
    let truth = common::random_mixture(2, 3, 21);
    let data = Dataset::from_rows(&common::sample(&truth, 5_000, 4), 3).unwrap();
    let fit = GmmParams::new(2).tol(1e-10).max_iter(500).fit(&data).unwrap();
    let again = GmmParams::new(2).init(Init::Params(fit.mixture().clone())).tol(1e-10).fit(&data).unwrap();
    assert!((again.report().log_likelihood - fit.report().log_likelihood).abs() < 1e-8);
    assert!(again.report().n_iter <= 3, "{}", again.report().n_iter);
}

/// The scale trap: scikit-learn's default (k-means on the raw data) ends clearly
/// below the default fit.
#[test]
fn default_escapes_the_scale_trap() {
    let data = Dataset::from_rows(&common::scale_trap(6_000, 0), 3).unwrap();
    assert!(data.variance()[0] > 1.5 && data.variance()[1] < 0.02 && data.variance()[2] < 0.02);
    let default = GmmParams::new(3).fit(&data).unwrap();
    let raw_kmeans = GmmParams::sklearn_like(3).fit(&data).unwrap();
    let (good, bad) = (default.report().log_likelihood, raw_kmeans.report().log_likelihood);
    println!("default {good}, k-means on raw data {bad}");
    assert!(good > bad + 0.3, "default {good}, k-means on raw data {bad}");
    // Not a lucky seed: the default finds it for every seed tried.
    for seed in 1..6 {
        let ll = GmmParams::new(3).seed(seed).fit(&data).unwrap().report().log_likelihood;
        let raw = GmmParams::sklearn_like(3).seed(seed).fit(&data).unwrap().report().log_likelihood;
        println!("seed {seed}: default {ll}, raw k-means {raw}");
        assert!(ll > good - 0.05, "seed {seed}: {ll} vs {good}");
    }
}

/// Standardising keeps each covariance type's shape in the data's coordinates, with
/// columns of very different scales: spherical stays `s^2 I`, tied stays one matrix.
#[test]
fn spherical_and_tied_keep_their_shape() {
    let truth = common::random_mixture(3, 3, 11);
    let mut rows = common::sample(&truth, 2_000, 5);
    rows.chunks_exact_mut(3).for_each(|r| r[0] *= 100.0);
    let data = Dataset::from_rows(&rows, 3).unwrap();
    for kind in [CovarianceType::Spherical, CovarianceType::Tied] {
        let fit = GmmParams::new(3).covariance_type(kind).fit(&data).unwrap();
        let comps = fit.mixture().components();
        for g in comps {
            for a in 0..3 {
                for b in 0..3 {
                    let v = g.cov_entry(a, b);
                    match kind {
                        CovarianceType::Spherical if a == b => {
                            assert!((v - g.cov_entry(0, 0)).abs() <= 1e-12 * v, "{kind:?} ({a},{b}) {v}")
                        }
                        CovarianceType::Spherical => assert_eq!(v, 0.0),
                        _ => assert!((v - comps[0].cov_entry(a, b)).abs() <= 1e-12 * v.abs().max(1.0)),
                    }
                }
            }
        }
        assert_eq!(fit.report().n_parameters, n_parameters(3, 3, kind));
        assert_eq!(CovarianceType::from_name(kind.name()), Some(kind));
        // Same bits on one and two threads.
        let one = in_pool(1, || GmmParams::new(3).covariance_type(kind).fit(&data).unwrap());
        let two = in_pool(2, || GmmParams::new(3).covariance_type(kind).fit(&data).unwrap());
        assert_eq!(bits(&one), bits(&two));
    }
}

/// The default search: `8 K` starts; the kept run is converged and the best of all the
/// starts' log-likelihoods (those stopped early by the halving are below it); with
/// one start it is exactly one k-means++ run.
#[test]
fn default_search_is_eight_starts_per_component() {
    let data = Dataset::from_rows(&common::scale_trap(3_000, 3), 3).unwrap();
    let fit = GmmParams::new(3).fit(&data).unwrap();
    let r = fit.report();
    assert_eq!(r.init_log_likelihoods.len(), 24);
    assert!(r.converged);
    assert_eq!(r.log_likelihood, r.init_log_likelihoods[r.best_init]);
    assert!(r.init_log_likelihoods.iter().all(|&v| v <= r.log_likelihood));
    let one = GmmParams::new(3).n_init(1).fit(&data).unwrap();
    let kpp = GmmParams::new(3).n_init(1).init(Init::KMeansPlusPlus).fit(&data).unwrap();
    assert_eq!(bits(&one), bits(&kpp));
    assert_eq!(GmmParams::new(5).n_init_for(5), 40);
}
