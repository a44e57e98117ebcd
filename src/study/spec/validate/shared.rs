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

/// The dotted path of the key whose value (or the key itself) holds byte `offset` of
/// `src`: `monte_carlo.samples`, `compare[1].lambda`, `plant.m1.uniform`; `None` where the
/// file does not parse or no key is there.
pub(super) fn key_path_at(src: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::ImDocument::parse(src).ok()?;
    path_in(doc.as_table(), offset, "")
}

fn path_in(table: &dyn toml_edit::TableLike, offset: usize, prefix: &str) -> Option<String> {
    let has = |r: Option<std::ops::Range<usize>>| r.is_some_and(|r| r.contains(&offset));
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    for (k, item) in table.iter() {
        let key_span = table.get_key_value(k).and_then(|(key, _)| key.span());
        match item {
            toml_edit::Item::Value(v) => {
                if has(key_span) || has(v.span()) {
                    return Some(match v.as_inline_table() {
                        Some(t) => path_in(t, offset, &join(k)).unwrap_or_else(|| join(k)),
                        None => join(k),
                    });
                }
            }
            toml_edit::Item::Table(t) => {
                if let Some(p) = path_in(t, offset, &join(k)) {
                    return Some(p);
                }
                if has(key_span) || has(t.span()) {
                    return Some(join(k));
                }
            }
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    let at = format!("{}[{i}]", join(k));
                    if let Some(p) = path_in(t, offset, &at) {
                        return Some(p);
                    }
                    if has(t.span()) {
                        return Some(at);
                    }
                }
            }
            toml_edit::Item::None => {}
        }
    }
    None
}

/// serde's type errors in the study's words: `invalid type: string "16", expected i64` is
/// `expected an integer, got a string "16"`; a per-joint pair `[f64; 2]` is asked for as
/// `[Λ1, Λ2] (two numbers)`. `None` for other messages.
pub(super) fn type_message(field: &str, msg: &str) -> Option<String> {
    let (got, expected) = if let Some(r) = msg.strip_prefix("invalid type: ") {
        let (got, exp) = r.split_once(", expected ")?;
        let got = if let Some(s) = got.strip_prefix("string ") {
            format!("a string {s}")
        } else if let Some(v) = ["floating point ", "integer ", "boolean "]
            .iter()
            .find_map(|p| got.strip_prefix(p))
        {
            v.trim_matches('`').to_string()
        } else {
            match got {
                "sequence" => "an array".into(),
                "map" => "a table".into(),
                other => other.to_string(),
            }
        };
        (got, exp)
    } else if let Some(r) = msg.strip_prefix("invalid length ") {
        let (n, exp) = r.split_once(", expected ")?;
        (format!("an array of length {n}"), exp)
    } else {
        return None;
    };
    let key = field.rsplit('.').next().unwrap_or(field);
    let expected = match expected {
        "i64" | "u64" | "i32" | "u32" | "usize" => "an integer".to_string(),
        "f64" | "f32" => "a number".to_string(),
        "a sequence" => "an array".to_string(),
        "an array of length 2" if ["lambda", "A", "K"].contains(&key) => {
            let sym = if key == "lambda" { "Λ" } else { key };
            format!("[{sym}1, {sym}2] (two numbers, one per joint)")
        }
        other => match other.strip_prefix("an array of length ") {
            Some(n) => format!("an array of {n} numbers"),
            None => other.to_string(),
        },
    };
    Some(format!("expected {expected}, got {got}"))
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
