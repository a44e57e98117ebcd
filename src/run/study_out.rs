//! The output folder of a study (`afsmc run`, `afsmc merge`).
//!
//! [`write_all`] writes, into one output folder and each file atomically (temp file, then
//! rename), in this order, so that a run interrupted half-way leaves complete files only:
//!
//! 1. `study.resolved.toml`: the study with every default filled in (re-runnable as is);
//! 2. `samples.csv`: one row per (controller, sample): parameters and every metric
//!    ([`crate::results::samples`]), and/or `samples.parquet`, the same table typed
//!    ([`crate::results::parquet`]; [`SamplesFormat`]), and `samples.columns.json`, its
//!    column dictionary ([`crate::results::columns`]);
//! 3. `summary.json`: `{"schema", "study_toml", "summary", "worst_replay", "nulls",
//!    "provenance"}` ([`crate::results::json`]) — the [`StudySummary`] and the f64 replay of
//!    the worst cases ([`super::replay`]). **`null`** marks a statistic that does not exist
//!    (no plant survived, fewer than 3 pairs, a constant input); no number in the file is
//!    NaN or infinite (any non-finite value that would reach it is written as `null` and
//!    reported through the log);
//! 4. `figures/*.png` and `figures/*.svg` (the plans: [`crate::report::study::figures`]);
//! 5. `report.md` and `report.html` (one self-contained file: inline CSS, every figure an
//!    inline SVG, no external resource), both rendered from one document model
//!    ([`crate::report::study`]), so they say the same thing.

use super::replay::replay_worst;
use crate::atomic::write_atomic_str;
use crate::mc::RunData;
use crate::render::doc::{render_html, render_md, FigOut};
use crate::render::plot;
use crate::report::study::build_doc;
use crate::report::study::figures::{plan_figures, FigPlan};
use crate::results::columns::samples_columns_json;
use crate::results::json::{non_finite, summary_json};
use crate::results::provenance::Provenance;
use crate::results::samples::write_samples_csv;
use crate::results::summary::StudySummary;
use crate::study::Study;
use anyhow::Context;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::Path;

#[cfg(test)]
mod tests;

/// Write the whole study output into `out/` (see the module docs for the files and their
/// order). `log` receives one line per file written (and warnings). Replays the worst cases
/// in f64 on the CPU (cost: `(worst + 1) × controllers` single-plant runs with traces).
///
/// A figure that cannot be rendered is logged and listed in the report instead of failing
/// the run; any I/O error on the other files is returned.
pub fn write_all(
    study: &Study,
    run: &dyn RunData,
    summary: &StudySummary,
    out: &Path,
    log: &dyn Fn(&str),
) -> anyhow::Result<()> {
    write_all_as(study, run, summary, out, SamplesFormat::Csv, log)
}

/// Which files hold the table of samples: samples.csv (the default), samples.parquet
/// ([`crate::results::parquet`]), or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SamplesFormat {
    #[default]
    Csv,
    Parquet,
    Both,
}

impl SamplesFormat {
    pub fn csv(self) -> bool {
        self != SamplesFormat::Parquet
    }

    pub fn parquet(self) -> bool {
        self != SamplesFormat::Csv
    }
}

impl std::str::FromStr for SamplesFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "csv" => Ok(SamplesFormat::Csv),
            "parquet" => Ok(SamplesFormat::Parquet),
            "both" => Ok(SamplesFormat::Both),
            _ => Err(format!("format: `{s}` is not csv, parquet or both")),
        }
    }
}

/// [`write_all`] with the table of samples in `format`.
pub fn write_all_as(
    study: &Study,
    run: &dyn RunData,
    summary: &StudySummary,
    out: &Path,
    format: SamplesFormat,
    log: &dyn Fn(&str),
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let put = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = out.join(name);
        write_atomic_str(&p, text).with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
        Ok(())
    };
    let toml = study.resolved_toml();
    put("study.resolved.toml", &toml)?;
    let provenance = Provenance::collect(run.backend());
    if format.csv() {
        // Streamed: at 10⁶ samples the text is about 1 GB.
        let p = out.join("samples.csv");
        crate::atomic::write_atomic_with(&p, &mut |w| write_samples_csv(study, run, 0, w))
            .with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
    }
    if format.parquet() {
        let p = out.join("samples.parquet");
        crate::atomic::write_atomic_with(&p, &mut |w| {
            crate::results::parquet::write_samples_parquet(study, run, &provenance, w)
        })
        .with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
    }
    put("samples.columns.json", &samples_columns_json(study)?)?;

    log("replaying the worst cases in f64 on the CPU");
    let replays = replay_worst(study, run, summary)?;
    let bad = non_finite(summary);
    if !bad.is_empty() {
        log(&format!(
            "warning: summary.json: non-finite values written as null at {}",
            bad.join(", ")
        ));
    }
    put(
        "summary.json",
        &summary_json(&toml, summary, &replays, &provenance)?,
    )?;

    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir).with_context(|| format!("creating {}", fig_dir.display()))?;
    let plans = plan_figures(study, run, summary, &replays);
    let mut rendered = render_figures(plans, &fig_dir);
    rendered.sort_by(|a, b| a.0.cmp(&b.0));
    for (stem, f) in &rendered {
        match &f.error {
            None => log(&format!(
                "wrote {}.{{png,svg}}",
                fig_dir.join(stem).display()
            )),
            Some(e) => log(&format!("warning: figure {stem} not rendered: {e}")),
        }
    }
    let figs: HashMap<String, FigOut> = rendered.into_iter().collect();

    let doc = build_doc(study, summary, &replays, &figs, &toml, &provenance);
    put("report.md", &render_md(&doc, &figs))?;
    put(
        "report.html",
        &render_html(&doc, &figs, &format!("Robustness study: {}", summary.study)),
    )?;
    Ok(())
}

/// Render every planned figure into `dir` (PNG and SVG, in parallel), keeping each SVG
/// for the html report; a figure that fails carries its error instead.
fn render_figures(plans: Vec<FigPlan>, dir: &Path) -> Vec<(String, FigOut)> {
    plans
        .into_par_iter()
        .map(|p| {
            let stem = dir.join(&p.stem);
            let res = plot::save(&p.figure, &stem)
                .map_err(|e| e.to_string())
                .and_then(|()| {
                    let mut name = stem.as_os_str().to_owned();
                    name.push(".svg");
                    std::fs::read_to_string(std::path::PathBuf::from(name))
                        .map_err(|e| e.to_string())
                });
            let (svg, error) = match res {
                Ok(s) => (Some(s), None),
                Err(e) => (None, Some(e)),
            };
            (
                p.stem,
                FigOut {
                    caption: p.caption,
                    svg,
                    error,
                },
            )
        })
        .collect()
}
