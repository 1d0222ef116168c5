//! Fig. 5: highest-density-region contours against Monte-Carlo samples and their
//! convex hull.

use super::contour::contour_lines;
use super::layout::{Glyph, KEY_HEIGHT, chart_builder, draw_key, draw_title, panel_cell, panel_grid, split_panel};
use super::scene::{Extent, SceneOverlay, SceneStyle, draw_lanes, draw_obstacle};
use super::{FONT, Figure, Target, fmt_tick, fmt_time, pe, save};
use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use reach_predict::analysis::DensityGrid;
use std::path::Path;

/// One HDR level: the region `{ln density >= log_threshold}` holds `mass` of the
/// probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HdrLevel {
    /// The probability the region holds, in `(0, 1)` (labels the contour: `0.9` is `90 %`).
    pub mass: f64,
    /// The log-density threshold (ln 1/m²) whose level set bounds the region.
    pub log_threshold: f64,
}

/// One panel of Fig. 5.
#[derive(Debug, Clone, Copy)]
pub struct HdrPanel<'a> {
    /// Time, seconds (titles the panel).
    pub t: f64,
    /// The panel's window.
    pub window: Extent,
    /// The position density whose HDR levels are contoured (none: samples only).
    pub grid: Option<&'a DensityGrid>,
    /// The HDR levels to contour (on `grid`).
    pub levels: &'a [HdrLevel],
    /// Monte-Carlo sample positions (grey dots).
    pub samples: &'a [[f64; 2]],
    /// Vertices of the samples' convex hull, in order around it (red dashed polygon;
    /// may be empty).
    pub hull: &'a [[f64; 2]],
}

struct Fig<'a> {
    panels: &'a [HdrPanel<'a>],
    scene: &'a SceneOverlay,
    cell: (u32, u32),
    extents: Vec<Extent>,
    /// The distinct HDR masses over all panels, increasing: a level's colour is that
    /// of its mass here, so it is the same in every panel.
    masses: Vec<f64>,
}

/// Fig. 5 to `path` (PNG, or SVG for a `.svg` name): one panel per entry of `panels`
/// (a near-square grid), each with the level sets of the density at the given HDR
/// thresholds (one colour per level, from marching squares on the grid), the
/// Monte-Carlo samples as grey dots, their convex hull as a red dashed polygon, and
/// the scene's lanes and obstacle. A key above the panels names the symbols; a
/// level's colour follows its mass, the same in every panel. Metres on both axes at
/// equal scale.
pub fn hdr_vs_hull(path: &Path, panels: &[HdrPanel<'_>], scene: &SceneOverlay) -> Result<()> {
    if panels.is_empty() {
        bail!("no HDR panels to draw");
    }
    for p in panels {
        if let Some(g) = p.grid
            && g.log_density.len() != g.nx * g.ny
        {
            bail!("the density grid at t = {} has {} values for {} x {} cells", p.t, g.log_density.len(), g.nx, g.ny);
        }
        if !p.levels.is_empty() && p.grid.is_none() {
            bail!("HDR levels at t = {} without a density grid to contour", p.t);
        }
        if let Some(l) = p.levels.iter().find(|l| !(l.log_threshold.is_finite() && l.mass.is_finite())) {
            bail!("HDR level {l:?} at t = {} is not finite", p.t);
        }
    }
    let extents: Vec<Extent> = panels.iter().map(|p| p.window).collect();
    let cell = panel_cell(&extents, 20);
    let mut masses: Vec<f64> = panels.iter().flat_map(|p| p.levels.iter().map(|l| l.mass)).collect();
    masses.sort_by(f64::total_cmp);
    masses.dedup();
    save(&Fig { panels, scene, cell, extents, masses }, path)
}

/// Contour colours, one per level in order (dark blue to orange), cycling.
const LEVEL_COLOURS: [RGBColor; 6] = [
    RGBColor(8, 48, 107),
    RGBColor(33, 113, 181),
    RGBColor(0, 150, 136),
    RGBColor(120, 170, 30),
    RGBColor(230, 150, 0),
    RGBColor(200, 60, 0),
];

impl Figure for Fig<'_> {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = panel_grid(self.panels.len(), &self.extents);
        (self.cell.0 * cols as u32, KEY_HEIGHT + self.cell.1 * rows as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _target: Target) -> Result<()> {
        let (key, body) = root.split_vertically(KEY_HEIGHT);
        draw_key(&key, &self.key(), None)?;
        let (rows, cols) = panel_grid(self.panels.len(), &self.extents);
        let areas = body.split_evenly((rows, cols));
        for (p, area) in self.panels.iter().zip(&areas) {
            self.draw_panel(p, area)?;
        }
        Ok(())
    }
}

const SAMPLE_GREY: RGBColor = RGBColor(120, 120, 120);

/// A panel's title names what it draws: HDR contours, the hull, the samples.
fn panel_title(p: &HdrPanel<'_>) -> String {
    let mut parts = Vec::new();
    if !p.levels.is_empty() {
        parts.push("HDR contours");
    }
    if p.hull.len() >= 2 {
        parts.push("Monte-Carlo hull");
    } else if !p.samples.is_empty() {
        parts.push("Monte-Carlo samples");
    }
    let n = if p.samples.is_empty() { String::new() } else { format!(" ({} samples)", p.samples.len()) };
    let what = if parts.is_empty() { "positions".to_string() } else { parts.join(" vs ") };
    format!("t = {}: {what}{n}", fmt_time(p.t))
}

impl Fig<'_> {
    fn colour(&self, mass: f64) -> RGBColor {
        let k = self.masses.iter().position(|m| *m == mass).unwrap_or(0);
        LEVEL_COLOURS[k % LEVEL_COLOURS.len()]
    }

    fn key(&self) -> Vec<(Glyph, String)> {
        let mut k: Vec<(Glyph, String)> = self
            .masses
            .iter()
            .map(|&m| (Glyph::Line(self.colour(m).to_rgba(), 2, false), format!("HDR {} %", fmt_tick(100.0 * m))))
            .collect();
        if self.panels.iter().any(|p| !p.samples.is_empty()) {
            k.push((Glyph::Dot(SAMPLE_GREY.to_rgba(), 2, false), "Monte-Carlo samples".into()));
        }
        if self.panels.iter().any(|p| p.hull.len() >= 2) {
            k.push((Glyph::Line(RED.to_rgba(), 2, true), "convex hull of the samples".into()));
        }
        if self.scene.obstacle.is_some() {
            k.push((Glyph::Fill(RGBColor(200, 200, 200).to_rgba()), "obstacle".into()));
        }
        if !self.scene.lanes.is_empty() {
            k.push((Glyph::Line(BLACK.to_rgba(), 2, false), "lanes".into()));
        }
        k
    }

    fn draw_panel<DB: DrawingBackend>(&self, p: &HdrPanel<'_>, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let e = p.window;
        let parts = split_panel(area, &e, 20);
        draw_title(&parts.title, &panel_title(p), 18)?;
        let mut chart = pe(chart_builder(&parts.chart).build_cartesian_2d(e.x[0]..e.x[1], e.y[0]..e.y[1]))?;
        pe(chart
            .configure_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(225, 225, 225))
            .x_desc(self.scene.axis_name(0))
            .y_desc(self.scene.axis_name(1))
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| fmt_tick(*v))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw())?;

        draw_obstacle(&mut chart, self.scene, &e, SceneStyle::OnWhite)?;
        draw_lanes(&mut chart, self.scene, &e, BLACK)?;

        let inside = |q: &&[f64; 2]| q[0] >= e.x[0] && q[0] <= e.x[1] && q[1] >= e.y[0] && q[1] <= e.y[1];
        let dots = p.samples.iter().filter(inside).map(|q| Circle::new((q[0], q[1]), 1, SAMPLE_GREY.filled()));
        pe(chart.draw_series(dots))?;

        if p.hull.len() >= 2 {
            let mut ring: Vec<(f64, f64)> = p.hull.iter().map(|q| (q[0], q[1])).collect();
            ring.push(ring[0]);
            pe(chart.draw_series(DashedLineSeries::new(ring, 10, 6, RED.stroke_width(2))))?;
        }

        for (level, grid) in p.levels.iter().zip(std::iter::repeat(p.grid).flatten()) {
            let colour = self.colour(level.mass);
            let lines = contour_lines(grid, level.log_threshold);
            let series = lines.into_iter().map(|l| {
                PathElement::new(l.into_iter().map(|q| (q[0], q[1])).collect::<Vec<_>>(), colour.stroke_width(2))
            });
            pe(chart.draw_series(series))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::scene::Extent;

    #[test]
    fn a_panel_title_names_only_what_it_draws() {
        let grid = DensityGrid::from_fn([0.0, 1.0], [0.0, 1.0], 2, 2, |_, _| 0.0).unwrap();
        let levels = [HdrLevel { mass: 0.9, log_threshold: -0.5 }];
        let samples = [[0.1, 0.2], [0.3, 0.4], [0.2, 0.9]];
        let window = Extent::new([0.0, 1.0], [0.0, 1.0]);
        let panel = |levels, samples, hull| HdrPanel { t: 1.5, window, grid: Some(&grid), levels, samples, hull };
        assert_eq!(
            panel_title(&panel(&levels, &samples, &samples)),
            "t = 1.5 s: HDR contours vs Monte-Carlo hull (3 samples)"
        );
        assert_eq!(panel_title(&panel(&[], &samples, &[])), "t = 1.5 s: Monte-Carlo samples (3 samples)");
        assert_eq!(panel_title(&panel(&levels, &[], &[])), "t = 1.5 s: HDR contours");
    }
}
