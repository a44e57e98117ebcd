//! `samples.csv`: one row per (controller, sample, replicate) with the sampled parameters, the
//! divergence and every metric (SI units; `samples.columns.json` describes each column, see
//! [`super::columns`]). Written whole ([`samples_csv`]), streamed ([`write_samples_csv`]),
//! or a shard's rows with their ids in the whole study ([`samples_csv_rows`]).

use crate::mc::sobol;
use crate::mc::store::{Block, RunData};
use crate::study::{Study, PARAMS};

/// `samples.csv`: one row per (controller, sample) with the parameters and every metric.
pub fn samples_csv(study: &Study, run: &dyn RunData) -> String {
    let mut v = Vec::new();
    write_samples_csv(study, run, 0, &mut v).expect("writing to a Vec cannot fail");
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

/// [`samples_csv`] streamed to `w` (a few MB buffered at a time, not the whole text), sample
/// ids counted from `first` (a shard's ids in the whole study).
pub fn write_samples_csv(
    study: &Study,
    run: &dyn RunData,
    first: usize,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    let mut s = samples_csv_header(study);
    for ci in 0..study.controllers.len() {
        samples_csv_rows(study, run, ci, first, &mut s, &mut |s| {
            if s.len() > 1 << 22 {
                w.write_all(s.as_bytes())?;
                s.clear();
            }
            Ok(())
        })?;
    }
    w.write_all(s.as_bytes())
}

/// Runs read from a store at a time.
const BLOCK: usize = 1 << 16;

/// Append the `samples.csv` rows of controller `ci` to `s`, sample ids counted from `first`
/// (a shard writes its rows with their ids in the whole study), a block of runs at a time,
/// calling `drain` after each row (to write out and clear what `s` holds).
pub fn samples_csv_rows(
    study: &Study,
    run: &dyn RunData,
    ci: usize,
    first: usize,
    s: &mut String,
    drain: &mut dyn FnMut(&mut String) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let n = run.runs();
    let mut k0 = 0;
    while k0 < n {
        let k1 = (k0 + BLOCK).min(n);
        let block = run.block(ci, k0..k1)?;
        for k in k0..k1 {
            samples_csv_row(study, run, &block, ci, k, first, s);
            drain(s)?;
        }
        k0 = k1;
    }
    Ok(())
}

/// Run `k` (sample `first + k / R`, replicate `k % R`) of controller `ci`; its metrics from
/// `block`.
fn samples_csv_row(
    study: &Study,
    run: &dyn RunData,
    block: &Block,
    ci: usize,
    k: usize,
    first: usize,
    s: &mut String,
) {
    use std::fmt::Write;
    let c = &study.controllers[ci];
    let i = run.sample_of(k);
    let _ = write!(
        s,
        "{},{},{}",
        c.name.replace(',', ";"),
        first + i,
        run.replicate_of(k)
    );
    for j in 0..PARAMS.len() {
        let _ = write!(s, ",{:e}", run.param(i, j));
    }
    let diverged = run.diverged(ci, k);
    let _ = write!(
        s,
        ",{},{}",
        diverged as u8,
        run.diverged_at(ci, k)
            .map(|t| format!("{t}"))
            .unwrap_or_default()
    );
    for m in 0..crate::sim::metrics::METRIC_NAMES.len() {
        if diverged {
            s.push(',');
        } else {
            let _ = write!(s, ",{:e}", block.get(k, m));
        }
    }
    // The Saltelli matrix and base row of the (global) sample id.
    if study.sensitivity.is_some() {
        let _ = write!(s, ",{}", sobol::csv_cells(first + i, study.varying().len()));
    }
    s.push('\n');
}
