//! The figure model: [`Figure`], [`Panel`], [`Series`] and its [`Style`], and why a figure
//! could not be drawn ([`PlotError`]).

use std::path::PathBuf;

/// The family name the bundled font is registered under.
pub const FONT_FAMILY: &str = "sans-serif";

/// Values whose magnitude exceeds this are treated like non-finite values (skipped), so that
/// range arithmetic cannot overflow.
pub(super) const VALUE_LIMIT: f64 = 1e300;
/// Smallest and largest accepted figure side, in pixels.
pub(super) const MIN_SIDE: u32 = 64;
pub(super) const MAX_SIDE: u32 = 16384;

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Style {
    /// Solid line through the points in order.
    #[default]
    Line,
    /// Dashed line through the points in order.
    Dashed,
    /// A marker at each point.
    Points,
    /// Staircase ("post" steps): the value `ys[i]` holds from `xs[i]` to `xs[i + 1]`.
    Step,
    /// Vertical bars: `xs[i]` is the centre of bar `i`, `ys[i]` its height from zero (from the
    /// bottom of the axis on a log axis). All bars are `width` wide in data units; a width
    /// that is not finite and positive is replaced by the smallest spacing of the centres.
    Bars { width: f64 },
    /// Horizontal bars from zero to `xs[i]` on row `ys[i]` (0.7 rows thick); `labels[i]` is
    /// written on the y axis at that row instead of numeric ticks, and `xs[i]` next to zero
    /// (on the side away from the bar). Positive bars are blue, negative ones red. Used by
    /// [`tornado_panel`](super::tornado_panel) and the Sobol figures.
    HBars {
        labels: Vec<String>,
        /// Rows whose value is an unsigned magnitude (Mardia's circular–linear R in [0, 1])
        /// rather than a signed correlation: drawn in their own colour (purple) and written
        /// without a sign. A missing entry is signed.
        unsigned: Vec<bool>,
        /// Each row's interval `(lo, hi)`, drawn as a whisker over its bar; the value is then
        /// written beyond the interval's upper end (never on the whisker) instead of next to
        /// zero. Empty: no whiskers; a non-finite end: none on that row.
        intervals: Vec<(f64, f64)>,
    },
}

/// One data series. Points are `(xs[i], ys[i])`; if the lengths differ the extra values
/// of the longer vector are ignored.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub style: Style,
}

impl Series {
    pub fn new(label: impl Into<String>, xs: Vec<f64>, ys: Vec<f64>, style: Style) -> Self {
        Series {
            label: label.into(),
            xs,
            ys,
            style,
        }
    }

    /// A solid line.
    pub fn line(label: impl Into<String>, xs: Vec<f64>, ys: Vec<f64>) -> Self {
        Self::new(label, xs, ys, Style::Line)
    }
}

/// One chart: axes, series and reference lines.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical reference lines `(x, label)`, drawn dashed with the label at the top.
    pub vlines: Vec<(f64, String)>,
    /// Horizontal reference lines `(y, label)`, drawn dashed with the label at the right.
    pub hlines: Vec<(f64, String)>,
    /// Same data units per pixel on both axes (a path in task space, a stick figure).
    /// Ignored when `log_y` is set.
    pub equal_aspect: bool,
    /// Logarithmic y axis; points with `y <= 0` are skipped.
    pub log_y: bool,
}

impl Panel {
    /// An empty panel with the given title and axis labels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Panel::default()
        }
    }
}

/// A figure: a title over a grid of panels, filled row by row, `cols` panels per row.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    /// Panels per row; 0 is read as 1, more than the number of panels as one row.
    pub cols: usize,
    /// Size in pixels (SVG user units); each side must be in 64..=16384.
    pub width: u32,
    pub height: u32,
    /// One legend for the whole figure, in a band under the title, from the first panel's
    /// labelled series (for panels that draw the same series in the same order, so the same
    /// colours); the panels then draw none, and so need no legend room above their data.
    pub shared_legend: bool,
}

impl Figure {
    /// A 1000 × 700 figure.
    pub fn new(title: impl Into<String>, panels: Vec<Panel>, cols: usize) -> Self {
        Figure {
            title: title.into(),
            panels,
            cols,
            width: 1000,
            height: 700,
            shared_legend: false,
        }
    }
}

impl Default for Figure {
    fn default() -> Self {
        Figure::new("", Vec::new(), 1)
    }
}

/// Why a figure could not be rendered or saved.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(
        "invalid figure size {width}x{height} px (each side must be in {MIN_SIDE}..={MAX_SIDE})"
    )]
    InvalidSize { width: u32, height: u32 },
    #[error("figure of {width}x{height} px is too small for its {rows}x{cols} grid of panels")]
    TooSmall {
        width: u32,
        height: u32,
        rows: usize,
        cols: usize,
    },
    #[error("the bundled font could not be loaded")]
    Font,
    #[error("drawing failed: {0}")]
    Draw(String),
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

pub(super) fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}
