//! The tick record: what [`tick_record`] collects of every panel drawn (its tick labels, its
//! texts against their room, its plotting rectangle, the box of every text drawn) and what
//! [`tick_problems`] finds unreadable in it. The text boxes come from [`Recorder`], a
//! backend that passes everything on to the real one and notes where each text lands.

use std::cell::{Cell, RefCell};

use plotters::coord::CoordTranslate;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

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
    /// The x range the plotting rectangle spans, in data units.
    pub x_range: (f64, f64),
    /// Which figure of the record the panel belongs to (0 for the first figure drawn).
    pub figure: usize,
    /// Every text drawn for the panel (with the figure title and shared legend going to its
    /// figure's first panel): tick labels, titles, axis labels, bar names and values,
    /// reference-line labels, legend entries.
    pub boxes: Vec<TextBox>,
}

/// A text as drawn and its box in figure pixels: left, top, right, bottom (right and bottom
/// exclusive), measured with the bundled font as plotters lays it out.
#[derive(Debug, Clone, PartialEq)]
pub struct TextBox {
    pub text: String,
    pub px: (i32, i32, i32, i32),
}

impl TextBox {
    /// Whether the two boxes share pixels (touching edges do not).
    pub fn overlaps(&self, o: &TextBox) -> bool {
        let (a, b) = (self.px, o.px);
        a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
    }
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
/// fewer than three labelled ticks, a title or axis label wider than its room (clipped), a
/// text with a character the bundled font lacks or a combining mark (drawn beside its
/// letter), or two texts of a figure drawn over each
/// other (their boxes overlap). One line per problem (empty when all is well).
pub fn tick_problems(ticks: &[PanelTicks]) -> Vec<String> {
    let mut out = Vec::new();
    let figures = ticks.iter().map(|t| t.figure + 1).max().unwrap_or(0);
    for f in 0..figures {
        let boxes: Vec<(&str, &TextBox)> = ticks
            .iter()
            .filter(|t| t.figure == f)
            .flat_map(|t| t.boxes.iter().map(move |b| (t.title.as_str(), b)))
            .collect();
        for (p, b) in &boxes {
            let missing = super::missing_glyphs(&b.text);
            if !missing.is_empty() {
                out.push(format!(
                    "panel '{p}': text '{}' has characters the font lacks: {missing:?}",
                    b.text
                ));
            }
            let marks = super::combining_marks(&b.text);
            if !marks.is_empty() {
                out.push(format!(
                    "panel '{p}': text '{}' has combining marks drawn beside their letter: {marks:?}",
                    b.text
                ));
            }
        }
        for (i, (pa, a)) in boxes.iter().enumerate() {
            for (pb, b) in &boxes[i + 1..] {
                if a.overlaps(b) {
                    out.push(format!(
                        "panel '{pa}': text '{}' at {:?} overlaps '{}' at {:?} (panel '{pb}')",
                        a.text, a.px, b.text, b.px
                    ));
                }
            }
        }
    }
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
    pub(super) static TICKS: RefCell<Option<Vec<PanelTicks>>> = const { RefCell::new(None) };
    /// Text boxes drawn since the last [`flush_boxes`].
    static BOXES: RefCell<Vec<TextBox>> = const { RefCell::new(Vec::new()) };
    /// Figures started while recording.
    static FIGURES: Cell<usize> = const { Cell::new(0) };
}

fn recording() -> bool {
    TICKS.with(|t| t.borrow().is_some())
}

/// A figure starts (its panels get the next figure number of the record).
pub(super) fn start_figure() {
    if recording() {
        FIGURES.with(|f| f.set(f.get() + 1));
        BOXES.with(|b| b.borrow_mut().clear());
    }
}

/// Hands the text boxes drawn so far to the last panel recorded (texts drawn before a
/// figure's first panel is recorded wait for it).
pub(super) fn flush_boxes() {
    TICKS.with(|t| {
        if let Some(last) = t.borrow_mut().as_mut().and_then(|v| v.last_mut()) {
            BOXES.with(|b| last.boxes.append(&mut b.borrow_mut()));
        }
    });
}

/// A backend that passes everything on to `inner` and, while [`tick_record`] records, notes
/// the box of every text drawn.
pub(super) struct Recorder<B>(pub(super) B);

impl<B: DrawingBackend> DrawingBackend for Recorder<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }
    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        if recording() && style.color().alpha > 0.0 && !text.trim().is_empty() {
            if let Ok(((x0, y0), (x1, y1))) = style.layout_box(text) {
                // Where plotters' text drawing puts it: the anchor, then the rotation.
                let (w, h) = (x1 - x0, y1 - y0);
                let dx = match style.anchor().h_pos {
                    HPos::Left => 0,
                    HPos::Right => -w,
                    HPos::Center => -w / 2,
                };
                let dy = match style.anchor().v_pos {
                    VPos::Top => 0,
                    VPos::Center => -h / 2,
                    VPos::Bottom => -h,
                };
                let t = style.transform();
                let (ax, ay) = t.transform(dx, dy);
                let (bx, by) = t.transform(dx + w, dy + h);
                let px = (
                    pos.0 + ax.min(bx),
                    pos.1 + ay.min(by),
                    pos.0 + ax.max(bx),
                    pos.1 + ay.max(by),
                );
                BOXES.with(|b| {
                    b.borrow_mut().push(TextBox {
                        text: text.to_string(),
                        px,
                    })
                });
            }
        }
        self.0.draw_text(text, style, pos)
    }
    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.0.estimate_text_size(text, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }
}

/// Render with `f` and return, beside its result, the ticks of every panel it drew on this
/// thread: the figure check of the tests reads every axis of every figure this way.
pub fn tick_record<R>(f: impl FnOnce() -> R) -> (R, Vec<PanelTicks>) {
    let prev = TICKS.with(|t| t.borrow_mut().replace(Vec::new()));
    let prev_figures = FIGURES.with(|c| c.replace(0));
    let r = f();
    let got = TICKS.with(|t| std::mem::replace(&mut *t.borrow_mut(), prev));
    FIGURES.with(|c| c.set(prev_figures));
    BOXES.with(|b| b.borrow_mut().clear());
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
                x_range: lay.x,
                figure: FIGURES.with(|f| f.get()).saturating_sub(1),
                boxes: Vec::new(),
            });
        }
    });
}
