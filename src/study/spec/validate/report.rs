//! `[report]`: the headline metric, the worst cases shown, the trace decimation.

use super::super::raw::RawReport;
use super::super::StudyError;
use super::shared::{check_metric, span_line};
use toml::Spanned;

/// The checked `[report]` table (defaults where unset).
pub(super) struct Report {
    pub(super) headline: String,
    pub(super) worst: i64,
    pub(super) trace_every: i64,
}

/// The `[report]` checks in order: headline, worst, trace_every.
pub(super) fn report(report: Option<Spanned<RawReport>>, src: &str) -> Result<Report, StudyError> {
    let (rep_line, rep) = match report {
        Some(r) => (span_line(src, r.span()), Some(r.into_inner())),
        None => (None, None),
    };
    let headline = rep
        .as_ref()
        .and_then(|r| r.headline.clone())
        .unwrap_or_else(|| "task.pos.max".into());
    check_metric("report.headline", &headline).map_err(|e| e.at(rep_line))?;
    let worst = rep.as_ref().and_then(|r| r.worst).unwrap_or(3);
    if !(0..=100).contains(&worst) {
        return Err(
            StudyError::new("report.worst", format!("must be in 0..=100 (got {worst})"))
                .at(rep_line),
        );
    }
    let trace_every = rep.as_ref().and_then(|r| r.trace_every).unwrap_or(10);
    if trace_every < 1 {
        return Err(StudyError::new(
            "report.trace_every",
            format!("must be ≥ 1 (got {trace_every})"),
        )
        .at(rep_line));
    }
    Ok(Report {
        headline,
        worst,
        trace_every,
    })
}
