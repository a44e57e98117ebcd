//! A small declarative figure layer over `plotters`.
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel holds [`Series`] (lines, dashed lines,
//! points, steps, vertical or horizontal bars) plus labelled reference lines. Rendering
//! computes everything else: axis ranges from the data (with a small margin), tick
//! formatting, legends (only when more than one series has a label, placed in the corner
//! with the least data, or above the data when every corner is busy), logarithmic y axes,
//! and equal aspect (same metres per pixel on both axes) for paths in task space.
//!
//! Rendering is total on data: non-finite points are skipped (they break a line into
//! pieces), empty series are skipped, constant data get a sensible range, a log axis skips
//! non-positive values. Problems with the figure itself (a size too small for its grid, a
//! font that does not load, an I/O failure) are returned as a [`PlotError`], never a panic.
//!
//! Text uses the DejaVu Sans font bundled in the crate (registered with plotters' `ab_glyph`
//! support under the family name `"sans-serif"`), so no system font is needed. In SVG output
//! text stays text (`<text font-family="sans-serif">`), so it is searchable in HTML reports.
//!
//! Every axis gets at least three labelled ticks (a log axis: decades, or 1-2-5 within a
//! short range). [`tick_record`] records, for the tests, the ticks of every panel drawn and
//! each title and axis label against the room it has; [`tick_problems`] lists a single-tick
//! axis, an empty panel or a clipped text.
//!
//! Long lines are thinned before drawing (per pixel column: first, min, max and last point
//! are kept), so a 10^5-step time series gives a small SVG that looks the same.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::atomic::write_atomic;

/// The family name the bundled font is registered under.
pub const FONT_FAMILY: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Values whose magnitude exceeds this are treated like non-finite values (skipped), so that
/// range arithmetic cannot overflow.
const VALUE_LIMIT: f64 = 1e300;
/// Smallest and largest accepted figure side, in pixels.
const MIN_SIDE: u32 = 64;
const MAX_SIDE: u32 = 16384;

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
    /// written on the y axis at that row instead of numeric ticks, and `xs[i]` next to zero.
    /// Positive bars are blue, negative ones red. Used by [`tornado_panel`].
    HBars { labels: Vec<String> },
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
    // issue 10: one legend for panels that draw the same series (the worst-case traces).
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

/// Renders the figure as a standalone SVG document.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    check_size(fig)?;
    ensure_font()?;
    let mut buf = String::new();
    guarded(|| {
        let root = SVGBackend::with_string(&mut buf, (fig.width, fig.height)).into_drawing_area();
        draw_figure(&root, fig)?;
        root.present().map_err(draw_err)
    })?;
    Ok(buf)
}

/// Renders the figure as PNG bytes (RGB, `fig.width` × `fig.height`).
///
/// Drawn into an RGB buffer in memory and encoded there: no temporary file (plotters' own
/// encoder writes to a path, and a run killed while plotting left empty files behind in the
/// system temporary directory).
pub fn render_png(fig: &Figure) -> Result<Vec<u8>, PlotError> {
    check_size(fig)?;
    ensure_font()?;
    let (w, h) = (fig.width, fig.height);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    guarded(|| {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw_figure(&root, fig)?;
        root.present().map_err(draw_err)
    })?;
    let img = image::RgbImage::from_raw(w, h, rgb)
        .ok_or_else(|| PlotError::Draw(format!("a {w}×{h} RGB buffer of the wrong size")))?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageOutputFormat::Png)
        .map_err(|e| PlotError::Draw(format!("PNG encoding: {e}")))?;
    Ok(png.into_inner())
}

/// Writes `stem.png` and `stem.svg` (the extension is appended to the stem's file name),
/// each atomically. Both are rendered before either is written.
pub fn save(fig: &Figure, stem: &Path) -> Result<(), PlotError> {
    let png = render_png(fig)?;
    let svg = render_svg(fig)?;
    for (ext, bytes) in [("png", png.as_slice()), ("svg", svg.as_bytes())] {
        let mut name = stem.as_os_str().to_owned();
        name.push(".");
        name.push(ext);
        let path = PathBuf::from(name);
        write_atomic(&path, bytes).map_err(|source| PlotError::Io { path, source })?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Helpers building common panels.

/// Finite values of `values` (non-finite ones are dropped).
fn finite(values: &[f64]) -> Vec<f64> {
    values
        .iter()
        .copied()
        .filter(|v| v.is_finite() && v.abs() <= VALUE_LIMIT)
        .collect()
}

/// A histogram of the finite `values` in `bins` equal bins (at least one) over their range,
/// with an optional labelled vertical line (a specification limit). The y axis is "count".
pub fn histogram_panel(
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    spec_line: Option<(f64, String)>,
) -> Panel {
    let vals = finite(values);
    let mut panel = Panel::new(title, x_label, "count");
    panel.vlines.extend(spec_line);
    if vals.is_empty() {
        return panel;
    }
    let bins = bins.max(1);
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if hi - lo > 1e-12 * (lo.abs() + hi.abs()) && hi > lo {
        (lo, hi)
    } else {
        let half = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        (lo - half, lo + half)
    };
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0.0f64; bins];
    for v in &vals {
        let i = (((v - lo) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[i] += 1.0;
    }
    let centres = (0..bins).map(|i| lo + (i as f64 + 0.5) * width).collect();
    panel
        .series
        .push(Series::new("", centres, counts, Style::Bars { width }));
    panel
}

/// The empirical CDF of the finite `values` (a step line from 0 to 1; y axis "fraction ≤ x"),
/// with an optional labelled vertical line.
pub fn ecdf_panel(
    title: &str,
    x_label: &str,
    values: &[f64],
    spec_line: Option<(f64, String)>,
) -> Panel {
    let mut vals = finite(values);
    vals.sort_by(f64::total_cmp);
    let mut panel = Panel::new(title, x_label, "fraction ≤ x");
    panel.vlines.extend(spec_line);
    if vals.is_empty() {
        return panel;
    }
    let n = vals.len() as f64;
    let mut xs = Vec::with_capacity(vals.len() + 1);
    let mut ys = Vec::with_capacity(vals.len() + 1);
    xs.push(vals[0]);
    ys.push(0.0);
    for (i, v) in vals.iter().enumerate() {
        xs.push(*v);
        ys.push((i + 1) as f64 / n);
    }
    panel.series.push(Series::new("", xs, ys, Style::Step));
    panel
}

/// A scatter plot of `(xs[i], ys[i])`.
pub fn scatter_panel(title: &str, x_label: &str, y_label: &str, xs: &[f64], ys: &[f64]) -> Panel {
    let mut panel = Panel::new(title, x_label, y_label);
    panel
        .series
        .push(Series::new("", xs.to_vec(), ys.to_vec(), Style::Points));
    panel
}

/// A tornado chart of sensitivities (e.g. Spearman rank correlations, in [-1, 1]): one
/// horizontal bar per `(name, value)`, the largest |value| at the top, names on the y axis.
/// The x axis spans [-1, 1] (light dashed lines mark ±1). Non-finite values keep their row
/// with the name suffixed " (n/a)" and no bar, at the bottom.
pub fn tornado_panel(title: &str, bars: &[(String, f64)]) -> Panel {
    let mut sorted: Vec<(String, f64)> = bars.to_vec();
    sorted.sort_by(|a, b| {
        let ka = if a.1.is_finite() { a.1.abs() } else { -1.0 };
        let kb = if b.1.is_finite() { b.1.abs() } else { -1.0 };
        kb.total_cmp(&ka)
    });
    let n = sorted.len();
    let mut panel = Panel::new(title, "rank correlation", "");
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    for (i, (name, v)) in sorted.into_iter().enumerate() {
        ys.push((n - 1 - i) as f64);
        if v.is_finite() {
            xs.push(v);
            labels.push(name);
        } else {
            xs.push(f64::NAN);
            labels.push(format!("{name} (n/a)"));
        }
    }
    panel
        .series
        .push(Series::new("", xs, ys, Style::HBars { labels }));
    panel.vlines = vec![(-1.0, String::new()), (1.0, String::new())];
    panel
}

// ---------------------------------------------------------------------------------------
// Rendering internals.

/// Removes the file when dropped.
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

fn check_size(fig: &Figure) -> Result<(), PlotError> {
    let ok = |s: u32| (MIN_SIDE..=MAX_SIDE).contains(&s);
    if ok(fig.width) && ok(fig.height) {
        Ok(())
    } else {
        Err(PlotError::InvalidSize {
            width: fig.width,
            height: fig.height,
        })
    }
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Runs `f`, turning a panic inside plotters into a [`PlotError::Draw`] (a last line of
/// defence: inputs are sanitised before they reach plotters).
fn guarded<T>(f: impl FnOnce() -> Result<T, PlotError>) -> Result<T, PlotError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(PlotError::Draw(format!("plotting panicked: {msg}")))
        }
    }
}

/// Font sizes and strokes, scaled with the figure.
struct Sizes {
    s: f64,
    fig_title: f64,
    title: f64,
    desc: f64,
    tick: f64,
    legend: f64,
    stroke: u32,
    radius: i32,
}

impl Sizes {
    fn for_figure(w: u32, h: u32) -> Self {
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
    fn px(&self, v: f64) -> i32 {
        (v * self.s).round() as i32
    }
}

fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size).into_font()).color(&BLACK)
}

const PALETTE: [RGBColor; 10] = [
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
const POSITIVE: RGBColor = RGBColor(31, 119, 180);
const NEGATIVE: RGBColor = RGBColor(214, 39, 40);

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let sz = Sizes::for_figure(fig.width, fig.height);
    let area = if fig.title.is_empty() {
        root.clone()
    } else {
        root.margin(sz.px(6.0), 0, 0, 0)
            .titled(&fig.title, font(sz.fig_title))
            .map_err(draw_err)?
    };
    let n = fig.panels.len();
    if n == 0 {
        return Ok(());
    }
    // issue 10: a shared legend band; the panels then draw their series unlabelled.
    let unlabelled: Vec<Panel>;
    let (area, panels) = if fig.shared_legend {
        let rest = draw_legend_band(&area, fig, &sz)?;
        unlabelled = fig
            .panels
            .iter()
            .map(|p| {
                let mut p = p.clone();
                p.series.iter_mut().for_each(|s| s.label.clear());
                p
            })
            .collect();
        (rest, &unlabelled[..])
    } else {
        (area, &fig.panels[..])
    };
    let cols = fig.cols.clamp(1, n);
    let rows = n.div_ceil(cols);
    let cells = area.split_evenly((rows, cols));
    let too_small = PlotError::TooSmall {
        width: fig.width,
        height: fig.height,
        rows,
        cols,
    };
    for cell in &cells {
        let (w, h) = cell.dim_in_pixel();
        if w < 120 || h < 90 {
            return Err(too_small);
        }
    }
    for (panel, cell) in panels.iter().zip(cells.iter()) {
        draw_panel(cell, panel, &sz).map_err(|e| match e {
            PlotError::TooSmall { .. } => PlotError::TooSmall {
                width: fig.width,
                height: fig.height,
                rows,
                cols,
            },
            e => e,
        })?;
    }
    if !fig.title.is_empty() {
        let width = root
            .estimate_text_size(&fig.title, &font(sz.fig_title))
            .map(|(w, _)| w as i32)
            .unwrap_or(0);
        TICKS.with(|t| {
            if let Some(last) = t.borrow_mut().as_mut().and_then(|v| v.last_mut()) {
                last.texts.push(TextFit {
                    what: "figure title",
                    text: fig.title.clone(),
                    width,
                    room: root.dim_in_pixel().0 as i32,
                });
            }
        });
    }
    Ok(())
}

/// Draws [`Figure::shared_legend`]'s band at the top of `area` (entries in centred rows,
/// wrapped to the width) and returns the area below it.
fn draw_legend_band<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    sz: &Sizes,
) -> Result<DrawingArea<DB, Shift>, PlotError> {
    let entries: Vec<(&Series, RGBColor)> = fig.panels[0]
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.label.is_empty())
        .map(|(i, s)| (s, PALETTE[i % PALETTE.len()]))
        .collect();
    if entries.is_empty() {
        return Ok(area.clone());
    }
    let f = font(sz.legend);
    let (w, _) = area.dim_in_pixel();
    let (swatch, gap, pad) = (sz.px(30.0), sz.px(6.0), sz.px(12.0));
    let row_h = (sz.legend * 1.6).round() as i32;
    let width_of = |s: &Series| {
        let tw = area
            .estimate_text_size(&s.label, &f)
            .map(|(w, _)| w as i32)
            .unwrap_or((s.label.chars().count() as f64 * sz.legend * 0.6) as i32);
        swatch + gap + tw + pad
    };
    // Rows of (entry, width), each as wide as fits.
    let mut rows: Vec<Vec<(usize, i32)>> = vec![Vec::new()];
    let mut used = 0;
    for (k, (s, _)) in entries.iter().enumerate() {
        let ew = width_of(s);
        let row = rows.last_mut().expect("one row");
        if !row.is_empty() && used + ew > w as i32 - 2 * pad {
            rows.push(Vec::new());
            used = 0;
        }
        rows.last_mut().expect("one row").push((k, ew));
        used += ew;
    }
    let band_h = rows.len() as i32 * row_h + sz.px(8.0);
    let (band, rest) = area.split_vertically(band_h);
    let (dash, dgap) = (sz.px(8.0).max(2), sz.px(5.0).max(2));
    for (r, row) in rows.iter().enumerate() {
        let total: i32 = row.iter().map(|(_, ew)| ew).sum();
        let mut x = ((w as i32 - total) / 2).max(0);
        let y = r as i32 * row_h + row_h / 2;
        for &(k, ew) in row {
            let (s, color) = entries[k];
            let style = ShapeStyle {
                color: color.to_rgba(),
                filled: false,
                stroke_width: sz.stroke,
            };
            let pts = vec![(x, y), (x + swatch, y)];
            match s.style {
                Style::Dashed => band.draw(&DashedPathElement::new(pts, dash, dgap, style)),
                Style::Points => {
                    band.draw(&Circle::new((x + swatch / 2, y), sz.radius, color.filled()))
                }
                _ => band.draw(&PathElement::new(pts, style)),
            }
            .map_err(draw_err)?;
            band.draw(&Text::new(
                s.label.clone(),
                (x + swatch + gap, y),
                f.pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(draw_err)?;
            x += ew;
        }
    }
    Ok(rest)
}

/// A series reduced to what gets drawn: valid points only (finite, positive on a log axis).
enum Geom {
    /// Pieces of a line, split where points were invalid.
    Path {
        segs: Vec<Vec<(f64, f64)>>,
        dashed: bool,
    },
    Points(Vec<(f64, f64)>),
    /// (centre, height)
    Bars {
        bars: Vec<(f64, f64)>,
        width: f64,
    },
    /// Bars (value, row) and row labels (row, label).
    HBars {
        bars: Vec<(f64, f64)>,
        labels: Vec<(f64, String)>,
    },
}

struct Prepared {
    label: String,
    geom: Geom,
    color: RGBColor,
}

impl Prepared {
    fn is_empty(&self) -> bool {
        match &self.geom {
            Geom::Path { segs, .. } => segs.is_empty(),
            Geom::Points(p) => p.is_empty(),
            Geom::Bars { bars, .. } => bars.is_empty(),
            Geom::HBars { bars, labels } => bars.is_empty() && labels.is_empty(),
        }
    }
}

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= VALUE_LIMIT
}

fn valid_point(x: f64, y: f64, log_y: bool) -> bool {
    usable(x) && usable(y) && (!log_y || y > 0.0)
}

fn prepare(series: &Series, index: usize, log_y: bool) -> Prepared {
    let pts: Vec<(f64, f64)> = series
        .xs
        .iter()
        .copied()
        .zip(series.ys.iter().copied())
        .collect();
    let geom = match &series.style {
        Style::Line | Style::Dashed | Style::Step => {
            let pts = if series.style == Style::Step {
                staircase(&pts)
            } else {
                pts
            };
            let mut segs = Vec::new();
            let mut cur: Vec<(f64, f64)> = Vec::new();
            for (x, y) in pts {
                if valid_point(x, y, log_y) {
                    cur.push((x, y));
                } else if !cur.is_empty() {
                    segs.push(std::mem::take(&mut cur));
                }
            }
            if !cur.is_empty() {
                segs.push(cur);
            }
            Geom::Path {
                segs,
                dashed: series.style == Style::Dashed,
            }
        }
        Style::Points => Geom::Points(
            pts.into_iter()
                .filter(|&(x, y)| valid_point(x, y, log_y))
                .collect(),
        ),
        Style::Bars { width } => {
            let bars: Vec<(f64, f64)> = pts
                .into_iter()
                .filter(|&(x, y)| valid_point(x, y, log_y))
                .collect();
            let width = if width.is_finite() && *width > 0.0 && *width <= VALUE_LIMIT {
                *width
            } else {
                let mut cs: Vec<f64> = bars.iter().map(|b| b.0).collect();
                cs.sort_by(f64::total_cmp);
                cs.windows(2)
                    .map(|w| w[1] - w[0])
                    .filter(|d| *d > 0.0)
                    .fold(f64::INFINITY, f64::min)
            };
            let width = if width.is_finite() { width } else { 1.0 };
            Geom::Bars { bars, width }
        }
        Style::HBars { labels } => {
            let mut bars = Vec::new();
            let mut rows = Vec::new();
            for (i, &(x, y)) in pts.iter().enumerate() {
                if !valid_point(0.0, y, log_y) {
                    continue;
                }
                if usable(x) {
                    bars.push((x, y));
                }
                if let Some(l) = labels.get(i) {
                    rows.push((y, l.clone()));
                }
            }
            Geom::HBars { bars, labels: rows }
        }
    };
    Prepared {
        label: series.label.clone(),
        geom,
        color: PALETTE[index % PALETTE.len()],
    }
}

/// "Post" steps: (x0,y0) (x1,y0) (x1,y1) (x2,y1) ...
fn staircase(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(pts.len() * 2);
    for (i, &p) in pts.iter().enumerate() {
        if i > 0 {
            out.push((p.0, pts[i - 1].1));
        }
        out.push(p);
    }
    out
}

/// Running min/max of x and of the (transformed) y.
#[derive(Clone, Copy)]
struct Bounds {
    x: (f64, f64),
    y: (f64, f64),
}

impl Bounds {
    fn empty() -> Self {
        Bounds {
            x: (f64::INFINITY, f64::NEG_INFINITY),
            y: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }
    fn add_x(&mut self, x: f64) {
        if x.is_finite() {
            self.x = (self.x.0.min(x), self.x.1.max(x));
        }
    }
    fn add_y(&mut self, y: f64) {
        if y.is_finite() {
            self.y = (self.y.0.min(y), self.y.1.max(y));
        }
    }
}

/// Pads a (transformed) data range by 5% on each side; a missing or zero-width range is
/// widened around its value.
fn pad(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        // No data at all.
        return (0.0, 1.0);
    }
    let tiny = 1e-9 * (lo.abs().max(hi.abs()));
    if hi - lo <= tiny || hi - lo < 1e-290 {
        let c = 0.5 * (lo + hi);
        let half = if log {
            0.5
        } else if c == 0.0 {
            1.0
        } else {
            c.abs() * 0.1
        };
        return (c - half, c + half);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// Expands the range needing fewer units per pixel so both axes use the same scale.
fn equalise(x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> ((f64, f64), (f64, f64)) {
    let ux = (x.1 - x.0) / pw;
    let uy = (y.1 - y.0) / ph;
    let u = ux.max(uy);
    let grow = |r: (f64, f64), n: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - 0.5 * u * n, c + 0.5 * u * n)
    };
    (grow(x, pw), grow(y, ph))
}

/// Tick label for a linear axis over `r` with at most `n` ticks: the decimals of
/// [`nice_step`] plus one, that extra digit dropped when it is a zero (labels stay exact even
/// if plotters picks a finer step than predicted).
fn fmt_linear(v: f64, r: (f64, f64), n: usize) -> String {
    let (span, mag) = (r.1 - r.0, r.0.abs().max(r.1.abs()));
    if v == 0.0 || v.abs() < span * 1e-9 {
        return "0".to_string();
    }
    let step = nice_step(r, n);
    let k = step.log10().floor();
    if !(1e-3..1e5).contains(&mag) {
        let digits = (v.abs().log10().floor() - k + 1.0).clamp(0.0, 6.0) as usize;
        let s = format!("{:.*e}", digits, v);
        let (mant, exp) = s.split_once('e').unwrap_or((s.as_str(), "0"));
        let mant = if mant.contains('.') {
            mant.trim_end_matches('0').trim_end_matches('.')
        } else {
            mant
        };
        return format!("{mant}e{exp}");
    }
    let decimals = (-k).clamp(0.0, 10.0) as usize + 1;
    let mut s = format!("{v:.decimals$}");
    if s.ends_with('0') {
        s.pop();
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        return "0".to_string();
    }
    s
}

/// Tick label for a logarithmic axis (ticks are powers of ten or simple multiples).
fn fmt_log(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:e}")
    }
}

/// Everything [`draw_contents`] needs, independent of the y coordinate type.
struct Layout<'a> {
    panel: &'a Panel,
    sz: &'a Sizes,
    prepared: Vec<Prepared>,
    x: (f64, f64),
    /// y range in data units (not transformed)
    y: (f64, f64),
    legend: Option<SeriesLabelPosition>,
    /// rows of vertical-line labels above the plot, and their height in pixels
    vrows: usize,
    line_h: i32,
    x_labels: usize,
    y_labels: usize,
}

fn draw_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    panel: &Panel,
    sz: &Sizes,
) -> Result<(), PlotError> {
    let log_y = panel.log_y;
    let ty = |y: f64| if log_y { y.log10() } else { y };
    let area = cell.margin(sz.px(6.0), sz.px(8.0), sz.px(8.0), sz.px(22.0));
    let title_room = area.dim_in_pixel().0 as i32;
    let area = if panel.title.is_empty() {
        area
    } else {
        area.titled(&panel.title, font(sz.title))
            .map_err(draw_err)?
    };

    let prepared: Vec<Prepared> = panel
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| prepare(s, i, log_y))
        .filter(|p| !p.is_empty())
        .collect();
    let vlines: Vec<&(f64, String)> = panel.vlines.iter().filter(|l| usable(l.0)).collect();
    let hlines: Vec<&(f64, String)> = panel
        .hlines
        .iter()
        .filter(|l| usable(l.0) && (!log_y || l.0 > 0.0))
        .collect();

    // Labels of reference lines go outside the plot, so they never cover data: those of
    // vertical lines in a band above it (two rows when there are several), those of
    // horizontal lines in a band right of it.
    let n_vlabels = vlines.iter().filter(|l| !l.1.is_empty()).count();
    let vrows = n_vlabels.min(2);
    let line_h = (sz.tick * 1.3).round() as i32;
    let top_band = if vrows > 0 {
        vrows as i32 * line_h + sz.px(4.0)
    } else {
        0
    };
    let right_band = hlines
        .iter()
        .filter(|l| !l.1.is_empty())
        .map(|l| {
            area.estimate_text_size(&l.1, &font(sz.tick))
                .map(|(w, _)| w as i32)
                .unwrap_or(0)
                + sz.px(6.0)
        })
        .max()
        .unwrap_or(0);
    let area = area.margin(top_band, 0, 0, right_band);

    // Data bounds (y transformed).
    let mut b = Bounds::empty();
    let mut bars_from_zero = false;
    let mut hbars = false;
    for p in &prepared {
        match &p.geom {
            Geom::Path { segs, .. } => {
                for &(x, y) in segs.iter().flatten() {
                    b.add_x(x);
                    b.add_y(ty(y));
                }
            }
            Geom::Points(pts) => {
                for &(x, y) in pts {
                    b.add_x(x);
                    b.add_y(ty(y));
                }
            }
            Geom::Bars { bars, width } => {
                for &(x, y) in bars {
                    b.add_x(x - 0.5 * width);
                    b.add_x(x + 0.5 * width);
                    b.add_y(ty(y));
                }
                if !log_y {
                    b.add_y(0.0);
                    bars_from_zero = true;
                }
            }
            Geom::HBars { bars, labels } => {
                hbars = true;
                b.add_x(0.0);
                for &(x, _) in bars {
                    b.add_x(x);
                }
                for (row, _) in labels {
                    b.add_y(ty(*row - 0.5));
                    b.add_y(ty(*row + 0.5));
                }
            }
        }
    }
    for (x, _) in &vlines {
        b.add_x(*x);
    }
    for (y, _) in &hlines {
        b.add_y(ty(*y));
    }
    let has_data = b.x.0 <= b.x.1 && b.y.0 <= b.y.1;
    let x = pad(b.x.0, b.x.1, false);
    let mut y = pad(b.y.0, b.y.1, log_y);
    if hbars {
        // Rows are already padded by half a row.
        y = (b.y.0, b.y.1);
    } else if bars_from_zero && b.y.0 >= 0.0 && y.0 < 0.0 && b.y.1 > 0.0 {
        y.0 = 0.0;
    }
    if !has_data && log_y {
        y = (0.0, 1.0);
    }

    // Label areas and the plotting area in pixels.
    let desc_h = sz.desc;
    let x_area = (sz.tick
        + sz.px(14.0) as f64
        + if panel.x_label.is_empty() {
            0.0
        } else {
            desc_h + sz.px(8.0) as f64
        })
    .round() as i32;
    let text_w = |t: &str, f: f64| -> i32 {
        area.estimate_text_size(t, &font(f))
            .map(|(w, _)| w as i32)
            .unwrap_or((t.chars().count() as f64 * f * 0.6) as i32)
    };
    let too_small = || PlotError::TooSmall {
        width: 0,
        height: 0,
        rows: 0,
        cols: 0,
    };
    let (aw, ah) = area.dim_in_pixel();
    let ph = ah as i32 - x_area;
    if ph < 30 {
        return Err(too_small());
    }
    let phf = ph as f64;
    let y_labels = if hbars {
        0
    } else {
        ((phf / (55.0 * sz.s)) as usize).clamp(2, 10)
    };
    let y_desc_w = if panel.y_label.is_empty() {
        0
    } else {
        desc_h.round() as i32 + sz.px(10.0)
    };
    let hbar_label_w = prepared
        .iter()
        .filter_map(|p| match &p.geom {
            Geom::HBars { labels, .. } => labels.iter().map(|(_, l)| text_w(l, sz.tick)).max(),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let y_area_for = |y: (f64, f64)| -> i32 {
        let ticks = if hbars {
            hbar_label_w
        } else {
            y_tick_texts(y, three_ticks(y, y_labels, log_y), log_y)
                .iter()
                .map(|t| text_w(t, sz.tick))
                .max()
                .unwrap_or(0)
        };
        ticks + sz.px(14.0) + y_desc_w
    };
    let equal = panel.equal_aspect && !log_y && has_data;

    // Thin long lines and dense point clouds to what the pixels can show.
    let mut prepared = prepared;
    let est_pw = (aw as i32 - y_area_for(y)).max(40) as f64;
    for p in &mut prepared {
        match &mut p.geom {
            Geom::Path { segs, .. } => {
                for seg in segs.iter_mut() {
                    thin_path(seg, x, y, &ty, est_pw, phf);
                }
            }
            Geom::Points(pts) => thin_points(pts, x, y, &ty, est_pw, phf),
            _ => {}
        }
    }

    // Legend: only when more than one drawn series has a label.
    let labelled: Vec<&str> = prepared
        .iter()
        .filter(|p| !p.label.is_empty())
        .map(|p| p.label.as_str())
        .collect();
    let legend_px = if labelled.len() > 1 {
        let lw = labelled
            .iter()
            .map(|l| text_w(l, sz.legend))
            .max()
            .unwrap_or(0)
            + sz.px(30.0)
            + 2 * sz.px(10.0);
        let lh = (sz.legend * (1.0 + 1.25 * (labelled.len() - 1) as f64)).round() as i32
            + 2 * sz.px(10.0);
        Some((lw, lh))
    } else {
        None
    };

    // Final ranges; the y tick labels may widen once the ranges are final: refit then.
    let mut y_area = y_area_for(y);
    let mut tries = 0;
    let fit = loop {
        let pw = aw as i32 - y_area;
        if pw < 40 {
            return Err(too_small());
        }
        let ctx = FitInput {
            prepared: &prepared,
            vlines: &vlines,
            hlines: &hlines,
            ty: &ty,
            equal,
            legend_px,
        };
        let f = fit_ranges(&ctx, x, y, pw as f64, phf);
        let need = y_area_for(f.y);
        tries += 1;
        if need <= y_area || tries >= 3 {
            break (f, pw);
        }
        y_area = need;
    };
    let (fit, pw) = fit;
    let (x, y) = (fit.x, fit.y);

    let y_data = if log_y {
        (10f64.powf(y.0), 10f64.powf(y.1))
    } else {
        y
    };
    let layout = Layout {
        panel,
        sz,
        prepared,
        x,
        y: y_data,
        legend: fit.legend,
        vrows,
        line_h,
        x_labels: three_ticks(
            x,
            ((pw as f64 / (90.0 * sz.s)) as usize).clamp(4, 10),
            false,
        ),
        y_labels: if hbars {
            y_labels
        } else {
            three_ticks(y, y_labels, log_y)
        },
    };
    // What each text needs against the room it has (a title wider than its panel, or an
    // axis label longer than its axis, is clipped).
    let mut texts = Vec::new();
    let mut fit = |what: &'static str, text: &str, size: f64, room: i32| {
        if !text.is_empty() {
            texts.push(TextFit {
                what,
                text: text.to_string(),
                width: text_w(text, size),
                room,
            });
        }
    };
    fit("title", &panel.title, sz.title, title_room);
    fit("x label", &panel.x_label, sz.desc, pw);
    fit("y label", &panel.y_label, sz.desc, ph);

    let mut builder = ChartBuilder::on(&area);
    builder.x_label_area_size(x_area).y_label_area_size(y_area);
    if log_y {
        // The labelled ticks are ours (decades, or 1-2-5 within a short range), so that the
        // axis shows, and the record holds, at least three of them.
        let ticks = log_ticks(y_data.0, y_data.1, layout.y_labels);
        let mut chart = builder
            .build_cartesian_2d(
                x.0..x.1,
                (y_data.0..y_data.1).log_scale().with_key_points(ticks),
            )
            .map_err(draw_err)?;
        record_ticks(&layout, has_data, hbars, texts, chart.plotting_area());
        draw_contents(&mut chart, &layout, &vlines, &hlines, has_data)
    } else {
        let mut chart = builder
            .build_cartesian_2d(x.0..x.1, y_data.0..y_data.1)
            .map_err(draw_err)?;
        record_ticks(&layout, has_data, hbars, texts, chart.plotting_area());
        draw_contents(&mut chart, &layout, &vlines, &hlines, has_data)
    }
}

struct FitInput<'a> {
    prepared: &'a [Prepared],
    vlines: &'a [&'a (f64, String)],
    hlines: &'a [&'a (f64, String)],
    ty: &'a dyn Fn(f64) -> f64,
    equal: bool,
    legend_px: Option<(i32, i32)>,
}

struct Fit {
    x: (f64, f64),
    /// transformed (log10 on a log axis)
    y: (f64, f64),
    legend: Option<SeriesLabelPosition>,
}

/// Final axis ranges for a plotting area of `pw` × `ph` pixels: equal aspect if asked, and a
/// legend corner free of data (or, when every corner holds data, headroom above the data).
fn fit_ranges(c: &FitInput<'_>, x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> Fit {
    let (mut x, mut y) = (x, y);
    if c.equal {
        (x, y) = equalise(x, y, pw, ph);
    }
    let Some((lw, lh)) = c.legend_px else {
        return Fit { x, y, legend: None };
    };
    let fw = (lw + 10) as f64 / pw;
    let fh = (lh + 10) as f64 / ph;
    let obstacles = obstacles(c.prepared, c.vlines, c.hlines, x, y, c.ty);
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    let boxes = [
        (1.0 - fw, 1.0 - fh, 1.0, 1.0),
        (0.0, 1.0 - fh, fw, 1.0),
        (1.0 - fw, 0.0, 1.0, fh),
        (0.0, 0.0, fw, fh),
    ];
    let counts: Vec<usize> = boxes
        .iter()
        .map(|bx| obstacles.iter().filter(|o| overlaps(o, bx)).count())
        .collect();
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    if counts[best] == 0 || fh > 0.6 || fw > 0.9 {
        return Fit {
            x,
            y,
            legend: Some(corners[best].clone()),
        };
    }
    // Every corner holds data: make room above the data.
    y.1 = y.0 + (y.1 - y.0) / (1.0 - fh - 0.02);
    if c.equal {
        (x, y) = equalise(x, y, pw, ph);
    }
    Fit {
        x,
        y,
        legend: Some(SeriesLabelPosition::UpperRight),
    }
}

/// The tick step plotters uses for at most `n` ticks over `r`: the finest of 1, 2 or 5 times
/// a power of ten for which no more than `n` multiples fall inside `r`.
fn nice_step(r: (f64, f64), n: usize) -> f64 {
    let (lo, hi) = r;
    let span = hi - lo;
    if n == 0 || span.is_nan() || span <= 0.0 || !span.is_finite() {
        return if span > 0.0 && span.is_finite() {
            span
        } else {
            1.0
        };
    }
    let count = |s: f64| (hi / s).floor() - (lo / s).ceil() + 1.0;
    let mut cur = 10f64.powf(span.log10().ceil());
    for _ in 0..4 {
        if count(cur) <= n as f64 {
            break;
        }
        cur *= 10.0;
    }
    let mut best = cur;
    for _ in 0..40 {
        for m in [2.0, 5.0, 10.0] {
            let s = cur / m;
            if count(s) > n as f64 {
                return best;
            }
            best = s;
        }
        cur /= 10.0;
    }
    best
}

/// The label count to ask for so that a linear axis over `r` shows at least three labelled
/// ticks (a single "0" tells nothing of the magnitude): `n`, raised until [`nice_step`]'s
/// step leaves three multiples inside `r`. Log axes keep `n` (their ticks come from
/// [`log_ticks`], which gives three or more by itself).
fn three_ticks(r: (f64, f64), n: usize, log: bool) -> usize {
    let span = r.1 - r.0;
    if log || span.is_nan() || span <= 0.0 || !span.is_finite() {
        return n;
    }
    let count = |n: usize| {
        let step = nice_step(r, n);
        (r.1 / step).floor() - (r.0 / step).ceil() + 1.0
    };
    let mut m = n.max(1);
    while count(m) < 3.0 && m < n + 40 {
        m += 1;
    }
    m
}

/// The labelled ticks of a log axis over `[lo, hi]` (data units, `0 < lo < hi`): the decades
/// inside it (every k-th when there are more than `n`); when fewer than three decades fall
/// inside, the 1-2-5 multiples of each decade, then every 1..9 multiple; on a range
/// narrower than that, linear ticks. Exact decimals (`2e-3`, not `2·0.001`).
fn log_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let sets: [&[u32]; 3] = [&[1], &[1, 2, 5], &[1, 2, 3, 4, 5, 6, 7, 8, 9]];
    for mult in sets {
        let mut v: Vec<f64> = Vec::new();
        for k in k0..=k1.min(k0 + 400) {
            for m in mult {
                let x: f64 = format!("{m}e{k}").parse().unwrap_or(f64::NAN);
                if inside(x) {
                    v.push(x);
                }
            }
        }
        if v.len() >= 3 {
            let n = n.max(3);
            if mult.len() == 1 && v.len() > n {
                // ⌊len/n⌋ keeps at least n of them.
                let every = v.len() / n;
                v = v.into_iter().step_by(every).collect();
            }
            return v;
        }
    }
    let step = nice_step((lo, hi), 4);
    let (a, b) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
    (a..=b.min(a + 50)).map(|k| k as f64 * step).collect()
}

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
    static TICKS: std::cell::RefCell<Option<Vec<PanelTicks>>> = const { std::cell::RefCell::new(None) };
}

/// Render with `f` and return, beside its result, the ticks of every panel it drew on this
/// thread: the figure check of the tests reads every axis of every figure this way.
pub fn tick_record<R>(f: impl FnOnce() -> R) -> (R, Vec<PanelTicks>) {
    let prev = TICKS.with(|t| t.borrow_mut().replace(Vec::new()));
    let r = f();
    let got = TICKS.with(|t| std::mem::replace(&mut *t.borrow_mut(), prev));
    (r, got.unwrap_or_default())
}

fn record_ticks<DB: DrawingBackend, C: CoordTranslate>(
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

/// The tick labels a linear (or, `log`, a log10-transformed) axis over `r` will show, for
/// measuring their width.
fn y_tick_texts(r: (f64, f64), n: usize, log: bool) -> Vec<String> {
    if log {
        return log_ticks(10f64.powf(r.0), 10f64.powf(r.1), n)
            .into_iter()
            .map(fmt_log)
            .collect();
    }
    let step = nice_step(r, n);
    let k0 = (r.0 / step).ceil() as i64;
    let k1 = (r.1 / step).floor() as i64;
    (k0..=k1.min(k0 + 50))
        .map(|k| fmt_linear(k as f64 * step, r, n))
        .collect()
}

/// Keeps, per pixel column, the first, lowest, highest and last point of a long line whose x
/// never decreases; for other long lines drops points that land on the pixel of the previous
/// kept point.
fn thin_path(
    seg: &mut Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
    pw: f64,
    ph: f64,
) {
    if seg.len() <= 4 * pw as usize {
        return;
    }
    let col = |v: f64| ((v - x.0) / (x.1 - x.0) * pw).floor() as i64;
    let row = |v: f64| ((ty(v) - y.0) / (y.1 - y.0) * ph).floor() as i64;
    let monotone = seg.windows(2).all(|w| w[1].0 >= w[0].0);
    let mut out = Vec::with_capacity(8 * pw as usize);
    if monotone {
        let mut i = 0;
        while i < seg.len() {
            let c = col(seg[i].0);
            let mut j = i;
            let (mut lo, mut hi) = (i, i);
            while j < seg.len() && col(seg[j].0) == c {
                if seg[j].1 < seg[lo].1 {
                    lo = j;
                }
                if seg[j].1 > seg[hi].1 {
                    hi = j;
                }
                j += 1;
            }
            let mut keep = [i, lo, hi, j - 1];
            keep.sort_unstable();
            let mut last = usize::MAX;
            for k in keep {
                if k != last {
                    out.push(seg[k]);
                    last = k;
                }
            }
            i = j;
        }
    } else {
        let mut last = (i64::MIN, i64::MIN);
        let n = seg.len();
        for (k, &p) in seg.iter().enumerate() {
            let px = (col(p.0), row(p.1));
            if px != last || k == n - 1 {
                out.push(p);
                last = px;
            }
        }
    }
    *seg = out;
}

/// Splits a polyline, given by the backend pixels its points are drawn at, into pieces
/// (index ranges; neighbours share their end point) none of which turns by more than 90° at
/// a vertex. A single point or a line without sharp turns is one piece.
///
/// Why: plotters' bitmap backend fills a stroke wider than one pixel as one polygon offset by
/// half the width d on each side of the line. At a vertex with interior angle θ the two
/// offset edges on the inner side meet d / sin(θ/2) away from it (plotters bevels only the
/// outer side), so a near reversal — which the per-column thinning of `thin_path` makes of
/// every noisy line: first, min, max, last point of a column — shot a thin spike hundreds of
/// pixels out of the panel in the PNG (the SVG, stroked by the browser, was fine). With turns
/// of at most 90° every join stays within √2·d of its vertex; the SVG is split the same way,
/// so both formats draw the same picture.
fn split_sharp_turns(px: &[(i32, i32)]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    // Index of the last point at a new pixel, and the direction that reached it.
    let mut last = 0;
    let mut dir: Option<(i64, i64)> = None;
    for i in 1..px.len() {
        if px[i] == px[last] {
            continue;
        }
        let d = (
            i64::from(px[i].0 - px[last].0),
            i64::from(px[i].1 - px[last].1),
        );
        if let Some(p) = dir {
            if p.0 * d.0 + p.1 * d.1 < 0 {
                out.push(start..last + 1);
                start = last;
            }
        }
        dir = Some(d);
        last = i;
    }
    out.push(start..px.len());
    out
}

/// Drops points that land on an already used pixel.
fn thin_points(
    pts: &mut Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
    pw: f64,
    ph: f64,
) {
    if pts.len() <= 2000 {
        return;
    }
    let mut seen = HashSet::new();
    pts.retain(|&(px, py)| {
        let c = ((px - x.0) / (x.1 - x.0) * pw).floor() as i64;
        let r = ((ty(py) - y.0) / (y.1 - y.0) * ph).floor() as i64;
        seen.insert((c, r))
    });
}

/// Rectangles (u0, v0, u1, v1) in plot-normalised coordinates ([0,1]², v up) covered by data.
fn obstacles(
    prepared: &[Prepared],
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
) -> Vec<(f64, f64, f64, f64)> {
    let u = |v: f64| (v - x.0) / (x.1 - x.0);
    let w = |v: f64| (ty(v) - y.0) / (y.1 - y.0);
    let mut out = Vec::new();
    for p in prepared {
        match &p.geom {
            Geom::Path { segs, .. } => {
                for seg in segs {
                    for (k, &(px, py)) in seg.iter().enumerate() {
                        let (a, b) = (u(px), w(py));
                        out.push((a, b, a, b));
                        if let Some(&(qx, qy)) = seg.get(k + 1) {
                            // Sample long segments so a line crossing a corner counts.
                            let (c, d) = (u(qx), w(qy));
                            let len = (c - a).hypot(d - b);
                            let steps = ((len / 0.02).ceil() as usize).min(50);
                            for s in 1..steps {
                                let t = s as f64 / steps as f64;
                                let (e, f) = (a + t * (c - a), b + t * (d - b));
                                out.push((e, f, e, f));
                            }
                        }
                    }
                }
            }
            Geom::Points(pts) => {
                out.extend(pts.iter().map(|&(px, py)| {
                    let (a, b) = (u(px), w(py));
                    (a, b, a, b)
                }));
            }
            Geom::Bars { bars, width } => {
                // Bars stand on zero, or on the bottom of a log axis (where ty(0) = -inf).
                let base = if ty(0.0).is_finite() { w(0.0) } else { 0.0 };
                for &(cx, h) in bars {
                    let (a0, a1) = (u(cx - 0.5 * width), u(cx + 0.5 * width));
                    let top = w(h);
                    out.push((a0, base.min(top), a1, top.max(base)));
                }
            }
            Geom::HBars { bars, .. } => {
                for &(vx, row) in bars {
                    let (a0, a1) = (u(0.0).min(u(vx)), u(0.0).max(u(vx)));
                    out.push((a0, w(row - 0.35), a1, w(row + 0.35)));
                }
            }
        }
    }
    for (vx, _) in vlines {
        let a = u(*vx);
        out.push((a, 0.0, a, 1.0));
    }
    for (vy, _) in hlines {
        let b = w(*vy);
        out.push((0.0, b, 1.0, b));
    }
    out
}

fn overlaps(o: &(f64, f64, f64, f64), bx: &(f64, f64, f64, f64)) -> bool {
    o.0 <= bx.2 && o.2 >= bx.0 && o.1 <= bx.3 && o.3 >= bx.1
}

fn draw_contents<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    lay: &Layout<'_>,
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    has_data: bool,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let sz = lay.sz;
    let panel = lay.panel;
    let (x, y) = (lay.x, lay.y);
    let log_y = panel.log_y;

    // Axes and grid.
    let (nx, ny) = (lay.x_labels, lay.y_labels);
    let xf = move |v: &f64| fmt_linear(*v, x, nx);
    let yf = move |v: &f64| {
        if log_y {
            fmt_log(*v)
        } else {
            fmt_linear(*v, y, ny)
        }
    };
    {
        let mut mesh = chart.configure_mesh();
        mesh.x_labels(lay.x_labels)
            .y_labels(lay.y_labels)
            .label_style(font(sz.tick))
            .axis_desc_style(font(sz.desc))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK.mix(0.8))
            .x_label_formatter(&xf)
            .y_label_formatter(&yf);
        if !panel.x_label.is_empty() {
            mesh.x_desc(panel.x_label.as_str());
        }
        if !panel.y_label.is_empty() {
            mesh.y_desc(panel.y_label.as_str());
        }
        mesh.draw().map_err(draw_err)?;
    }

    let stroke = sz.stroke;
    let with_legend = lay.legend.is_some();
    let lsz = sz.px(20.0);

    for p in &lay.prepared {
        let color = p.color;
        let line_style = ShapeStyle {
            color: color.to_rgba(),
            filled: false,
            stroke_width: stroke,
        };
        let label = if with_legend && !p.label.is_empty() {
            Some(p.label.as_str())
        } else {
            None
        };
        match &p.geom {
            Geom::Path { segs, dashed } => {
                let (dash, gap) = (sz.px(8.0).max(2), sz.px(5.0).max(2));
                let mut first = true;
                // Each piece is drawn on its own so that no stroke turns sharply (see
                // `split_sharp_turns`).
                let pieces: Vec<&[(f64, f64)]> = segs
                    .iter()
                    .flat_map(|seg| {
                        let px: Vec<(i32, i32)> =
                            seg.iter().map(|p| chart.backend_coord(p)).collect();
                        split_sharp_turns(&px).into_iter().map(move |r| &seg[r])
                    })
                    .collect();
                for seg in pieces {
                    let anno = if seg.len() == 1 {
                        chart
                            .draw_series(std::iter::once(Circle::new(
                                seg[0],
                                sz.radius,
                                color.filled(),
                            )))
                            .map_err(draw_err)?
                    } else if *dashed {
                        chart
                            .draw_series(DashedLineSeries::new(
                                seg.iter().copied(),
                                dash,
                                gap,
                                line_style,
                            ))
                            .map_err(draw_err)?
                    } else {
                        chart
                            .draw_series(LineSeries::new(seg.iter().copied(), line_style))
                            .map_err(draw_err)?
                    };
                    if first {
                        if let Some(l) = label {
                            let is_dashed = *dashed;
                            anno.label(l).legend(move |(lx, ly)| {
                                let pts = vec![(lx, ly), (lx + lsz, ly)];
                                if is_dashed {
                                    DashedPathElement::new(pts, dash, gap, line_style).into_dyn()
                                } else {
                                    PathElement::new(pts, line_style).into_dyn()
                                }
                            });
                        }
                    }
                    first = false;
                }
            }
            Geom::Points(pts) => {
                let r = sz.radius;
                let anno = chart
                    .draw_series(pts.iter().map(|&pt| Circle::new(pt, r, color.filled())))
                    .map_err(draw_err)?;
                if let Some(l) = label {
                    anno.label(l)
                        .legend(move |(lx, ly)| Circle::new((lx + lsz / 2, ly), r, color.filled()));
                }
            }
            Geom::Bars { bars, width } => {
                let base = if log_y { y.0 } else { 0.0 };
                let hw = 0.5 * width;
                let fill = color.mix(0.55).filled();
                let edge = ShapeStyle {
                    color: color.to_rgba(),
                    filled: false,
                    stroke_width: 1,
                };
                let anno = chart
                    .draw_series(
                        bars.iter()
                            .map(|&(cx, h)| Rectangle::new([(cx - hw, base), (cx + hw, h)], fill)),
                    )
                    .map_err(draw_err)?;
                if let Some(l) = label {
                    let half = sz.px(6.0);
                    anno.label(l).legend(move |(lx, ly)| {
                        Rectangle::new([(lx, ly - half), (lx + lsz, ly + half)], fill)
                    });
                }
                chart
                    .draw_series(
                        bars.iter()
                            .map(|&(cx, h)| Rectangle::new([(cx - hw, base), (cx + hw, h)], edge)),
                    )
                    .map_err(draw_err)?;
            }
            Geom::HBars { bars, labels } => {
                chart
                    .draw_series(bars.iter().map(|&(vx, row)| {
                        let c = if vx >= 0.0 { POSITIVE } else { NEGATIVE };
                        Rectangle::new([(0.0, row - 0.35), (vx, row + 0.35)], c.mix(0.75).filled())
                    }))
                    .map_err(draw_err)?;
                // Names on the y axis.
                let name_style = font(sz.tick).pos(Pos::new(HPos::Right, VPos::Center));
                let off = sz.px(8.0);
                chart
                    .draw_series(labels.iter().map(|(row, l)| {
                        EmptyElement::at((x.0, *row))
                            + Text::new(l.clone(), (-off, 0), name_style.clone())
                    }))
                    .map_err(draw_err)?;
                // Values next to zero, on the side away from the bar.
                let right = font(sz.tick * 0.9).pos(Pos::new(HPos::Left, VPos::Center));
                let left = font(sz.tick * 0.9).pos(Pos::new(HPos::Right, VPos::Center));
                let gap = sz.px(5.0);
                chart
                    .draw_series(bars.iter().map(|&(vx, row)| {
                        let t = format!("{vx:+.2}");
                        if vx >= 0.0 {
                            EmptyElement::at((0.0, row)) + Text::new(t, (-gap, 0), left.clone())
                        } else {
                            EmptyElement::at((0.0, row)) + Text::new(t, (gap, 0), right.clone())
                        }
                    }))
                    .map_err(draw_err)?;
            }
        }
    }

    // Reference lines, labels outside the plot (see `draw_panel`).
    let ref_style = ShapeStyle {
        color: BLACK.mix(0.7),
        filled: false,
        stroke_width: stroke,
    };
    let faint = ShapeStyle {
        color: BLACK.mix(0.3),
        filled: false,
        stroke_width: 1,
    };
    let (dash, gap) = (sz.px(6.0).max(2), sz.px(4.0).max(2));
    let label_font = font(sz.tick);
    let pad = sz.px(4.0);
    let plot_w = chart.plotting_area().dim_in_pixel().0 as i32;
    let measure = chart.plotting_area().strip_coord_spec();
    let text_w = |t: &str| {
        measure
            .estimate_text_size(t, &label_font)
            .map(|(w, _)| w as i32)
            .unwrap_or(0)
    };
    let (left_px, _) = chart.backend_coord(&(x.0, y.1));
    let mut vlabels: Vec<(i32, f64, &str, i32)> = Vec::new();
    for (vx, label) in vlines {
        let style = if label.is_empty() { faint } else { ref_style };
        chart
            .draw_series(DashedLineSeries::new(
                [(*vx, y.0), (*vx, y.1)],
                dash,
                gap,
                style,
            ))
            .map_err(draw_err)?;
        if !label.is_empty() {
            let (px, _) = chart.backend_coord(&(*vx, y.1));
            vlabels.push((px - left_px, *vx, label.as_str(), text_w(label)));
        }
    }
    // Centred over their line, kept within the plot's width, rows assigned greedily.
    vlabels.sort_by_key(|l| l.0);
    let rows = lay.vrows.max(1);
    let mut row_end = vec![i32::MIN; rows];
    for (rel, vx, label, tw) in vlabels {
        let x0 = (rel - tw / 2).clamp(-pad, (plot_w + pad - tw).max(-pad));
        let row = (0..rows)
            .find(|&r| row_end[r] + pad * 2 <= x0)
            .unwrap_or_else(|| (0..rows).min_by_key(|&r| row_end[r]).unwrap_or(0));
        row_end[row] = x0 + tw;
        let dy = -pad - row as i32 * lay.line_h;
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((vx, y.1))
                    + Text::new(
                        label.to_string(),
                        (x0 - rel, dy),
                        label_font.clone().pos(Pos::new(HPos::Left, VPos::Bottom)),
                    ),
            ))
            .map_err(draw_err)?;
    }
    for (hy, label) in hlines {
        chart
            .draw_series(DashedLineSeries::new(
                [(x.0, *hy), (x.1, *hy)],
                dash,
                gap,
                ref_style,
            ))
            .map_err(draw_err)?;
        if !label.is_empty() {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x.1, *hy))
                        + Text::new(
                            label.clone(),
                            (pad, 0),
                            label_font.clone().pos(Pos::new(HPos::Left, VPos::Center)),
                        ),
                ))
                .map_err(draw_err)?;
        }
    }

    if !has_data {
        let mid = (x.0 + x.1) * 0.5;
        let ymid = if log_y {
            (y.0 * y.1).sqrt()
        } else {
            (y.0 + y.1) * 0.5
        };
        chart
            .draw_series(std::iter::once(Text::new(
                "no data",
                (mid, ymid),
                font(sz.title)
                    .color(&BLACK.mix(0.5))
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )))
            .map_err(draw_err)?;
    }

    if let Some(pos) = lay.legend.clone() {
        chart
            .configure_series_labels()
            .position(pos)
            .margin(sz.px(10.0).max(1) as u32)
            .legend_area_size(sz.px(30.0).max(1) as u32)
            .label_font(font(sz.legend))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::sync::atomic::{AtomicU64, Ordering};

    fn scratch_dir(tag: &str) -> PathBuf {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "afsmc-plot-test-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    // issue 10: the shared legend band.
    #[test]
    fn shared_legend_names_each_series_once_above_the_panels() {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
        let panel = |k: f64| {
            let mut p = Panel::new(format!("panel {k}"), "t (s)", "y");
            for (j, name) in ["alpha-series", "beta-series", "gamma-series"]
                .iter()
                .enumerate()
            {
                let ys = t.iter().map(|t| k * (t + j as f64)).collect();
                let style = if j == 0 { Style::Dashed } else { Style::Line };
                p.series.push(Series::new(*name, t.clone(), ys, style));
            }
            p
        };
        let mut fig = Figure::new("shared", vec![panel(1.0), panel(2.0), panel(3.0)], 3);
        fig.width = 1200;
        fig.height = 500;
        let count = |fig: &Figure| render_svg(fig).unwrap().matches("beta-series").count();
        assert_eq!(count(&fig), 3, "one legend per panel");
        fig.shared_legend = true;
        assert_eq!(count(&fig), 1, "one legend for the figure");
        // Without per-panel legends the data fill the y range (no headroom): the top tick
        // of the first panel (data 0..3.99) stays below 4.4.
        let (r, ticks) = tick_record(|| render_svg(&fig));
        r.unwrap();
        let top: f64 = ticks[0].y.last().unwrap().parse().unwrap();
        assert!(top <= 4.4, "{:?}", ticks[0].y);
    }

    fn two_panel_figure() -> Figure {
        let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.01).collect();
        let mut a = Panel::new("Joint angles", "time [s]", "angle [rad]");
        a.series.push(Series::line(
            "q1",
            t.clone(),
            t.iter().map(|t| (2.0 * t).sin()).collect(),
        ));
        a.series.push(Series::new(
            "q1 reference",
            t.clone(),
            t.iter().map(|t| (2.0 * t).sin() * 0.9).collect(),
            Style::Dashed,
        ));
        a.series.push(Series::line(
            "q2",
            t.clone(),
            t.iter().map(|t| (3.0 * t).cos() * 0.5).collect(),
        ));
        a.hlines.push((0.8, "limit".into()));
        let mut b = Panel::new("Tracking error", "time [s]", "|e| [rad]");
        b.log_y = true;
        b.series.push(Series::line(
            "",
            t.clone(),
            t.iter().map(|t| 0.1 * (-t).exp() + 1e-4).collect(),
        ));
        b.vlines.push((2.5, "settled".into()));
        Figure::new("Nominal plant", vec![a, b], 2)
    }

    fn ihdr_size(png: &[u8]) -> (u32, u32) {
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        (w, h)
    }

    #[test]
    fn svg_contains_title_and_labels() {
        let svg = render_svg(&two_panel_figure()).unwrap();
        assert!(svg.contains("<svg"));
        for text in [
            "Nominal plant",
            "Joint angles",
            "Tracking error",
            "time [s]",
            "angle [rad]",
            "q1 reference",
            "settled",
            "limit",
        ] {
            assert!(svg.contains(text), "missing {text:?}");
        }
    }

    #[test]
    fn png_has_signature_size_and_content() {
        let mut fig = two_panel_figure();
        fig.width = 900;
        fig.height = 600;
        let png = render_png(&fig).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        assert_eq!(ihdr_size(&png), (900, 600));
        let distinct: HashSet<u8> = png.iter().copied().collect();
        assert!(distinct.len() > 100, "{} distinct bytes", distinct.len());
    }

    fn degenerate_figure() -> Figure {
        let mut constant = Panel::new("constant", "x", "y");
        constant
            .series
            .push(Series::line("c", vec![1.0, 1.0, 1.0], vec![2.0, 2.0, 2.0]));
        constant
            .series
            .push(Series::new("d", vec![1.0], vec![2.0], Style::Points));
        let mut empty = Panel::new("empty", "x", "y");
        empty.series.push(Series::line("e", vec![], vec![]));
        empty
            .series
            .push(Series::new("f", vec![], vec![], Style::Bars { width: 1.0 }));
        let mut nan = Panel::new("nan", "x", "y");
        nan.series.push(Series::line(
            "n",
            vec![0.0, 1.0, f64::NAN, 3.0, 4.0, 5.0],
            vec![1.0, f64::INFINITY, 2.0, f64::NAN, 1.5, f64::NEG_INFINITY],
        ));
        nan.series.push(Series::new(
            "all nan",
            vec![f64::NAN; 3],
            vec![f64::NAN; 3],
            Style::Points,
        ));
        nan.vlines.push((f64::NAN, "bad".into()));
        nan.hlines.push((f64::INFINITY, "bad".into()));
        let mut log = Panel::new("log", "x", "y");
        log.log_y = true;
        log.series.push(Series::line(
            "zeros",
            vec![0.0, 1.0, 2.0, 3.0],
            vec![0.0, 1e-3, 0.0, -1.0],
        ));
        log.series.push(Series::new(
            "steps",
            vec![0.0, 1.0, 2.0],
            vec![1.0, 10.0, 0.0],
            Style::Step,
        ));
        log.hlines.push((0.0, "zero".into()));
        let mut all_zero_log = Panel::new("log of zeros", "x", "y");
        all_zero_log.log_y = true;
        all_zero_log
            .series
            .push(Series::line("", vec![0.0, 1.0], vec![0.0, 0.0]));
        let mut aspect = Panel::new("equal aspect, one point", "x [m]", "y [m]");
        aspect.equal_aspect = true;
        aspect.series.push(Series::line("", vec![0.3], vec![0.4]));
        let huge = Panel {
            series: vec![Series::line("", vec![0.0, 1.0], vec![-1e308, 1e308])],
            ..Panel::new("huge", "", "")
        };
        Figure::new(
            "degenerate",
            vec![constant, empty, nan, log, all_zero_log, aspect, huge],
            3,
        )
    }

    #[test]
    fn degenerate_data_renders() {
        let fig = degenerate_figure();
        render_svg(&fig).unwrap();
        render_png(&fig).unwrap();
        // Panels count without data too; cols = 0 means one column; no panels at all.
        render_svg(&Figure::new("", vec![Panel::default()], 0)).unwrap();
        render_png(&Figure::new("nothing", vec![], 1)).unwrap();
        // Helpers on empty or non-finite input.
        let fig = Figure::new(
            "empty helpers",
            vec![
                histogram_panel("h", "x", &[], 10, None),
                histogram_panel("h", "x", &[f64::NAN, 3.0, 3.0], 0, Some((3.0, "s".into()))),
                ecdf_panel("e", "x", &[f64::NAN], None),
                scatter_panel("s", "x", "y", &[1.0], &[]),
                tornado_panel("t", &[]),
                tornado_panel("t", &[("a".into(), f64::NAN), ("b".into(), 0.0)]),
            ],
            3,
        );
        render_png(&fig).unwrap();
    }

    #[test]
    fn tick_labels_are_short_and_exact() {
        assert_eq!(nice_step((0.0, 1.0), 5), 0.5);
        assert_eq!(nice_step((0.0, 1.0), 6), 0.2);
        assert_eq!(nice_step((-1.1, 1.1), 4), 1.0);
        let r = (-1.1, 1.1);
        let t: Vec<String> = [-1.0, -0.5, 0.0, 0.5, 1.0]
            .iter()
            .map(|&v| fmt_linear(v, r, 5))
            .collect();
        assert_eq!(t, ["-1.0", "-0.5", "0", "0.5", "1.0"]);
        assert_eq!(fmt_linear(2.0, (0.0, 5.25), 6), "2");
        assert_eq!(fmt_linear(0.02, (0.019, 0.052), 4), "0.02");
        assert_eq!(fmt_linear(1.5e-4, (0.0, 2e-4), 5), "1.5e-4");
        assert_eq!(fmt_linear(250000.0, (0.0, 5e5), 6), "2.5e5");
        assert_eq!(fmt_log(0.001), "0.001");
        assert_eq!(fmt_log(1e-6), "1e-6");
        assert_eq!(fmt_log(100.0), "100");
    }

    #[test]
    fn log_axes_get_three_exact_ticks() {
        // Decades when there are three or more; every k-th when there are many; 1-2-5 on a
        // range of a decade or two; 1..9 on a shorter one; linear inside a factor of 1.2.
        assert_eq!(log_ticks(1e-4, 0.2, 8), [1e-4, 1e-3, 1e-2, 1e-1]);
        assert_eq!(
            log_ticks(1e-12, 1e3, 5),
            [1e-12, 1e-9, 1e-6, 1e-3, 1.0, 1e3]
        );
        assert_eq!(log_ticks(0.03, 0.9, 6), [0.05, 0.1, 0.2, 0.5]);
        assert_eq!(log_ticks(2.5, 4.5, 6), [3.0, 4.0]);
        assert_eq!(log_ticks(2.05, 4.5, 6), [3.0, 4.0]);
        assert_eq!(log_ticks(1.5, 4.5, 6), [2.0, 3.0, 4.0]);
        assert_eq!(log_ticks(1.0, 1.1, 6), [1.0, 1.05, 1.1]);
        assert!(log_ticks(0.0, 1.0, 6).is_empty());
        // As drawn and recorded: the log panel of the sample figure has three or more
        // labelled ticks, all checked by tick_problems (which no longer skips log axes).
        let (r, ticks) = tick_record(|| render_svg(&two_panel_figure()));
        let svg = r.unwrap();
        let log = ticks
            .iter()
            .find(|t| t.log_y)
            .expect("a log panel recorded");
        assert!(log.y.len() >= 3, "{:?}", log.y);
        for t in &log.y {
            assert!(
                svg.contains(&format!(">\n{t}\n</text>")),
                "tick {t} not drawn"
            );
        }
        assert!(
            tick_problems(&ticks).is_empty(),
            "{:#?}",
            tick_problems(&ticks)
        );
        let mut one = ticks.clone();
        one.iter_mut().find(|t| t.log_y).unwrap().y.truncate(1);
        assert_eq!(tick_problems(&one).len(), 1);
    }

    #[test]
    fn a_clipped_title_or_label_is_a_problem() {
        let fig = two_panel_figure();
        let (r, ticks) = tick_record(|| render_svg(&fig));
        r.unwrap();
        let texts: Vec<&TextFit> = ticks.iter().flat_map(|t| &t.texts).collect();
        // Two panels × (title, x label, y label) and the figure title, each measured.
        assert_eq!(texts.len(), 7, "{texts:#?}");
        assert!(texts.iter().all(|f| f.width > 0 && f.width <= f.room));
        let mut long = fig.clone();
        long.title = "A figure title far too long for a figure a thousand pixels wide, \
                      which plotters would clip at both ends of the title line"
            .into();
        long.panels[1].y_label = "a y label longer than the plot is tall: ".repeat(4);
        let (r, ticks) = tick_record(|| render_svg(&long));
        r.unwrap();
        let p = tick_problems(&ticks);
        assert_eq!(p.len(), 2, "{p:#?}");
        assert!(
            p[0].contains("y label") && p[1].contains("figure title"),
            "{p:#?}"
        );
    }

    #[test]
    fn bad_sizes_are_errors() {
        let mut fig = two_panel_figure();
        fig.width = 0;
        assert!(matches!(
            render_svg(&fig),
            Err(PlotError::InvalidSize { .. })
        ));
        let fig = Figure {
            width: 200,
            height: 150,
            ..Figure::new("t", vec![Panel::default(); 12], 4)
        };
        assert!(matches!(render_png(&fig), Err(PlotError::TooSmall { .. })));
    }

    // issue 10: a wide stroke that turns sharply drew spikes far outside its panel in the PNG.
    #[test]
    fn png_lines_stay_inside_the_plotting_rectangle() {
        // A reversal at every point (1.5 px across, hundreds of pixels up or down), and a long
        // noisy line that `thin_path` turns into a zig-zag in every pixel column.
        let zig_x: Vec<f64> = (0..600).map(f64::from).collect();
        let zig_y: Vec<f64> = (0..600)
            .map(|i| f64::from(i % 2) + 1e-3 * f64::from(i))
            .collect();
        let mut state = 12345u64;
        let noisy_x: Vec<f64> = (0..50_000).map(|i| f64::from(i) * 2e-4).collect();
        let noisy_y: Vec<f64> = noisy_x
            .iter()
            .map(|t| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (3.0 * t).sin() + ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5)
            })
            .collect();
        for (name, xs, ys) in [("zig-zag", zig_x, zig_y), ("noisy", noisy_x, noisy_y)] {
            let mut p = Panel::new(name, "t", "y");
            p.series.push(Series::line("", xs, ys));
            let fig = Figure::new("", vec![p], 1);
            let (png, ticks) = tick_record(|| render_png(&fig));
            let img = image::load_from_memory(&png.unwrap()).unwrap().to_rgb8();
            assert_eq!(ticks.len(), 1);
            // A stroke on the edge of the rectangle may reach half its width beyond it.
            let slack = Sizes::for_figure(fig.width, fig.height).stroke as i32;
            let (l, t, r, b) = ticks[0].plot_px;
            assert!(
                l > 0 && t >= 0 && r > l + 100 && b > t + 100,
                "{:?}",
                ticks[0].plot_px
            );
            let (mut inside, mut outside) = (0, Vec::new());
            for (x, y, px) in img.enumerate_pixels() {
                let c = PALETTE[0];
                let dist: i32 = (0..3)
                    .map(|k| (i32::from(px[k]) - i32::from([c.0, c.1, c.2][k])).abs())
                    .sum();
                if dist > 60 {
                    continue;
                }
                let (x, y) = (x as i32, y as i32);
                if x >= l - slack && x < r + slack && y >= t - slack && y < b + slack {
                    inside += 1;
                } else {
                    outside.push((x, y));
                }
            }
            assert!(
                inside > 1000,
                "{name}: only {inside} pixels of the line drawn"
            );
            assert!(
                outside.is_empty(),
                "{name}: {} pixels of the line outside the plotting rectangle {:?}, e.g. {:?}",
                outside.len(),
                ticks[0].plot_px,
                &outside[..outside.len().min(5)]
            );
        }
    }

    #[test]
    fn split_sharp_turns_cuts_only_at_reversals() {
        // A smooth arc, a right angle and repeated pixels stay one piece.
        assert_eq!(split_sharp_turns(&[(0, 0)]), vec![0..1]);
        assert_eq!(
            split_sharp_turns(&[(0, 0), (5, 0), (5, 0), (5, 5), (9, 9)]),
            vec![0..5]
        );
        // A reversal at (5, 0) (after a repeated pixel) and a 135° turn at (0, 1).
        let px = [(0, 0), (5, 0), (5, 0), (1, 0), (0, 1), (3, -2)];
        assert_eq!(split_sharp_turns(&px), vec![0..2, 1..5, 4..6]);
    }

    #[test]
    fn long_lines_are_thinned() {
        let n = 100_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-4).collect();
        let y: Vec<f64> = t.iter().map(|t| (40.0 * t).sin()).collect();
        let mut p = Panel::new("long", "t", "y");
        p.series.push(Series::line("", t, y));
        let svg = render_svg(&Figure::new("", vec![p], 1)).unwrap();
        assert!(svg.len() < 400_000, "svg is {} bytes", svg.len());
    }

    #[test]
    fn helper_panels_save_png_and_svg() {
        let dir = scratch_dir("helpers");
        let values: Vec<f64> = (0..400)
            .map(|i| {
                let u = (i as f64 + 0.5) / 400.0;
                0.02 + 0.01 * (u * 6.0).sin() + 0.02 * u * u
            })
            .collect();
        let xs: Vec<f64> = (0..200).map(|i| 0.8 + 0.4 * (i as f64 / 200.0)).collect();
        let ys: Vec<f64> = xs
            .iter()
            .enumerate()
            .map(|(i, x)| 0.03 * x + 0.004 * ((i * 37 % 11) as f64 - 5.0) / 5.0)
            .collect();
        let bars = vec![
            ("link-1 mass".to_string(), 0.72),
            ("payload".to_string(), -0.41),
            ("friction".to_string(), 0.05),
            ("link-2 length".to_string(), -0.88),
            ("sensor noise".to_string(), 0.23),
        ];
        let spec = Some((0.05, "spec 0.05 rad".to_string()));
        let mut arm = Panel::new("Arm, task space", "x [m]", "y [m]");
        arm.equal_aspect = true;
        arm.series.push(Series::line(
            "links",
            vec![0.0, 0.6, 0.9],
            vec![0.0, 0.4, 0.1],
        ));
        let circle: Vec<f64> = (0..=100)
            .map(|i| i as f64 / 100.0 * std::f64::consts::TAU)
            .collect();
        arm.series.push(Series::new(
            "target path",
            circle.iter().map(|a| 0.7 + 0.2 * a.cos()).collect(),
            circle.iter().map(|a| 0.2 + 0.2 * a.sin()).collect(),
            Style::Dashed,
        ));
        let panels = vec![
            (
                "hist",
                histogram_panel("Peak error", "max |e| [rad]", &values, 20, spec.clone()),
            ),
            (
                "ecdf",
                ecdf_panel("Peak error ECDF", "max |e| [rad]", &values, spec),
            ),
            (
                "scatter",
                scatter_panel("Error vs mass", "mass scale", "max |e| [rad]", &xs, &ys),
            ),
            ("tornado", tornado_panel("Sensitivity (Spearman)", &bars)),
            ("arm", arm),
        ];
        let mut all = Vec::new();
        for (name, panel) in panels {
            all.push(panel.clone());
            let stem = dir.join(name);
            save(&Figure::new(name, vec![panel], 1), &stem).unwrap();
            for ext in ["png", "svg"] {
                let path = dir.join(format!("{name}.{ext}"));
                let len = fs::metadata(&path).unwrap().len();
                assert!(len > 0, "{} is empty", path.display());
            }
        }
        save(&Figure::new("All helpers", all, 3), &dir.join("all")).unwrap();
        save(&two_panel_figure(), &dir.join("two_panel")).unwrap();
        save(&degenerate_figure(), &dir.join("degenerate")).unwrap();
        // Only the finished files are left: no temporary files.
        let stray: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(stray.is_empty(), "{stray:?}");
        if std::env::var_os("AFSMC_KEEP_PLOTS").is_none() {
            fs::remove_dir_all(&dir).unwrap();
        } else {
            eprintln!("plots kept in {}", dir.display());
        }
    }
}
