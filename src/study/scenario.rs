//! The scenario parts of a study file: the `[reference]` kinds beyond the cosine
//! family (`point-to-point`, `waypoints`, `joint-waypoints`) and the `[plant] tones`
//! spectrum of the multi-tone load. Errors are `(field, message)` pairs, turned into one-line
//! [`super::StudyError`]s by the caller; a waypoint file's errors name the file and its row.

use crate::model::kinematics::{ik, CosinePath, Geometry, PointToPoint, Spline, Trajectory};
use crate::model::paths::parse_waypoints;
use crate::model::{ToneSpec, MAX_TONES};
use std::fmt::Write;
use std::path::Path;

type FieldError = (String, String);

fn fe(field: &str, msg: impl Into<String>) -> FieldError {
    (field.to_string(), msg.into())
}

/// The `[reference]` keys as typed.
pub struct PathKeys<'a> {
    pub kind: Option<&'a str>,
    /// Which cosine-family keys were set.
    pub cosine_set: [(&'static str, bool); 8],
    pub points: Option<&'a [Vec<f64>]>,
    pub move_time: Option<&'a toml::Value>,
    pub dwell: Option<&'a toml::Value>,
    pub file: Option<&'a str>,
}

/// The path a `[reference]` table names; `cosine` is the cosine family as parsed.
pub fn trajectory(
    k: &PathKeys,
    cosine: CosinePath,
    g: &Geometry,
    dir: Option<&Path>,
) -> Result<Trajectory, FieldError> {
    let kind = k.kind.unwrap_or("cosine");
    let only = |set: bool, key: &str, kinds: &str| {
        if set {
            Err(fe(
                &format!("reference.{key}"),
                format!("not used by kind = \"{kind}\" (only by {kinds})"),
            ))
        } else {
            Ok(())
        }
    };
    if kind != "cosine" {
        for (key, set) in k.cosine_set {
            only(set, key, "kind = \"cosine\"")?;
        }
    }
    let reach = |p: [f64; 2]| -> Result<(), String> {
        match ik(g, p) {
            Some(_) => Ok(()),
            None => Err(format!(
                "point ({}, {}) m is outside the workspace (reach {}..{} m)",
                p[0],
                p[1],
                (g.l1 - g.l2).abs(),
                g.l1 + g.l2
            )),
        }
    };
    match kind {
        "cosine" => {
            only(k.points.is_some(), "points", "point-to-point and waypoints")?;
            only(k.move_time.is_some(), "move_time", "point-to-point")?;
            only(k.dwell.is_some(), "dwell", "point-to-point")?;
            only(k.file.is_some(), "file", "waypoints")?;
            Ok(Trajectory::Cosine(cosine))
        }
        "point-to-point" => {
            only(k.file.is_some(), "file", "waypoints")?;
            let pts = k.points.ok_or_else(|| {
                fe(
                    "reference.points",
                    "kind = \"point-to-point\" needs points = [[x, y], ...] (m)",
                )
            })?;
            if pts.len() < 2 {
                return Err(fe(
                    "reference.points",
                    format!("needs at least two points (got {})", pts.len()),
                ));
            }
            let mut points = Vec::with_capacity(pts.len());
            for (i, p) in pts.iter().enumerate() {
                let f = format!("reference.points[{i}]");
                if p.len() != 2 || !p.iter().all(|x| x.is_finite()) {
                    return Err(fe(&f, format!("expected [x, y], finite, m (got {p:?})")));
                }
                reach([p[0], p[1]]).map_err(|m| fe(&f, m))?;
                points.push([p[0], p[1]]);
            }
            let n = points.len();
            let move_time = per_item(k.move_time, n - 1, "reference.move_time", true)?
                .ok_or_else(|| {
                    fe(
                        "reference.move_time",
                        "kind = \"point-to-point\" needs move_time (s, one number or one per move)",
                    )
                })?;
            let dwell = per_item(k.dwell, n, "reference.dwell", false)?.unwrap_or(vec![0.0; n]);
            Ok(Trajectory::PointToPoint(PointToPoint {
                points,
                move_time,
                dwell,
            }))
        }
        "waypoints" | "joint-waypoints" => {
            only(k.move_time.is_some(), "move_time", "point-to-point")?;
            only(k.dwell.is_some(), "dwell", "point-to-point")?;
            let joint = kind == "joint-waypoints";
            let no_check = |_: [f64; 2]| Ok(());
            let check: &dyn Fn([f64; 2]) -> Result<(), String> =
                if joint { &no_check } else { &reach };
            let (t, y) = match (k.file, k.points) {
                (Some(_), Some(_)) => {
                    return Err(fe(
                        "reference.file",
                        "give either file or points, not both",
                    ))
                }
                (None, None) => {
                    return Err(fe(
                        "reference.file",
                        format!(
                            "kind = \"{kind}\" needs file = \"….csv\" (rows t, {}) or points = [[t, …, …], ...]",
                            if joint { "q1, q2" } else { "x, y" }
                        ),
                    ))
                }
                (Some(f), None) => {
                    let path = match dir {
                        Some(d) => d.join(f),
                        None => Path::new(f).to_path_buf(),
                    };
                    let text = std::fs::read_to_string(&path).map_err(|e| {
                        fe("reference.file", format!("{}: cannot read: {e}", path.display()))
                    })?;
                    parse_waypoints(&text, check)
                        .map_err(|m| fe("reference.file", format!("{}: {m}", path.display())))?
                }
                (None, Some(rows)) => {
                    // The inline form, as `resolved_toml` writes it: one CSV row per entry.
                    let mut text = String::new();
                    for r in rows {
                        let cells: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
                        let _ = writeln!(text, "{}", cells.join(", "));
                    }
                    parse_waypoints(&text, check).map_err(|m| {
                        fe("reference.points", m.replacen("row ", "entry ", 1))
                    })?
                }
            };
            let s = Spline::new(t, y);
            Ok(if joint {
                Trajectory::JointWaypoints(s)
            } else {
                Trajectory::Waypoints(s)
            })
        }
        other => Err(fe(
            "reference.kind",
            format!(
                "unknown kind '{other}' (expected \"cosine\", \"point-to-point\", \"waypoints\" or \"joint-waypoints\")"
            ),
        )),
    }
}

/// A number for every item, or a list of exactly `n` numbers; each > 0 (`positive`) or ≥ 0.
fn per_item(
    v: Option<&toml::Value>,
    n: usize,
    field: &str,
    positive: bool,
) -> Result<Option<Vec<f64>>, FieldError> {
    let Some(v) = v else { return Ok(None) };
    let num = |x: &toml::Value| match x {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let list = match v {
        toml::Value::Array(a) => {
            if a.len() != n {
                return Err(fe(field, format!("expected {n} numbers (got {})", a.len())));
            }
            a.iter()
                .map(|x| num(x).ok_or_else(|| fe(field, "expected numbers (s)")))
                .collect::<Result<Vec<_>, _>>()?
        }
        x => {
            vec![num(x).ok_or_else(|| fe(field, "expected a number or a list of numbers (s)"))?; n]
        }
    };
    for (i, x) in list.iter().enumerate() {
        let ok = x.is_finite() && if positive { *x > 0.0 } else { *x >= 0.0 };
        if !ok {
            return Err(fe(
                &format!("{field}[{i}]"),
                format!(
                    "must be a finite number {} 0 (got {x})",
                    if positive { ">" } else { "≥" }
                ),
            ));
        }
    }
    Ok(Some(list))
}

/// `[plant] tones = { count = K, band = [lo, hi], slope = α }` (slope 0 by default).
pub fn tone_spec(v: &toml::Value, field: &str) -> Result<ToneSpec, FieldError> {
    let t = v.as_table().ok_or_else(|| {
        fe(
            field,
            "expected a table { count = K, band = [lo, hi] Hz, slope = α }",
        )
    })?;
    for key in t.keys() {
        if !["count", "band", "slope"].contains(&key.as_str()) {
            return Err(fe(
                &format!("{field}.{key}"),
                "unknown key (expected count, band, slope)",
            ));
        }
    }
    let num = |x: &toml::Value| match x {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let count = match t.get("count") {
        Some(toml::Value::Integer(i)) if *i >= 1 && *i as usize <= MAX_TONES => *i as usize,
        Some(x) => {
            return Err(fe(
                &format!("{field}.count"),
                format!("must be an integer in 1..={MAX_TONES} (got {x})"),
            ))
        }
        None => return Err(fe(&format!("{field}.count"), "missing (number of tones)")),
    };
    let band = match t.get("band").and_then(|b| b.as_array()) {
        Some(a) if a.len() == 2 && a.iter().all(|x| num(x).is_some()) => {
            [num(&a[0]).unwrap_or(0.0), num(&a[1]).unwrap_or(0.0)]
        }
        _ => {
            return Err(fe(
                &format!("{field}.band"),
                "expected [lo, hi] (Hz, two numbers)",
            ))
        }
    };
    let slope = match t.get("slope") {
        None => 0.0,
        Some(x) => num(x).ok_or_else(|| fe(&format!("{field}.slope"), "expected a number"))?,
    };
    let spec = ToneSpec { count, band, slope };
    spec.validate(field).map_err(|m| match m.split_once(": ") {
        Some((f, m)) => fe(f, m),
        None => fe(field, m),
    })?;
    Ok(spec)
}

/// The `[reference]` table of a non-cosine path, every value resolved and waypoints inline
/// (so the resolved study needs no other file).
pub fn resolved_reference(t: &Trajectory) -> String {
    let mut s = String::from("[reference]\n");
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(s, "kind = \"{}\"", t.kind());
    match t {
        Trajectory::Cosine(_) => {}
        Trajectory::PointToPoint(p) => {
            let pts: Vec<String> = p.points.iter().map(|q| format!("[{}]", list(q))).collect();
            let _ = writeln!(s, "points = [{}]", pts.join(", "));
            let _ = writeln!(s, "move_time = [{}]", list(&p.move_time));
            let _ = writeln!(s, "dwell = [{}]", list(&p.dwell));
        }
        Trajectory::Waypoints(sp) | Trajectory::JointWaypoints(sp) => {
            let rows: Vec<String> =
                sp.t.iter()
                    .zip(&sp.y)
                    .map(|(t, y)| format!("[{t:?}, {:?}, {:?}]", y[0], y[1]))
                    .collect();
            let _ = writeln!(s, "points = [{}]", rows.join(", "));
        }
    }
    s
}
