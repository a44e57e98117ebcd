//! Tests of the figure layer: rendering, degenerate data, ticks and texts, sizes, thinning,
//! the PNG strokes, the helper panels.

use std::collections::HashSet;
use std::fs;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use super::axes::{fmt_linear, fmt_log, log_ticks, nice_step};
use super::theme::{Sizes, PALETTE};
use super::thin::split_sharp_turns;
use super::*;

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

// The shared legend band.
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
            tornado_panel(
                "t",
                &[("a".into(), f64::NAN, false), ("b".into(), 0.0, true)],
            ),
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
    // Both clipped, and the title, wider than the figure, runs over the y label.
    assert_eq!(p.len(), 3, "{p:#?}");
    assert!(
        p[0].contains("overlaps") && p[1].contains("y label") && p[2].contains("figure title"),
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

// A wide stroke that turns sharply once drew spikes far outside its panel in the PNG.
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
        ("link-1 mass".to_string(), 0.72, false),
        ("payload".to_string(), -0.41, false),
        ("friction".to_string(), 0.05, false),
        ("link-2 length".to_string(), -0.88, false),
        ("disturbance phase".to_string(), 0.23, true),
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

/// The fill colour as the SVG writes it.
fn svg_fill(c: plotters::style::RGBColor) -> String {
    format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2)
}

// A phase's circular–linear R has no sign: it was drawn as a blue "+0.06" like a ρ > 0.
#[test]
fn tornado_writes_r_unsigned_in_its_own_colour() {
    use super::theme::{NEGATIVE, POSITIVE, UNSIGNED};
    let bars = [
        ("mass".to_string(), 0.42, false),
        ("payload".to_string(), -0.3, false),
        ("dist_phase1".to_string(), 0.06, true),
        ("dist_phase2".to_string(), 0.11, true),
    ];
    let fig = Figure::new("", vec![tornado_panel("", &bars)], 1);
    let (svg, ticks) = tick_record(|| render_svg(&fig));
    let svg = svg.unwrap();
    let texts: Vec<&str> = ticks[0].boxes.iter().map(|b| b.text.as_str()).collect();
    for t in ["+0.42", "-0.30", "0.06", "0.11"] {
        assert!(texts.contains(&t), "{t} not drawn: {texts:?}");
    }
    assert!(
        !texts.contains(&"+0.06") && !texts.contains(&"+0.11"),
        "{texts:?}"
    );
    // One bar per colour for ρ > 0 and ρ < 0, the two R bars in the R colour.
    assert_ne!(UNSIGNED, POSITIVE);
    assert_ne!(UNSIGNED, NEGATIVE);
    assert_eq!(svg.matches(&svg_fill(POSITIVE)).count(), 1, "{svg}");
    assert_eq!(svg.matches(&svg_fill(NEGATIVE)).count(), 1);
    assert_eq!(svg.matches(&svg_fill(UNSIGNED)).count(), 2);
    assert!(
        tick_problems(&ticks).is_empty(),
        "{:#?}",
        tick_problems(&ticks)
    );
}

/// Horizontal bars with whiskers, as the Sobol figures draw them.
fn interval_bars() -> Panel {
    let mut p = Panel::new("Sᵢ (first order)", "share of variance", "");
    p.series.push(Series::new(
        "",
        vec![0.62, 0.21, -0.02, 0.004],
        vec![3.0, 2.0, 1.0, 0.0],
        Style::HBars {
            labels: vec![
                "mass".into(),
                "payload".into(),
                "amp".into(),
                "phase".into(),
            ],
            unsigned: Vec::new(),
            intervals: vec![(0.48, 0.77), (0.1, 0.31), (-0.08, 0.05), (-0.01, 0.02)],
        },
    ));
    p.vlines = vec![(0.0, String::new())];
    p
}

// The values were written next to zero, over the whiskers of the small indices.
#[test]
fn a_value_is_written_beyond_its_whisker() {
    let fig = Figure::new("", vec![interval_bars(), interval_bars()], 2);
    let (svg, ticks) = tick_record(|| render_svg(&fig));
    svg.unwrap();
    assert_eq!(ticks.len(), 2);
    for t in &ticks {
        let (l, _, r, _) = t.plot_px;
        let (x0, x1) = t.x_range;
        let px = |v: f64| l as f64 + (v - x0) / (x1 - x0) * (r - l) as f64;
        for (v, hi) in [(0.62, 0.77), (0.21, 0.31), (-0.02, 0.05), (0.004, 0.02)] {
            let text = format!("{v:+.2}");
            let b = t
                .boxes
                .iter()
                .find(|b| b.text == text)
                .unwrap_or_else(|| panic!("{text} not drawn: {:?}", t.boxes));
            assert!(
                b.px.0 as f64 > px(hi) + 1.0,
                "{text} starts at {} px, its whisker ends at {:.1} px",
                b.px.0,
                px(hi)
            );
            // Inside the plot, so the widened range left it room.
            assert!(b.px.2 <= r, "{text} ends at {} px, the plot at {r}", b.px.2);
        }
    }
    assert!(
        tick_problems(&ticks).is_empty(),
        "{:#?}",
        tick_problems(&ticks)
    );
}

#[test]
fn texts_drawn_over_each_other_are_a_problem() {
    // A reference-line label at the right of the plot and a tick label are boxes apart;
    // two labels on the same line are not.
    let mut p = Panel::new("two labels", "x", "y");
    p.series
        .push(Series::line("", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.5]));
    p.hlines = vec![(0.5, "limit".into()), (0.5, "limit too".into())];
    let (r, ticks) = tick_record(|| render_svg(&Figure::new("", vec![p.clone()], 1)));
    r.unwrap();
    let bad = tick_problems(&ticks);
    assert_eq!(bad.len(), 1, "{bad:#?}");
    assert!(
        bad[0].contains("'limit'") && bad[0].contains("'limit too'"),
        "{bad:?}"
    );
    p.hlines[1].0 = 0.9;
    let (r, ticks) = tick_record(|| render_svg(&Figure::new("", vec![p], 1)));
    r.unwrap();
    assert!(
        tick_problems(&ticks).is_empty(),
        "{:#?}",
        tick_problems(&ticks)
    );
    // Every text is recorded once per figure drawn, with its figure's number.
    let fig = two_panel_figure();
    let (r, ticks) = tick_record(|| (render_svg(&fig), render_png(&fig)));
    r.0.unwrap();
    r.1.unwrap();
    assert_eq!(ticks.len(), 4);
    assert_eq!(
        ticks.iter().map(|t| t.figure).collect::<Vec<_>>(),
        [0, 0, 1, 1]
    );
    let titles = |f: usize| {
        ticks
            .iter()
            .filter(|t| t.figure == f)
            .flat_map(|t| &t.boxes)
            .filter(|b| b.text == "Nominal plant")
            .count()
    };
    assert_eq!((titles(0), titles(1)), (1, 1));
    assert!(
        tick_problems(&ticks).is_empty(),
        "{:#?}",
        tick_problems(&ticks)
    );
}

#[test]
fn a_character_the_font_lacks_is_a_problem() {
    assert!(missing_glyphs("Sᵢ Sₜᵢ ρ − ≥ ±").is_empty());
    // DejaVu Sans has no CJK.
    assert_eq!(missing_glyphs("x 中 y 中"), ['中']);
    let p = Panel::new("a title with 中", "x", "y");
    let (r, ticks) = tick_record(|| render_svg(&Figure::new("", vec![p], 1)));
    r.unwrap();
    let bad = tick_problems(&ticks);
    assert!(bad.iter().any(|b| b.contains("font lacks")), "{bad:#?}");
}

// Fig. 4 drew μ̂ as μ with the hat over the parenthesis after it, Fig. 12 q̇ as "q˙".
#[test]
fn a_combining_mark_is_a_problem() {
    assert_eq!(combining_marks("μ̂(t) and q̇ − q̇_d"), ['\u{302}', '\u{307}']);
    assert!(combining_marks("ė Sᵢ θ_ZO dq/dt").is_empty());
    let mut p = Panel::new("Robust estimate μ̂(t)", "x", "y");
    p.series
        .push(Series::line("", vec![0.0, 1.0, 2.0], vec![0.5, 0.6, 0.7]));
    let (r, ticks) = tick_record(|| render_svg(&Figure::new("", vec![p], 1)));
    r.unwrap();
    let bad = tick_problems(&ticks);
    assert_eq!(bad.len(), 1, "{bad:#?}");
    assert!(bad[0].contains("combining marks"), "{bad:#?}");
}

#[test]
fn a_large_ecdf_steps_evenly_and_through_its_tail() {
    use super::builders::{ecdf_steps, ECDF_STEPS, ECDF_TAIL};
    assert_eq!(ecdf_steps(5), vec![0, 1, 2, 3, 4]);
    for n in [ECDF_STEPS + 1, 1_000_003] {
        let s = ecdf_steps(n);
        assert!(s.len() <= ECDF_STEPS, "{n}: {}", s.len());
        assert_eq!((s[0], *s.last().unwrap()), (0, n - 1));
        assert!(s.windows(2).all(|w| w[0] < w[1]));
        // The tail one by one; elsewhere no step skips more than n / (ECDF_STEPS − TAIL).
        assert!((n - ECDF_TAIL..n).all(|i| s.binary_search(&i).is_ok()));
        let gap = s.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert!(
            gap <= n.div_ceil(ECDF_STEPS - ECDF_TAIL - 1),
            "{n}: gap {gap}"
        );
    }
    // The panel of 10⁶ values: at most ECDF_STEPS + 1 points, each (x, F(x)) exact.
    let n = 1_000_000;
    let values: Vec<f64> = (0..n).rev().map(|i| i as f64 * 0.5).collect();
    let p = ecdf_panel("e", "x", &values, None);
    let s = &p.series[0];
    assert!(s.xs.len() <= ECDF_STEPS + 1);
    for (x, y) in s.xs.iter().zip(&s.ys).skip(1) {
        assert_eq!(*y, (x / 0.5 + 1.0) / n as f64);
    }
    assert_eq!(*s.ys.last().unwrap(), 1.0);
}
