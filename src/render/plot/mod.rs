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
//! axis, an empty panel, a clipped text, a character the font lacks, or two texts drawn
//! over each other (every text drawn is recorded with its box).
//!
//! Long lines are thinned before drawing (per pixel column: first, min, max and last point
//! are kept), so a 10^5-step time series gives a small SVG that looks the same.
//!
//! Parts: `model` (the figure model and [`PlotError`]), `builders` (the common panels),
//! `draw` (the figure, its shared legend band, each panel's frame and fit), `contents` (a
//! panel's axes, series, reference lines and legend), `axes` (ranges, ticks and their
//! labels), `ticks` (the tick record and its check), `geom` (series reduced to what gets
//! drawn), `thin` (thinning, sharp turns, the data a legend avoids) and `theme` (sizes and
//! colours). This module holds the entry points ([`render_svg`], [`render_png`], [`save`])
//! and re-exports the public items of its parts.

mod axes;
mod builders;
mod contents;
mod draw;
mod geom;
mod model;
mod theme;
mod thin;
mod ticks;

#[cfg(test)]
mod tests;

pub use builders::{ecdf_panel, histogram_panel, scatter_panel, tornado_panel};
pub use model::{Figure, Panel, PlotError, Series, Style, FONT_FAMILY};
pub use ticks::{tick_problems, tick_record, PanelTicks, TextBox, TextFit};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::atomic::write_atomic;
use draw::draw_figure;
use model::{draw_err, MAX_SIDE, MIN_SIDE};
use ticks::Recorder;

static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// The characters of `text` the bundled font has no glyph for (drawn as a box in the PNG),
/// in order, each once. Whitespace counts as present.
pub fn missing_glyphs(text: &str) -> Vec<char> {
    use ab_glyph::Font;
    let Ok(font) = ab_glyph::FontRef::try_from_slice(FONT_BYTES) else {
        return text.chars().collect();
    };
    let mut out: Vec<char> = Vec::new();
    for c in text.chars() {
        if !c.is_whitespace() && font.glyph_id(c).0 == 0 && !out.contains(&c) {
            out.push(c);
        }
    }
    out
}

/// The combining marks in `text` (a dot or hat written after its letter, as in q̇ or μ̂),
/// each once. The figure layout advances past each glyph, so it draws the mark beside its
/// letter, not over it: a figure text spells such a symbol out (dq/dt, "estimate of μ") or
/// uses a precomposed letter (ė).
pub fn combining_marks(text: &str) -> Vec<char> {
    let mut out: Vec<char> = Vec::new();
    for c in text.chars() {
        let combining = matches!(c as u32, 0x0300..=0x036F | 0x1AB0..=0x1AFF | 0x1DC0..=0x1DFF | 0x20D0..=0x20FF);
        if combining && !out.contains(&c) {
            out.push(c);
        }
    }
    out
}

/// Renders the figure as a standalone SVG document.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    check_size(fig)?;
    ensure_font()?;
    let mut buf = String::new();
    guarded(|| {
        let root = Recorder(SVGBackend::with_string(&mut buf, (fig.width, fig.height)))
            .into_drawing_area();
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
        let root = Recorder(BitMapBackend::with_buffer(&mut rgb, (w, h))).into_drawing_area();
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

/// Registers the bundled font under [`FONT_FAMILY`], once; an error when it does not load.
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
