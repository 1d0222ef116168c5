//! Curves on the unit square: the calibration reliability diagram (observed against
//! nominal coverage) and ROC curves of alarms.

use super::layout::{Glyph, KEY_HEIGHT, draw_key, draw_title};
use super::{FONT, Figure, Target, fmt_tick, pe, save};
use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One curve: its label in the key and its points `(x, y)`, both in `[0, 1]`.
#[derive(Debug, Clone, Copy)]
pub struct Curve<'a> {
    /// The key's label.
    pub label: &'a str,
    /// The points, in drawing order.
    pub points: &'a [(f64, f64)],
}

/// A unit-square chart's text.
#[derive(Debug, Clone, Copy)]
pub struct UnitChart<'a> {
    /// The title.
    pub title: &'a str,
    /// The x axis's name.
    pub x: &'a str,
    /// The y axis's name.
    pub y: &'a str,
    /// Whether to draw the diagonal `y = x` (perfect calibration, a chance ROC).
    pub diagonal: bool,
}

/// Curve colours, in order.
const COLOURS: [RGBColor; 5] = [
    RGBColor(200, 60, 0),
    RGBColor(33, 113, 181),
    RGBColor(0, 150, 136),
    RGBColor(120, 120, 120),
    RGBColor(8, 48, 107),
];

struct Fig<'a> {
    chart: UnitChart<'a>,
    curves: &'a [Curve<'a>],
}

/// The curves on the unit square to `path` (PNG, or SVG for a `.svg` name), with
/// markers at their points and a key naming them.
pub fn unit_curves(path: &Path, chart: UnitChart<'_>, curves: &[Curve<'_>]) -> Result<()> {
    if curves.is_empty() {
        bail!("no curves to draw");
    }
    if let Some(c) = curves.iter().find(|c| c.points.iter().any(|p| !(p.0.is_finite() && p.1.is_finite()))) {
        bail!("the curve {:?} has a non-finite point", c.label);
    }
    save(&Fig { chart, curves }, path)
}

impl Figure for Fig<'_> {
    fn size(&self) -> (u32, u32) {
        (980, 40 + KEY_HEIGHT + 720)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _target: Target) -> Result<()> {
        let (title, body) = root.split_vertically(40);
        let (key, body) = body.split_vertically(KEY_HEIGHT);
        draw_title(&title, self.chart.title, 20)?;
        let mut items: Vec<(Glyph, String)> = self
            .curves
            .iter()
            .enumerate()
            .map(|(i, c)| (Glyph::Line(COLOURS[i % COLOURS.len()].to_rgba(), 3, false), c.label.to_string()))
            .collect();
        if self.chart.diagonal {
            items.push((Glyph::Line(BLACK.to_rgba(), 1, true), "y = x".into()));
        }
        draw_key(&key, &items, None)?;
        let mut chart = pe(ChartBuilder::on(&body)
            .margin(15)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0))?;
        pe(chart
            .configure_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(220, 220, 220))
            .x_desc(self.chart.x)
            .y_desc(self.chart.y)
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| fmt_tick(*v))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .draw())?;
        if self.chart.diagonal {
            pe(chart.draw_series(DashedLineSeries::new([(0.0, 0.0), (1.0, 1.0)], 8, 6, BLACK.stroke_width(1))))?;
        }
        for (i, c) in self.curves.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            pe(chart.draw_series(LineSeries::new(c.points.iter().copied(), colour.stroke_width(3))))?;
            pe(chart.draw_series(c.points.iter().map(|&(x, y)| Circle::new((x, y), 3, colour.filled()))))?;
        }
        Ok(())
    }
}
