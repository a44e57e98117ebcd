//! `samples.csv`: one row per (controller, sample, replicate) with the sampled parameters, the
//! divergence and every metric (SI units; `samples.columns.json` describes each column, see
//! [`super::columns`]). Written whole ([`samples_csv`]), streamed ([`write_samples_csv`]),
//! or a shard's rows with their ids in the whole study ([`samples_csv_rows`]).

use crate::mc::{sobol, StudyRun};
use crate::study::{Study, PARAMS};

/// `samples.csv`: one row per (controller, sample) with the parameters and every metric.
pub fn samples_csv(study: &Study, run: &StudyRun) -> String {
    let mut v = Vec::new();
    write_samples_csv(study, run, &mut v).expect("writing to a Vec cannot fail");
    String::from_utf8(v).expect("the csv is UTF-8")
}

/// The header line of `samples.csv` (with its newline).
pub fn samples_csv_header(study: &Study) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = write!(s, "controller,sample,replicate");
    for p in PARAMS {
        let _ = write!(s, ",{}", p.0);
    }
    let _ = write!(s, ",diverged,diverged_at");
    for m in crate::sim::metrics::METRIC_NAMES {
        let _ = write!(s, ",{m}");
    }
    // Each row's matrix (A, B, AB_i) and base row in a Saltelli design.
    let design = study.sensitivity.as_ref().map(|_| study.varying().len());
    if design.is_some() {
        s.push_str(",matrix,base");
    }
    s.push('\n');
    s
}

/// The `samples.csv` rows of controller `ci`, sample ids counted from `first` (a shard
/// writes its rows with their ids in the whole study).
pub fn samples_csv_rows(study: &Study, run: &StudyRun, ci: usize, first: usize, s: &mut String) {
    for k in 0..run.runs() {
        samples_csv_row(study, run, ci, k, first, s);
    }
}

/// [`samples_csv`] streamed to `w` (a few MB buffered at a time, not the whole text).
pub fn write_samples_csv(
    study: &Study,
    run: &StudyRun,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    let mut s = samples_csv_header(study);
    for ci in 0..study.controllers.len() {
        for k in 0..run.runs() {
            samples_csv_row(study, run, ci, k, 0, &mut s);
            if s.len() > 1 << 22 {
                w.write_all(s.as_bytes())?;
                s.clear();
            }
        }
    }
    w.write_all(s.as_bytes())
}

/// Run `k` (sample `first + k / R`, replicate `k % R`) of controller `ci`.
fn samples_csv_row(
    study: &Study,
    run: &StudyRun,
    ci: usize,
    k: usize,
    first: usize,
    s: &mut String,
) {
    use std::fmt::Write;
    let names = crate::sim::metrics::METRIC_NAMES;
    let c = &study.controllers[ci];
    let i = run.sample_of(k);
    let row = &run.rows[i];
    let r = &run.records[ci][k];
    let _ = write!(
        s,
        "{},{},{}",
        c.name.replace(',', ";"),
        first + i,
        run.replicate_of(k)
    );
    for v in row {
        let _ = write!(s, ",{v:e}");
    }
    let _ = write!(
        s,
        ",{},{}",
        r.diverged as u8,
        r.diverged_at.map(|t| format!("{t}")).unwrap_or_default()
    );
    for m in names {
        if r.diverged {
            s.push(',');
        } else {
            let _ = write!(s, ",{:e}", r.get(m).unwrap_or(f64::NAN));
        }
    }
    // The Saltelli matrix and base row of the (global) sample id.
    if study.sensitivity.is_some() {
        let _ = write!(s, ",{}", sobol::csv_cells(first + i, study.varying().len()));
    }
    s.push('\n');
}
