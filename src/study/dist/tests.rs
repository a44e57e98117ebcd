use super::parse::PCT_ULPS;
use super::*;
use crate::study::sample::{sample_matrix, sample_row, Method};
use proptest::prelude::*;
use std::f64::consts::PI;

fn val(src: &str) -> toml::Value {
    let table: toml::Table = format!("x = {src}").parse().expect("test TOML parses");
    table["x"].clone()
}

fn parse(src: &str, nominal: Option<f64>) -> Result<Dist, DistError> {
    Dist::from_toml(&val(src), nominal, "plant.x")
}

fn normal(mean: f64, sd: f64, min: Option<f64>, max: Option<f64>) -> Dist {
    Dist::Normal { mean, sd, min, max }
}

#[test]
fn parses_every_documented_form() {
    let cases: Vec<(&str, Dist)> = vec![
        ("0.8", Dist::Fixed(0.8)),
        ("3", Dist::Fixed(3.0)),
        ("{ fixed = 0.3 }", Dist::Fixed(0.3)),
        ("{ fixed = 2 }", Dist::Fixed(2.0)),
        (
            "{ uniform = [0.64, 0.96] }",
            Dist::Uniform { lo: 0.64, hi: 0.96 },
        ),
        ("{ uniform = [0, 1] }", Dist::Uniform { lo: 0.0, hi: 1.0 }),
        (
            "{ normal = [0.125, 0.01] }",
            normal(0.125, 0.01, None, None),
        ),
        (
            "{ normal = [0.125, 0.01], min = 0.1, max = 0.15 }",
            normal(0.125, 0.01, Some(0.1), Some(0.15)),
        ),
        (
            "{ normal = [0.125, 0.01], min = 0.1 }",
            normal(0.125, 0.01, Some(0.1), None),
        ),
        (
            "{ normal = [0.125, 0.01], max = 0.13 }",
            normal(0.125, 0.01, None, Some(0.13)),
        ),
        (
            "{ lognormal = [0.2, 0.5] }",
            Dist::LogNormal {
                median: 0.2,
                sigma: 0.5,
            },
        ),
    ];
    for (src, want) in cases {
        assert_eq!(parse(src, None).unwrap(), want, "{src}");
    }
}

#[test]
fn pct_bounds_are_the_short_decimals_of_the_exact_product() {
    // (nominal, pct, lo, hi): the exact decimal products, worked by hand.
    let cases = [
        (0.8, 20.0, "0.64", "0.96"),
        (0.5, 20.0, "0.4", "0.6"),
        (1.25, 10.0, "1.125", "1.375"),
        (0.3, 15.0, "0.255", "0.345"),
        (2.0, 12.5, "1.75", "2.25"),
        (-2.0, 10.0, "-2.2", "-1.8"),
        (0.07, 30.0, "0.049", "0.091"),
        (9.81, 5.0, "9.3195", "10.3005"),
        (0.0123, 33.0, "0.008241", "0.016359"),
        (0.1, 30.0, "0.07", "0.13"),
    ];
    let ulp = |x: f64| f64::from_bits(x.abs().to_bits() + 1) - x.abs();
    let mut fixed = 0;
    for (nom, pct, lo, hi) in cases {
        let d = parse(&format!("{{ pct = {pct} }}"), Some(nom)).unwrap();
        let Dist::Uniform { lo: a, hi: b } = d else {
            panic!("{d:?}")
        };
        assert_eq!(d.to_string(), format!("{{ uniform = [{lo}, {hi}] }}"));
        for (v, exact) in [(a, lo), (b, hi)] {
            let e: f64 = exact.parse().unwrap();
            assert!((v - e).abs() <= ulp(e), "{v} vs {exact}");
        }
        // The plain float product misses some of them (so the test can fail).
        let p = pct / 100.0;
        fixed += (format!("{}", nom * (1.0 - p)) != lo) as usize
            + (format!("{}", nom * (1.0 + p)) != hi) as usize;
    }
    assert!(fixed > 0, "no case needs the rounding");
    // A bound that is no short decimal moves by at most PCT_ULPS ulps.
    for nom in [0.123456789012345, std::f64::consts::PI, 1.0 / 3.0, 7.77e-5] {
        for pct in [1.0, 17.3, 50.0] {
            let p = pct / 100.0;
            let Dist::Uniform { lo, hi } = parse(&format!("{{ pct = {pct} }}"), Some(nom)).unwrap()
            else {
                panic!()
            };
            for (v, x) in [(lo, nom * (1.0 - p)), (hi, nom * (1.0 + p))] {
                assert!((v - x).abs() <= PCT_ULPS * ulp(x), "{v} vs {x}");
            }
        }
    }
}

#[test]
fn pct_resolves_against_the_nominal() {
    assert_eq!(
        parse("{ pct = 20 }", Some(0.5)).unwrap(),
        Dist::Uniform {
            lo: 0.5 * 0.8,
            hi: 0.5 * 1.2
        }
    );
    // A negative nominal still gives lo < hi.
    assert_eq!(
        parse("{ pct = 10.0 }", Some(-2.0)).unwrap(),
        Dist::Uniform {
            lo: -2.0 * 1.1,
            hi: -2.0 * 0.9
        }
    );
    assert_eq!(parse("{ pct = 0 }", Some(0.7)).unwrap(), Dist::Fixed(0.7));
    assert_eq!(
        parse("{ pct = 20 }", Some(0.5)).unwrap().to_string(),
        "{ uniform = [0.4, 0.6] }"
    );
}

#[test]
fn display_writes_toml_back() {
    let cases = [
        ("0.8", "0.8"),
        ("{ fixed = 2 }", "2"),
        ("{ uniform = [0.64, 0.96] }", "{ uniform = [0.64, 0.96] }"),
        (
            "{ normal = [0.125, 0.01], min = 0.1, max = 0.15 }",
            "{ normal = [0.125, 0.01], min = 0.1, max = 0.15 }",
        ),
        (
            "{ normal = [0.125, 0.01], max = 0.15 }",
            "{ normal = [0.125, 0.01], max = 0.15 }",
        ),
        ("{ lognormal = [0.2, 0.5] }", "{ lognormal = [0.2, 0.5] }"),
        ("{ uniform = [1e-7, 1e20] }", "{ uniform = [1e-7, 1e20] }"),
    ];
    for (src, want) in cases {
        let d = parse(src, None).unwrap();
        assert_eq!(d.to_string(), want);
        assert_eq!(parse(&d.to_string(), None).unwrap(), d);
    }
}

/// Every malformed input is an error whose Display is one line that starts with the
/// field name and names the problem.
#[test]
fn malformed_inputs_give_one_line_errors() {
    let nominal = Some(0.5);
    let cases: Vec<(&str, Option<f64>, &str)> = vec![
        ("nan", nominal, "NaN is not allowed"),
        ("-nan", nominal, "NaN is not allowed"),
        ("inf", nominal, "infinite values are not allowed (got inf)"),
        ("-inf", nominal, "infinite values are not allowed (got -inf)"),
        ("\"0.8\"", nominal, "got the string \"0.8\""),
        ("true", nominal, "got the boolean true"),
        ("1979-05-27", nominal, "got the datetime 1979-05-27"),
        ("[0.64, 0.96]", nominal, "got an array of 2 elements"),
        (
            "{ uniform = [0.96, 0.64] }",
            nominal,
            "uniform needs lo < hi (got [0.96, 0.64])",
        ),
        ("{ uniform = [1, 1] }", nominal, "uniform needs lo < hi (got [1, 1])"),
        (
            "{ uniform = [1] }",
            nominal,
            "uniform expects [lo, hi], an array of 2 numbers (got an array of 1 element)",
        ),
        ("{ uniform = [1, 2, 3] }", nominal, "(got an array of 3 elements)"),
        ("{ uniform = [] }", nominal, "(got an array of 0 elements)"),
        ("{ uniform = 1.5 }", nominal, "uniform expects [lo, hi]"),
        ("{ uniform = { lo = 1, hi = 2 } }", nominal, "(got a table)"),
        (
            "{ uniform = [1, \"2\"] }",
            nominal,
            "uniform hi must be a number (got the string \"2\")",
        ),
        ("{ uniform = [nan, 1] }", nominal, "NaN is not allowed (in uniform lo)"),
        ("{ uniform = [0, inf] }", nominal, "infinite values are not allowed (in uniform hi)"),
        ("{ uniform = [true, 1] }", nominal, "uniform lo must be a number"),
        (
            "{ uniform = [-1e308, 1e308] }",
            nominal,
            "uniform parameters are too large",
        ),
        (
            "{ unifrom = [0.64, 0.96] }",
            nominal,
            "unknown distribution key 'unifrom' (expected one of fixed, uniform, pct, normal, lognormal)",
        ),
        ("{ uniform = [0, 1], sd = 2 }", nominal, "unknown distribution key 'sd'"),
        ("{ \"a\\nb\" = 1 }", nominal, "unknown distribution key 'a\\nb'"),
        ("{}", nominal, "no distribution kind given (expected one of fixed"),
        ("{ min = 0.1 }", nominal, "no distribution kind given"),
        (
            "{ uniform = [0, 1], normal = [0.5, 0.1] }",
            nominal,
            "several distribution kinds given (uniform, normal); give exactly one",
        ),
        ("{ fixed = 1, pct = 2 }", nominal, "several distribution kinds given (fixed, pct)"),
        ("{ uniform = [0, 1], min = 0.1 }", nominal, "'min' applies only to normal, not to uniform"),
        ("{ lognormal = [1, 1], max = 3 }", nominal, "'max' applies only to normal"),
        ("{ pct = -1 }", nominal, "pct must be in [0, 100) (got -1)"),
        ("{ pct = 100 }", nominal, "pct must be in [0, 100) (got 100)"),
        ("{ pct = 250.5 }", nominal, "pct must be in [0, 100) (got 250.5)"),
        ("{ pct = nan }", nominal, "NaN is not allowed (in pct)"),
        ("{ pct = \"20\" }", nominal, "pct must be a number (got the string \"20\")"),
        ("{ pct = [20] }", nominal, "pct must be a number (got an array of 1 element)"),
        ("{ pct = 20 }", None, "pct needs the parameter's nominal value"),
        ("{ pct = 20 }", Some(0.0), "is an empty range"),
        ("{ pct = 20 }", Some(f64::NAN), "pct needs a finite nominal value"),
        ("{ normal = [0.125, -1] }", nominal, "normal sd must be > 0 (got -1)"),
        ("{ normal = [0.125, 0] }", nominal, "normal sd must be > 0 (got 0)"),
        ("{ normal = [0.125, -0.0] }", nominal, "normal sd must be > 0 (got -0)"),
        ("{ normal = [0.125] }", nominal, "normal expects [mean, sd], an array of 2 numbers"),
        ("{ normal = [1, 1e200] }", nominal, "normal parameters are too large"),
        (
            "{ normal = [0.125, 0.01], min = 0.2, max = 0.1 }",
            nominal,
            "normal needs min < max (got min = 0.2, max = 0.1)",
        ),
        ("{ normal = [0, 1], min = 1, max = 1 }", nominal, "normal needs min < max"),
        ("{ normal = [0, 1], min = 10 }", nominal, "of the probability mass inside [min, max]"),
        ("{ normal = [0, 1], max = -7 }", nominal, "of the probability mass"),
        ("{ normal = [0, 1], min = 6.5, max = 7 }", nominal, "(needs at least 1e-9)"),
        ("{ normal = [0, 1], min = 0, max = 1e-12 }", nominal, "of the probability mass"),
        ("{ normal = [0, 1], min = -inf }", nominal, "infinite values are not allowed (in normal min)"),
        ("{ normal = [0, 1], max = \"1\" }", nominal, "normal max must be a number"),
        ("{ lognormal = [0, 0.5] }", nominal, "lognormal median must be > 0 (got 0)"),
        ("{ lognormal = [-1, 0.5] }", nominal, "lognormal median must be > 0 (got -1)"),
        ("{ lognormal = [1, 0] }", nominal, "lognormal sigma must be > 0 (got 0)"),
        ("{ lognormal = [1, 40] }", nominal, "lognormal parameters are too large"),
        ("{ lognormal = [1e300, 3] }", nominal, "lognormal parameters are too large"),
        ("{ fixed = \"a\" }", nominal, "fixed value must be a number (got the string \"a\")"),
        ("{ fixed = nan }", nominal, "NaN is not allowed (in fixed value)"),
        ("{ fixed = [1, 2] }", nominal, "fixed value must be a number"),
    ];
    for (src, nom, want) in cases {
        let err = match Dist::from_toml(&val(src), nom, "plant.x") {
            Ok(d) => panic!("{src} was accepted as {d:?}"),
            Err(e) => e.to_string(),
        };
        assert!(err.starts_with("plant.x: "), "{src}: {err}");
        assert!(err.contains(want), "{src}: {err:?} lacks {want:?}");
        assert!(!err.contains('\n'), "{src}: {err:?} spans lines");
    }
    // The brief's exact examples.
    let e = |s: &str, f: &str| Dist::from_toml(&val(s), None, f).unwrap_err().to_string();
    assert_eq!(
        e("{ uniform = [0.96, 0.64] }", "plant.m2"),
        "plant.m2: uniform needs lo < hi (got [0.96, 0.64])"
    );
    assert_eq!(
        e("{ unifrom = 20 }", "plant.I1"),
        "plant.I1: unknown distribution key 'unifrom' (expected one of fixed, uniform, pct, normal, lognormal)"
    );
    assert_eq!(e("nan", "plant.m1"), "plant.m1: NaN is not allowed");
    assert_eq!(
        e("{ normal = [0.125, -1] }", "plant.s1"),
        "plant.s1: normal sd must be > 0 (got -1)"
    );
    // Long strings are shortened, not echoed whole.
    let long = format!("\"{}\"", "y".repeat(10_000));
    assert!(e(&long, "plant.m1").len() < 200);
}

#[test]
fn validate_range_checks_the_whole_support() {
    let pos = |s: &str| {
        parse(s, None)
            .unwrap()
            .validate_range("plant.m", 0.0, f64::INFINITY, false)
    };
    assert!(pos("0.8").is_ok());
    assert!(pos("{ uniform = [0.64, 0.96] }").is_ok());
    assert!(pos("{ normal = [0.125, 0.01], min = 0.1 }").is_ok());
    assert!(pos("{ lognormal = [0.2, 0.5] }").is_ok());

    let err = |s: &str| pos(s).unwrap_err().to_string();
    assert_eq!(
        err("{ uniform = [-0.1, 1] }"),
        "plant.m: { uniform = [-0.1, 1] } reaches outside the allowed range: values must be > 0"
    );
    assert!(err("{ uniform = [0, 1] }").contains("values must be > 0"));
    assert_eq!(
        err("{ normal = [0.8, 0.1] }"),
        "plant.m: { normal = [0.8, 0.1] } is unbounded below but values must be > 0; add `min = …` to truncate it"
    );
    assert!(err("{ normal = [0.8, 0.1], min = 0 }").contains("reaches min = 0"));
    assert!(err("{ normal = [0.8, 0.1], max = 1 }").contains("add `min = …`"));
    assert!(err("0").contains("value 0 is out of range: must be > 0"));
    assert!(err("-0.0").contains("out of range"));
    assert!(err("-3").contains("out of range"));

    // Inclusive lower bound and a finite upper bound (a phase in [0, 2π]).
    let tau = 2.0 * PI;
    let phase = |s: &str| {
        parse(s, None)
            .unwrap()
            .validate_range("dist.phase", 0.0, tau, true)
    };
    assert!(phase("{ uniform = [0, 6.2] }").is_ok());
    assert!(phase("0").is_ok());
    assert!(phase("{ normal = [3, 0.5], min = 0, max = 6 }").is_ok());
    let e = phase("{ uniform = [0, 7] }").unwrap_err().to_string();
    assert!(
        e.contains("values must be in [0, 6.283185307179586]"),
        "{e}"
    );
    let e = phase("{ normal = [3, 0.5], min = 0 }")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unbounded above") && e.contains("add `max = …`"),
        "{e}"
    );
    let e = phase("{ lognormal = [1, 0.1] }").unwrap_err().to_string();
    assert!(e.contains("unbounded above"), "{e}");
    let e = Dist::LogNormal {
        median: 1.0,
        sigma: 0.1,
    }
    .validate_range("plant.x", 0.5, f64::INFINITY, false)
    .unwrap_err()
    .to_string();
    assert!(e.contains("values must be > 0.5"), "{e}");
}

#[test]
fn truncated_normal_moments_match_known_values() {
    let tol = 1e-12;
    // Half-normal: mean sqrt(2/π), variance 1 − 2/π, on either side.
    let upper = normal(0.0, 1.0, Some(0.0), None);
    assert!((upper.mean() - (2.0 / PI).sqrt()).abs() < tol);
    assert!((upper.variance() - (1.0 - 2.0 / PI)).abs() < tol);
    let lower = normal(0.0, 1.0, None, Some(0.0));
    assert!((lower.mean() + (2.0 / PI).sqrt()).abs() < tol);
    assert!((lower.variance() - (1.0 - 2.0 / PI)).abs() < tol);
    // Scaled and shifted.
    let d = normal(2.0, 3.0, Some(2.0), None);
    assert!((d.mean() - (2.0 + 3.0 * (2.0 / PI).sqrt())).abs() < 1e-11);
    assert!((d.variance() - 9.0 * (1.0 - 2.0 / PI)).abs() < 1e-11);
    // Symmetric window: mean is the centre.
    let d = normal(0.125, 0.01, Some(0.1), Some(0.15));
    assert!((d.mean() - 0.125).abs() < 1e-15);
}

/// Moments against a fine Simpson integration of the truncated density, on both
/// the closed-form and the quadrature (narrow window) paths and near the switch.
#[test]
fn truncated_normal_moments_match_numerical_integration() {
    let windows = [
        (-1.0, 2.0),
        (0.3, 5.0),
        (-5.0, -0.2),
        (4.0, 6.0),
        (-6.0, -4.5),
        (0.1, 1.099),
        (0.1, 1.101),
        (2.0, 2.01),
        (-3.0, -2.9999),
        (-0.001, 0.0),
    ];
    for (a, b) in windows {
        let d = normal(1.0, 2.0, Some(1.0 + 2.0 * a), Some(1.0 + 2.0 * b));
        let n = 20_000;
        let h = (b - a) / n as f64;
        let (mut i0, mut i1, mut i2) = (0.0, 0.0, 0.0);
        let c = (a + b) / 2.0;
        for k in 0..=n {
            let x = a + k as f64 * h;
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let f = w * (-0.5 * (x * x - c * c)).exp();
            i0 += f;
            i1 += f * (x - c);
            i2 += f * (x - c) * (x - c);
        }
        let m = c + i1 / i0;
        let v = i2 / i0 - (i1 / i0).powi(2);
        let (dm, dv) = ((d.mean() - 1.0) / 2.0, d.variance() / 4.0);
        assert!(
            (dm - m).abs() < 1e-9 * (1.0 + m.abs()),
            "[{a}, {b}]: mean {dm} vs {m}"
        );
        assert!(
            (dv - v).abs() < 1e-7 * v,
            "[{a}, {b}]: variance {dv} vs {v}"
        );
    }
}

#[test]
fn inverse_cdf_inverts_cdf_and_stays_in_support() {
    let dists = [
        Dist::Fixed(0.3),
        Dist::Uniform { lo: 0.64, hi: 0.96 },
        normal(0.125, 0.01, None, None),
        normal(0.125, 0.01, Some(0.1), Some(0.15)),
        normal(0.125, 0.01, Some(0.13), None),
        normal(0.125, 0.01, None, Some(0.11)),
        normal(0.0, 1.0, Some(5.5), None),
        Dist::LogNormal {
            median: 0.2,
            sigma: 0.5,
        },
    ];
    for d in dists {
        let (lo, hi) = d.support();
        for u in [
            0.0,
            1e-300,
            1e-12,
            0.01,
            0.25,
            0.5,
            0.75,
            0.99,
            1.0 - 1e-12,
            1.0,
        ] {
            let x = d.inverse_cdf(u);
            assert!(x.is_finite() && lo <= x && x <= hi, "{d}: u={u} x={x}");
            if !d.is_fixed() && (1e-6..1.0 - 1e-6).contains(&u) {
                let back = d.cdf(x);
                assert!((back - u).abs() < 1e-9, "{d}: u={u} cdf(x)={back}");
            }
        }
        assert!(d.inverse_cdf(f64::NAN).is_nan());
    }
    // Standard normal quantiles.
    let n = normal(0.0, 1.0, None, None);
    assert!((n.inverse_cdf(0.975) - 1.959963984540054).abs() < 1e-12);
    let lg = Dist::LogNormal {
        median: 0.2,
        sigma: 0.5,
    };
    assert!((lg.inverse_cdf(0.5) - 0.2).abs() < 1e-15);
}

/// Empirical mean and variance of 20 000 random samples against `mean()` and
/// `variance()`. Tolerance: 5 standard errors, the SE of the mean being
/// sqrt(σ²/N) and that of the sample variance sqrt((μ₄ − s⁴)/N) with μ₄ the sample
/// fourth central moment (a fixed seed, so the test is deterministic; a correct
/// implementation fails a given 5-SE check with probability ~6e-7).
#[test]
fn random_samples_match_mean_and_variance() {
    let dists = vec![
        Dist::Uniform { lo: 0.64, hi: 0.96 },
        normal(0.125, 0.01, None, None),
        normal(0.125, 0.01, Some(0.1), Some(0.15)),
        normal(0.125, 0.01, Some(0.118), Some(0.122)),
        normal(0.125, 0.01, Some(0.13), None),
        normal(0.125, 0.01, None, Some(0.12)),
        normal(1.0, 0.5, Some(0.0), None),
        Dist::LogNormal {
            median: 0.2,
            sigma: 0.5,
        },
        Dist::Fixed(0.3),
    ];
    let n = 20_000;
    for method in [Method::Random, Method::LatinHypercube, Method::Sobol] {
        let m = sample_matrix(&dists, n, 2024, method);
        assert_eq!(m.len(), n);
        for (j, d) in dists.iter().enumerate() {
            let xs: Vec<f64> = m.iter().map(|row| row[j]).collect();
            let (lo, hi) = d.support();
            assert!(
                xs.iter().all(|&x| x.is_finite() && lo <= x && x <= hi),
                "{d}"
            );
            let nf = n as f64;
            let mean = xs.iter().sum::<f64>() / nf;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (nf - 1.0);
            let m4 = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / nf;
            let se_mean = (d.variance() / nf).sqrt();
            let se_var = ((m4 - var * var).max(0.0) / nf).sqrt();
            if d.is_fixed() {
                assert!(xs.iter().all(|&x| x == 0.3));
                continue;
            }
            assert!(
                (mean - d.mean()).abs() <= 5.0 * se_mean,
                "{method:?} {d}: mean {mean} vs {} (se {se_mean})",
                d.mean()
            );
            assert!(
                (var - d.variance()).abs() <= 5.0 * se_var,
                "{method:?} {d}: variance {var} vs {} (se {se_var})",
                d.variance()
            );
        }
    }
}

// ------------------------------------------------------------------------------
// Property test: arbitrary TOML values never panic the parser, and whatever is
// accepted is a well-formed distribution.

fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e308),
        Just(-1e308),
        Just(f64::MAX),
        Just(-0.0),
        Just(0.0),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        -10.0..10.0f64,
        0.0..2.0f64,
    ]
}

fn number_value() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        3 => float().prop_map(toml::Value::Float),
        1 => any::<i64>().prop_map(toml::Value::Integer),
        1 => (-200i64..200).prop_map(toml::Value::Integer),
    ]
}

fn leaf() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        4 => number_value(),
        1 => ".{0,12}".prop_map(toml::Value::String),
        1 => any::<bool>().prop_map(toml::Value::Boolean),
        1 => Just(val("1979-05-27T07:32:00Z")),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(vec![
            "fixed", "uniform", "pct", "normal", "lognormal", "min", "max"
        ])
        .prop_map(String::from),
        1 => ".{0,8}",
    ]
}

fn any_value() -> impl Strategy<Value = toml::Value> {
    leaf().prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..6).prop_map(toml::Value::Array),
            proptest::collection::vec((key(), inner), 0..5)
                .prop_map(|kv| toml::Value::Table(kv.into_iter().collect())),
        ]
    })
}

/// Mostly sane magnitudes, sometimes anything.
fn sane_number() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        4 => (-3.0..3.0f64).prop_map(toml::Value::Float),
        2 => (0.0..1.0f64).prop_map(toml::Value::Float),
        1 => (-5i64..120).prop_map(toml::Value::Integer),
        1 => number_value(),
    ]
}

/// Tables that look like real entries, so that the accepting paths are exercised.
fn plausible_value() -> impl Strategy<Value = toml::Value> {
    let kind = proptest::sample::select(vec!["fixed", "uniform", "pct", "normal", "lognormal"]);
    let arg = prop_oneof![
        6 => (sane_number(), sane_number())
            .prop_map(|(a, b)| toml::Value::Array(vec![a, b])),
        4 => sane_number(),
        1 => proptest::collection::vec(number_value(), 0..4).prop_map(toml::Value::Array),
        1 => proptest::collection::vec(number_value(), 0..3000).prop_map(toml::Value::Array),
    ];
    (
        kind,
        arg,
        proptest::option::weighted(0.25, sane_number()),
        proptest::option::weighted(0.25, sane_number()),
    )
        .prop_map(|(kind, arg, min, max)| {
            let mut t = toml::Table::new();
            t.insert(kind.to_string(), arg);
            // Bounds mostly where they belong.
            let bounds = kind == "normal" || (min.is_some() as u8 + max.is_some() as u8) == 2;
            if let (Some(m), true) = (min, bounds) {
                t.insert("min".into(), m);
            }
            if let (Some(m), true) = (max, bounds) {
                t.insert("max".into(), m);
            }
            toml::Value::Table(t)
        })
}

fn all_params_finite(d: &Dist) -> bool {
    match *d {
        Dist::Fixed(v) => v.is_finite(),
        Dist::Uniform { lo, hi } => lo.is_finite() && hi.is_finite(),
        Dist::Normal { mean, sd, min, max } => {
            mean.is_finite()
                && sd.is_finite()
                && min.is_none_or(f64::is_finite)
                && max.is_none_or(f64::is_finite)
        }
        Dist::LogNormal { median, sigma } => median.is_finite() && sigma.is_finite(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn from_toml_never_panics_and_accepts_only_sound_dists(
        value in prop_oneof![1 => any_value(), 3 => plausible_value()],
        nominal in proptest::option::weighted(0.8, prop_oneof![3 => -3.0..3.0f64, 1 => float()]),
    ) {
        match Dist::from_toml(&value, nominal, "plant.p") {
            Err(e) => {
                let s = e.to_string();
                prop_assert!(s.starts_with("plant.p: "), "{}", s);
                prop_assert!(!s.contains('\n'), "{}", s);
                prop_assert!(s.len() < 400, "{}", s);
            }
            Ok(d) => {
                prop_assert!(all_params_finite(&d), "{:?}", d);
                let (lo, hi) = d.support();
                prop_assert!(lo <= hi, "{:?}", d);
                prop_assert!(lo < hi || d.is_fixed(), "{:?}", d);
                let (mean, var) = (d.mean(), d.variance());
                prop_assert!(mean.is_finite() && lo <= mean && mean <= hi, "{:?} mean {}", d, mean);
                prop_assert!(var.is_finite() && var >= 0.0, "{:?} var {}", d, var);
                for u in [0.0, 1e-300, 1e-9, 0.3, 0.5, 0.9, 1.0 - 1e-16, 1.0] {
                    let x = d.inverse_cdf(u);
                    prop_assert!(x.is_finite() && lo <= x && x <= hi, "{:?} u {} x {}", d, u, x);
                    if matches!(d, Dist::LogNormal { .. }) {
                        prop_assert!(x > 0.0);
                    }
                }
                for i in 0..4 {
                    let x = sample_row(&[d], i, 7)[0];
                    prop_assert!(x.is_finite() && lo <= x && x <= hi, "{:?} sample {}", d, x);
                }
                // A strictly positive quantity: accepted iff the support stays above 0.
                let positive = d.validate_range("plant.p", 0.0, f64::INFINITY, false);
                let reaches_zero = lo <= 0.0 && !matches!(d, Dist::LogNormal { .. });
                prop_assert_eq!(positive.is_err(), reaches_zero, "{:?}", d);
                // The TOML echo reads back as the same distribution.
                let back = Dist::from_toml(&val(&d.to_string()), None, "plant.p");
                prop_assert_eq!(back, Ok(d));
            }
        }
    }
}
