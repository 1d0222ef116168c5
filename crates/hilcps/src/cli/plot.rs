//! `hilcps plot`: draw a prediction or a Monte-Carlo file.

use anyhow::{Context, Result, bail};
use hilcps::files::{read_scenario, read_text};
use hilcps::plot::{
    ColourScale, DensityPanel, Extent, HdrPanel, SceneOverlay, density_heatmaps, hdr_vs_hull, position_density,
};
use hilcps_dynamics::CsvTable;
use reach_predict::analysis::convex_hull;
use std::path::{Path, PathBuf};

/// Draw a prediction (density heat maps, like the paper's Fig. 4) or a Monte-Carlo CSV
/// (sample positions and their convex hull, like Fig. 5) at chosen times.
#[derive(clap::Args)]
#[command(after_help = "\
Examples:
  hilcps predict --model fixtures/model_m3.json --output pred.json
  hilcps plot --input pred.json --times 0,1.5,3,4 --out figs/
  hilcps simulate --uniform-inputs --samples 5000 --times 1.5,3,4 --output mc.csv
  hilcps plot --input mc.csv --out figs/

Input: a prediction file ({\"dt\", \"steps\": [{\"k\", \"t\", \"mixture\", ...}]}, from hilcps
predict) or a Monte-Carlo CSV (sample,k,t,<states>, from hilcps simulate), told apart
by the .csv extension. Writes DIR/prediction.png or DIR/samples.png. The scenario
gives the geometry (lanes, obstacle, danger zone) and the position dimensions.")]
pub struct Args {
    /// Prediction JSON or Monte-Carlo CSV.
    #[arg(long)]
    input: PathBuf,
    /// Scenario file for the geometry; the default scenario without it.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Times to draw, s (the nearest stored step of each); default: 0, 1.5, 3, 4 for a
    /// prediction (those within it), every time in a Monte-Carlo file.
    #[arg(long, value_delimiter = ',')]
    times: Vec<f64>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let scn = read_scenario(a.scenario.as_deref())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let path = if a.input.extension().is_some_and(|e| e == "csv") {
        plot_samples(&a, &scn)?
    } else {
        plot_prediction(&a, &scn)?
    };
    println!("wrote {}", path.display());
    Ok(())
}

/// The stored entry nearest to each wanted time.
fn nearest(times: &[f64], wanted: &[f64]) -> Vec<usize> {
    let mut out: Vec<usize> = wanted
        .iter()
        .map(|w| (0..times.len()).min_by(|&i, &j| (times[i] - w).abs().total_cmp(&(times[j] - w).abs())).unwrap_or(0))
        .collect();
    out.dedup();
    out
}

fn plot_prediction(a: &Args, scn: &hilcps_dynamics::Scenario) -> Result<PathBuf> {
    let text = read_text(&a.input)?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", a.input.display()))?;
    let steps = v["steps"]
        .as_array()
        .with_context(|| format!("{}: no \"steps\" array (a hilcps predict file?)", a.input.display()))?;
    if steps.is_empty() {
        bail!("{}: \"steps\" is empty", a.input.display());
    }
    let mut times = Vec::with_capacity(steps.len());
    for (i, s) in steps.iter().enumerate() {
        times.push(s["t"].as_f64().with_context(|| format!("{}: steps[{i}].t is not a number", a.input.display()))?);
    }
    let last = *times.last().expect("non-empty");
    let wanted: Vec<f64> = if a.times.is_empty() {
        [0.0, 1.5, 3.0, 4.0].into_iter().filter(|t| *t <= last + 1e-9).collect()
    } else {
        a.times.clone()
    };
    let chosen = nearest(&times, &wanted);
    let mut mixtures = Vec::new();
    for &i in &chosen {
        let m = gmm_core::Mixture::from_json_value(steps[i]["mixture"].clone())
            .with_context(|| format!("{}: steps[{i}].mixture", a.input.display()))?;
        if m.dim() != scn.initial.dim() {
            bail!("{}: steps[{i}] has {} dimensions, the scenario {}", a.input.display(), m.dim(), scn.initial.dim());
        }
        mixtures.push(m);
    }
    let scene = SceneOverlay::from_scenario(scn);
    let window = mixtures.iter().try_fold(Extent::around_scene(&scene), |e, m| -> Result<Extent> {
        Ok(e.include_mixture(&m.marginal(&scn.position_dims)?, 3.0))
    })?;
    let grids = mixtures
        .iter()
        .map(|m| position_density(m, scn.position_dims, window, 300, 300))
        .collect::<Result<Vec<_>>>()?;
    let panels: Vec<DensityPanel<'_>> = chosen
        .iter()
        .zip(&grids)
        .map(|(&i, g)| DensityPanel {
            t: times[i],
            grid: g,
            collision_probability: steps[i]["collision_probability"].as_f64(),
            position: None,
        })
        .collect();
    let path = a.out.join("prediction.png");
    density_heatmaps(&path, &panels, &scene, &[], ColourScale::Linear)?;
    Ok(path)
}

/// Sample positions grouped by reported time.
type Groups = (Vec<f64>, Vec<Vec<[f64; 2]>>);

/// Reads `sample,k,t,<states>` rows: positions grouped by time.
fn read_samples(path: &Path, dims: [usize; 2]) -> Result<Groups> {
    let text = read_text(path)?;
    let at = |e: hilcps_dynamics::DynamicsError| anyhow::anyhow!("{}: {e}", path.display());
    let table = CsvTable::parse(&text).map_err(at)?;
    let h = table.header();
    if h.len() < 3 + dims[0].max(dims[1]) + 1 || h[..3] != ["sample", "k", "t"] {
        bail!("{}: line 1: expected a header sample,k,t,<states> (from hilcps simulate)", path.display());
    }
    let t = table.numbers(2).map_err(at)?;
    let (x, y) = (table.numbers(3 + dims[0]).map_err(at)?, table.numbers(3 + dims[1]).map_err(at)?);
    let mut times: Vec<f64> = Vec::new();
    let mut groups: Vec<Vec<[f64; 2]>> = Vec::new();
    for r in 0..table.len() {
        let g = match times.iter().position(|&s| s == t[r]) {
            Some(g) => g,
            None => {
                times.push(t[r]);
                groups.push(Vec::new());
                times.len() - 1
            }
        };
        groups[g].push([x[r], y[r]]);
    }
    if times.is_empty() {
        bail!("{}: no samples", path.display());
    }
    Ok((times, groups))
}

fn plot_samples(a: &Args, scn: &hilcps_dynamics::Scenario) -> Result<PathBuf> {
    let (times, groups) = read_samples(&a.input, scn.position_dims)?;
    let chosen = if a.times.is_empty() { (0..times.len()).collect() } else { nearest(&times, &a.times) };
    let scene = SceneOverlay::from_scenario(scn);
    let window =
        chosen.iter().flat_map(|&i| groups[i].iter()).fold(Extent::around_scene(&scene), |e, p| e.include_point(*p));
    let hulls: Vec<Vec<[f64; 2]>> = chosen.iter().map(|&i| convex_hull(&groups[i])).collect();
    let panels: Vec<HdrPanel<'_>> = chosen
        .iter()
        .zip(&hulls)
        .map(|(&i, h)| HdrPanel { t: times[i], window, grid: None, levels: &[], samples: &groups[i], hull: h })
        .collect();
    let path = a.out.join("samples.png");
    hdr_vs_hull(&path, &panels, &scene)?;
    Ok(path)
}
