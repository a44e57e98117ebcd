//! The contents of a panel's chart, in drawing order: axes and grid, each series by its
//! geometry, reference lines with their labels outside the plot, a "no data" note, the
//! legend.

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::{fmt_linear, fmt_log, Layout};
use super::geom::{Geom, HBar, Prepared};
use super::model::{draw_err, PlotError};
use super::theme::{font, Sizes, NEGATIVE, POSITIVE, UNSIGNED, VALUE_FONT};
use super::thin::split_sharp_turns;

/// A chart with a linear x axis and a y axis of type `Y` (linear or log).
type Chart<'a, DB, Y> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>;

pub(super) fn draw_contents<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    has_data: bool,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    draw_mesh(chart, lay)?;
    for p in &lay.prepared {
        draw_prepared(chart, lay, p)?;
    }
    // Reference lines, labels outside the plot (see `draw_panel`).
    let refs = RefStyle::new(lay.sz);
    draw_vlines(chart, lay, &refs, vlines)?;
    draw_hlines(chart, lay, &refs, hlines)?;
    if !has_data {
        draw_no_data(chart, lay)?;
    }
    if let Some(pos) = lay.legend.clone() {
        draw_legend(chart, lay.sz, pos)?;
    }
    Ok(())
}

/// Axes and grid.
fn draw_mesh<'a, DB, Y>(chart: &mut Chart<'a, DB, Y>, lay: &Layout<'_>) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let sz = lay.sz;
    let panel = lay.panel;
    let (x, y) = (lay.x, lay.y);
    let log_y = panel.log_y;
    let (nx, ny) = (lay.x_labels, lay.y_labels);
    let xf = move |v: &f64| fmt_linear(*v, x, nx);
    let yf = move |v: &f64| {
        if log_y {
            fmt_log(*v)
        } else {
            fmt_linear(*v, y, ny)
        }
    };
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
    mesh.draw().map_err(draw_err)
}

/// One series, by its geometry; its legend entry when the panel has a legend.
fn draw_prepared<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    p: &Prepared,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let sz = lay.sz;
    let with_legend = lay.legend.is_some();
    let color = p.color;
    let line_style = ShapeStyle {
        color: color.to_rgba(),
        filled: false,
        stroke_width: sz.stroke,
    };
    let label = if with_legend && !p.label.is_empty() {
        Some(p.label.as_str())
    } else {
        None
    };
    match &p.geom {
        Geom::Path { segs, dashed } => {
            draw_path(chart, sz, segs, *dashed, color, line_style, label)
        }
        Geom::Points(pts) => draw_points(chart, sz, pts, color, label),
        Geom::Bars { bars, width } => draw_bars(chart, lay, bars, *width, color, label),
        Geom::HBars { bars, labels } => draw_hbars(chart, lay, bars, labels),
    }
}

/// A line (solid or dashed) in pieces that never turn sharply; a piece of one point is a dot.
fn draw_path<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    sz: &Sizes,
    segs: &[Vec<(f64, f64)>],
    dashed: bool,
    color: RGBColor,
    line_style: ShapeStyle,
    label: Option<&str>,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let lsz = sz.px(20.0);
    let (dash, gap) = (sz.px(8.0).max(2), sz.px(5.0).max(2));
    let mut first = true;
    // Each piece is drawn on its own so that no stroke turns sharply (see
    // `split_sharp_turns`).
    let pieces: Vec<&[(f64, f64)]> = segs
        .iter()
        .flat_map(|seg| {
            let px: Vec<(i32, i32)> = seg.iter().map(|p| chart.backend_coord(p)).collect();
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
        } else if dashed {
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
                let is_dashed = dashed;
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
    Ok(())
}

/// A marker at each point.
fn draw_points<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    sz: &Sizes,
    pts: &[(f64, f64)],
    color: RGBColor,
    label: Option<&str>,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let lsz = sz.px(20.0);
    let r = sz.radius;
    let anno = chart
        .draw_series(pts.iter().map(|&pt| Circle::new(pt, r, color.filled())))
        .map_err(draw_err)?;
    if let Some(l) = label {
        anno.label(l)
            .legend(move |(lx, ly)| Circle::new((lx + lsz / 2, ly), r, color.filled()));
    }
    Ok(())
}

/// Vertical bars from zero (from the bottom of a log axis): the fills, then their edges.
fn draw_bars<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    bars: &[(f64, f64)],
    width: f64,
    color: RGBColor,
    label: Option<&str>,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let sz = lay.sz;
    let lsz = sz.px(20.0);
    let base = if lay.panel.log_y { lay.y.0 } else { 0.0 };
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
        anno.label(l)
            .legend(move |(lx, ly)| Rectangle::new([(lx, ly - half), (lx + lsz, ly + half)], fill));
    }
    chart
        .draw_series(
            bars.iter()
                .map(|&(cx, h)| Rectangle::new([(cx - hw, base), (cx + hw, h)], edge)),
        )
        .map_err(draw_err)?;
    Ok(())
}

/// Horizontal bars (blue when positive, red when negative, purple when unsigned), their
/// whiskers, the row names on the y axis and each value: next to zero on the side away from
/// the bar, or beyond the whisker's upper end when the bar has one.
fn draw_hbars<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    bars: &[HBar],
    labels: &[(f64, String)],
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let sz = lay.sz;
    let x = lay.x;
    chart
        .draw_series(bars.iter().map(|b| {
            let c = if b.unsigned {
                UNSIGNED
            } else if b.value >= 0.0 {
                POSITIVE
            } else {
                NEGATIVE
            };
            Rectangle::new(
                [(0.0, b.row - 0.35), (b.value, b.row + 0.35)],
                c.mix(0.75).filled(),
            )
        }))
        .map_err(draw_err)?;
    // Whiskers: the interval with a cap at each end.
    let whisker = ShapeStyle {
        color: BLACK.mix(0.8),
        filled: false,
        stroke_width: sz.stroke,
    };
    for b in bars {
        let Some((lo, hi)) = b.interval else { continue };
        let (r, cap) = (b.row, 0.15);
        for pts in [
            [(lo, r), (hi, r)],
            [(lo, r - cap), (lo, r + cap)],
            [(hi, r - cap), (hi, r + cap)],
        ] {
            chart
                .draw_series(std::iter::once(PathElement::new(pts.to_vec(), whisker)))
                .map_err(draw_err)?;
        }
    }
    // Names on the y axis.
    let name_style = font(sz.tick).pos(Pos::new(HPos::Right, VPos::Center));
    let off = sz.px(8.0);
    chart
        .draw_series(labels.iter().map(|(row, l)| {
            EmptyElement::at((x.0, *row)) + Text::new(l.clone(), (-off, 0), name_style.clone())
        }))
        .map_err(draw_err)?;
    // Values: beyond the whisker, or next to zero on the side away from the bar.
    let right = font(sz.tick * VALUE_FONT).pos(Pos::new(HPos::Left, VPos::Center));
    let left = font(sz.tick * VALUE_FONT).pos(Pos::new(HPos::Right, VPos::Center));
    let gap = sz.px(5.0);
    chart
        .draw_series(bars.iter().map(|b| {
            let t = b.text();
            if let Some(end) = b.text_after() {
                EmptyElement::at((end, b.row)) + Text::new(t, (gap, 0), right.clone())
            } else if b.value >= 0.0 {
                EmptyElement::at((0.0, b.row)) + Text::new(t, (-gap, 0), left.clone())
            } else {
                EmptyElement::at((0.0, b.row)) + Text::new(t, (gap, 0), right.clone())
            }
        }))
        .map_err(draw_err)?;
    Ok(())
}

/// How reference lines and their labels are drawn.
struct RefStyle {
    /// a labelled line
    line: ShapeStyle,
    /// an unlabelled vertical line
    faint: ShapeStyle,
    dash: i32,
    gap: i32,
    label_font: TextStyle<'static>,
    pad: i32,
}

impl RefStyle {
    fn new(sz: &Sizes) -> Self {
        let ref_style = ShapeStyle {
            color: BLACK.mix(0.7),
            filled: false,
            stroke_width: sz.stroke,
        };
        let faint = ShapeStyle {
            color: BLACK.mix(0.3),
            filled: false,
            stroke_width: 1,
        };
        let (dash, gap) = (sz.px(6.0).max(2), sz.px(4.0).max(2));
        RefStyle {
            line: ref_style,
            faint,
            dash,
            gap,
            label_font: font(sz.tick),
            pad: sz.px(4.0),
        }
    }
}

/// Vertical reference lines, then their labels in the band above the plot: centred over
/// their line, kept within the plot's width, rows assigned greedily.
fn draw_vlines<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    refs: &RefStyle,
    vlines: &[&(f64, String)],
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (x, y) = (lay.x, lay.y);
    let (ref_style, faint) = (refs.line, refs.faint);
    let (dash, gap) = (refs.dash, refs.gap);
    let label_font = &refs.label_font;
    let pad = refs.pad;
    let plot_w = chart.plotting_area().dim_in_pixel().0 as i32;
    let measure = chart.plotting_area().strip_coord_spec();
    let text_w = |t: &str| {
        measure
            .estimate_text_size(t, label_font)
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
    Ok(())
}

/// Horizontal reference lines, each with its label right of the plot.
fn draw_hlines<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    lay: &Layout<'_>,
    refs: &RefStyle,
    hlines: &[&(f64, String)],
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let x = lay.x;
    for (hy, label) in hlines {
        chart
            .draw_series(DashedLineSeries::new(
                [(x.0, *hy), (x.1, *hy)],
                refs.dash,
                refs.gap,
                refs.line,
            ))
            .map_err(draw_err)?;
        if !label.is_empty() {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x.1, *hy))
                        + Text::new(
                            label.clone(),
                            (refs.pad, 0),
                            refs.label_font
                                .clone()
                                .pos(Pos::new(HPos::Left, VPos::Center)),
                        ),
                ))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// "no data" in the middle of an empty panel.
fn draw_no_data<'a, DB, Y>(chart: &mut Chart<'a, DB, Y>, lay: &Layout<'_>) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (x, y) = (lay.x, lay.y);
    let mid = (x.0 + x.1) * 0.5;
    let ymid = if lay.panel.log_y {
        (y.0 * y.1).sqrt()
    } else {
        (y.0 + y.1) * 0.5
    };
    chart
        .draw_series(std::iter::once(Text::new(
            "no data",
            (mid, ymid),
            font(lay.sz.title)
                .color(&BLACK.mix(0.5))
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))
        .map_err(draw_err)?;
    Ok(())
}

/// The legend of the labelled series, in the corner the fit chose.
fn draw_legend<'a, DB, Y>(
    chart: &mut Chart<'a, DB, Y>,
    sz: &Sizes,
    pos: SeriesLabelPosition,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_series_labels()
        .position(pos)
        .margin(sz.px(10.0).max(1) as u32)
        .legend_area_size(sz.px(30.0).max(1) as u32)
        .label_font(font(sz.legend))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(draw_err)
}
