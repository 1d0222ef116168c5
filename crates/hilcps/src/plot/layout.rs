//! Panel layout shared by the figures: equal-scale position panels, titles, and a
//! key (legend) strip drawn outside the plots so it never hides data.

use super::scene::Extent;
use super::{FONT, pe};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

const TITLE_HEIGHT: u32 = 36;
const X_LABELS: u32 = 50;
const Y_LABELS: u32 = 62;
const MARGIN: u32 = 12;
/// Width of the plotting area of a position panel, pixels, for windows at least
/// about as tall as wide; wider windows get wider plots (up to 960 px) so that the
/// plot stays about 300 px tall.
fn plot_width(ratio: f64) -> f64 {
    (320.0 / ratio).clamp(460.0, 960.0)
}

/// The height-to-width ratio that sizes the panels: the tallest window's.
fn ratio(extents: &[Extent]) -> f64 {
    extents.iter().map(|e| e.span()[1] / e.span()[0]).fold(0.0, f64::max).clamp(0.2, 2.0)
}

/// Rows and columns of `n` position panels: near-square, or one column when the
/// windows are so wide that their plots are wide.
pub(crate) fn panel_grid(n: usize, extents: &[Extent]) -> (usize, usize) {
    if plot_width(ratio(extents)) > 700.0 { (n.max(1), 1) } else { super::grid_shape(n) }
}
/// Height of a key strip.
pub(crate) const KEY_HEIGHT: u32 = 34;

/// Size of one position panel, so that the tallest extent fits at equal scale, with
/// `right` pixels beside the chart (a colour bar).
pub(crate) fn panel_cell(extents: &[Extent], right: u32) -> (u32, u32) {
    let r = ratio(extents);
    let pw = plot_width(r);
    let w = Y_LABELS + pw as u32 + 2 * MARGIN + right;
    let h = TITLE_HEIGHT + X_LABELS + 2 * MARGIN + (pw * r).round() as u32;
    (w, h)
}

/// The parts of a position panel.
pub(crate) struct PanelAreas<DB: DrawingBackend> {
    /// The title strip.
    pub title: DrawingArea<DB, Shift>,
    /// The chart, sized so its plotting area (after [`chart_builder`]'s label areas)
    /// has equal metres per pixel on both axes.
    pub chart: DrawingArea<DB, Shift>,
    /// The strip right of the chart.
    pub right: DrawingArea<DB, Shift>,
    /// Top offset and height of the plotting area within `right`, to align a colour bar.
    pub plot_rows: (u32, u32),
}

/// Splits a panel for the extent `e`, keeping `right` pixels at the right.
pub(crate) fn split_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, e: &Extent, right: u32) -> PanelAreas<DB> {
    let (w, h) = area.dim_in_pixel();
    let (title, body) = area.split_vertically(TITLE_HEIGHT);
    let (left, right_area) = body.split_horizontally(w.saturating_sub(right));
    let avail_w = (w.saturating_sub(right + Y_LABELS + 2 * MARGIN)).max(10);
    let avail_h = (h.saturating_sub(TITLE_HEIGHT + X_LABELS + 2 * MARGIN)).max(10);
    let s = (avail_w as f64 / e.span()[0]).min(avail_h as f64 / e.span()[1]);
    let pw = ((e.span()[0] * s).round() as u32).min(avail_w);
    let ph = ((e.span()[1] * s).round() as u32).min(avail_h);
    let (extra_w, extra_h) = (avail_w - pw, avail_h - ph);
    let top = MARGIN + extra_h / 2;
    let bottom = MARGIN + extra_h - extra_h / 2;
    let chart = left.margin(top, bottom, MARGIN + extra_w / 2, MARGIN + extra_w - extra_w / 2);
    PanelAreas { title, chart, right: right_area, plot_rows: (top, ph) }
}

/// A chart builder with the label areas [`split_panel`] reserves.
pub(crate) fn chart_builder<'a, 'b, DB: DrawingBackend>(area: &'a DrawingArea<DB, Shift>) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.x_label_area_size(X_LABELS).y_label_area_size(Y_LABELS);
    b
}

/// Draws `text` centred in `area` at `size` points.
pub(crate) fn draw_title<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, size: u32) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    pe(area.draw_text(
        text,
        &(FONT, size).into_text_style(area).pos(Pos::new(HPos::Center, VPos::Center)),
        (w as i32 / 2, h as i32 / 2 + 2),
    ))
}

/// A symbol in a key.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Glyph {
    /// A line of this colour and width, dashed or not.
    Line(RGBAColor, u32, bool),
    /// A filled box.
    Fill(RGBAColor),
    /// An outlined box.
    Outline(RGBAColor),
    /// A filled dot of this radius, with a white rim when the flag is set.
    Dot(RGBAColor, u32, bool),
    /// A ring of this radius.
    Ring(RGBAColor, u32),
}

/// Draws a one-line key, centred in `area`; each swatch is drawn on `swatch_bg`.
pub(crate) fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[(Glyph, String)],
    swatch_bg: Option<RGBColor>,
) -> Result<()> {
    const SW: i32 = 26;
    const GAP: i32 = 6;
    const SPACE: i32 = 22;
    let style = (FONT, 14).into_text_style(area).pos(Pos::new(HPos::Left, VPos::Center));
    let widths: Vec<i32> = items
        .iter()
        .map(|(_, t)| area.estimate_text_size(t, &style).map(|(w, _)| w as i32).unwrap_or(8 * t.len() as i32))
        .collect();
    let total: i32 = widths.iter().map(|w| SW + GAP + w).sum::<i32>() + SPACE * (items.len() as i32 - 1).max(0);
    let (aw, ah) = area.dim_in_pixel();
    let mut x = ((aw as i32 - total) / 2).max(4);
    let y = ah as i32 / 2;
    for ((glyph, text), w) in items.iter().zip(widths) {
        let (x0, x1) = (x, x + SW);
        if let Some(bg) = swatch_bg {
            pe(area.draw(&Rectangle::new([(x0, y - 9), (x1, y + 9)], bg.filled())))?;
        }
        let c = (x0 + x1) / 2;
        match *glyph {
            Glyph::Line(col, width, dashed) => {
                if dashed {
                    for s in [x0 + 1, x0 + 10, x0 + 19] {
                        pe(area.draw(&PathElement::new([(s, y), (s + 6, y)], col.stroke_width(width))))?;
                    }
                } else {
                    pe(area.draw(&PathElement::new([(x0 + 1, y), (x1 - 1, y)], col.stroke_width(width))))?;
                }
            }
            Glyph::Fill(col) => pe(area.draw(&Rectangle::new([(x0 + 3, y - 6), (x1 - 3, y + 6)], col.filled())))?,
            Glyph::Outline(col) => {
                pe(area.draw(&Rectangle::new([(x0 + 3, y - 6), (x1 - 3, y + 6)], col.stroke_width(2))))?
            }
            Glyph::Dot(col, r, rim) => {
                if rim {
                    pe(area.draw(&Circle::new((c, y), r as i32 + 2, WHITE.filled())))?;
                }
                pe(area.draw(&Circle::new((c, y), r as i32, col.filled())))?;
            }
            Glyph::Ring(col, r) => pe(area.draw(&Circle::new((c, y), r as i32, col.stroke_width(2))))?,
        }
        pe(area.draw_text(text, &style, (x1 + GAP, y)))?;
        x = x1 + GAP + w + SPACE;
    }
    Ok(())
}

/// About `n + 1` round tick values in `[lo, hi]` (steps of 1, 2, 2.5 or 5 times a
/// power of ten).
pub(crate) fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    // The candidate step whose tick count is nearest `n + 1`.
    let count = |s: f64| ((hi - lo) / s).floor() + 1.0;
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .min_by(|a, b| (count(*a) - (n + 1) as f64).abs().total_cmp(&(count(*b) - (n + 1) as f64).abs()))
        .unwrap_or(mag);
    let first = (lo / step).ceil();
    let mut out = Vec::new();
    let mut k = first;
    while k * step <= hi + 1e-9 * step {
        let v = k * step;
        out.push(if v.abs() < 1e-9 * step { 0.0 } else { v });
        k += 1.0;
    }
    out
}
