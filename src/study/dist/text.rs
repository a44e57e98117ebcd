//! How numbers and values are written in messages and in the TOML written back.

/// A short, one-line description of a value for error messages.
pub(super) fn describe(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => format!("the string {}", quote_str(s)),
        toml::Value::Integer(i) => format!("the integer {i}"),
        toml::Value::Float(x) => format!("the number {}", num(*x)),
        toml::Value::Boolean(b) => format!("the boolean {b}"),
        toml::Value::Datetime(d) => format!("the datetime {d}"),
        toml::Value::Array(a) => match a.len() {
            1 => "an array of 1 element".to_string(),
            n => format!("an array of {n} elements"),
        },
        toml::Value::Table(_) => "a table".to_string(),
    }
}

const QUOTE_MAX: usize = 40;

/// `'key'`, escaped onto one line and shortened if long.
pub(super) fn quote(s: &str) -> String {
    format!("'{}'", shorten(s))
}

fn quote_str(s: &str) -> String {
    format!("\"{}\"", shorten(s))
}

fn shorten(s: &str) -> String {
    let mut out: String = s.chars().take(QUOTE_MAX).collect::<String>();
    let cut = out.len() < s.len();
    out = out.escape_debug().to_string();
    if cut {
        out.push('…');
    }
    out
}

pub(super) fn describe_range(lo: f64, hi: f64, lo_inclusive: bool) -> String {
    let lo_op = if lo_inclusive { "≥" } else { ">" };
    match (lo > f64::NEG_INFINITY, hi < f64::INFINITY) {
        (true, true) => format!(
            "in {}{}, {}]",
            if lo_inclusive { "[" } else { "(" },
            num(lo),
            num(hi)
        ),
        (true, false) => format!("{lo_op} {}", num(lo)),
        (false, true) => format!("≤ {}", num(hi)),
        (false, false) => "finite".to_string(),
    }
}

/// Formats a number the way TOML reads it back exactly: shortest round-trip digits,
/// exponent form for very large or small magnitudes, `nan` / `inf` spelled as TOML.
pub(super) fn num(x: f64) -> String {
    if x.is_nan() {
        "nan".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.to_string()
    } else if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
