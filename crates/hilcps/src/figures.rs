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
use reach_predict::analysis::{HdrRegions, convex_hull};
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

/// The plotted window: the scene, each step's position marginal to 3 sd, and the
/// sample positions.
pub fn window(scn: &Scenario, steps: &[&PredictedStep], samples: &[Vec<[f64; 2]>]) -> Result<Extent> {
    let scene = SceneOverlay::from_scenario(scn);
    let mut e = Extent::around_scene(&scene);
    for s in steps {
        e = e.include_mixture(&s.mixture.marginal(&scn.position_dims)?, 3.0);
    }
    for p in samples.iter().flatten() {
        e = e.include_point(*p);
    }
    Ok(e)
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
    let window = window(scn, steps, &[])?;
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

/// Fig. 5: the HDR contours of each step's position density (`regions`, computed once:
/// the same grid and thresholds the reported areas come from) over Monte-Carlo sample
/// positions and their convex hull, in `window`.
pub fn fig5(
    out: &Path,
    scn: &Scenario,
    times: &[f64],
    regions: &[HdrRegions],
    samples: &[Vec<[f64; 2]>],
    window: Extent,
) -> Result<PathBuf> {
    let scene = SceneOverlay::from_scenario(scn);
    let levels: Vec<Vec<HdrLevel>> = regions
        .iter()
        .map(|r| {
            r.levels.iter().zip(&r.log_thresholds).map(|(m, t)| HdrLevel { mass: *m, log_threshold: *t }).collect()
        })
        .collect();
    let hulls: Vec<Vec<[f64; 2]>> = samples.iter().map(|p| convex_hull(p)).collect();
    let panels: Vec<HdrPanel<'_>> = (0..regions.len())
        .map(|i| HdrPanel {
            t: times[i],
            window,
            grid: Some(&regions[i].grid),
            levels: &levels[i],
            samples: &samples[i],
            hull: &hulls[i],
        })
        .collect();
    let path = out.join("fig5_hdr_vs_hull.png");
    hdr_vs_hull(&path, &panels, &scene)?;
    Ok(path)
}

/// What the demo's figures are drawn from.
#[derive(Debug, Clone, Copy)]
pub struct DemoFigures<'a> {
    /// The output directory.
    pub out: &'a Path,
    /// The scenario (geometry, position dimensions).
    pub scn: &'a Scenario,
    /// The GMR bands over the logs' time.
    pub bands: &'a [gmr::Band],
    /// The training logs.
    pub train: &'a [LogRow],
    /// Every predicted step.
    pub steps: &'a [PredictedStep],
    /// The report steps.
    pub record: &'a [usize],
    /// The held-out trial predicted from.
    pub truth: &'a [LogRow],
    /// Uniform-input sample positions at each report step.
    pub samples: &'a [Vec<[f64; 2]>],
    /// The HDRs at each report step, and the window they were gridded over.
    pub regions: &'a [HdrRegions],
    /// The window of Fig. 5.
    pub window: Extent,
}

/// All three figures of the demo.
pub fn demo_figures(f: &DemoFigures<'_>) -> Result<Vec<PathBuf>> {
    let dims = f.scn.position_dims;
    let xy = |r: &LogRow| [r.state[dims[0]], r.state[dims[1]]];
    let trajectory: Vec<[f64; 2]> = f.truth.iter().map(xy).collect();
    let mut shown: Vec<usize> = vec![0];
    shown.extend_from_slice(f.record);
    let at: Vec<&PredictedStep> = shown.iter().map(|&k| &f.steps[k]).collect();
    let truth_at: Vec<Option<[f64; 2]>> = shown.iter().map(|&k| f.truth.get(k).map(xy)).collect();
    let times: Vec<f64> = f.record.iter().map(|&k| f.steps[k].t).collect();
    Ok(vec![
        fig3(f.out, f.bands, f.train)?,
        fig4(f.out, f.scn, &at, &trajectory, &truth_at)?,
        fig5(f.out, f.scn, &times, f.regions, f.samples, f.window)?,
    ])
}
