//! What several tables' checks share: where an error is in the file (its line, its
//! table) and the value checks more than one table makes.

use super::super::StudyError;
use crate::model::Gravity;
use crate::sim::metrics::METRIC_NAMES;

/// The `[table]` (or `[[table]]`) whose body holds byte `offset` of `src`; `None` at the top
/// level.
pub(super) fn table_at(src: &str, offset: usize) -> Option<String> {
    let before = &src[..offset.min(src.len())];
    before.lines().rev().find_map(|l| {
        let l = l.trim();
        let name = l.strip_prefix("[[").and_then(|r| r.split("]]").next());
        let name = name.or_else(|| l.strip_prefix('[').and_then(|r| r.split(']').next()));
        name.map(|n| n.trim().to_string())
    })
}

/// The line of `key = …` inside `[table]`, for errors about a value (not the table header).
pub(super) fn key_line(src: &str, table: &str, key: &str) -> Option<usize> {
    let mut inside = false;
    for (i, l) in src.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            inside = table_at(&format!("{t}\n"), t.len() + 1).as_deref() == Some(table);
            continue;
        }
        if inside {
            let k = t.split('=').next().unwrap_or("").trim().trim_matches('"');
            if t.contains('=') && k == key {
                return Some(i + 1);
            }
        }
    }
    None
}

pub(super) fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())].matches('\n').count() + 1
}

pub(super) fn finite_pos(field: &str, v: f64) -> Result<f64, StudyError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(StudyError::new(
            field,
            format!("must be a finite number > 0 (got {v})"),
        ))
    }
}

pub(super) fn parse_gravity(field: &str, s: &str) -> Result<Gravity, StudyError> {
    match s {
        "physical" => Ok(Gravity::Physical),
        "paper-eq31" => Ok(Gravity::PaperEq31),
        _ => Err(StudyError::new(
            field,
            format!("unknown gravity '{s}' (expected \"physical\" or \"paper-eq31\")"),
        )),
    }
}

/// The line of the start of `span` in `src`.
pub(super) fn span_line(src: &str, span: std::ops::Range<usize>) -> Option<usize> {
    Some(line_of(src, span.start))
}

/// `ArmParams::validate` returns "field: message"; split it into a StudyError.
pub(super) fn split_field(e: StudyError) -> StudyError {
    match e.message.split_once(": ") {
        Some((f, m)) => StudyError {
            line: e.line,
            field: f.to_string(),
            message: m.to_string(),
        },
        None => e,
    }
}

pub(super) fn check_metric(field: &str, name: &str) -> Result<(), StudyError> {
    if METRIC_NAMES.contains(&name) {
        Ok(())
    } else {
        Err(StudyError::new(
            field,
            crate::sim::metrics::unknown_metric_message(name),
        ))
    }
}
