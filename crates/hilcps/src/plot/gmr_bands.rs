//! Fig. 3: the GMR mean and 1/2/3-sigma bands of each input over time, with training
//! input logs overlaid.

use super::layout::{Glyph, KEY_HEIGHT, draw_key, draw_title};
use super::{FONT, Figure, Target, fmt_tick, pe, save};
use anyhow::{Result, bail};
use gmr::Band;
use hilcps_dynamics::LogRow;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One logged trial's inputs: `inputs[j][i]` is input `j` at time `t[i]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InputLog {
    /// Times, seconds.
    pub t: Vec<f64>,
    /// One series per input, each as long as `t`.
    pub inputs: Vec<Vec<f64>>,
}

impl InputLog {
    /// One log per trial, in order of first appearance, from parsed log rows.
    pub fn from_rows(rows: &[LogRow]) -> Vec<InputLog> {
        let mut order: Vec<usize> = Vec::new();
        let mut logs: Vec<InputLog> = Vec::new();
        for r in rows {
            let k = match order.iter().position(|&t| t == r.trial) {
                Some(k) => k,
                None => {
                    order.push(r.trial);
                    logs.push(InputLog { t: Vec::new(), inputs: vec![Vec::new(); r.input.len()] });
                    logs.len() - 1
                }
            };
            logs[k].t.push(r.t);
            for (s, &u) in logs[k].inputs.iter_mut().zip(&r.input) {
                s.push(u);
            }
        }
        logs
    }
}

const GREEN: RGBColor = RGBColor(0, 128, 0);
const LOG_BLUE: RGBColor = RGBColor(40, 90, 220);
/// The bands, widest first so the narrower ones shade darker on top: `(n, opacity)`.
const BANDS: [(f64, f64); 3] = [(3.0, 0.15), (2.0, 0.2), (1.0, 0.3)];

struct Fig<'a> {
    bands: &'a [Band],
    logs: &'a [InputLog],
    labels: &'a [String],
}

/// Fig. 3 to `path` (PNG, or SVG for a `.svg` name): one panel per input, stacked,
/// each with the GMR mean (green line) and the 1, 2 and 3-sigma bands (green
/// shading, lighter further out) against time, and the training logs as thin blue
/// lines.
///
/// `bands` is [`gmr::bands`] over a time grid: `at[0]` is the time (seconds) and
/// `mean[j]`, `sd[j]` belong to input `j`. `labels[j]` names input `j` on its axis,
/// with units (e.g. `alpha [rad]`). `logs` may be empty.
pub fn gmr_bands(path: &Path, bands: &[Band], logs: &[InputLog], labels: &[String]) -> Result<()> {
    if bands.is_empty() {
        bail!("no GMR bands to draw");
    }
    let q = bands[0].mean.len();
    if q == 0 || labels.len() != q {
        bail!("{} input labels for {q} GMR outputs", labels.len());
    }
    if bands.iter().any(|b| b.at.is_empty() || b.mean.len() != q || b.sd.len() != q) {
        bail!("GMR bands of unequal widths, or without a time");
    }
    if let Some(k) = logs.iter().position(|l| l.inputs.len() != q || l.inputs.iter().any(|s| s.len() != l.t.len())) {
        bail!("input log {k} does not have {q} input series as long as its times");
    }
    save(&Fig { bands, logs, labels }, path)
}

impl Figure for Fig<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 40 + KEY_HEIGHT + 330 * self.labels.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _target: Target) -> Result<()> {
        let (title, body) = root.split_vertically(40);
        let (key, body) = body.split_vertically(KEY_HEIGHT);
        let text = match self.logs.len() {
            0 => "GMR prediction of the pilot's inputs".to_string(),
            n => format!("GMR prediction of the pilot's inputs, with {n} training logs"),
        };
        draw_title(&title, &text, 22)?;
        let mut items = vec![(Glyph::Line(GREEN.to_rgba(), 3, false), "GMR mean".to_string())];
        for (n, alpha) in BANDS.iter().rev() {
            items.push((Glyph::Fill(GREEN.mix(*alpha)), format!("±{n:.0}σ")));
        }
        if !self.logs.is_empty() {
            items.push((Glyph::Line(LOG_BLUE.mix(0.8), 1, false), "training logs".into()));
        }
        draw_key(&key, &items, None)?;

        let panels = body.split_evenly((self.labels.len(), 1));
        let t_of = |b: &Band| b.at[0];
        let (t0, t1) =
            self.bands.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, z), b| (a.min(t_of(b)), z.max(t_of(b))));
        let (t0, t1) = if t1 > t0 { (t0, t1) } else { (t0 - 0.5, t0 + 0.5) };
        for (j, area) in panels.iter().enumerate() {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for b in self.bands {
                lo = lo.min(b.mean[j] - 3.0 * b.sd[j]);
                hi = hi.max(b.mean[j] + 3.0 * b.sd[j]);
            }
            for l in self.logs {
                for &u in &l.inputs[j] {
                    if u.is_finite() {
                        lo = lo.min(u);
                        hi = hi.max(u);
                    }
                }
            }
            if !(hi > lo) {
                (lo, hi) = (lo - 1.0, lo + 1.0);
            }
            let pad = 0.05 * (hi - lo);
            let mut chart = pe(ChartBuilder::on(area)
                .margin(10)
                .margin_right(25)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad)))?;
            pe(chart
                .configure_mesh()
                .light_line_style(RGBColor(235, 235, 235))
                .bold_line_style(RGBColor(215, 215, 215))
                .x_desc("time since the obstacle appeared [s]")
                .y_desc(self.labels[j].as_str())
                .x_label_formatter(&|v| fmt_tick(*v))
                .y_label_formatter(&|v| fmt_tick(*v))
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 17))
                .draw())?;
            for &(n, alpha) in &BANDS {
                let upper = self.bands.iter().map(|b| (t_of(b), b.mean[j] + n * b.sd[j]));
                let lower = self.bands.iter().rev().map(|b| (t_of(b), b.mean[j] - n * b.sd[j]));
                let poly: Vec<(f64, f64)> = upper.chain(lower).collect();
                pe(chart.draw_series([Polygon::new(poly, GREEN.mix(alpha).filled())]))?;
            }
            for l in self.logs {
                let pts: Vec<(f64, f64)> =
                    l.t.iter()
                        .zip(&l.inputs[j])
                        .filter(|(t, u)| t.is_finite() && u.is_finite())
                        .map(|(&t, &u)| (t, u))
                        .collect();
                pe(chart.draw_series(LineSeries::new(pts, LOG_BLUE.mix(0.8).stroke_width(1))))?;
            }
            let mean = self.bands.iter().map(|b| (t_of(b), b.mean[j]));
            pe(chart.draw_series(LineSeries::new(mean, GREEN.stroke_width(3))))?;
        }
        Ok(())
    }
}
