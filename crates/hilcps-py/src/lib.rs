//! # hilcps-py
//!
//! The Python module `hilcps`: the workspace's crates from Python, with numpy `float64`
//! arrays in and out. This crate is the native part, `hilcps._native` (PyO3, an abi3
//! extension for CPython >= 3.9); the Python part (`python/hilcps/`) adds the estimators
//! that must be plain Python classes: `GaussianMixture` (scikit-learn's API, so that
//! `sklearn.base.clone` and model selection work) and `GMM` (the `gmr` library's).
//!
//! Built by maturin: `pip install crates/hilcps-py` (see this crate's README). It sits
//! at the top of the stack beside the CLI crate `hilcps`: it may use every library crate,
//! and nothing depends on it (`cargo xtask layers`).
//!
//! | Python | Rust |
//! | --- | --- |
//! | `Mixture` | [`gmm_core::Mixture`]: densities, sampling, marginals, Runnalls' reduction, box probabilities, ISE, JSON |
//! | `Conditioner`, `condition`, `Conditionals` | [`::gmr::Conditioner`]: GMR batched over values |
//! | `GaussianMixture` (Python), `_fit_gmm` | [`gmm_em::GmmParams`]: EM |
//! | `Scenario`, `Model`, `predict`, `simulate` | [`hilcps_dynamics::Scenario`], [`reach_predict`] |
//! | `OnlinePredictor` | [`reach_predict::OnlinePredictor`]: `hilcps watch`'s loop |
//!
//! Errors: every Rust error becomes a `ValueError` with the Rust error's message (the
//! CLI's, with the same file context where a file is read). Input shapes, indices and
//! counts are checked before any Rust code runs, so no input reaches a panic. The GIL is
//! released around every computation that can take long (fits, densities of many
//! points, conditioning, reduction, prediction, Monte-Carlo).
//!
//! The crate's library is a `cdylib` only, without Rust tests (`test = false`): its
//! tests are the pytest suite in `tests/`, which `cargo xtask test` runs after building
//! the module into a virtual environment under `target/pyenv`.

mod convert;
mod em;
mod gmr;
mod mixture;
mod online;
mod predict;

use pyo3::prelude::*;

/// The native part of the `hilcps` Python package (import `hilcps`, not this).
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<mixture::PyMixture>()?;
    m.add_function(wrap_pyfunction!(mixture::ise, m)?)?;
    m.add_function(wrap_pyfunction!(mixture::nise, m)?)?;
    m.add_class::<gmr::PyConditioner>()?;
    m.add_class::<gmr::PyConditionals>()?;
    m.add_function(wrap_pyfunction!(gmr::condition, m)?)?;
    m.add_function(wrap_pyfunction!(em::fit_gmm, m)?)?;
    m.add_function(wrap_pyfunction!(em::score, m)?)?;
    m.add_function(wrap_pyfunction!(em::n_parameters, m)?)?;
    m.add("COVARIANCE_TYPES", em::COVARIANCE_TYPES.to_vec())?;
    m.add("INIT_PARAMS", em::INIT_PARAMS.to_vec())?;
    m.add_class::<predict::PyScenario>()?;
    m.add_class::<predict::PyModel>()?;
    m.add_class::<predict::PyStep>()?;
    m.add_class::<predict::PySamples>()?;
    m.add_function(wrap_pyfunction!(predict::predict, m)?)?;
    m.add_function(wrap_pyfunction!(predict::simulate, m)?)?;
    m.add_class::<online::PyOnlinePredictor>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // "release" for an optimised wheel (pip install), "dev" for `maturin develop` with
    // debug assertions: the benchmark script refuses the latter.
    m.add("_BUILD_PROFILE", if cfg!(debug_assertions) { "dev" } else { "release" })?;
    Ok(())
}
