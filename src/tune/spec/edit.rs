//! Format-preserving edits of the tune study's own text, for the study files a tune run
//! writes (`tuned.toml`, `best-infeasible.toml`): the document is the original file parsed by
//! `toml_edit`, so every comment, blank line and key order survives, and only the values the
//! run changed are rewritten.
//!
//! Two rules keep the comments where a reader expects them. A replaced value keeps its
//! decor (the spaces and the `# comment` after it on its line). A key appended to a table
//! goes after the table's last key, and the comment lines that continue that key's own
//! comment (indented `#` lines right under it, before the next blank line — `toml_edit`
//! files them under the *next* table's header) move up with it instead of ending up below
//! the new key.

use crate::control::GainSpec;
use crate::study::Study;
use toml_edit::{Array, DocumentMut, Item, Table, Value};

/// The document of a tune study without `[tune]` (every `[tune…]` table and dotted `tune.`
/// key) and with a waypoint file inlined as `points` (the written study lives elsewhere and
/// must not depend on the study's folder).
pub(super) fn base_document(src: &str, study: &Study) -> Result<DocumentMut, String> {
    let mut doc: DocumentMut = src
        .parse()
        .map_err(|e: toml_edit::TomlError| e.message().replace('\n', " ").trim().to_string())?;
    // Comment lines that continue the last line before the first `[tune…]` header belong to
    // that line: they stay, in front of whatever follows once `[tune]` is gone.
    let first = first_header_position(doc.as_table(), "tune");
    let keep = first.map_or(String::new(), |p| {
        take_continuation(&mut doc, p.saturating_sub(1))
    });
    doc.remove("tune");
    if let Some(p) = first {
        prepend_next(&mut doc, p.saturating_sub(1), &keep);
    }
    inline_waypoints(&mut doc, study);
    Ok(doc)
}

/// Set `key` of the top-level table `table` (created when missing) to `v`: in place when it
/// is there (its line comment kept), else appended after the table's last key.
pub(super) fn set(doc: &mut DocumentMut, table: &str, key: &str, v: Value) {
    if doc.get(table).is_none() {
        doc.insert(table, Item::Table(Table::new()));
    }
    let exists = doc
        .get(table)
        .and_then(Item::as_table_like)
        .is_some_and(|t| t.contains_key(key));
    let position = doc
        .get(table)
        .and_then(Item::as_table)
        .and_then(Table::position);
    // A new key takes the comment lines that continue the table's last line.
    let moved = match (exists, position) {
        (false, Some(p)) => take_continuation(doc, p),
        _ => String::new(),
    };
    let Some(t) = doc.get_mut(table).and_then(Item::as_table_like_mut) else {
        return;
    };
    match t.get_mut(key) {
        Some(Item::Value(old)) => {
            let decor = old.decor().clone();
            *old = v;
            *old.decor_mut() = decor;
        }
        _ => {
            t.insert(key, Item::Value(v));
            if !moved.is_empty() {
                if let Some(mut k) = t.key_mut(key) {
                    k.leaf_decor_mut().set_prefix(moved);
                }
            }
        }
    }
}

/// [`set`], with `note` as the line's comment in place of the old one (for a value whose old
/// comment describes the old value).
pub(super) fn set_noted(doc: &mut DocumentMut, table: &str, key: &str, v: Value, note: &str) {
    set(doc, table, key, v);
    if let Some(Item::Value(x)) = doc.get_mut(table).and_then(|t| t.get_mut(key)) {
        x.decor_mut().set_suffix(format!("  # {note}"));
    }
}

/// Remove `key` from the top-level table `table`, if both are there.
pub(super) fn remove(doc: &mut DocumentMut, table: &str, key: &str) {
    if let Some(t) = doc.get_mut(table).and_then(Item::as_table_like_mut) {
        t.remove(key);
    }
}

/// A float as TOML writes it: Rust's shortest round-trip `{}`, with `.0` on an integral
/// value (`toml_edit`'s own float representation).
pub(super) fn float(x: f64) -> Value {
    Value::from(x)
}

/// An inline array of floats.
pub(super) fn floats(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| float(x)).collect::<Array>())
}

/// The `[controller]` keys of `g` that differ, bit for bit, from `base`, each with its TOML
/// value: the values a tuned study must write (an adaptation option that is off, 0, is
/// `None`: removed rather than written).
pub(super) fn changed_gains(g: &GainSpec, base: &GainSpec) -> Vec<(&'static str, Option<Value>)> {
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let theta = |t: &[[f64; 5]; 2]| {
        if same(&t[0], &t[1]) {
            floats(&t[0])
        } else {
            Value::Array(t.iter().map(|row| floats(row)).collect::<Array>())
        }
    };
    let mut out = vec![];
    let mut push = |key, a: &[f64], b: &[f64], v: Value| {
        if !same(a, b) {
            out.push((key, Some(v)));
        }
    };
    push("lambda", &g.lambda, &base.lambda, floats(&g.lambda));
    push("A", &g.a, &base.a, floats(&g.a));
    push("K", &g.k, &base.k, floats(&g.k));
    push("centres", &g.centres, &base.centres, floats(&g.centres));
    push("sigma", &[g.sigma], &[base.sigma], float(g.sigma));
    push(
        "theta0",
        g.theta0.as_flattened(),
        base.theta0.as_flattened(),
        theta(&g.theta0),
    );
    push("eta", &[g.eta], &[base.eta], float(g.eta));
    push("gamma", &[g.gamma], &[base.gamma], float(g.gamma));
    push("eps", &[g.eps], &[base.eps], float(g.eps));
    push("mu0", &[g.mu0], &[base.mu0], float(g.mu0));
    for ((k, v), (_, b)) in g
        .adaptation_options()
        .into_iter()
        .zip(base.adaptation_options())
    {
        if !same(&[v], &[b]) {
            out.push((k, (v != 0.0).then(|| float(v))));
        }
    }
    out
}

/// The smallest header position of the tables under the top-level key `key` (itself, its
/// sub-tables, its arrays of tables).
fn first_header_position(root: &Table, key: &str) -> Option<usize> {
    let mut out = vec![];
    if let Some(item) = root.get(key) {
        headers_of(item, &mut vec![Step::Key(key.to_string())], &mut out);
    }
    out.into_iter().map(|(p, _)| p).min()
}

/// One step of a path from the root to a table: a key, or an index into an array of tables.
#[derive(Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// Every table with a header at or under `item` (reached by `path`): (position, path).
fn headers_of(item: &Item, path: &mut Vec<Step>, out: &mut Vec<(usize, Vec<Step>)>) {
    match item {
        Item::Table(t) => {
            if let (false, Some(p)) = (t.is_implicit(), t.position()) {
                out.push((p, path.clone()));
            }
            headers_under(t, path, out);
        }
        Item::ArrayOfTables(a) => {
            for (i, t) in a.iter().enumerate() {
                path.push(Step::Index(i));
                if let Some(p) = t.position() {
                    out.push((p, path.clone()));
                }
                headers_under(t, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

/// [`headers_of`] every entry of the table `t`.
fn headers_under(t: &Table, path: &mut Vec<Step>, out: &mut Vec<(usize, Vec<Step>)>) {
    for (k, sub) in t.iter() {
        path.push(Step::Key(k.to_string()));
        headers_of(sub, path, out);
        path.pop();
    }
}

/// The table that `path` leads to from `item`.
fn table_at<'a>(item: &'a mut Item, path: &[Step]) -> Option<&'a mut Table> {
    match (item, path.split_first()) {
        (Item::Table(t), None) => Some(t),
        (Item::Table(t), Some((Step::Key(k), rest))) => table_at(t.get_mut(k)?, rest),
        (Item::ArrayOfTables(a), Some((Step::Index(i), rest))) => {
            let t = a.get_mut(*i)?;
            match rest.split_first() {
                None => Some(t),
                Some((Step::Key(k), rest)) => table_at(t.get_mut(k)?, rest),
                Some((Step::Index(_), _)) => None,
            }
        }
        _ => None,
    }
}

/// The decor prefix of the first header after position `p` (the document's trailing text
/// when none follows): the text between the end of `p`'s table and the next header.
fn next_gap(doc: &mut DocumentMut, p: usize) -> Gap<'_> {
    let mut all = vec![];
    headers_under(doc.as_table(), &mut vec![], &mut all);
    match all
        .into_iter()
        .filter(|(q, _)| *q > p)
        .min_by_key(|(q, _)| *q)
    {
        Some((_, path)) => match table_at(doc.as_item_mut(), &path) {
            Some(t) => Gap::Header(t),
            None => Gap::None,
        },
        None => Gap::Trailing(doc),
    }
}

enum Gap<'a> {
    Header(&'a mut Table),
    Trailing(&'a mut DocumentMut),
    None,
}

impl Gap<'_> {
    fn text(&self) -> String {
        match self {
            Gap::Header(t) => t.decor().prefix().and_then(|r| r.as_str()).unwrap_or(""),
            Gap::Trailing(d) => d.trailing().as_str().unwrap_or(""),
            Gap::None => "",
        }
        .to_string()
    }

    fn set(&mut self, s: String) {
        match self {
            Gap::Header(t) => t.decor_mut().set_prefix(s),
            Gap::Trailing(d) => d.set_trailing(s),
            Gap::None => {}
        }
    }
}

/// Cut out of the gap after the table at position `p` the comment lines that continue its
/// last line: the leading `#` lines, when a blank line follows them (with no blank line the
/// comment introduces the next header and stays). Returns them (each ending in `\n`).
fn take_continuation(doc: &mut DocumentMut, p: usize) -> String {
    let mut gap = next_gap(doc, p);
    let text = gap.text();
    let mut cut = 0;
    for line in text.split_inclusive('\n') {
        if !line.trim_start().starts_with('#') {
            break;
        }
        cut += line.len();
    }
    let rest = &text[cut..];
    let blank_follows = rest
        .split_inclusive('\n')
        .next()
        .is_some_and(|l| l.trim().is_empty() && l.ends_with('\n'));
    if cut == 0 || !blank_follows {
        return String::new();
    }
    let moved = text[..cut].to_string();
    gap.set(rest.to_string());
    moved
}

/// Put `text` in front of the gap after position `p`.
fn prepend_next(doc: &mut DocumentMut, p: usize, text: &str) {
    if text.is_empty() {
        return;
    }
    let mut gap = next_gap(doc, p);
    let old = gap.text();
    gap.set(format!("{text}{old}"));
}

/// A waypoint file named by `[reference] file` becomes inline `points` (one row per line).
fn inline_waypoints(doc: &mut DocumentMut, study: &Study) {
    use crate::model::kinematics::Trajectory;
    let has_file = doc
        .get("reference")
        .and_then(Item::as_table_like)
        .is_some_and(|r| r.contains_key("file"));
    let (true, Trajectory::Waypoints(sp) | Trajectory::JointWaypoints(sp)) =
        (has_file, &study.trajectory)
    else {
        return;
    };
    remove(doc, "reference", "file");
    let mut rows: Array =
        sp.t.iter()
            .zip(&sp.y)
            .map(|(t, y)| {
                let mut row = floats(&[*t, y[0], y[1]]);
                row.decor_mut().set_prefix("\n    ");
                row
            })
            .collect();
    rows.set_trailing_comma(true);
    rows.set_trailing("\n");
    set(doc, "reference", "points", Value::Array(rows));
}
