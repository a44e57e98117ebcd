//! `afsmc reproduce` end to end: check `--out`, run the five controllers of section 4 and
//! the "As built" section on the nominal plant ([`crate::mc::reproduce`]), write the
//! figures, `report.md` and a self-contained `report.html` (one document,
//! [`crate::report::reproduce`]), `summary.json` and `study.resolved.toml` into a staging
//! folder swapped in as one set at the end ([`crate::run::outdir`]).

use crate::atomic::write_atomic_str;
use crate::mc::reproduce::{
    continuous_study, digital_runs, five_controllers, run_five, sampled_study, RunMode,
};
use crate::render::doc::{render_html, render_md, FigOut};
use crate::render::plot::{self, Figure};
use crate::report::reproduce::{
    chattering_verdict, console_summary, digital_section, figure_captions, figures, firing,
    provenance_section, report_doc, summary_json, DIGITAL_FIGURE_STEM,
};
use crate::run::outdir::Staged;
use crate::study::Study;
use anyhow::Context;
use std::collections::HashMap;
use std::path::Path;

/// Reproduce the paper's simulation section for `study` into `out`; returns a short
/// console summary. `control_rate_hz` is the digital controller's rate for the sampled
/// chattering runs and must divide `1/dt`.
pub fn reproduce(study: &Study, out: &Path, control_rate_hz: f64) -> anyhow::Result<String> {
    let ctrls = five_controllers(study)?;
    let cont_study = continuous_study(study);
    let (samp_study, every) = sampled_study(study, control_rate_hz)?;
    // Before any work: `out` can take the report; the folder is built beside it and swapped
    // in as one set at the end (run/outdir.rs), as `run` does.
    let staged = Staged::begin(out)?;
    let runs = run_five(study, &ctrls, &cont_study, &samp_study, every)?;

    let fig_dir = staged.dir().join("figures");
    std::fs::create_dir_all(&fig_dir).with_context(|| format!("creating {}", fig_dir.display()))?;
    for (stem, fig) in figures(study, &runs, control_rate_hz)? {
        save_fig(&fig, &fig_dir, stem)?;
    }

    let af = &runs[0];
    let fire = firing(&af.trace);
    let verdicts = vec![
        (
            RunMode::Continuous,
            chattering_verdict(&runs, RunMode::Continuous),
        ),
        (
            RunMode::Sampled,
            chattering_verdict(&runs, RunMode::Sampled),
        ),
    ];
    let mut doc = report_doc(
        study,
        &cont_study,
        &samp_study,
        control_rate_hz,
        every,
        &runs,
        &fire,
        &verdicts,
    );

    let digital = digital_section(study, &ctrls, &digital_runs(study, &ctrls)?);
    if let Some(fig) = &digital.figure {
        save_fig(fig, &fig_dir, DIGITAL_FIGURE_STEM)?;
    }
    let provenance =
        crate::results::provenance::Provenance::collect("CPU, f64 (single-plant runs)");
    doc.extend(digital.blocks);
    provenance_section(&mut doc, &provenance);
    let figs = written_figures(&fig_dir)?;
    let summary = summary_json(
        study,
        control_rate_hz,
        every,
        &runs,
        &fire,
        &verdicts,
        &provenance,
        &digital.json,
    );
    let json_text = serde_json::to_string_pretty(&summary)?;
    let w = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = staged.dir().join(name);
        write_atomic_str(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    w("summary.json", &json_text)?;
    w("study.resolved.toml", &study.resolved_toml())?;
    w("report.md", &render_md(&doc, &figs))?;
    w(
        "report.html",
        &render_html(
            &doc,
            &figs,
            &format!("Reproduction of the paper's section 4: {}", study.name),
        ),
    )?;
    staged.commit()?;

    Ok(console_summary(
        study,
        ctrls.len(),
        out,
        &runs,
        &digital.console,
        &verdicts,
    ))
}

/// Write `fig` as `dir/stem.png` and `dir/stem.svg`.
fn save_fig(fig: &Figure, dir: &Path, stem: &str) -> anyhow::Result<()> {
    plot::save(fig, &dir.join(stem)).with_context(|| format!("writing figure {stem}"))
}

/// The figures as written into `fig_dir` (each saved as png and svg), with their captions,
/// for both renderers.
fn written_figures(fig_dir: &Path) -> anyhow::Result<HashMap<String, FigOut>> {
    let mut figs = HashMap::new();
    for (stem, caption) in figure_captions() {
        let p = fig_dir.join(format!("{stem}.svg"));
        if p.is_file() {
            let svg =
                std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            figs.insert(
                stem.to_string(),
                FigOut {
                    caption,
                    svg: Some(svg),
                    error: None,
                },
            );
        }
    }
    Ok(figs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::reproduce::tests::short_study;
    use crate::render::plot;
    use crate::report::reproduce::{DIGITAL_FIGURE_STEM, FIGURE_STEMS, SCHEMA};
    use serde_json::Value;

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("afsmc-reproduce-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn reproduce_writes_report_summary_and_figures() {
        let study = short_study();
        let dir = scratch("short");
        // A folder of an older run, with a figure this run does not write: the new report
        // replaces the folder as a whole (run/outdir.rs).
        std::fs::create_dir_all(dir.join("figures")).unwrap();
        std::fs::write(dir.join("report.md"), "old").unwrap();
        std::fs::write(dir.join("figures").join("stale.svg"), "old").unwrap();
        crate::run::outdir::stamp(&dir).unwrap();
        // Every figure it writes, every axis: at least three labelled ticks, no empty panel.
        let (summary, ticks) = plot::tick_record(|| reproduce(&study, &dir, 5000.0));
        let summary = summary.expect("reproduce runs");
        assert!(ticks.len() > 20, "{} panels recorded", ticks.len());
        let problems = plot::tick_problems(&ticks);
        assert!(problems.is_empty(), "{problems:#?}");
        assert!(summary.contains("afsmc"), "{summary}");
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains("## Provenance") && md.contains("afsmc version"));
        assert!(
            !dir.join("figures").join("stale.svg").exists(),
            "stale figure kept"
        );
        let staging = crate::run::outdir::sibling(&dir, ".", ".staging").unwrap();
        assert!(!staging.exists(), "staging folder left behind");
        // report.html from the same document: every table cell, every figure inline, no
        // external reference (the check every command's report gets).
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let c = crate::render::doc::check::report_problems(&md, &html);
        assert!(c.problems.is_empty(), "{:#?}", c.problems);
        assert!(c.cells > 150, "only {} cells checked", c.cells);
        assert_eq!(c.figures, FIGURE_STEMS.len() + 1);
        assert!(
            html.contains("<strong>Under realistic sensing"),
            "bold verdict"
        );
        let js: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(js["provenance"]["afsmc_version"], env!("CARGO_PKG_VERSION"));
        assert!(md.contains("Table 3"));
        assert!(md.contains("0.0889"));
        assert!(md.chars().filter(|c| c.is_ascii_digit()).count() > 200);
        assert!(!md.contains("NaN"), "NaN in report");
        for stem in FIGURE_STEMS {
            assert!(
                md.contains(&format!("figures/{stem}.png")),
                "link to {stem}"
            );
            for ext in ["png", "svg"] {
                let p = dir.join("figures").join(format!("{stem}.{ext}"));
                assert!(
                    std::fs::metadata(&p)
                        .map(|m| m.len() > 1000)
                        .unwrap_or(false),
                    "{}",
                    p.display()
                );
            }
        }
        let j: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(j["schema"], SCHEMA);
        assert_eq!(j["runs"].as_array().unwrap().len(), 10);
        assert!(j["resolved_toml"]
            .as_str()
            .unwrap()
            .contains("[controller]"));
        assert!(j["runs"][0]["metrics"]["task.pos.max"].as_f64().unwrap() > 0.0);
        assert_eq!(
            j["paper_table3"]["values"]["y"]["vel_mm_per_s"]["max"],
            3.9522
        );
        let toml = std::fs::read_to_string(dir.join("study.resolved.toml")).unwrap();
        assert!(Study::from_toml(&toml).is_ok());
        // The "As built" section: 2 rates × ideal/as built × 2 controllers, its figure, and
        // the effects visibly on (the torque limit is reached only as built, noise adds TV).
        assert!(md.contains("## As built"), "as-built section");
        assert!(md.contains(&format!("figures/{DIGITAL_FIGURE_STEM}.png")));
        for ext in ["png", "svg"] {
            let p = dir
                .join("figures")
                .join(format!("{DIGITAL_FIGURE_STEM}.{ext}"));
            assert!(std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false));
        }
        let ab = j["as_built"]["runs"].as_array().unwrap();
        assert_eq!(ab.len(), 8);
        let tv = |rate: f64, sensing: &str, ctrl: &str| {
            ab.iter()
                .find(|r| {
                    r["rate_hz"] == rate && r["sensing"] == sensing && r["controller"] == ctrl
                })
                .map(|r| {
                    (
                        r["diverged"].as_bool().unwrap(),
                        r["metrics"]["tv"].as_f64().unwrap(),
                    )
                })
                .unwrap()
        };
        let (d_ideal, tv_ideal) = tv(10_000.0, "ideal", "afsmc");
        let (d_built, tv_built) = tv(10_000.0, "as built", "afsmc");
        assert!(!d_ideal && !d_built);
        assert!(tv_built > 10.0 * tv_ideal, "{tv_built} vs {tv_ideal}");
        assert!(md.contains("Under realistic sensing the paper's chattering claim"));
        // At 1 kHz the paper's gains are unstable (T·λ ≈ 9): with ideal sensing every run
        // diverges, and is counted so with no metrics shown; as built, a run either diverges
        // too or is held by the torque limit, at which it then spends most of its time.
        let slow: Vec<&Value> = ab.iter().filter(|r| r["rate_hz"] == 1000.0).collect();
        let mut n_div = 0;
        for r in &slow {
            if r["diverged"].as_bool().unwrap() {
                n_div += 1;
                assert!(r["diverged_at"].as_f64().unwrap() < 0.1, "{r}");
            } else {
                assert_eq!(r["sensing"], "as built", "{r}");
                assert!(r["metrics"]["sat"].as_f64().unwrap() > 0.5, "{r}");
            }
        }
        assert!(n_div >= 2, "the ideal 1 kHz runs diverge");
        assert!(
            md.contains(&format!("At 1000 Hz {n_div} of the 4 runs diverged")),
            "{md}"
        );
        if std::env::var_os("AFSMC_KEEP_REPORT").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        } else {
            eprintln!("report kept in {}", dir.display());
        }
    }

    #[test]
    fn reproduce_checks_out_before_any_work() {
        let study = short_study();
        let dir = scratch("outfile");
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a-file");
        std::fs::write(&file, "x").unwrap();
        let err = format!("{:#}", reproduce(&study, &file, 5000.0).unwrap_err());
        assert!(
            err.starts_with("--out:") && err.contains("is a file"),
            "{err}"
        );
        let foreign = dir.join("thesis");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
        let err = format!("{:#}", reproduce(&study, &foreign, 5000.0).unwrap_err());
        assert!(err.contains("not an afsmc output"), "{err}");
        assert!(foreign.join("thesis.tex").is_file());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn reproduce_rejects_a_rate_that_does_not_divide() {
        let study = short_study();
        let err = reproduce(&study, &scratch("badrate"), 3000.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--control-rate"), "{err}");
        assert!(err.contains("10000"), "{err}");
        let err = reproduce(&study, &scratch("badrate"), -1.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--control-rate"), "{err}");
    }
}
