//! Scenario geometry in position coordinates, and the plotted window.

use super::pe;
use anyhow::Result;
use gmm_core::{BoxRegion, Mixture};
use hilcps_dynamics::Scenario;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// An axis-aligned rectangle in the position plane, metres. Bounds may be infinite
/// (a box that does not constrain one of the position coordinates); drawing clips
/// them to the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// `[min, max]` of the horizontal coordinate.
    pub x: [f64; 2],
    /// `[min, max]` of the vertical coordinate.
    pub y: [f64; 2],
}

impl Rect {
    /// The part of a box over the position dimensions `dims`: a coordinate the box
    /// does not name is unbounded. `None` when the box constrains no position
    /// dimension at all.
    pub fn from_box(b: &BoxRegion, dims: [usize; 2]) -> Option<Rect> {
        let bound = |d: usize| b.dims().iter().position(|&k| k == d).map(|i| [b.lower()[i], b.upper()[i]]);
        let (x, y) = (bound(dims[0]), bound(dims[1]));
        if x.is_none() && y.is_none() {
            return None;
        }
        let all = [f64::NEG_INFINITY, f64::INFINITY];
        Some(Rect { x: x.unwrap_or(all), y: y.unwrap_or(all) })
    }

    /// This rectangle clipped to the window; `None` when they do not overlap.
    pub fn clip(&self, e: &Extent) -> Option<Rect> {
        let x = [self.x[0].max(e.x[0]), self.x[1].min(e.x[1])];
        let y = [self.y[0].max(e.y[0]), self.y[1].min(e.y[1])];
        (x[0] <= x[1] && y[0] <= y[1]).then_some(Rect { x, y })
    }
}

/// What the figures draw of a scenario, in position coordinates (metres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneOverlay {
    /// Horizontal positions of the lane lines. The outermost two are drawn solid, the
    /// ones between dotted (the centre line the pilot follows).
    pub lanes: Vec<f64>,
    /// The obstacle (a grey box).
    pub obstacle: Option<Rect>,
    /// The danger zone (a red outline).
    pub danger_zone: Option<Rect>,
    /// The landing pad (a dark bar).
    pub touch_pad: Option<Rect>,
    /// The start position (a red circle).
    pub start: Option<[f64; 2]>,
    /// The names of the two axes, with units.
    pub axis_names: [String; 2],
}

impl SceneOverlay {
    /// The overlay of a scenario: its lanes, obstacle, danger zone and start position
    /// (the start state, or the initial mixture's mean), over `position_dims`.
    pub fn from_scenario(s: &Scenario) -> SceneOverlay {
        let dims = s.position_dims;
        let start = s.start_state_or_mean();
        let names = s.state_names();
        let name = |d: usize| names.get(d).map(|n| format!("{n} [m]")).unwrap_or_else(|| format!("x{d} [m]"));
        SceneOverlay {
            lanes: s.lanes.clone(),
            obstacle: s.obstacle.as_ref().and_then(|b| Rect::from_box(b, dims)),
            danger_zone: s.danger_zone.as_ref().and_then(|b| Rect::from_box(b, dims)),
            touch_pad: s.touch_pad.as_ref().and_then(|b| Rect::from_box(b, dims)),
            start: (start.len() > dims[0].max(dims[1])).then(|| [start[dims[0]], start[dims[1]]]),
            axis_names: [name(dims[0]), name(dims[1])],
        }
    }

    /// Axis names, `x [m]` and `y [m]` when none were set.
    pub(crate) fn axis_name(&self, i: usize) -> String {
        if self.axis_names[i].is_empty() { ["x [m]", "y [m]"][i].to_string() } else { self.axis_names[i].clone() }
    }
}

/// The plotted window, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// `[min, max]` of the horizontal coordinate.
    pub x: [f64; 2],
    /// `[min, max]` of the vertical coordinate.
    pub y: [f64; 2],
}

impl Extent {
    /// A window; the bounds are sorted and a degenerate or non-finite range is widened
    /// to one metre about its centre.
    pub fn new(x: [f64; 2], y: [f64; 2]) -> Extent {
        Extent { x: fix_range(x), y: fix_range(y) }
    }

    /// The window covering the scene's lanes, finite box bounds (obstacle, danger zone,
    /// landing pad) and start, with a one-metre margin.
    pub fn around_scene(scene: &SceneOverlay) -> Extent {
        let mut e = Empty::default();
        for &l in &scene.lanes {
            e.x(l);
        }
        for r in [scene.obstacle, scene.danger_zone, scene.touch_pad].into_iter().flatten() {
            r.x.iter().for_each(|&v| e.x(v));
            r.y.iter().for_each(|&v| e.y(v));
        }
        if let Some(p) = scene.start {
            e.x(p[0]);
            e.y(p[1]);
        }
        e.finish(1.0)
    }

    /// This window grown to include `p` (ignored when not finite).
    pub fn include_point(mut self, p: [f64; 2]) -> Extent {
        if p[0].is_finite() {
            self.x = [self.x[0].min(p[0]), self.x[1].max(p[0])];
        }
        if p[1].is_finite() {
            self.y = [self.y[0].min(p[1]), self.y[1].max(p[1])];
        }
        self
    }

    /// This window grown to include each component of a 2-D mixture out to `sigmas`
    /// standard deviations along each axis (components of weight below `1e-4` are
    /// ignored). A mixture of another dimension leaves it as it is.
    pub fn include_mixture(mut self, m: &Mixture, sigmas: f64) -> Extent {
        if m.dim() != 2 {
            return self;
        }
        for (w, g) in m.weights().iter().zip(m.components()) {
            if *w < 1e-4 {
                continue;
            }
            let (mu, sx, sy) = (g.mean(), g.cov_entry(0, 0).max(0.0).sqrt(), g.cov_entry(1, 1).max(0.0).sqrt());
            self = self.include_point([mu[0] - sigmas * sx, mu[1] - sigmas * sy]);
            self = self.include_point([mu[0] + sigmas * sx, mu[1] + sigmas * sy]);
        }
        self
    }

    /// Width and height.
    pub fn span(&self) -> [f64; 2] {
        [self.x[1] - self.x[0], self.y[1] - self.y[0]]
    }
}

fn fix_range(r: [f64; 2]) -> [f64; 2] {
    let (a, b) = (r[0].min(r[1]), r[0].max(r[1]));
    if !a.is_finite() || !b.is_finite() {
        return [-1.0, 1.0];
    }
    if b - a < 1e-9 { [a - 0.5, b + 0.5] } else { [a, b] }
}

/// Running bounds.
#[derive(Default)]
struct Empty {
    x: Option<[f64; 2]>,
    y: Option<[f64; 2]>,
}

impl Empty {
    fn x(&mut self, v: f64) {
        grow(&mut self.x, v)
    }
    fn y(&mut self, v: f64) {
        grow(&mut self.y, v)
    }
    fn finish(self, margin: f64) -> Extent {
        let x = self.x.unwrap_or([-1.0, 1.0]);
        let y = self.y.unwrap_or([-1.0, 1.0]);
        Extent::new([x[0] - margin, x[1] + margin], [y[0] - margin, y[1] + margin])
    }
}

fn grow(r: &mut Option<[f64; 2]>, v: f64) {
    if v.is_finite() {
        *r = Some(match *r {
            None => [v, v],
            Some([a, b]) => [a.min(v), b.max(v)],
        });
    }
}

/// How the scene is drawn: over a dark heat map (white lanes) or over white (black).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SceneStyle {
    OnHeatmap,
    OnWhite,
}

pub(crate) type Chart2d<'a, 'b, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Lanes (solid outer, dotted inner).
pub(crate) fn draw_lanes<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, '_, DB>,
    scene: &SceneOverlay,
    e: &Extent,
    colour: RGBColor,
) -> Result<()> {
    let (lo, hi) = scene.lanes.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &l| (a.min(l), b.max(l)));
    for &l in &scene.lanes {
        if !(l >= e.x[0] && l <= e.x[1]) {
            continue;
        }
        let line = [(l, e.y[0]), (l, e.y[1])];
        if l == lo || l == hi {
            pe(chart.draw_series(LineSeries::new(line, colour.stroke_width(2))))?;
        } else {
            // Dashes of 8 px with 8 px gaps.
            pe(chart.draw_series(DashedLineSeries::new(line, 8, 8, colour.stroke_width(2))))?;
        }
    }
    Ok(())
}

/// Fill of the obstacle on heat maps.
pub(crate) const OBSTACLE_GREY: RGBColor = RGBColor(150, 150, 150);
/// Fill of the landing pad.
pub(crate) const PAD_COLOUR: RGBColor = RGBColor(90, 160, 230);

/// The landing pad: a filled bar.
pub(crate) fn draw_touch_pad<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, '_, DB>,
    scene: &SceneOverlay,
    e: &Extent,
) -> Result<()> {
    if let Some(r) = scene.touch_pad.and_then(|r| r.clip(e)) {
        pe(chart.draw_series([Rectangle::new([(r.x[0], r.y[0]), (r.x[1], r.y[1])], PAD_COLOUR.filled())]))?;
    }
    Ok(())
}

/// The obstacle: a grey box (filled on the heat map, outlined black on white).
pub(crate) fn draw_obstacle<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, '_, DB>,
    scene: &SceneOverlay,
    e: &Extent,
    style: SceneStyle,
) -> Result<()> {
    if let Some(r) = scene.obstacle.and_then(|r| r.clip(e)) {
        let corners = [(r.x[0], r.y[0]), (r.x[1], r.y[1])];
        match style {
            SceneStyle::OnHeatmap => {
                pe(chart.draw_series([Rectangle::new(corners, OBSTACLE_GREY.filled())]))?;
            }
            SceneStyle::OnWhite => {
                pe(chart.draw_series([Rectangle::new(corners, RGBColor(200, 200, 200).filled())]))?;
                pe(chart.draw_series([Rectangle::new(corners, BLACK.stroke_width(2))]))?;
            }
        }
    }
    Ok(())
}

/// The danger zone: a red outline.
pub(crate) fn draw_danger_zone<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, '_, DB>,
    scene: &SceneOverlay,
    e: &Extent,
) -> Result<()> {
    if let Some(r) = scene.danger_zone.and_then(|r| r.clip(e)) {
        let corners = [(r.x[0], r.y[0]), (r.x[1], r.y[1])];
        pe(chart.draw_series([Rectangle::new(corners, RED.stroke_width(2))]))?;
    }
    Ok(())
}

/// The start position: a hollow red circle.
pub(crate) fn draw_start<DB: DrawingBackend>(chart: &mut Chart2d<'_, '_, DB>, scene: &SceneOverlay) -> Result<()> {
    if let Some(p) = scene.start {
        pe(chart.draw_series([Circle::new((p[0], p[1]), 7, RED.stroke_width(3))]))?;
    }
    Ok(())
}
