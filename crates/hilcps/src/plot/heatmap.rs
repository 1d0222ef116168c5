//! Fig. 4: the predicted position density as a heat map at several times.

use super::layout::{
    Glyph, KEY_HEIGHT, chart_builder, draw_key, draw_title, nice_ticks, panel_cell, panel_grid, split_panel,
};
use super::scene::{
    Extent, SceneOverlay, SceneStyle, draw_danger_zone, draw_lanes, draw_obstacle, draw_start, draw_touch_pad,
};
use super::{FONT, Figure, Target, fmt_prob, fmt_tick, fmt_ticks, fmt_time, pe, save, viridis};
use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use reach_predict::analysis::DensityGrid;
use std::path::Path;

/// How densities map to colours (viridis: dark is low, yellow is high).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColourScale {
    /// Linear from 0 to the panel's largest value.
    Linear,
    /// `log10` of the density over the top `decades` decades below the panel's
    /// largest value; lower values take the lowest colour.
    Log {
        /// How many decades the colour bar spans (e.g. 4).
        decades: f64,
    },
}

/// One panel of Fig. 4.
#[derive(Debug, Clone, Copy)]
pub struct DensityPanel<'a> {
    /// Time, seconds (titles the panel).
    pub t: f64,
    /// The position density ([`super::position_density`]); its rectangle is the panel's
    /// window.
    pub grid: &'a DensityGrid,
    /// The danger zone's predicted probability, shown in the title when given.
    pub collision_probability: Option<f64>,
    /// The true position at `t` (a black dot), when known.
    pub position: Option<[f64; 2]>,
}

struct Fig<'a> {
    panels: &'a [DensityPanel<'a>],
    scene: &'a SceneOverlay,
    trajectory: &'a [[f64; 2]],
    scale: ColourScale,
    cell: (u32, u32),
    extents: Vec<Extent>,
}

/// At most this many heat-map cells each way in SVG (blocks of grid cells are
/// averaged), to keep the files small.
const SVG_CELLS: usize = 120;

/// Width of the colour-bar strip.
const BAR_WIDTH: u32 = 120;

/// Fig. 4 to `path` (PNG, or SVG for a `.svg` name): one panel per entry of `panels`
/// (laid out in a near-square grid; pass one panel per call for one file each), each
/// a heat map of its density grid with a colour bar, the scene's lanes (white, the
/// inner ones dashed), obstacle (grey box), danger zone (red outline), landing pad and
/// start (red circle), the true `trajectory` (grey line, may be empty), the true
/// position at that time (black dot), components too narrow for the grid (white
/// rings; see [`DensityGrid`]) and, in the title, the time and collision
/// probability. A key above the panels names the symbols. Metres on both axes at
/// equal scale.
pub fn density_heatmaps(
    path: &Path,
    panels: &[DensityPanel<'_>],
    scene: &SceneOverlay,
    trajectory: &[[f64; 2]],
    scale: ColourScale,
) -> Result<()> {
    if panels.is_empty() {
        bail!("no density panels to draw");
    }
    if let ColourScale::Log { decades } = scale
        && !(decades > 0.0 && decades.is_finite())
    {
        bail!("the log colour scale needs a positive number of decades, got {decades}");
    }
    for p in panels {
        let g = p.grid;
        if g.log_density.len() != g.nx * g.ny {
            bail!("the density grid at t = {} has {} values for {} x {} cells", p.t, g.log_density.len(), g.nx, g.ny);
        }
    }
    let extents: Vec<Extent> = panels.iter().map(|p| Extent::new(p.grid.x, p.grid.y)).collect();
    let cell = panel_cell(&extents, BAR_WIDTH);
    save(&Fig { panels, scene, trajectory, scale, cell, extents }, path)
}

impl Figure for Fig<'_> {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = panel_grid(self.panels.len(), &self.extents);
        (self.cell.0 * cols as u32, KEY_HEIGHT + self.cell.1 * rows as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, target: Target) -> Result<()> {
        let (key, body) = root.split_vertically(KEY_HEIGHT);
        draw_key(&key, &self.key(), Some(viridis(0.0)))?;
        let (rows, cols) = panel_grid(self.panels.len(), &self.extents);
        let areas = body.split_evenly((rows, cols));
        for (p, area) in self.panels.iter().zip(&areas) {
            self.draw_panel(p, area, target)?;
        }
        Ok(())
    }
}

const TRAJECTORY: RGBColor = RGBColor(190, 190, 190);

impl Fig<'_> {
    fn key(&self) -> Vec<(Glyph, String)> {
        let s = self.scene;
        let mut k = Vec::new();
        if s.start.is_some() {
            k.push((Glyph::Ring(RED.to_rgba(), 6), "start".to_string()));
        }
        if self.trajectory.len() >= 2 {
            k.push((Glyph::Line(TRAJECTORY.to_rgba(), 2, false), "true trajectory".into()));
        }
        if self.panels.iter().any(|p| p.position.is_some()) {
            k.push((Glyph::Dot(BLACK.to_rgba(), 4, true), "position at t".into()));
        }
        if s.obstacle.is_some() {
            k.push((Glyph::Fill(super::scene::OBSTACLE_GREY.to_rgba()), "obstacle".into()));
        }
        if s.danger_zone.is_some() {
            k.push((Glyph::Outline(RED.to_rgba()), "danger zone".into()));
        }
        if s.touch_pad.is_some() {
            k.push((Glyph::Fill(super::scene::PAD_COLOUR.to_rgba()), "landing pad".into()));
        }
        if !s.lanes.is_empty() {
            k.push((Glyph::Line(WHITE.to_rgba(), 2, false), "lanes".into()));
        }
        if self.panels.iter().any(|p| !p.grid.widened.is_empty()) {
            k.push((Glyph::Ring(WHITE.to_rgba(), 5), "point mass".into()));
        }
        k
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        p: &DensityPanel<'_>,
        area: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> Result<()> {
        let g = p.grid;
        let e = Extent::new(g.x, g.y);
        let parts = split_panel(area, &e, BAR_WIDTH);
        let mut text = format!("t = {}", fmt_time(p.t));
        if let Some(pc) = p.collision_probability {
            text.push_str(&format!(",  P(collision) = {}", fmt_prob(pc)));
        }
        draw_title(&parts.title, &text, 19)?;

        let mut chart = pe(chart_builder(&parts.chart).build_cartesian_2d(e.x[0]..e.x[1], e.y[0]..e.y[1]))?;
        pe(chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.scene.axis_name(0))
            .y_desc(self.scene.axis_name(1))
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| fmt_tick(*v))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw())?;

        // Heat map: one rectangle a cell (blocks of cells in SVG, to keep files small).
        let max = g.max_density();
        let block = match target {
            Target::Png => 1,
            Target::Svg => g.nx.max(g.ny).div_ceil(SVG_CELLS),
        };
        let [dx, dy] = g.cell();
        let mut rects = Vec::new();
        for j0 in (0..g.ny).step_by(block) {
            let j1 = (j0 + block).min(g.ny);
            // Runs of equal colour along a row are one rectangle.
            let mut run: Option<(usize, RGBColor)> = None;
            let flush = |start: usize, end: usize, c: RGBColor, rects: &mut Vec<Rectangle<(f64, f64)>>| {
                let (x0, y0) = (e.x[0] + start as f64 * dx, e.y[0] + j0 as f64 * dy);
                let (x1, y1) = (e.x[0] + end as f64 * dx, e.y[0] + j1 as f64 * dy);
                rects.push(Rectangle::new([(x0, y0), (x1, y1)], c.filled()));
            };
            for i0 in (0..g.nx).step_by(block) {
                let i1 = (i0 + block).min(g.nx);
                let mut sum = 0.0;
                for j in j0..j1 {
                    for i in i0..i1 {
                        sum += g.density(i, j);
                    }
                }
                let c = viridis(self.unit(sum / ((i1 - i0) * (j1 - j0)) as f64, max));
                match run {
                    Some((_, rc)) if rc == c => {}
                    Some((start, rc)) => {
                        flush(start, i0, rc, &mut rects);
                        run = Some((i0, c));
                    }
                    None => run = Some((i0, c)),
                }
            }
            if let Some((start, rc)) = run {
                flush(start, g.nx, rc, &mut rects);
            }
        }
        pe(chart.draw_series(rects))?;

        draw_touch_pad(&mut chart, self.scene, &e)?;
        draw_obstacle(&mut chart, self.scene, &e, SceneStyle::OnHeatmap)?;
        draw_danger_zone(&mut chart, self.scene, &e)?;
        draw_lanes(&mut chart, self.scene, &e, WHITE)?;
        let traj: Vec<(f64, f64)> =
            self.trajectory.iter().filter(|q| q[0].is_finite() && q[1].is_finite()).map(|q| (q[0], q[1])).collect();
        if traj.len() >= 2 {
            pe(chart.draw_series(LineSeries::new(traj, TRAJECTORY.stroke_width(2))))?;
        }
        for w in &g.widened {
            pe(chart.draw_series([Circle::new((w[0], w[1]), 5, WHITE.stroke_width(2))]))?;
        }
        draw_start(&mut chart, self.scene)?;
        if let Some(q) = p.position {
            pe(chart.draw_series([
                Circle::new((q[0], q[1]), 6, WHITE.filled()),
                Circle::new((q[0], q[1]), 4, BLACK.filled()),
            ]))?;
        }

        self.draw_bar(&parts.right, parts.plot_rows, max)
    }

    /// The colour coordinate of `v` in `[0, 1]`.
    fn unit(&self, v: f64, max: f64) -> f64 {
        if !(max > 0.0) || !v.is_finite() || v <= 0.0 {
            return 0.0;
        }
        match self.scale {
            ColourScale::Linear => v / max,
            ColourScale::Log { decades } => 1.0 + (v / max).log10() / decades,
        }
    }

    /// The colour bar, its plot-aligned rows `(top, h)`, ticks at round values.
    fn draw_bar<DB: DrawingBackend>(&self, bar: &DrawingArea<DB, Shift>, (top, h): (u32, u32), max: f64) -> Result<()> {
        let (bw, bh) = bar.dim_in_pixel();
        let area = bar.margin(top, bh.saturating_sub(top + h), 4, 0);
        let width = 20u32.min(bw);
        let (strip, labels) = area.split_horizontally(width);
        let steps = h.max(2);
        for s in 0..steps {
            let u = (steps - 1 - s) as f64 / (steps - 1) as f64;
            pe(strip.draw(&Rectangle::new([(0, s as i32), (width as i32, s as i32 + 1)], viridis(u).filled())))?;
        }
        pe(strip.draw(&Rectangle::new([(0, 0), (width as i32 - 1, h as i32 - 1)], BLACK.stroke_width(1))))?;
        let style = (FONT, 13).into_text_style(&labels).pos(Pos::new(HPos::Left, VPos::Center));
        let max = if max > 0.0 { max } else { 1.0 };
        // Ticks as (position in [0, 1], label).
        let ticks: Vec<(f64, String)> = match self.scale {
            ColourScale::Linear => {
                let v = nice_ticks(0.0, max, 5);
                v.iter().map(|v| v / max).zip(fmt_ticks(&v)).collect()
            }
            ColourScale::Log { decades } => {
                let lo = max.log10() - decades;
                let step = (decades / 5.0).ceil().max(1.0);
                let mut t = Vec::new();
                let mut k = max.log10().floor();
                while k >= lo - 1e-9 {
                    t.push(((k - lo) / decades, format!("1e{k:.0}")));
                    k -= step;
                }
                t
            }
        };
        for (u, text) in ticks {
            let y = ((1.0 - u) * (h as f64 - 1.0)).round() as i32;
            pe(labels.draw(&PathElement::new([(-5, y), (2, y)], BLACK)))?;
            pe(labels.draw_text(&text, &style, (5, y)))?;
        }
        let desc = (FONT, 14)
            .into_text_style(&labels)
            .transform(FontTransform::Rotate90)
            .pos(Pos::new(HPos::Center, VPos::Center));
        pe(labels.draw_text("density [1/m²]", &desc, (62, h as i32 / 2)))?;
        Ok(())
    }
}
