//! The paper's figures, drawn with [`plotters`].
//!
//! Each figure is a function of plain data, so the demo, `hilcps plot` and
//! `cargo xtask validate --figures DIR` draw the same pictures:
//!
//! - [`gmr_bands`] (Fig. 3): the GMR mean and 1/2/3-sigma bands of each input over
//!   time, with training input logs overlaid.
//! - [`density_heatmaps`] (Fig. 4): the predicted position density at several times,
//!   with the scenario's lanes, obstacle, danger zone, start, a true trajectory and
//!   the collision probability.
//! - [`hdr_vs_hull`] (Fig. 5): highest-density-region contours (our own marching
//!   squares, [`contour_lines`]) over Monte-Carlo samples and their convex hull.
//! - [`unit_curves`]: curves on the unit square, for the calibration reliability
//!   diagram and the alarms' ROC curves.
//!
//! Helpers: [`position_density`] evaluates a mixture's 2-D position marginal on
//! `reach_predict`'s one [`DensityGrid`] (the grid HDR areas are counted on, too);
//! [`SceneOverlay`] holds the scenario geometry in position
//! coordinates; [`Extent`] is the plotted window in metres.
//!
//! **Output.** The file name's extension picks the format: `.svg` writes SVG (text as
//! SVG `<text>`), anything else PNG. Files are written whole or not at all
//! ([`crate::files::write_atomic`]).
//!
//! **Text.** Text is rasterised by plotters' `ab_glyph` backend from DejaVu Sans, which
//! is committed under `crates/hilcps/assets/fonts/` (Bitstream Vera licence, see
//! `LICENSE-DejaVu.txt` there) and embedded in the binary; no system font or
//! fontconfig is needed. [`register_fonts`] registers it (every figure function
//! calls it).

mod contour;
mod curves;
mod gmr_bands;
mod hdr;
mod heatmap;
mod layout;
mod scene;

pub use contour::{contour_lines, contour_segments};
pub use curves::{Curve, UnitChart, unit_curves};
pub use gmr_bands::{InputLog, gmr_bands};
pub use hdr::{HdrLevel, HdrPanel, hdr_vs_hull};
pub use heatmap::{ColourScale, DensityPanel, density_heatmaps};
pub use scene::{Extent, Rect, SceneOverlay};

pub use reach_predict::analysis::DensityGrid;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// DejaVu Sans 2.37 (Bitstream Vera licence; see `assets/fonts/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The font family every figure uses (registered by [`register_fonts`]).
pub const FONT: &str = "sans-serif";

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` (and `serif`,
/// `monospace`) family. Idempotent and cheap after the first call; every figure
/// function calls it, so callers need it only to draw with plotters themselves.
pub fn register_fonts() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        ["sans-serif", "serif", "monospace"]
            .iter()
            .all(|name| plotters::style::register_font(name, FontStyle::Normal, DEJAVU_SANS).is_ok())
    });
    if ok { Ok(()) } else { Err(anyhow!("the embedded font DejaVuSans.ttf could not be parsed")) }
}

/// Which backend a figure is being drawn on: heat maps draw fewer cells into SVG.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Target {
    Png,
    Svg,
}

/// Something that can draw itself on any plotters backend.
pub(crate) trait Figure {
    /// Size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws onto `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, target: Target) -> Result<()>;
}

/// Turns a plotters error (whose types differ per backend) into `anyhow`.
pub(crate) fn pe<T, E: std::fmt::Debug>(r: std::result::Result<T, E>) -> Result<T> {
    r.map_err(|e| anyhow!("drawing failed: {e:?}"))
}

/// Draws `fig` and writes it to `path` atomically: SVG when the extension is `svg`,
/// PNG otherwise.
pub(crate) fn save(fig: &impl Figure, path: &Path) -> Result<()> {
    register_fonts()?;
    let (w, h) = fig.size();
    let is_svg = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let bytes = if is_svg {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            pe(root.fill(&WHITE))?;
            fig.draw(&root, Target::Svg)?;
            pe(root.present())?;
        }
        text.into_bytes()
    } else {
        let mut rgb = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            pe(root.fill(&WHITE))?;
            fig.draw(&root, Target::Png)?;
            pe(root.present())?;
        }
        encode_png(&rgb, w, h)?
    };
    crate::files::write_atomic(path, &bytes).with_context(|| format!("cannot save the figure {}", path.display()))
}

/// PNG bytes of an 8-bit RGB buffer.
fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        let mut writer = enc.write_header().context("PNG header")?;
        writer.write_image_data(rgb).context("PNG data")?;
    }
    Ok(out)
}

/// Viridis, sampled at 9 points (matplotlib's, perceptually uniform, dark = low).
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The viridis colour at `u` in `[0, 1]` (clamped; NaN is the low end).
pub fn viridis(u: f64) -> RGBColor {
    let u = if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) };
    let s = u * (VIRIDIS.len() - 1) as f64;
    let i = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// `t` for titles: `1.5 s`, `0 s`, `4.48 s`.
pub(crate) fn fmt_time(t: f64) -> String {
    let s = format!("{t:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s} s")
}

/// A probability for titles: fixed for ordinary values, scientific below 1e-3.
pub(crate) fn fmt_prob(p: f64) -> String {
    if p == 0.0 {
        "0".into()
    } else if p.abs() < 1e-3 {
        format!("{p:.2e}")
    } else {
        format!("{p:.4}")
    }
}

/// Tick labels: as few decimals as the step needs (rounding noise such as `1e-16`
/// in place of 0 prints as 0).
pub(crate) fn fmt_tick(v: f64) -> String {
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Labels for a set of tick values: the fewest decimals (up to 6) that keep them
/// distinct and exact, scientific notation when none exceeds `1e-3` in magnitude.
pub(crate) fn fmt_ticks(values: &[f64]) -> Vec<String> {
    let big = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let exact = |l: &[String]| {
        distinct(l) && values.iter().zip(l).all(|(v, s)| s.parse::<f64>().is_ok_and(|p| (p - v).abs() <= 1e-9 * big))
    };
    if big > 0.0 && big <= 1e-3 {
        for d in 0..=4 {
            let l: Vec<String> =
                values.iter().map(|v| if *v == 0.0 { "0".into() } else { format!("{v:.d$e}") }).collect();
            if exact(&l) {
                return l;
            }
        }
    }
    for d in 0..=6 {
        let l: Vec<String> = values.iter().map(|v| fmt_tick_decimals(*v, d)).collect();
        if exact(&l) {
            return l;
        }
    }
    values.iter().map(|v| fmt_tick(*v)).collect()
}

fn fmt_tick_decimals(v: f64, d: usize) -> String {
    if v.abs() < 1e-12 { "0".into() } else { format!("{v:.d$}") }
}

fn distinct(l: &[String]) -> bool {
    l.iter().enumerate().all(|(i, a)| l[i + 1..].iter().all(|b| a != b))
}

/// Rows and columns for `n` panels: near-square, wider than tall.
pub(crate) fn grid_shape(n: usize) -> (usize, usize) {
    let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
    (n.div_ceil(cols).max(1), cols)
}

#[cfg(test)]
mod tests;

/// The marginal of `mixture` over `dims` (two state coordinates, e.g. a scenario's
/// `position_dims`) on an `nx x ny` grid over `extent`.
pub fn position_density(
    mixture: &gmm_core::Mixture,
    dims: [usize; 2],
    extent: Extent,
    nx: usize,
    ny: usize,
) -> Result<DensityGrid> {
    Ok(DensityGrid::of_marginal(mixture, dims, extent.x, extent.y, nx, ny)?)
}
