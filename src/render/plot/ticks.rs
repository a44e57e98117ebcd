//! The tick record: what [`tick_record`] collects of every panel drawn (its tick labels, its
//! texts against their room, its plotting rectangle) and what [`tick_problems`] finds
//! unreadable in it.

use plotters::coord::CoordTranslate;
use plotters::prelude::*;

use super::axes::{y_tick_texts, Layout};
use super::geom::Geom;

/// The labelled ticks of one drawn panel, as recorded while rendering (see [`tick_record`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PanelTicks {
    pub title: String,
    /// Tick labels of the x axis.
    pub x: Vec<String>,
    /// Tick labels of the y axis (category names for horizontal bars).
    pub y: Vec<String>,
    pub log_y: bool,
    /// The y axis names categories (horizontal bars), not numbers.
    pub categorical: bool,
    /// Whether the panel had any data to draw.
    pub has_data: bool,
    /// The panel's title and axis labels against their room (the figure title goes with the
    /// last panel of its figure).
    pub texts: Vec<TextFit>,
    /// The plotting rectangle (inside the axes) in figure pixels: left, top, right, bottom
    /// (right and bottom exclusive). Data is drawn only inside it.
    pub plot_px: (i32, i32, i32, i32),
}

/// A text of a figure and the room it has, in pixels (measured with the bundled font at the
/// size it is drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct TextFit {
    /// "figure title", "title", "x label" or "y label".
    pub what: &'static str,
    pub text: String,
    pub width: i32,
    pub room: i32,
}

/// What is unreadable in recorded panels: an empty panel, a numeric axis (linear or log) with
/// fewer than three labelled ticks, or a title or axis label wider than its room (clipped).
/// One line per problem (empty when all is well).
pub fn tick_problems(ticks: &[PanelTicks]) -> Vec<String> {
    let mut out = Vec::new();
    for t in ticks {
        for f in t.texts.iter().filter(|f| f.width > f.room) {
            out.push(format!(
                "panel '{}': {} '{}' is {} px wide, {} px fit (clipped)",
                t.title, f.what, f.text, f.width, f.room
            ));
        }
        if !t.has_data {
            out.push(format!("panel '{}': no data", t.title));
            continue;
        }
        if t.x.len() < 3 {
            out.push(format!("panel '{}': x ticks {:?}", t.title, t.x));
        }
        if !t.categorical && t.y.len() < 3 {
            out.push(format!("panel '{}': y ticks {:?}", t.title, t.y));
        }
    }
    out
}

thread_local! {
    pub(super) static TICKS: std::cell::RefCell<Option<Vec<PanelTicks>>> = const { std::cell::RefCell::new(None) };
}

/// Render with `f` and return, beside its result, the ticks of every panel it drew on this
/// thread: the figure check of the tests reads every axis of every figure this way.
pub fn tick_record<R>(f: impl FnOnce() -> R) -> (R, Vec<PanelTicks>) {
    let prev = TICKS.with(|t| t.borrow_mut().replace(Vec::new()));
    let r = f();
    let got = TICKS.with(|t| std::mem::replace(&mut *t.borrow_mut(), prev));
    (r, got.unwrap_or_default())
}

/// Records the ticks and texts of a panel drawn, when [`tick_record`] is recording.
pub(super) fn record_ticks<DB: DrawingBackend, C: CoordTranslate>(
    lay: &Layout,
    has_data: bool,
    hbars: bool,
    texts: Vec<TextFit>,
    plot: &DrawingArea<DB, C>,
) {
    TICKS.with(|t| {
        if let Some(v) = t.borrow_mut().as_mut() {
            let (xs, ys) = plot.get_pixel_range();
            let panel = lay.panel;
            let y = if hbars {
                lay.prepared
                    .iter()
                    .filter_map(|p| match &p.geom {
                        Geom::HBars { labels, .. } => Some(labels.iter().map(|l| l.1.clone())),
                        _ => None,
                    })
                    .flatten()
                    .collect()
            } else if panel.log_y {
                let (a, b) = (lay.y.0.log10(), lay.y.1.log10());
                y_tick_texts((a, b), lay.y_labels, true)
            } else {
                y_tick_texts(lay.y, lay.y_labels, false)
            };
            v.push(PanelTicks {
                title: panel.title.clone(),
                x: y_tick_texts(lay.x, lay.x_labels, false),
                y,
                log_y: panel.log_y,
                categorical: hbars,
                has_data,
                texts,
                plot_px: (xs.start, ys.start, xs.end, ys.end),
            });
        }
    });
}
