//! report.html as a reader sees it, in headless Chromium, at a phone's width (390 px) and at a
//! desktop's (1400 px): no page-level horizontal overflow, tables that scroll within
//! themselves with their first column fixed, figures no smaller than 60 % of their drawn
//! size, and the verdict on the first screen.
//!
//! Headless Chromium's window is at least 500 px wide (at `--window-size=390,…` the page is
//! laid out 500 px wide and the screenshot is its left 390 px), so the phone width is an
//! iframe of 390 px in a host page: inside it the report's viewport is 390 px, media queries
//! and all. A script added to the copy of the report measures the layout and paints the
//! numbers as coloured squares in its top-left corner (red = high byte, green = low byte),
//! which the test reads back from the screenshot's pixels.
//!
//! Without Chromium the test prints `SKIPPED`, unless `AFSMC_REQUIRE_CHROMIUM=1` (as in CI).

use afsmc::mc::run_study;
use afsmc::results::summary::summarize;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::Study;
use std::path::{Path, PathBuf};
use std::process::Command;

const STUDY: &str = r#"
name = "width"
description = "two controllers, two specs with accepted failure probabilities, a worst case"
[sim]
horizon = 0.4
dt = 1e-4
[plant]
m2 = { pct = 20 }
I2 = { pct = 20 }
dist_amp1 = { uniform = [0.5, 2.0] }
dist_phase1 = { uniform = [0.0, 1.0] }
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fixed K=5"
kind = "smc-fixed"
K = [5.0, 5.0]
[monte_carlo]
samples = 24
seed = 5
[[spec]]
metric = "task.pos.max"
max = 2e-4
max_probability = 0.05
label = "max task-space position error ≤ 0.2 mm"
[[spec]]
metric = "tv"
max = 1000.0
max_probability = 0.01
label = "torque variation ≤ 1000 N·m/s"
[report]
worst = 2
trace_every = 10
"#;

/// Measures the page it is added to; paints one square per value.
const MEASURE: &str = r#"<script>
(function () {
  const de = document.documentElement, W = window.innerWidth;
  // Anything drawn right of the viewport that the page itself would scroll to.
  let past = 0;
  for (const e of document.querySelectorAll("main > *")) {
    if (e.getBoundingClientRect().right > W + 0.5) past++;
  }
  // Table wrappers wider than the viewport; first columns that do not stay put.
  let wide = 0, loose = 0, tables = 0;
  for (const t of document.querySelectorAll(".table-wrap")) {
    tables++;
    if (t.getBoundingClientRect().right > W + 0.5) wide++;
    const c = t.querySelector("tr td:first-child, tr th:first-child");
    if (c && getComputedStyle(c).position !== "sticky") loose++;
  }
  // The smallest figure scale (drawn width / the SVG's own width), in thousandths.
  let scale = 9999, figs = 0;
  for (const s of document.querySelectorAll("figure svg")) {
    figs++;
    const w = parseFloat(s.getAttribute("width"));
    scale = Math.min(scale, Math.round(1000 * s.getBoundingClientRect().width / w));
  }
  const v = document.getElementById("verdict");
  const verdictTop = v ? Math.round(v.getBoundingClientRect().top) : 65535;
  const vals = [4660, de.scrollWidth, W, past, wide, loose, tables, scale, figs, verdictTop];
  const box = document.createElement("div");
  box.style.cssText = "position:fixed;left:0;top:0;z-index:2147483647;display:flex";
  for (const x of vals) {
    const c = document.createElement("div");
    c.style.cssText = "width:10px;height:10px;background:rgb(" + ((x >> 8) & 255) + "," + (x & 255) + ",0)";
    box.appendChild(c);
  }
  document.body.appendChild(box);
})();
</script>"#;

fn chromium() -> Option<PathBuf> {
    let require = std::env::var("AFSMC_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1");
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        if let Ok(o) = Command::new("which").arg(name).output() {
            if o.status.success() {
                return Some(PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()));
            }
        }
    }
    assert!(!require, "no chromium and AFSMC_REQUIRE_CHROMIUM=1");
    println!("SKIPPED: no headless Chromium (set AFSMC_REQUIRE_CHROMIUM=1 to make this a failure)");
    None
}

/// A screenshot of `page` in a `w`×`h` window, decoded.
fn screenshot(chrome: &Path, page: &Path, w: u32, h: u32, dir: &Path) -> image::RgbImage {
    let png = dir.join(format!("shot-{w}.png"));
    let out = Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-color-profile=srgb",
            "--force-device-scale-factor=1",
            // Let the measuring script run before the shot.
            "--virtual-time-budget=5000",
            "--allow-file-access-from-files",
        ])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .arg(format!("--window-size={w},{h}"))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run chromium");
    assert!(
        png.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    image::open(&png).expect("decode the screenshot").to_rgb8()
}

/// The values the script painted at the image's offset `(x0, y0)`.
fn read_values(img: &image::RgbImage, x0: u32, y0: u32, n: u32) -> Vec<u32> {
    (0..n)
        .map(|i| {
            let p = img.get_pixel(x0 + 10 * i + 5, y0 + 5);
            256 * p[0] as u32 + p[1] as u32
        })
        .collect()
}

struct Layout {
    scroll_width: u32,
    inner_width: u32,
    past_edge: u32,
    wide_tables: u32,
    loose_first_columns: u32,
    tables: u32,
    figure_scale: f64,
    figures: u32,
    verdict_top: u32,
}

fn layout(v: &[u32]) -> Layout {
    assert_eq!(v[0], 4660, "the measuring script did not paint: {v:?}");
    Layout {
        scroll_width: v[1],
        inner_width: v[2],
        past_edge: v[3],
        wide_tables: v[4],
        loose_first_columns: v[5],
        tables: v[6],
        figure_scale: v[7] as f64 / 1000.0,
        figures: v[8],
        verdict_top: v[9],
    }
}

fn check(l: &Layout, w: u32, what: &str) {
    eprintln!(
        "{what}: page {} px in a {} px viewport, {} tables ({} wider than the page, {} first columns not fixed), {} figures at ≥ {:.2} of their size, verdict at {} px",
        l.scroll_width,
        l.inner_width,
        l.tables,
        l.wide_tables,
        l.loose_first_columns,
        l.figures,
        l.figure_scale,
        l.verdict_top
    );
    assert_eq!(l.inner_width, w, "{what}: viewport");
    assert!(
        l.scroll_width <= w,
        "{what}: the page scrolls sideways ({} px for a {w} px viewport)",
        l.scroll_width
    );
    assert_eq!(l.past_edge, 0, "{what}: blocks drawn past the right edge");
    assert_eq!(
        l.wide_tables, 0,
        "{what}: a table wrapper wider than the page"
    );
    assert!(l.tables >= 8, "{what}: {} tables", l.tables);
    assert_eq!(
        l.loose_first_columns, 0,
        "{what}: a first column that scrolls away"
    );
    assert!(l.figures >= 4, "{what}: {} figures", l.figures);
    assert!(
        l.figure_scale >= 0.59,
        "{what}: a figure drawn at {} of its size",
        l.figure_scale
    );
    assert!(
        l.verdict_top < 700,
        "{what}: the verdict starts at {} px, below the first screen",
        l.verdict_top
    );
}

#[test]
fn report_html_reads_at_a_phone_and_a_desktop_width() {
    let Some(chrome) = chromium() else {
        return;
    };
    let study = Study::from_toml(STUDY).unwrap_or_else(|e| panic!("{e}"));
    let be = CpuBackend::new(Precision::F32);
    let run = run_study(&study, study.samples, &be, &|_, _| {}).expect("run");
    let summary = summarize(&study, &run);
    let dir = std::env::temp_dir().join(format!("afsmc-width-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    afsmc::run::study_out::write_all(&study, &run, &summary, &dir, &|_| {}).unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("</body>"));
    let measured = dir.join("measured.html");
    std::fs::write(
        &measured,
        html.replace("</body>", &format!("{MEASURE}</body>")),
    )
    .unwrap();

    // Desktop: the window is the viewport, and the screenshot is as wide.
    let img = screenshot(&chrome, &measured, 1400, 900, &dir);
    assert_eq!(img.width(), 1400);
    check(&layout(&read_values(&img, 0, 0, 10)), 1400, "1400 px");

    // Phone: the report in a 390 px iframe at the host page's top-left corner.
    let host = dir.join("phone.html");
    std::fs::write(
        &host,
        "<!DOCTYPE html><html><body style=\"margin:0\"><iframe src=\"measured.html\" \
         style=\"border:0;width:390px;height:844px;display:block\"></iframe></body></html>",
    )
    .unwrap();
    let img = screenshot(&chrome, &host, 600, 844, &dir);
    let phone = layout(&read_values(&img, 0, 0, 10));
    check(&phone, 390, "390 px");
    let _ = std::fs::remove_dir_all(&dir);
}
