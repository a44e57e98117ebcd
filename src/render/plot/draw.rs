//! Drawing a figure: its title, the shared legend band, and each panel in its cell (the
//! title, the bands for reference-line labels, the data's ranges, the room the axis labels
//! take, the final fit, then the chart and its contents).

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::{
    fit_ranges, log_ticks, pad, three_ticks, y_tick_texts, Bounds, Fit, FitInput, Layout,
};
use super::contents::draw_contents;
use super::geom::{prepare, usable, Geom, Prepared};
use super::model::{draw_err, Figure, Panel, PlotError, Series, Style};
use super::theme::{font, Sizes, PALETTE, VALUE_FONT};
use super::thin::thin_prepared;
use super::ticks::{flush_boxes, record_ticks, start_figure, TextFit, TICKS};

/// Draws the figure: white ground, the title, the shared legend band if asked, then the
/// panels in a grid of equal cells.
pub(super) fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), PlotError> {
    start_figure();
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
    // A shared legend band; the panels then draw their series unlabelled.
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

/// Draws one panel into its cell: the title, then axes fitted to the data and to the room
/// their labels take, then the contents (see [`draw_contents`]).
pub(super) fn draw_panel<DB: DrawingBackend>(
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

    let bands = label_bands(&area, &vlines, &hlines, sz);
    let area = area.margin(bands.top, 0, 0, bands.right);
    let DataRanges {
        has_data,
        hbars,
        x,
        y,
    } = data_ranges(&prepared, &vlines, &hlines, log_y, &ty);
    let room = AxisRoom::measure(&area, panel, &prepared, hbars, sz)?;
    let (ph, phf) = (room.ph, room.ph as f64);
    let equal = panel.equal_aspect && !log_y && has_data;

    // Thin long lines and dense point clouds to what the pixels can show.
    let mut prepared = prepared;
    let est_pw = (room.aw - room.y_area(y)).max(40) as f64;
    thin_prepared(&mut prepared, x, y, &ty, est_pw, phf);

    let legend_px = legend_size(&room, &prepared);
    let ctx = FitInput {
        prepared: &prepared,
        vlines: &vlines,
        hlines: &hlines,
        ty: &ty,
        equal,
        legend_px,
    };
    let (fit, pw, y_area) = fit_axes(&room, &ctx, x, y)?;
    let (x, y) = (value_room(&room, &prepared, fit.x, pw), fit.y);

    let y_data = if log_y {
        (10f64.powf(y.0), 10f64.powf(y.1))
    } else {
        y
    };
    let y_labels = room.y_labels;
    let layout = Layout {
        panel,
        sz,
        prepared,
        x,
        y: y_data,
        legend: fit.legend,
        vrows: bands.vrows,
        line_h: bands.line_h,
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
    let texts = panel_texts(&room, panel, title_room, pw, ph);

    let mut builder = ChartBuilder::on(&area);
    builder
        .x_label_area_size(room.x_area)
        .y_label_area_size(y_area);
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
        draw_contents(&mut chart, &layout, &vlines, &hlines, has_data)?;
    } else {
        let mut chart = builder
            .build_cartesian_2d(x.0..x.1, y_data.0..y_data.1)
            .map_err(draw_err)?;
        record_ticks(&layout, has_data, hbars, texts, chart.plotting_area());
        draw_contents(&mut chart, &layout, &vlines, &hlines, has_data)?;
    }
    flush_boxes();
    Ok(())
}

/// A panel too small for its contents (its figure's sizes are filled in by [`draw_figure`]).
fn too_small() -> PlotError {
    PlotError::TooSmall {
        width: 0,
        height: 0,
        rows: 0,
        cols: 0,
    }
}

/// The bands that the labels of reference lines take outside the plot.
struct LabelBands {
    /// rows of vertical-line labels above the plot, and their height in pixels
    vrows: usize,
    line_h: i32,
    /// height of the band above the plot and width of the band right of it, in pixels
    top: i32,
    right: i32,
}

/// Labels of reference lines go outside the plot, so they never cover data: those of
/// vertical lines in a band above it (two rows when there are several), those of
/// horizontal lines in a band right of it.
fn label_bands<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    sz: &Sizes,
) -> LabelBands {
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
    LabelBands {
        vrows,
        line_h,
        top: top_band,
        right: right_band,
    }
}

/// The padded ranges of a panel's data (y transformed), before the final fit.
struct DataRanges {
    has_data: bool,
    /// The panel draws horizontal bars (its y axis names their rows).
    hbars: bool,
    x: (f64, f64),
    y: (f64, f64),
}

/// Data bounds (y transformed by `ty`) of the series and reference lines, padded; bars keep
/// zero in range, horizontal bars their rows.
fn data_ranges(
    prepared: &[Prepared],
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    log_y: bool,
    ty: &dyn Fn(f64) -> f64,
) -> DataRanges {
    let mut b = Bounds::empty();
    let mut bars_from_zero = false;
    let mut hbars = false;
    for p in prepared {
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
                for bar in bars {
                    b.add_x(bar.value);
                    if let Some((lo, hi)) = bar.interval {
                        b.add_x(lo);
                        b.add_x(hi);
                    }
                }
                for (row, _) in labels {
                    b.add_y(ty(*row - 0.5));
                    b.add_y(ty(*row + 0.5));
                }
            }
        }
    }
    for (x, _) in vlines {
        b.add_x(*x);
    }
    for (y, _) in hlines {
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
    DataRanges {
        has_data,
        hbars,
        x,
        y,
    }
}

/// Label areas and the plotting area in pixels: the room the axes' labels take, measured
/// with the bundled font in the panel's area.
struct AxisRoom<'a, DB: DrawingBackend> {
    area: &'a DrawingArea<DB, Shift>,
    sz: &'a Sizes,
    /// height of the x label area
    x_area: i32,
    /// width of the whole area and height of the plotting area
    aw: i32,
    ph: i32,
    /// labels asked of the y axis (0 for horizontal bars)
    y_labels: usize,
    /// width of the y axis description
    y_desc_w: i32,
    /// width of the widest row name of horizontal bars
    hbar_label_w: i32,
    hbars: bool,
    log_y: bool,
}

impl<'a, DB: DrawingBackend> AxisRoom<'a, DB> {
    fn measure(
        area: &'a DrawingArea<DB, Shift>,
        panel: &Panel,
        prepared: &[Prepared],
        hbars: bool,
        sz: &'a Sizes,
    ) -> Result<Self, PlotError> {
        let desc_h = sz.desc;
        let x_area = (sz.tick
            + sz.px(14.0) as f64
            + if panel.x_label.is_empty() {
                0.0
            } else {
                desc_h + sz.px(8.0) as f64
            })
        .round() as i32;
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
        let mut room = AxisRoom {
            area,
            sz,
            x_area,
            aw: aw as i32,
            ph,
            y_labels,
            y_desc_w,
            hbar_label_w: 0,
            hbars,
            log_y: panel.log_y,
        };
        room.hbar_label_w = prepared
            .iter()
            .filter_map(|p| match &p.geom {
                Geom::HBars { labels, .. } => {
                    labels.iter().map(|(_, l)| room.text_w(l, sz.tick)).max()
                }
                _ => None,
            })
            .max()
            .unwrap_or(0);
        Ok(room)
    }

    /// Width of `t` at font size `f` (estimated from its length when it cannot be measured).
    fn text_w(&self, t: &str, f: f64) -> i32 {
        self.area
            .estimate_text_size(t, &font(f))
            .map(|(w, _)| w as i32)
            .unwrap_or((t.chars().count() as f64 * f * 0.6) as i32)
    }

    /// Width of the y label area for a y range `y` (transformed): its widest tick label (or
    /// row name), the ticks' room and the axis description.
    fn y_area(&self, y: (f64, f64)) -> i32 {
        let sz = self.sz;
        let ticks = if self.hbars {
            self.hbar_label_w
        } else {
            y_tick_texts(y, three_ticks(y, self.y_labels, self.log_y), self.log_y)
                .iter()
                .map(|t| self.text_w(t, sz.tick))
                .max()
                .unwrap_or(0)
        };
        ticks + sz.px(14.0) + self.y_desc_w
    }
}

/// Legend: only when more than one drawn series has a label; its size in pixels.
fn legend_size<DB: DrawingBackend>(
    room: &AxisRoom<'_, DB>,
    prepared: &[Prepared],
) -> Option<(i32, i32)> {
    let sz = room.sz;
    let labelled: Vec<&str> = prepared
        .iter()
        .filter(|p| !p.label.is_empty())
        .map(|p| p.label.as_str())
        .collect();
    if labelled.len() > 1 {
        let lw = labelled
            .iter()
            .map(|l| room.text_w(l, sz.legend))
            .max()
            .unwrap_or(0)
            + sz.px(30.0)
            + 2 * sz.px(10.0);
        let lh = (sz.legend * (1.0 + 1.25 * (labelled.len() - 1) as f64)).round() as i32
            + 2 * sz.px(10.0);
        Some((lw, lh))
    } else {
        None
    }
}

/// The x range `x`, widened on the right so that each value written beyond its whisker
/// (horizontal bars with intervals, see `HBar::text_after`) fits inside the plot of `pw`
/// pixels.
fn value_room<DB: DrawingBackend>(
    room: &AxisRoom<'_, DB>,
    prepared: &[Prepared],
    x: (f64, f64),
    pw: i32,
) -> (f64, f64) {
    let sz = room.sz;
    let mut x1 = x.1;
    for p in prepared {
        let Geom::HBars { bars, .. } = &p.geom else {
            continue;
        };
        for b in bars {
            let Some(end) = b.text_after() else { continue };
            let need = (room.text_w(&b.text(), sz.tick * VALUE_FONT) + 2 * sz.px(5.0)) as f64;
            let free = pw as f64 - need;
            if free > 0.2 * pw as f64 && end > x.0 {
                // (end - x0) / (x1 - x0) · pw + need ≤ pw
                x1 = x1.max(x.0 + (end - x.0) * pw as f64 / free);
            }
        }
    }
    (x.0, x1)
}

/// Final ranges; the y tick labels may widen once the ranges are final: refit then (at most
/// three fits). Returns the fit, the plotting width and the y label area's width.
fn fit_axes<DB: DrawingBackend>(
    room: &AxisRoom<'_, DB>,
    ctx: &FitInput<'_>,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<(Fit, i32, i32), PlotError> {
    let phf = room.ph as f64;
    let mut y_area = room.y_area(y);
    let mut tries = 0;
    loop {
        let pw = room.aw - y_area;
        if pw < 40 {
            return Err(too_small());
        }
        let f = fit_ranges(ctx, x, y, pw as f64, phf);
        let need = room.y_area(f.y);
        tries += 1;
        if need <= y_area || tries >= 3 {
            return Ok((f, pw, y_area));
        }
        y_area = need;
    }
}

/// What each text needs against the room it has (a title wider than its panel, or an axis
/// label longer than its axis, is clipped).
fn panel_texts<DB: DrawingBackend>(
    room: &AxisRoom<'_, DB>,
    panel: &Panel,
    title_room: i32,
    pw: i32,
    ph: i32,
) -> Vec<TextFit> {
    let sz = room.sz;
    let mut texts = Vec::new();
    let mut fit = |what: &'static str, text: &str, size: f64, room_px: i32| {
        if !text.is_empty() {
            texts.push(TextFit {
                what,
                text: text.to_string(),
                width: room.text_w(text, size),
                room: room_px,
            });
        }
    };
    fit("title", &panel.title, sz.title, title_room);
    fit("x label", &panel.x_label, sz.desc, pw);
    fit("y label", &panel.y_label, sz.desc, ph);
    texts
}
