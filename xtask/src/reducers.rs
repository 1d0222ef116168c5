//! `cargo xtask compare-reducers [--seeds N] [--paper] [--output FILE]`: every
//! reduction method of gmm-core side by side.
//!
//! - Crouse et al. (FUSION 2011, "A look at Gaussian mixture reduction algorithms"):
//!   1-D mixtures of 10 components, weights Dirichlet(1), means U[0, 3], variances
//!   Wishart(df 3, scale 1/50) (in 1-D: `chi^2_3 / 50`), reduced to 5; each method's
//!   mean and sd ISE against the input over `--seeds` mixtures (1000 by default), its
//!   mean time per reduction, and how often it finds the brute-force optimum. Mixture
//!   `s` is drawn from `ChaCha8Rng::seed_from_u64(s)`: the table is the same on every
//!   machine but for the times.
//! - `--paper`: the paper's prediction (4 s, cap 16, `fixtures/model_m3.json`), each
//!   method's NISE at 4 s against a reference, and its prediction time. The unreduced
//!   mixture has `3^100` components, so the reference is Runnalls' prediction at cap
//!   [`REFERENCE_CAP`] (its own distance from cap `REFERENCE_CAP / 2` is printed).
//!
//! The tables replace the marked blocks of `docs/reducers.md`; the prose around them
//! is kept.

use gmm_core::{Gaussian, Method, Mixture, ReduceOptions, ise, normalised_ise, reduce_by};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{ChiSquared, Distribution, Exp1, Uniform};
use std::path::PathBuf;
use std::time::Instant;

/// The cap of the paper problem's reference prediction.
pub const REFERENCE_CAP: usize = 128;

struct Options {
    seeds: u64,
    paper: bool,
    output: PathBuf,
}

fn options(args: &[String]) -> Result<Options, String> {
    let mut o = Options { seeds: 1000, paper: false, output: crate::workspace_root().join("docs/reducers.md") };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--seeds" => o.seeds = value("--seeds")?.parse().map_err(|e| format!("--seeds: {e}"))?,
            "--paper" => o.paper = true,
            "--output" => o.output = PathBuf::from(value("--output")?),
            other => return Err(format!("compare-reducers: unknown argument {other:?}")),
        }
    }
    if o.seeds == 0 {
        return Err("--seeds must be at least 1".into());
    }
    Ok(o)
}

/// Runs the comparison and writes the tables.
pub fn run(args: &[String]) -> Result<(), String> {
    let o = options(args)?;
    let table = crouse_table(o.seeds)?;
    println!("{table}");
    let mut doc = std::fs::read_to_string(&o.output).map_err(|e| format!("{}: {e}", o.output.display()))?;
    doc = replace_block(&doc, "crouse", &table)?;
    if o.paper {
        let paper = paper_table()?;
        println!("{paper}");
        doc = replace_block(&doc, "paper", &paper)?;
    }
    std::fs::write(&o.output, doc).map_err(|e| format!("{}: {e}", o.output.display()))
}

/// Replaces the text between `<!-- NAME table -->` and `<!-- end NAME table -->`.
fn replace_block(doc: &str, name: &str, table: &str) -> Result<String, String> {
    let (open, close) = (format!("<!-- {name} table -->\n"), format!("<!-- end {name} table -->"));
    let a = doc.find(&open).ok_or(format!("no `{}` marker", open.trim()))? + open.len();
    let b = doc[a..].find(&close).ok_or(format!("no `{close}` marker"))? + a;
    Ok(format!("{}{table}{}", &doc[..a], &doc[b..]))
}

/// Crouse et al.'s random mixture number `seed`.
pub fn crouse_mixture(seed: u64) -> Mixture {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Dirichlet(1, .., 1): independent Exp(1) draws, normalised.
    let raw: Vec<f64> = (0..10).map(|_| Exp1.sample(&mut rng)).collect();
    let means = Uniform::new(0.0, 3.0).expect("a valid range");
    let chi = ChiSquared::new(3.0).expect("3 degrees of freedom");
    let components = (0..10)
        .map(|_| {
            let m: f64 = means.sample(&mut rng);
            let v: f64 = chi.sample(&mut rng) / 50.0;
            Gaussian::new(vec![m], vec![v]).expect("a positive variance")
        })
        .collect();
    Mixture::normalised(raw, components).expect("positive weights")
}

/// The methods compared (all of them).
const METHODS: [Method; 9] = Method::ALL;

/// One method's results on the Crouse set-up.
#[derive(Default, Clone)]
struct Stats {
    ise: Vec<f64>,
    seconds: f64,
    /// Mixtures where the method's ISE is the brute-force optimum's (within rounding).
    optimal: usize,
    /// Mixtures where it is below the optimum (possible only for re-weighting methods).
    below: usize,
}

fn crouse_table(seeds: u64) -> Result<String, String> {
    let mut stats = vec![Stats::default(); METHODS.len()];
    let opts = ReduceOptions::new(5);
    for seed in 0..seeds {
        let f = crouse_mixture(seed);
        let mut ises = Vec::with_capacity(METHODS.len());
        for (m, s) in METHODS.iter().zip(stats.iter_mut()) {
            let t = Instant::now();
            let r = reduce_by(*m, f.weights(), f.components(), &opts).map_err(|e| format!("{m}, seed {seed}: {e}"))?;
            s.seconds += t.elapsed().as_secs_f64();
            // GM-PHD's capped mass is lost: rescaled to a probability mixture, as the CLI does.
            let g = Mixture::normalised(r.weights, r.components).map_err(|e| format!("{m}: {e}"))?;
            let v = ise(&f, &g).map_err(|e| format!("{m}: {e}"))?;
            s.ise.push(v);
            ises.push(v);
        }
        let best = ises[METHODS.iter().position(|&m| m == Method::BruteForce).expect("listed")];
        for (s, &v) in stats.iter_mut().zip(&ises) {
            let rounding = 1e-12 * best.max(1e-300) + 1e-15;
            s.optimal += usize::from((v - best).abs() <= rounding.max(1e-9 * best));
            s.below += usize::from(v < best - rounding.max(1e-9 * best));
        }
    }
    let mut out = String::from(
        "| method | mean ISE | sd ISE | time per reduction (µs) | at the brute-force optimum | below it |\n\
         | --- | ---: | ---: | ---: | ---: | ---: |\n",
    );
    for (m, s) in METHODS.iter().zip(&stats) {
        let n = s.ise.len() as f64;
        let mean = s.ise.iter().sum::<f64>() / n;
        let sd = (s.ise.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        out += &format!(
            "| {m} | {mean:.5} | {sd:.5} | {:.1} | {:.1} % | {:.1} % |\n",
            s.seconds / n * 1e6,
            100.0 * s.optimal as f64 / n,
            100.0 * s.below as f64 / n
        );
    }
    out += &format!("\n{seeds} mixtures (seeds 0..{seeds}), 10 -> 5 components, 1-D.\n");
    Ok(out)
}

/// The paper problem: each method's NISE at 4 s against the cap-[`REFERENCE_CAP`]
/// prediction, and its prediction time.
fn paper_table() -> Result<String, String> {
    let root = crate::workspace_root();
    let text = std::fs::read_to_string(root.join("fixtures/model_m3.json")).map_err(|e| e.to_string())?;
    let model = Mixture::from_json_str(&text).map_err(|e| e.to_string())?;
    let human = reach_predict::HumanModel::new(&model, 0, 2).map_err(|e| e.to_string())?;
    let last = |method: Method, cap: usize| -> Result<(Mixture, f64), String> {
        let mut scn = hilcps_dynamics::Scenario::paper_default();
        (scn.reduction, scn.max_components) = (method, cap);
        let t = Instant::now();
        let steps = reach_predict::scenario::predictor(&scn, &human)
            .and_then(|mut p| p.predict())
            .map_err(|e| format!("{method}: {e}"))?;
        let seconds = t.elapsed().as_secs_f64();
        let m = steps.into_iter().last().ok_or("no step")?.mixture;
        Ok((m, seconds))
    };
    let (reference, ref_time) = last(Method::Runnalls, REFERENCE_CAP)?;
    let (half, _) = last(Method::Runnalls, REFERENCE_CAP / 2)?;
    let mut out = String::from("| method | NISE at 4 s | prediction time (s) |\n| --- | ---: | ---: |\n");
    for m in METHODS {
        match last(m, 16) {
            Ok((g, seconds)) => {
                let nise = normalised_ise(&reference, &g).map_err(|e| e.to_string())?;
                out += &format!("| {m} | {nise:.3e} | {seconds:.2} |\n");
            }
            Err(e) => out += &format!("| {m} | n/a ({e}) | |\n"),
        }
    }
    let floor = normalised_ise(&reference, &half).map_err(|e| e.to_string())?;
    out += &format!(
        "\nReference: Runnalls at cap {REFERENCE_CAP} ({ref_time:.1} s); Runnalls at cap {} is {floor:.3e} from it.\n",
        REFERENCE_CAP / 2
    );
    Ok(out)
}
