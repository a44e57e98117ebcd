//! Numbers and units as the reports print them: about four significant digits ([`num`]), a
//! metric in its display unit ([`mval`], [`mval_u`]), configuration values ([`plain`],
//! [`tidy_numbers`]), spec thresholds and pass conditions ([`threshold`], [`pass_when`]),
//! percentages and p-values ([`pct`], [`pval`], [`p_is`]). Shared by every report.

use crate::results::units::metric_unit;

/// A metric's name with its display unit, e.g. "task.pos.max (mm)".
pub fn with_unit(metric: &str) -> String {
    match metric_unit(metric).1 {
        "" => metric.to_string(),
        u => format!("{metric} ({u})"),
    }
}

/// About four significant digits; "n/a" when not finite.
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    format!("{x:.decimals$}")
}

/// A metric value in its display unit (number only).
pub fn mval(metric: &str, x: f64) -> String {
    num(x * metric_unit(metric).0)
}

/// A metric value with its unit (in the report's display unit: mm, mrad, N·m, …).
pub fn mval_u(metric: &str, x: f64) -> String {
    match metric_unit(metric).1 {
        "" => mval(metric, x),
        u => format!("{} {u}", mval(metric, x)),
    }
}

/// `num` without trailing zeros ("0.5000" → "0.5", "1.000e-4" → "1e-4").
pub fn trim_num(s: String) -> String {
    let (mant, exp) = match s.find('e') {
        Some(i) => (s[..i].to_string(), s[i..].to_string()),
        None => (s.clone(), String::new()),
    };
    if !mant.contains('.') {
        return s;
    }
    let m = mant.trim_end_matches('0').trim_end_matches('.');
    format!("{m}{exp}")
}

/// A configuration value (horizon, step, threshold, distribution bound): up to six
/// significant digits, no trailing zeros.
pub fn plain(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    if r != 0.0 && !(1e-4..1e9).contains(&r.abs()) {
        format!("{r:e}")
    } else {
        format!("{r}")
    }
}

/// Every number in a text (e.g. a distribution's TOML form) written with [`plain`].
pub fn tidy_numbers(s: &str) -> String {
    let mut out = String::new();
    let mut tok = String::new();
    let flush = |tok: &mut String, out: &mut String| {
        match tok.parse::<f64>() {
            Ok(v) if tok.chars().any(|c| c.is_ascii_digit()) => out.push_str(&plain(v)),
            _ => out.push_str(tok),
        }
        tok.clear();
    };
    for c in s.chars() {
        if c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-') {
            tok.push(c);
        } else {
            flush(&mut tok, &mut out);
            out.push(c);
        }
    }
    flush(&mut tok, &mut out);
    out
}

/// A spec threshold in the display unit.
pub fn threshold(metric: &str, x: f64) -> String {
    let v = plain(x * metric_unit(metric).0);
    match metric_unit(metric).1 {
        "" => v,
        u => format!("{v} {u}"),
    }
}

/// A fraction as a percentage, e.g. "14.25 %".
pub fn pct(p: f64) -> String {
    format!("{} %", trim_num(num(100.0 * p)))
}

/// A proportion and its interval as percentages: "5.2 % [3.908 %, 6.764 %]".
pub fn pct_interval(p: &crate::stats::Proportion) -> String {
    format!("{} [{}, {}]", pct(p.p_hat), pct(p.lo), pct(p.hi))
}

/// A probability for a reader: a percentage ("5.2 %") from 0.1 %, scientific below
/// ("4.247e-6"), "0" for zero.
pub fn prob(p: f64) -> String {
    if p == 0.0 {
        "0".into()
    } else if p.abs() >= 1e-3 {
        pct(p)
    } else {
        format!("{p:.3e}")
    }
}

/// A count with its thousands grouped by spaces, e.g. "12 288".
pub fn count(n: u64) -> String {
    let d = n.to_string();
    let mut out = String::new();
    for (i, c) in d.chars().enumerate() {
        if i > 0 && (d.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// "p = 0.0013" or "p < 0.0001".
pub fn p_is(p: f64) -> String {
    let v = pval(p);
    if v.starts_with('<') {
        format!("p {v}")
    } else {
        format!("p = {v}")
    }
}

/// A p-value as the reports print it: 4 decimals, `< 0.0001` below that.
pub fn pval(p: f64) -> String {
    if !p.is_finite() {
        "n/a".into()
    } else if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

/// A spec's pass condition in the report's units (`min`, `max` or both).
pub fn pass_when(metric: &str, min: Option<f64>, max: Option<f64>) -> String {
    match (min, max) {
        (Some(a), Some(b)) => format!(
            "{} ≤ `{metric}` ≤ {}",
            threshold(metric, a),
            threshold(metric, b)
        ),
        (Some(a), None) => format!("`{metric}` ≥ {}", threshold(metric, a)),
        (None, Some(b)) => format!("`{metric}` ≤ {}", threshold(metric, b)),
        (None, None) => format!("`{metric}` (no bound)"),
    }
}

/// A run's id in a table: the sample id, with its noise replicate when the study has
/// replicates (`12 · r3`).
pub fn run_id(sample: usize, replicate: usize, replicates: usize) -> String {
    if replicates > 1 {
        format!("{sample} · r{replicate}")
    } else {
        sample.to_string()
    }
}

/// The controller mode in words (no Rust Debug text): continuous, or the digital
/// controller's rate.
pub fn mode_text(study: &crate::study::Study) -> String {
    match study.sim.mode {
        crate::sim::Mode::Continuous => "continuous (the law inside every RK4 stage)".into(),
        crate::sim::Mode::Sampled { every } => format!(
            "sampled: digital controller at {} Hz (every {every} steps), torque held in between",
            plain(
                study
                    .sim
                    .control_rate
                    .unwrap_or(1.0 / (every as f64 * study.sim.dt))
            )
        ),
    }
}
