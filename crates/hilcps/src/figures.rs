//! The paper's three figures from a prediction run: the glue between the computations
//! (`reach-predict`, `gmr`) and the drawing ([`crate::plot`]), shared by `hilcps demo`,
//! `hilcps plot` and `cargo xtask validate --figures`.

use crate::plot::{
    ColourScale, DensityPanel, Extent, HdrLevel, HdrPanel, InputLog, SceneOverlay, density_heatmaps, gmr_bands,
    hdr_vs_hull, position_density,
};
use anyhow::Result;
use hilcps_dynamics::{LogRow, Scenario};
use reach_predict::PredictedStep;
use reach_predict::analysis::{HDR_LEVELS, convex_hull, hdr_log_thresholds, positions};
use std::path::{Path, PathBuf};

/// Cells a side of the figures' density grids.
pub const FIGURE_GRID: usize = 300;
/// Training logs drawn over the GMR bands (the paper shows 10).
pub const LOGS_SHOWN: usize = 10;

/// Fig. 3: GMR mean and 1/2/3-sigma bands of each input, over `LOGS_SHOWN` training logs.
pub fn fig3(out: &Path, bands: &[gmr::Band], train: &[LogRow]) -> Result<PathBuf> {
    let mut logs = InputLog::from_rows(train);
    logs.truncate(LOGS_SHOWN);
    let path = out.join("fig3_gmr_bands.png");
    gmr_bands(&path, bands, &logs, &["alpha".to_string(), "thrust".to_string()])?;
    Ok(path)
}

/// The plotted window: the scene, and each step's position marginal to 3 sd.
fn extent(scene: &SceneOverlay, scn: &Scenario, steps: &[&PredictedStep]) -> Extent {
    steps.iter().fold(Extent::around_scene(scene), |e, s| {
        e.include_mixture(&s.mixture.marginal(&scn.position_dims).expect("position dims are valid"), 3.0)
    })
}

/// Fig. 4: the predicted position density at each of `steps`, with the scenario's
/// geometry and the true trajectory (positions, may be empty).
pub fn fig4(
    out: &Path,
    scn: &Scenario,
    steps: &[&PredictedStep],
    truth: &[[f64; 2]],
    truth_at: &[Option<[f64; 2]>],
) -> Result<PathBuf> {
    let scene = SceneOverlay::from_scenario(scn);
    let window = extent(&scene, scn, steps);
    let grids = steps
        .iter()
        .map(|s| position_density(&s.mixture, scn.position_dims, window, FIGURE_GRID, FIGURE_GRID))
        .collect::<Result<Vec<_>>>()?;
    let panels: Vec<DensityPanel<'_>> = steps
        .iter()
        .zip(&grids)
        .zip(truth_at)
        .map(|((s, g), p)| DensityPanel {
            t: s.t,
            grid: g,
            collision_probability: s.collision_probability,
            position: *p,
        })
        .collect();
    let path = out.join("fig4_density.png");
    density_heatmaps(&path, &panels, &scene, truth, ColourScale::Linear)?;
    Ok(path)
}

/// Fig. 5: HDR contours (50/90/95/99 %) of the predicted position density over
/// Monte-Carlo sample positions and their convex hull, at each of `steps`.
pub fn fig5(
    out: &Path,
    scn: &Scenario,
    steps: &[&PredictedStep],
    samples: &[Vec<[f64; 2]>],
    seed: u64,
) -> Result<PathBuf> {
    let scene = SceneOverlay::from_scenario(scn);
    let mut window = extent(&scene, scn, steps);
    for p in samples.iter().flatten() {
        window = window.include_point(*p);
    }
    let mut grids = Vec::new();
    let mut levels = Vec::new();
    let mut hulls = Vec::new();
    for (s, pts) in steps.iter().zip(samples) {
        let pos = s.mixture.marginal(&scn.position_dims)?;
        let th = hdr_log_thresholds(&pos, &HDR_LEVELS, 100_000, seed)?;
        levels.push(
            HDR_LEVELS.iter().zip(&th).map(|(m, t)| HdrLevel { mass: *m, threshold: t.exp() }).collect::<Vec<_>>(),
        );
        grids.push(position_density(&s.mixture, scn.position_dims, window, FIGURE_GRID, FIGURE_GRID)?);
        hulls.push(convex_hull(pts));
    }
    let panels: Vec<HdrPanel<'_>> = (0..steps.len())
        .map(|i| HdrPanel { t: steps[i].t, grid: &grids[i], levels: &levels[i], samples: &samples[i], hull: &hulls[i] })
        .collect();
    let path = out.join("fig5_hdr_vs_hull.png");
    hdr_vs_hull(&path, &panels, &scene)?;
    Ok(path)
}

/// All three figures of the demo.
#[allow(clippy::too_many_arguments)]
pub fn demo_figures(
    out: &Path,
    scn: &Scenario,
    bands: &[gmr::Band],
    train: &[LogRow],
    steps: &[PredictedStep],
    record: &[usize],
    truth: &[LogRow],
    uniform: &reach_predict::Samples,
    seed: u64,
) -> Result<Vec<PathBuf>> {
    let dims = scn.position_dims;
    let xy = |r: &LogRow| [r.state[dims[0]], r.state[dims[1]]];
    let trajectory: Vec<[f64; 2]> = truth.iter().map(xy).collect();
    let mut shown: Vec<usize> = vec![0];
    shown.extend_from_slice(record);
    let at: Vec<&PredictedStep> = shown.iter().map(|&k| &steps[k]).collect();
    let truth_at: Vec<Option<[f64; 2]>> = shown.iter().map(|&k| truth.get(k).map(xy)).collect();
    let n = uniform.n;
    let samples: Vec<Vec<[f64; 2]>> =
        record.iter().map(|&k| positions(uniform.at_step(k).expect("recorded"), n, dims)).collect();
    let reported: Vec<&PredictedStep> = record.iter().map(|&k| &steps[k]).collect();
    Ok(vec![
        fig3(out, bands, train)?,
        fig4(out, scn, &at, &trajectory, &truth_at)?,
        fig5(out, scn, &reported, &samples, seed)?,
    ])
}
