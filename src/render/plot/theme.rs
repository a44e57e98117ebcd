//! Font sizes, strokes and colours, scaled with the figure.

use plotters::prelude::*;

use super::model::FONT_FAMILY;

/// Font sizes and strokes, scaled with the figure.
pub(super) struct Sizes {
    pub(super) s: f64,
    pub(super) fig_title: f64,
    pub(super) title: f64,
    pub(super) desc: f64,
    pub(super) tick: f64,
    pub(super) legend: f64,
    pub(super) stroke: u32,
    pub(super) radius: i32,
}

impl Sizes {
    pub(super) fn for_figure(w: u32, h: u32) -> Self {
        let s = ((w as f64 * h as f64) / (1000.0 * 700.0))
            .sqrt()
            .clamp(0.6, 3.0);
        Sizes {
            s,
            fig_title: 26.0 * s,
            title: 20.0 * s,
            desc: 17.0 * s,
            tick: 15.0 * s,
            legend: 15.0 * s,
            stroke: (2.0 * s).round().max(1.0) as u32,
            radius: (3.0 * s).round().max(2.0) as i32,
        }
    }
    pub(super) fn px(&self, v: f64) -> i32 {
        (v * self.s).round() as i32
    }
}

/// Size of the values written on horizontal bars, relative to the tick labels.
pub(super) const VALUE_FONT: f64 = 0.9;

pub(super) fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size).into_font()).color(&BLACK)
}

/// Colours of the series, by index.
pub(super) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// Colours of positive and negative horizontal bars.
pub(super) const POSITIVE: RGBColor = RGBColor(31, 119, 180);
pub(super) const NEGATIVE: RGBColor = RGBColor(214, 39, 40);
/// Colour of horizontal bars of an unsigned magnitude (a circular–linear R): neither sign's.
pub(super) const UNSIGNED: RGBColor = RGBColor(148, 103, 189);
