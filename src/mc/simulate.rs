//! The batched model as a function: a study's plants at parameter rows the caller gives (a
//! SALib, OpenTURNS or Optuna design, or a hand-made table), one record per row and
//! controller, on any backend. Row `i` is sample `i`: its measurement noise and multi-tone
//! phases are those sample `i` of the study has, so the study's own sample matrix given as
//! rows reproduces `afsmc run` to the bit.

use super::{run_rows, Progress, StudyRun};
use crate::sim::{Backend, SimError};
use crate::study::{Study, PARAMS};

/// The [`PARAMS`] columns that a table's header names (any of them, in any order): one the
/// study varies must be among them.
pub fn param_columns<S: AsRef<str>>(study: &Study, names: &[S]) -> Result<Vec<usize>, String> {
    let mut cols = Vec::new();
    for name in names.iter().map(|n| n.as_ref()) {
        let Some(j) = PARAMS.iter().position(|p| p.0 == name) else {
            let known: Vec<&str> = PARAMS.iter().map(|p| p.0).collect();
            return Err(format!(
                "`{name}` is not a parameter (one of {})",
                known.join(", ")
            ));
        };
        if cols.contains(&j) {
            return Err(format!("`{name}` is given twice"));
        }
        cols.push(j);
    }
    if let Some(&j) = study.varying().iter().find(|j| !cols.contains(j)) {
        return Err(format!(
            "the study varies `{}`, which the table does not give",
            PARAMS[j].0
        ));
    }
    Ok(cols)
}

/// A full row of the sample matrix: the study's fixed values, with `values` at the columns
/// `cols` ([`param_columns`]).
pub fn full_row(study: &Study, cols: &[usize], values: &[f64]) -> Vec<f64> {
    let mut row: Vec<f64> = study
        .dists
        .iter()
        .map(|d| {
            if d.is_fixed() {
                d.support().0
            } else {
                f64::NAN
            }
        })
        .collect();
    for (&j, &v) in cols.iter().zip(values) {
        row[j] = v;
    }
    row
}

/// The full rows of the sample matrix (one value per [`PARAMS`] entry) from a parameter
/// table: CSV with a header of parameter names ([`param_columns`]) and one row per plant. A
/// parameter the table does not give keeps the study's fixed value. Errors name the line and
/// column.
pub fn read_params(study: &Study, text: &str) -> Result<Vec<Vec<f64>>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err("the table is empty (it needs a header of parameter names)".into());
    };
    let names: Vec<&str> = header
        .split(',')
        .map(|c| c.trim().trim_matches('"'))
        .collect();
    let cols = param_columns(study, &names).map_err(|e| format!("line 1: {e}"))?;
    let mut rows = Vec::new();
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != cols.len() {
            return Err(format!(
                "line {}: {} values for {} columns",
                ln + 1,
                cells.len(),
                cols.len()
            ));
        }
        let mut values = Vec::with_capacity(cols.len());
        for (&j, cell) in cols.iter().zip(&cells) {
            let v: f64 = cell.trim().parse().map_err(|_| {
                format!(
                    "line {}: {}: `{}` is not a number",
                    ln + 1,
                    PARAMS[j].0,
                    cell.trim()
                )
            })?;
            if !v.is_finite() {
                return Err(format!(
                    "line {}: {}: {v} is not finite",
                    ln + 1,
                    PARAMS[j].0
                ));
            }
            values.push(v);
        }
        rows.push(full_row(study, &cols, &values));
    }
    if rows.is_empty() {
        return Err("the table has a header but no rows".into());
    }
    Ok(rows)
}

/// Every controller of `study` on the plants of `rows` (full rows, as [`read_params`] gives),
/// row `i` as sample `i`. The study's `[sensitivity]` design, if any, plays no part.
pub fn simulate(
    study: &Study,
    rows: Vec<Vec<f64>>,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    if rows.len() > crate::study::spec::MAX_SAMPLES {
        return Err(SimError::Invalid(format!(
            "params: {} rows; at most {} run at once",
            rows.len(),
            crate::study::spec::MAX_SAMPLES
        )));
    }
    if let Some(r) = rows.iter().find(|r| r.len() != PARAMS.len()) {
        return Err(SimError::Invalid(format!(
            "params: a row has {} values, not {}",
            r.len(),
            PARAMS.len()
        )));
    }
    run_rows(study, 0, rows, backend, progress)
}
