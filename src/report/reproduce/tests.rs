use super::figures::path_period;
use super::*;

const NOMINAL: &str = include_str!("../../../studies/paper-nominal.toml");

fn short_study() -> Study {
    let src = NOMINAL.replace("horizon = 10.0", "horizon = 1.0");
    assert_ne!(src, NOMINAL, "horizon line not found in paper-nominal.toml");
    Study::from_toml(&src).expect("short study parses")
}

#[test]
fn sig_formats() {
    assert_eq!(sig(0.0889, 3), "0.0889");
    assert_eq!(sig(1.23456, 3), "1.23");
    assert_eq!(sig(123.456, 3), "123");
    assert_eq!(sig(1.5e-5, 2), "1.5e-5");
    assert_eq!(sig(0.0, 3), "0");
    assert_eq!(sig(f64::INFINITY, 3), "∞");
}

#[test]
fn path_period_of_the_paper_is_four_seconds() {
    let study = short_study();
    assert!((path_period(&study, 10.0) - 4.0).abs() < 1e-9);
    assert!((path_period(&study, 1.0) - 1.0).abs() < 1e-12);
}
