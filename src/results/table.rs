//! Typed columns: samples.csv's table (and a replayed plant's trace) as one array per
//! column, each of the type its values have, for the consumers that want arrays rather than
//! text (the Python module hands them to numpy without a copy).
//!
//! The cells are samples.csv's, with two differences that a typed table allows: the
//! `diverged` column is boolean, and a value that means "none" is missing (`NaN`) instead
//! of a number standing for it: a diverged plant's metrics, `diverged_at` of a plant that did
//! not diverge, and a load time at [`NEVER`] ("never switches on").

use crate::mc::sobol;
use crate::mc::store::{Block, RunData};
use crate::model::NEVER;
use crate::sim::metrics::METRIC_NAMES;
use crate::sim::TracePoint;
use crate::study::{Study, PARAMS};

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    Text(Vec<String>),
    Int(Vec<i64>),
    Bool(Vec<bool>),
    /// `NaN` is a missing value.
    Float(Vec<f64>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::Text(v) => v.len(),
            Values::Int(v) => v.len(),
            Values::Bool(v) => v.len(),
            Values::Float(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub values: Values,
}

fn column(name: &str, values: Values) -> Column {
    Column {
        name: name.to_string(),
        values,
    }
}

/// A parameter's value as a typed cell: a load time at [`NEVER`] is missing.
pub fn param_cell(v: f64) -> f64 {
    if v >= NEVER {
        f64::NAN
    } else {
        v
    }
}

/// samples.csv's columns, in its order and with its names, one row per (controller, run),
/// sample ids counted from `first`.
pub fn sample_columns(
    study: &Study,
    run: &dyn RunData,
    first: usize,
) -> std::io::Result<Vec<Column>> {
    sample_columns_of(study, run, first, &sample_rows(study, run))
}

/// The (controller, run) of each of samples.csv's rows, controller-major as it has them.
pub fn sample_rows(study: &Study, run: &dyn RunData) -> Vec<(usize, usize)> {
    (0..study.controllers.len())
        .flat_map(|ci| (0..run.runs()).map(move |k| (ci, k)))
        .collect()
}

/// [`sample_columns`] of the rows `pairs` only ((controller, run) each): a slice of the
/// table, for a writer that goes through it a part at a time.
pub fn sample_columns_of(
    study: &Study,
    run: &dyn RunData,
    first: usize,
    pairs: &[(usize, usize)],
) -> std::io::Result<Vec<Column>> {
    let rows = pairs.len();
    let each = || pairs.iter().copied();
    let mut cols = vec![
        column(
            "controller",
            Values::Text(
                each()
                    .map(|(ci, _)| study.controllers[ci].name.replace(',', ";"))
                    .collect(),
            ),
        ),
        column(
            "sample",
            Values::Int(
                each()
                    .map(|(_, k)| (first + run.sample_of(k)) as i64)
                    .collect(),
            ),
        ),
        column(
            "replicate",
            Values::Int(each().map(|(_, k)| run.replicate_of(k) as i64).collect()),
        ),
    ];
    for (j, p) in PARAMS.iter().enumerate() {
        cols.push(column(
            p.0,
            Values::Float(
                each()
                    .map(|(_, k)| param_cell(run.param(run.sample_of(k), j)))
                    .collect(),
            ),
        ));
    }
    cols.push(column(
        "diverged",
        Values::Bool(each().map(|(ci, k)| run.diverged(ci, k)).collect()),
    ));
    cols.push(column(
        "diverged_at",
        Values::Float(
            each()
                .map(|(ci, k)| run.diverged_at(ci, k).unwrap_or(f64::NAN))
                .collect(),
        ),
    ));
    // The metrics a block of runs at a time (a spilled store reads each column's block once).
    let mut metrics: Vec<Vec<f64>> = vec![Vec::with_capacity(rows); METRIC_NAMES.len()];
    let mut block: Option<(usize, Block)> = None;
    for (ci, k) in each() {
        let hit = matches!(&block, Some((c, b)) if *c == ci && (b.start..b.start + b.cols[0].len()).contains(&k));
        if !hit {
            let end = (k + BLOCK).min(run.runs());
            block = Some((ci, run.block(ci, k..end)?));
        }
        let b = &block.as_ref().expect("a block").1;
        for (m, col) in metrics.iter_mut().enumerate() {
            col.push(b.get(k, m));
        }
    }
    for (m, values) in METRIC_NAMES.iter().zip(metrics) {
        cols.push(column(m, Values::Float(values)));
    }
    if study.sensitivity.is_some() {
        // samples.csv's two cells, split.
        let d = study.varying().len();
        let cells: Vec<(String, i64)> = each()
            .map(|(_, k)| {
                let c = sobol::csv_cells(first + run.sample_of(k), d);
                let (m, b) = c.split_once(',').expect("two cells");
                (m.to_string(), b.parse().expect("an integer base row"))
            })
            .collect();
        cols.push(column(
            "matrix",
            Values::Text(cells.iter().map(|c| c.0.clone()).collect()),
        ));
        cols.push(column(
            "base",
            Values::Int(cells.iter().map(|c| c.1).collect()),
        ));
    }
    debug_assert!(cols.iter().all(|c| c.values.len() == rows));
    Ok(cols)
}

/// Runs read from a store at a time.
const BLOCK: usize = 1 << 16;

/// A trace as columns: `t`, then per joint `q`, `q_ref`, `qd`, `qd_ref`, `e`, `ed`, `tau`
/// (applied over the step ending at `t`), `s`, `k`, `tau_r`, `theta_<set>` and `xi_<set>`
/// (joint number last: `q1`, `theta_3_2`), then `mu`, the tip `x`, `y` and its reference
/// `x_ref`, `y_ref`. SI units (rad, rad/s, N·m, m).
pub fn trace_columns(trace: &[TracePoint]) -> Vec<Column> {
    let mut cols = vec![column("t", Values::Float(trace_of(trace, |p| p.t)))];
    type Joint = fn(&TracePoint, usize) -> f64;
    let per_joint: [(&str, Joint); 10] = [
        ("q", |p, j| p.q[j]),
        ("q_ref", |p, j| p.q_ref[j]),
        ("qd", |p, j| p.qd[j]),
        ("qd_ref", |p, j| p.qd_ref[j]),
        ("e", |p, j| p.e[j]),
        ("ed", |p, j| p.ed[j]),
        ("tau", |p, j| p.tau[j]),
        ("s", |p, j| p.s[j]),
        ("k", |p, j| p.k[j]),
        ("tau_r", |p, j| p.tau_r[j]),
    ];
    for (name, f) in per_joint {
        for j in 0..2 {
            cols.push(column(
                &format!("{name}{}", j + 1),
                Values::Float(trace_of(trace, |p| f(p, j))),
            ));
        }
    }
    let sets = crate::control::NSETS;
    for (name, f) in [
        (
            "theta",
            (|p, j, l| p.theta[j][l]) as fn(&TracePoint, usize, usize) -> f64,
        ),
        ("xi", |p, j, l| p.xi[j][l]),
    ] {
        for j in 0..2 {
            for l in 0..sets {
                cols.push(column(
                    &format!("{name}_{}_{}", l + 1, j + 1),
                    Values::Float(trace_of(trace, |p| f(p, j, l))),
                ));
            }
        }
    }
    cols.push(column("mu", Values::Float(trace_of(trace, |p| p.mu))));
    cols.push(column("x", Values::Float(trace_of(trace, |p| p.x[0]))));
    cols.push(column("y", Values::Float(trace_of(trace, |p| p.x[1]))));
    cols.push(column(
        "x_ref",
        Values::Float(trace_of(trace, |p| p.x_ref[0])),
    ));
    cols.push(column(
        "y_ref",
        Values::Float(trace_of(trace, |p| p.x_ref[1])),
    ));
    cols
}

fn trace_of(trace: &[TracePoint], f: impl Fn(&TracePoint) -> f64) -> Vec<f64> {
    trace.iter().map(f).collect()
}

/// Columns as CSV: a header of the names, then one line per row (floats in the shortest
/// form that reads back to the same f64, a missing value as an empty cell, booleans 0/1).
pub fn to_csv(cols: &[Column]) -> String {
    use std::fmt::Write;
    let mut s = cols
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(",");
    s.push('\n');
    let rows = cols.first().map_or(0, |c| c.values.len());
    for i in 0..rows {
        for (j, c) in cols.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            let _ = match &c.values {
                Values::Text(v) => write!(s, "{}", v[i]),
                Values::Int(v) => write!(s, "{}", v[i]),
                Values::Bool(v) => write!(s, "{}", v[i] as u8),
                Values::Float(v) if v[i].is_nan() => Ok(()),
                Values::Float(v) => write!(s, "{:e}", v[i]),
            };
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_of_typed_columns() {
        let cols = vec![
            column("a", Values::Text(vec!["x".into(), "y".into()])),
            column("b", Values::Int(vec![3, -4])),
            column("c", Values::Bool(vec![true, false])),
            column("d", Values::Float(vec![0.1, f64::NAN])),
        ];
        assert_eq!(to_csv(&cols), "a,b,c,d\nx,3,1,1e-1\ny,-4,0,\n");
        assert!(param_cell(NEVER).is_nan());
        assert_eq!(param_cell(2.5), 2.5);
    }
}
