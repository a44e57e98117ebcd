//! Reading a distribution from a study-file value ([`Dist::from_toml`]: a bare number or
//! an inline table, one function per kind) and checking its support against a
//! parameter's physical range ([`Dist::validate_range`]).

use super::normal::Trunc;
use super::text::{describe, describe_range, num, quote};
use super::{Dist, DistError, KINDS, MIN_TRUNCATED_MASS};

impl Dist {
    /// Parses a study-file value: a bare number (fixed) or an inline table with exactly
    /// one of the keys `fixed`, `uniform`, `pct`, `normal`, `lognormal` (plus optional
    /// `min` / `max` for `normal`). `nominal` is the parameter's nominal value, needed
    /// only by `pct`. `field` names the parameter in error messages.
    pub fn from_toml(
        value: &toml::Value,
        nominal: Option<f64>,
        field: &str,
    ) -> Result<Dist, DistError> {
        let dist = match value {
            toml::Value::Integer(i) => Dist::Fixed(*i as f64),
            toml::Value::Float(x) => Dist::Fixed(finite(*x, "", field)?),
            toml::Value::Table(table) => parse_table(table, nominal, field)?,
            other => {
                let msg = format!(
                    "expected a number or an inline table such as {{ uniform = [lo, hi] }}, got {}",
                    describe(other)
                );
                return Err(DistError::new(field, msg));
            }
        };
        // The parameters may each be finite and still overflow the moments (e.g. a
        // uniform over [-1e308, 1e308]); such a distribution cannot be summarised.
        if !(dist.mean().is_finite() && dist.variance().is_finite()) {
            return Err(DistError::new(
                field,
                format!(
                    "{} parameters are too large: the mean or variance overflows f64 (got {dist})",
                    dist.kind()
                ),
            ));
        }
        Ok(dist)
    }

    /// Checks that the whole support lies in the parameter's physical range: above `lo`
    /// (inclusive if `lo_inclusive`, e.g. `lo = 0, lo_inclusive = false` for a mass) and
    /// at most `hi` (inclusive; `f64::INFINITY` for no upper limit, `f64::NEG_INFINITY`
    /// for `lo` for no lower limit).
    pub fn validate_range(
        &self,
        field: &str,
        lo: f64,
        hi: f64,
        lo_inclusive: bool,
    ) -> Result<(), DistError> {
        let range = describe_range(lo, hi, lo_inclusive);
        let (s_lo, s_hi) = self.support();
        let below_ok = |x: f64| if lo_inclusive { x >= lo } else { x > lo };
        let fail = |msg: String| Err(DistError::new(field, msg));
        match *self {
            Dist::Fixed(v) => {
                if !(below_ok(v) && v <= hi) {
                    return fail(format!("value {} is out of range: must be {range}", num(v)));
                }
            }
            Dist::Uniform { .. } => {
                if !(below_ok(s_lo) && s_hi <= hi) {
                    return fail(format!(
                        "{self} reaches outside the allowed range: values must be {range}"
                    ));
                }
            }
            Dist::Normal { min, max, .. } => {
                if !below_ok(s_lo) {
                    return fail(match min {
                        None => format!(
                            "{self} is unbounded below but values must be {range}; add `min = …` to truncate it"
                        ),
                        Some(m) => format!(
                            "{self} reaches min = {} but values must be {range}; raise `min`",
                            num(m)
                        ),
                    });
                }
                if s_hi > hi {
                    return fail(match max {
                        None => format!(
                            "{self} is unbounded above but values must be {range}; add `max = …` to truncate it"
                        ),
                        Some(m) => format!(
                            "{self} reaches max = {} but values must be {range}; lower `max`",
                            num(m)
                        ),
                    });
                }
            }
            Dist::LogNormal { .. } => {
                // Support (0, inf): the lower end is open.
                if s_lo < lo {
                    return fail(format!(
                        "{self} takes every value above 0 but values must be {range}; use a truncated normal or a uniform"
                    ));
                }
                if s_hi > hi {
                    return fail(format!(
                        "{self} is unbounded above but values must be {range}; use a truncated normal or a uniform"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// How far (in ulps of the product) a `pct` bound may move to the shortest decimal: the float
/// product `nominal·(1 ± p)` is within about 1.5 ulps of the exact decimal product.
pub(super) const PCT_ULPS: f64 = 2.0;

/// The shortest decimal (fewest significant digits) within `ulps` ulps of `x`; `x` itself
/// when none is (or when `x` is zero or not finite).
fn shortest_near(x: f64, ulps: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let ulp = f64::from_bits(x.abs().to_bits() + 1) - x.abs();
    for digits in 1..17 {
        let r: f64 = format!("{:.*e}", digits - 1, x).parse().unwrap_or(x);
        if (r - x).abs() <= ulps * ulp {
            return r;
        }
    }
    x
}

/// Every number read here has passed [`number`], so it is finite: plain comparisons
/// are exact (no NaN to slip through).
fn parse_table(table: &toml::Table, nominal: Option<f64>, field: &str) -> Result<Dist, DistError> {
    check_keys(table, field)?;
    let kind = table_kind(table, field)?;
    let value = &table[kind];
    let (min, max) = normal_bounds(table, kind, field)?;
    match kind {
        "fixed" => Ok(Dist::Fixed(number(value, "fixed value", field)?)),
        "uniform" => parse_uniform(value, field),
        "pct" => parse_pct(value, nominal, field),
        "normal" => parse_normal(value, min, max, field),
        "lognormal" => parse_lognormal(value, field),
        _ => unreachable!("kind is one of KINDS"),
    }
}

/// Every key of the table is a kind, `min` or `max`.
fn check_keys(table: &toml::Table, field: &str) -> Result<(), DistError> {
    for key in table.keys() {
        if !KINDS.contains(&key.as_str()) && key != "min" && key != "max" {
            return Err(DistError::new(
                field,
                format!(
                    "unknown distribution key {} (expected one of {})",
                    quote(key),
                    KINDS.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The one kind the table names.
fn table_kind(table: &toml::Table, field: &str) -> Result<&'static str, DistError> {
    let kinds: Vec<&str> = KINDS
        .iter()
        .copied()
        .filter(|k| table.contains_key(*k))
        .collect();
    let kind = match kinds.as_slice() {
        [k] => *k,
        [] => {
            return Err(DistError::new(
                field,
                format!(
                    "no distribution kind given (expected one of {})",
                    KINDS.join(", ")
                ),
            ))
        }
        several => {
            return Err(DistError::new(
                field,
                format!(
                    "several distribution kinds given ({}); give exactly one",
                    several.join(", ")
                ),
            ))
        }
    };
    Ok(kind)
}

/// `min` and `max` (only a normal may have them), each a finite number.
fn normal_bounds(
    table: &toml::Table,
    kind: &str,
    field: &str,
) -> Result<(Option<f64>, Option<f64>), DistError> {
    let (has_min, has_max) = (table.contains_key("min"), table.contains_key("max"));
    if kind != "normal" && (has_min || has_max) {
        let which = match (has_min, has_max) {
            (true, true) => "'min' and 'max' apply",
            (true, false) => "'min' applies",
            _ => "'max' applies",
        };
        return Err(DistError::new(
            field,
            format!("{which} only to normal, not to {kind}"),
        ));
    }
    let min = table
        .get("min")
        .map(|v| number(v, "normal min", field))
        .transpose()?;
    let max = table
        .get("max")
        .map(|v| number(v, "normal max", field))
        .transpose()?;
    Ok((min, max))
}

/// `uniform = [lo, hi]`, `lo < hi`.
fn parse_uniform(value: &toml::Value, field: &str) -> Result<Dist, DistError> {
    let (lo, hi) = pair(value, "uniform", ["lo", "hi"], field)?;
    if lo >= hi {
        return Err(DistError::new(
            field,
            format!("uniform needs lo < hi (got [{}, {}])", num(lo), num(hi)),
        ));
    }
    Ok(Dist::Uniform { lo, hi })
}

/// `pct = p`: ± `p` % of the nominal value, as a uniform between the shortest decimals
/// near its ends (a fixed value for `p = 0`).
fn parse_pct(value: &toml::Value, nominal: Option<f64>, field: &str) -> Result<Dist, DistError> {
    let pct = number(value, "pct", field)?;
    if !(0.0..100.0).contains(&pct) {
        return Err(DistError::new(
            field,
            format!("pct must be in [0, 100) (got {})", num(pct)),
        ));
    }
    let nom = match nominal {
        None => {
            return Err(DistError::new(
                field,
                "pct needs the parameter's nominal value, and none is known here; use { uniform = [lo, hi] }",
            ))
        }
        Some(n) if !n.is_finite() => {
            return Err(DistError::new(
                field,
                format!("pct needs a finite nominal value (nominal is {})", num(n)),
            ))
        }
        Some(n) => n,
    };
    if pct == 0.0 {
        return Ok(Dist::Fixed(nom));
    }
    let p = pct / 100.0;
    // The bounds the user means are decimals (0.8 ± 20 % is [0.64, 0.96]); the float
    // product is off by an ulp or so (0.8·0.8 = 0.6400000000000001), so each bound
    // is the shortest decimal within PCT_ULPS ulps of it.
    let (a, b) = (
        shortest_near(nom * (1.0 - p), PCT_ULPS),
        shortest_near(nom * (1.0 + p), PCT_ULPS),
    );
    let (lo, hi) = (a.min(b), a.max(b));
    if lo >= hi {
        return Err(DistError::new(
            field,
            format!(
                "pct = {} of the nominal value {} is an empty range; use {{ uniform = [lo, hi] }}",
                num(pct),
                num(nom)
            ),
        ));
    }
    Ok(Dist::Uniform { lo, hi })
}

/// `normal = [mean, sd]`, `sd > 0`, truncated to `[min, max]` where given (keeping at
/// least [`MIN_TRUNCATED_MASS`]).
fn parse_normal(
    value: &toml::Value,
    min: Option<f64>,
    max: Option<f64>,
    field: &str,
) -> Result<Dist, DistError> {
    let (mean, sd) = pair(value, "normal", ["mean", "sd"], field)?;
    if sd <= 0.0 {
        return Err(DistError::new(
            field,
            format!("normal sd must be > 0 (got {})", num(sd)),
        ));
    }
    if let (Some(a), Some(b)) = (min, max) {
        if a >= b {
            return Err(DistError::new(
                field,
                format!(
                    "normal needs min < max (got min = {}, max = {})",
                    num(a),
                    num(b)
                ),
            ));
        }
    }
    let dist = Dist::Normal { mean, sd, min, max };
    if min.is_some() || max.is_some() {
        let mass = Trunc::new(mean, sd, min, max).z;
        if mass.is_nan() || mass < MIN_TRUNCATED_MASS {
            return Err(DistError::new(
                field,
                format!(
                    "{dist} keeps only {} of the probability mass inside [min, max] (needs at least {}); move min/max towards the mean or widen sd",
                    num(mass),
                    num(MIN_TRUNCATED_MASS)
                ),
            ));
        }
    }
    Ok(dist)
}

/// `lognormal = [median, sigma]`, both > 0.
fn parse_lognormal(value: &toml::Value, field: &str) -> Result<Dist, DistError> {
    let (median, sigma) = pair(value, "lognormal", ["median", "sigma"], field)?;
    if median <= 0.0 {
        return Err(DistError::new(
            field,
            format!("lognormal median must be > 0 (got {})", num(median)),
        ));
    }
    if sigma <= 0.0 {
        return Err(DistError::new(
            field,
            format!("lognormal sigma must be > 0 (got {})", num(sigma)),
        ));
    }
    Ok(Dist::LogNormal { median, sigma })
}

/// A finite number (TOML integer or float); `what` names it in the message.
fn number(value: &toml::Value, what: &str, field: &str) -> Result<f64, DistError> {
    match value {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(x) => finite(*x, what, field),
        other => Err(DistError::new(
            field,
            format!("{what} must be a number (got {})", describe(other)),
        )),
    }
}

fn finite(x: f64, what: &str, field: &str) -> Result<f64, DistError> {
    let suffix = if what.is_empty() {
        String::new()
    } else {
        format!(" (in {what})")
    };
    if x.is_nan() {
        Err(DistError::new(field, format!("NaN is not allowed{suffix}")))
    } else if x.is_infinite() {
        Err(DistError::new(
            field,
            format!("infinite values are not allowed{suffix} (got {})", num(x)),
        ))
    } else {
        Ok(x)
    }
}

/// A two-number array `[a, b]` for `kind`, whose elements are called `names`.
fn pair(
    value: &toml::Value,
    kind: &str,
    names: [&str; 2],
    field: &str,
) -> Result<(f64, f64), DistError> {
    let expected = format!(
        "{kind} expects [{}, {}], an array of 2 numbers",
        names[0], names[1]
    );
    match value {
        toml::Value::Array(items) if items.len() == 2 => {
            let a = number(&items[0], &format!("{kind} {}", names[0]), field)?;
            let b = number(&items[1], &format!("{kind} {}", names[1]), field)?;
            Ok((a, b))
        }
        other => Err(DistError::new(
            field,
            format!("{expected} (got {})", describe(other)),
        )),
    }
}
