//! The paper's Figs. 3-5 from the committed fixtures, as an example of the
//! `hilcps::plot` API:
//!
//! ```text
//! cargo run -p hilcps --example paper_figures -- OUT_DIR [svg]
//! ```
//!
//! It uses the joint model in `fixtures/gmr/model.json` (time, alpha, thrust; M = 3),
//! the paper's default scenario, the first held-out trial as the true trajectory, and
//! 4000 uniform-input Monte-Carlo runs for Fig. 5. HDR thresholds are the
//! `1 - mass` quantiles of the predicted density at draws from the predicted
//! mixture (Hyndman's method).

use anyhow::{Context, Result};
use gmm_core::Mixture;
use hilcps::plot::{
    self, ColourScale, DensityPanel, Extent, HdrLevel, HdrPanel, InputLog, SceneOverlay, position_density,
};
use hilcps_dynamics::{Scenario, parse_log};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use reach_predict::{Dynamics, HumanModel, PredictConfig, Predictor};
use std::path::{Path, PathBuf};

const TIMES: [f64; 4] = [0.0, 1.5, 3.0, 4.0];

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "hilcps-out".into()));
    let ext = args.next().unwrap_or_else(|| "png".into());
    std::fs::create_dir_all(&out)?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = hilcps::files::read_mixture(&root.join("fixtures/gmr/model.json"))?;
    let scenario = Scenario::paper_default();

    // Fig. 3: bands over 0..4.48 s and the first 10 training logs.
    let gmr = gmr::Conditioner::new(&model, &[0])?;
    let grid: Vec<f64> = (0..=112).map(|k| k as f64 * 0.04).collect();
    let bands = gmr::bands(&gmr, &grid)?;
    let train = std::fs::read_to_string(root.join("fixtures/pilot_train.csv"))?;
    let logs: Vec<InputLog> = InputLog::from_rows(&parse_log(&train)?).into_iter().take(10).collect();
    let labels = ["alpha [rad]".to_string(), "thrust T [N]".to_string()];
    plot::gmr_bands(&out.join(format!("fig3_gmr_bands.{ext}")), &bands, &logs, &labels)?;

    // The prediction.
    let sys = scenario.linear_system()?;
    let dynamics = Dynamics::new(sys.state_dim(), sys.input_dim(), sys.a().to_vec(), sys.b().to_vec())?;
    let config = PredictConfig {
        dt: scenario.dt,
        start_time: scenario.start_time,
        steps: scenario.horizon_steps(),
        max_components: scenario.max_components,
        danger_zone: scenario.danger_zone.clone(),
    };
    let steps = Predictor::new(dynamics, HumanModel::new(&model, 0, 2)?, config, &scenario.initial)?.predict()?;

    // The true trajectory: the first held-out trial, from its own start.
    let held = parse_log(&std::fs::read_to_string(root.join("fixtures/pilot_heldout.csv"))?)?;
    let first = held[0].trial;
    let traj: Vec<(f64, [f64; 2])> =
        held.iter().take_while(|r| r.trial == first).map(|r| (r.t, [r.state[0], r.state[1]])).collect();
    let at = |t: f64| traj.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map(|p| p.1);
    let path: Vec<[f64; 2]> = traj.iter().map(|p| p.1).collect();

    // Monte-Carlo with uniform inputs (the reachability baseline of Fig. 5).
    let bounds = scenario.input_bounds.clone().context("the scenario has input bounds")?;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n_mc = 4000;
    let mut states = scenario.initial.sample_n(&mut rng, n_mc);
    let mut u = vec![0.0; 2 * n_mc];
    let mut mc: Vec<Vec<[f64; 2]>> = Vec::new();
    let report: Vec<usize> = TIMES.iter().map(|&t| scenario.step_of(t)).collect();
    for k in 0..=report.iter().copied().max().unwrap_or(0) {
        if report.contains(&k) {
            mc.push(states.chunks_exact(6).map(|x| [x[0], x[1]]).collect());
        }
        for c in u.chunks_exact_mut(2) {
            bounds.sample_uniform_into(&mut rng, c);
        }
        sys.step_batch(&mut states, &u)?;
    }

    let scene = SceneOverlay::from_scenario(&scenario);
    // The lanes and the initial spread (the paper's window); later densities may
    // reach beyond it.
    let initial = scenario.initial.marginal(&scenario.position_dims)?;
    let extent = Extent::around_scene(&scene).include_mixture(&initial, 3.0);
    let grids: Vec<_> = TIMES
        .iter()
        .map(|&t| position_density(&steps[scenario.step_of(t)].mixture, scenario.position_dims, extent, 400, 400))
        .collect::<Result<_>>()?;
    let panels: Vec<DensityPanel<'_>> = TIMES
        .iter()
        .zip(&grids)
        .map(|(&t, g)| DensityPanel {
            t,
            grid: g,
            collision_probability: steps[scenario.step_of(t)].collision_probability,
            position: at(t),
        })
        .collect();
    plot::density_heatmaps(&out.join(format!("fig4_density.{ext}")), &panels, &scene, &path, ColourScale::Linear)?;
    plot::density_heatmaps(
        &out.join(format!("fig4_density_log.{ext}")),
        &panels,
        &scene,
        &path,
        ColourScale::Log { decades: 4.0 },
    )?;

    // Fig. 5: a wider window holding every sample.
    let mut wide = extent;
    for s in &mc {
        for p in s {
            wide = wide.include_point(*p);
        }
    }
    let levels: Vec<Vec<HdrLevel>> = TIMES
        .iter()
        .map(|&t| hdr_levels(&steps[scenario.step_of(t)].mixture.marginal(&scenario.position_dims)?, &mut rng))
        .collect::<Result<_>>()?;
    let grids: Vec<_> = TIMES
        .iter()
        .map(|&t| position_density(&steps[scenario.step_of(t)].mixture, scenario.position_dims, wide, 400, 400))
        .collect::<Result<_>>()?;
    let hulls: Vec<Vec<[f64; 2]>> = mc.iter().map(|s| convex_hull(s)).collect();
    let panels: Vec<HdrPanel<'_>> = (0..TIMES.len())
        .map(|i| HdrPanel { t: TIMES[i], grid: &grids[i], levels: &levels[i], samples: &mc[i], hull: &hulls[i] })
        .collect();
    plot::hdr_vs_hull(&out.join(format!("fig5_hdr_vs_hull.{ext}")), &panels, &scene)?;
    println!("figures written to {}", out.display());
    Ok(())
}

/// Density thresholds of the 50/90/99 % HDRs: the `1 - mass` quantiles of the
/// density at 20 000 draws from it.
fn hdr_levels(m: &Mixture, rng: &mut ChaCha8Rng) -> Result<Vec<HdrLevel>> {
    let draws = m.sample_n(rng, 20_000);
    let mut d = m.log_pdf_many(&draws)?;
    d.sort_by(f64::total_cmp);
    Ok([0.5, 0.9, 0.99]
        .iter()
        .map(|&mass| HdrLevel { mass, threshold: d[((1.0 - mass) * d.len() as f64) as usize].exp() })
        .collect())
}

/// Andrew's monotone chain, counter-clockwise.
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}
