//! Closed-loop contract on the paper's nominal case (section 4): tracking accuracy and its
//! response to the disturbance and an unknown payload, f32 against f64, convergence in dt,
//! the sampled (digital) controller against the continuous one and the rate at which it goes
//! unstable, and the step-size check against what a run at the refused step does.
//!
//! Every run here is one plant for 10 s (10⁵ RK4 steps at dt = 1e-4, ~0.05 s each in the
//! optimized test profile).

use afsmc::control::{ControllerKind, GainSpec};
use afsmc::model::ArmParams;
use afsmc::sim::metrics::METRIC_NAMES;
use afsmc::sim::stability::{check_step, fast_mode, StepCheck};
use afsmc::sim::{run_single, Batch, Metrics, Mode};

const HORIZON: f64 = 10.0;
/// The headline metrics a study reports (README.md, Model: the step-size self-check's list).
const HEADLINE: &[&str] = &[
    "task.pos.max",
    "task.pos.mean",
    "task.pos.rms",
    "task.vel.rms",
    "joint1.pos.max",
    "joint2.pos.max",
    "tau.rms",
    "tv",
];

fn batch(kind: ControllerKind, mode: Mode, dt: f64) -> Batch {
    Batch::paper(kind, mode, dt, HORIZON).expect("the paper path has a reference")
}

fn run(b: &Batch) -> Metrics {
    run_single::<f64>(b, 0, None).0
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs().max(a.abs())
    }
}

/// The largest relative difference over `names`, and which metric it is.
fn worst(a: &Metrics, b: &Metrics, names: &[&'static str]) -> (f64, &'static str) {
    names
        .iter()
        .map(|n| (rel(a.get(n).unwrap(), b.get(n).unwrap()), *n))
        .fold((0.0, ""), |w, x| if x.0 > w.0 { x } else { w })
}

fn assert_alive(m: &Metrics, what: &str) {
    assert!(!m.diverged, "{what} diverged at {:?}", m.diverged_at);
    for (n, v) in m.all() {
        assert!(v.is_finite(), "{what}: {n} = {v}");
    }
}

#[test]
fn nominal_tracking_is_sub_millimetre_and_responds_to_disturbance_and_payload() {
    let b = batch(ControllerKind::Afsmc, Mode::Continuous, 1e-4);
    let nominal = run(&b);
    assert_alive(&nominal, "nominal");
    assert_eq!(nominal.steps, b.steps);

    let mut quiet = b.clone();
    quiet.plants[0].dist_amp = [0.0; 2];
    let quiet = run(&quiet);
    assert_alive(&quiet, "no disturbance");

    let mut heavy = b.clone();
    heavy.plants[0].arm.payload = 0.5;
    let heavy = run(&heavy);
    assert_alive(&heavy, "0.5 kg payload");

    let p = |m: &Metrics| m.get("task.pos.max").unwrap();
    println!(
        "task.pos.max: nominal {:.3e} m, no disturbance {:.3e} m, unknown 0.5 kg payload {:.3e} m",
        p(&nominal),
        p(&quiet),
        p(&heavy)
    );
    // Measured 2.4e-4 m: the 1 mm spec holds with a 4× margin.
    assert!(p(&nominal) < 1e-3);
    // Without d the controller knows the plant exactly and starts on the reference: the
    // error stays at rounding level (measured 3e-20 m), far below the disturbed run.
    assert!(p(&quiet) < 1e-3 * p(&nominal));
    // An unknown payload is an unmodelled load: the error grows (measured 5.5e-4 m, 2.3×)
    // but the robust loop keeps it bounded.
    assert!(p(&heavy) > 1.5 * p(&nominal));
    for n in ["task.pos.rms", "task.vel.rms", "joint1.pos.max"] {
        assert!(heavy.get(n).unwrap() > nominal.get(n).unwrap(), "{n}");
    }
}

#[test]
fn f32_and_f64_agree_on_every_metric() {
    for kind in [ControllerKind::Afsmc, ControllerKind::SmcFuzzy] {
        let b = batch(kind, Mode::Continuous, 1e-4);
        let (m32, _) = run_single::<f32>(&b, 0, None);
        let (m64, _) = run_single::<f64>(&b, 0, None);
        assert_alive(&m32, "f32");
        let (w, name) = worst(&m32, &m64, METRIC_NAMES);
        println!("{kind}: worst f32/f64 relative difference {w:.2e} ({name})");
        // The integrated state is the deviation from the reference and the adaptive states
        // are deviations from their initial values, so f32 keeps ~6 digits of each error:
        // measured 8e-7 (afsmc) and 7e-7 (smc-fuzzy); 1e-4 leaves two orders of margin and
        // still fails the absolute-q storage (0.2–16 %, README.md, Model).
        assert!(w <= 1e-4, "{kind}: {name} differs by {w:e}");
    }
    // smc-fixed: `sgn(s)` flips on rounding-level differences of s, so f32 and f64 take
    // different switching sequences. Measured: position-error metrics agree to ≤ 1.6e-2,
    // velocity-error metrics to ≤ 5.8e-2 (task.vel.max), torque RMS to 4e-3, while the
    // chattering index differs by 22 % (joint2.tv; 28 % relative to f64).
    let b = batch(ControllerKind::SmcFixed, Mode::Continuous, 1e-4);
    let (m32, _) = run_single::<f32>(&b, 0, None);
    let (m64, _) = run_single::<f64>(&b, 0, None);
    assert_alive(&m32, "smc-fixed f32");
    let errs: Vec<&'static str> = METRIC_NAMES
        .iter()
        .copied()
        .filter(|n| n.contains(".pos.") || n.contains(".vel."))
        .collect();
    let (we, ne) = worst(&m32, &m64, &errs);
    let (wa, na) = worst(&m32, &m64, METRIC_NAMES);
    println!("smc-fixed: worst f32/f64 difference: errors {we:.2e} ({ne}), all {wa:.2e} ({na})");
    assert!(we <= SMC_FIXED_ERR_TOL, "smc-fixed {ne}: {we:e}");
    assert!(wa <= SMC_FIXED_ALL_TOL, "smc-fixed {na}: {wa:e}");
}

/// Bounds for smc-fixed: the measured 5.8e-2 (tracking errors) and 0.22 (every metric, the
/// total variation) with ~2× margin; the sign flips make them seed-of-rounding dependent.
const SMC_FIXED_ERR_TOL: f64 = 0.1;
const SMC_FIXED_ALL_TOL: f64 = 0.5;

#[test]
fn halving_dt_changes_no_headline_metric() {
    let coarse = run(&batch(ControllerKind::Afsmc, Mode::Continuous, 1e-4));
    let fine = run(&batch(ControllerKind::Afsmc, Mode::Continuous, 5e-5));
    assert_alive(&coarse, "dt 1e-4");
    assert_alive(&fine, "dt 5e-5");
    let (wh, nh) = worst(&coarse, &fine, HEADLINE);
    // The switching metrics are per tick, and in continuous mode a tick is a plant step:
    // halving dt halves them at the same reversals (checked here instead).
    let continuum: Vec<&'static str> = METRIC_NAMES
        .iter()
        .copied()
        .filter(|n| !n.ends_with("switching"))
        .collect();
    let (wa, na) = worst(&coarse, &fine, &continuum);
    assert_eq!(coarse.switching.flips, fine.switching.flips);
    assert_eq!(2 * coarse.switching.ticks, fine.switching.ticks);
    println!("afsmc dt 1e-4 vs 5e-5: headline {wh:.2e} ({nh}), every metric {wa:.2e} ({na})");
    // The contract of the step-size self-check: 1e-3 on the headline metrics. Measured
    // 3.5e-6 (task.vel.rms; dt·λ_fast = 0.92 at 1e-4, and the fast mode is barely excited
    // by the tracking error); every metric within 1e-4 (measured 4.6e-6, task.vel.mean).
    assert!(wh <= 1e-3, "{nh} changes by {wh:e}");
    assert!(wa <= 1e-4, "{na} changes by {wa:e}");
}

#[test]
fn a_fast_digital_controller_approaches_the_continuous_loop() {
    let dt = 5e-5;
    let cont = run(&batch(ControllerKind::Afsmc, Mode::Continuous, dt));
    let mut diffs = Vec::new();
    for every in [1u32, 2, 4] {
        let m = run(&batch(ControllerKind::Afsmc, Mode::Sampled { every }, dt));
        assert_alive(&m, "sampled");
        let (wh, nh) = worst(&m, &cont, HEADLINE);
        let (wa, na) = worst(&m, &cont, METRIC_NAMES);
        let rate = 1.0 / (dt * every as f64);
        println!(
            "sampled at {rate:.0} Hz vs continuous: headline {wh:.2e} ({nh}), all {wa:.2e} ({na})"
        );
        diffs.push((wh, wa));
    }
    // 20 kHz: the zero-order hold delays the torque by T_c/2 = 25 µs; the headline metrics
    // are within 1e-3 of the continuous loop (measured 3.4e-4, joint1.pos.max) and every
    // metric within 1e-2 (measured 3.1e-3, task.y.vel.max).
    assert!(
        diffs[0].0 <= 1e-3 && diffs[0].1 <= 1e-2,
        "20 kHz: {:?}",
        diffs[0]
    );
    // The difference is about first order in T_c: 3.4e-4, 6.0e-4, 1.0e-3 at 20, 10, 5 kHz
    // (×1.75 per halving of the rate); [1.3, 3] per halving.
    assert!(
        diffs[1].0 > 1.3 * diffs[0].0 && diffs[2].0 > 1.3 * diffs[1].0,
        "{diffs:?}"
    );
    assert!(
        diffs[1].0 < 3.0 * diffs[0].0 && diffs[2].0 < 3.0 * diffs[1].0,
        "{diffs:?}"
    );
}

#[test]
fn a_slow_digital_controller_diverges_and_says_when() {
    let dt = 1e-4;
    let fm = fast_mode(
        ControllerKind::Afsmc,
        &GainSpec::paper_defaults(),
        &ArmParams::paper(),
    );
    let sampled = |every: u32| {
        let b = batch(ControllerKind::Afsmc, Mode::Sampled { every }, dt);
        let m = run(&b);
        let check = check_step(&fm, dt, Some(every as f64 * dt), "control_period");
        (m, check, b.steps)
    };
    // 5 kHz and 3.3 kHz hold (the lowest rate found stable at dt = 1e-4: every = 3; measured
    // task.pos.max 2.7e-4 m at 3.3 kHz); every = 4 (2.5 kHz) is the first that diverges.
    for every in [2u32, 3] {
        let (m, _, _) = sampled(every);
        assert_alive(&m, "sampled");
        assert!(m.get("task.pos.max").unwrap() < 1e-3);
    }
    // 2.5 kHz (T_c·λ_fast = 3.7) and 50 Hz (185) go unstable: the run reports the time at
    // which the error left its bounds and stops accumulating there.
    for (every, latest) in [(4u32, 5.0), (200, 0.1)] {
        let (m, check, steps) = sampled(every);
        let rate = 1.0 / (every as f64 * dt);
        println!(
            "sampled at {rate:.0} Hz: diverged {} at {:?} s; check: {check:?}",
            m.diverged, m.diverged_at
        );
        assert!(m.diverged, "{rate} Hz did not diverge");
        let t = m.diverged_at.expect("a divergence time");
        assert!(t > 0.0 && t < latest, "{rate} Hz diverged at {t}");
        assert!(m.steps < steps && m.steps as f64 <= t / dt);
        for (n, v) in m.all() {
            assert!(v.is_finite(), "{n} = {v} after divergence");
        }
        assert!(matches!(check, StepCheck::Warn(_)), "{check:?}");
    }
    // The digital-loop check passes at 5 kHz (T_c·λ_fast = 1.85).
    assert_eq!(
        check_step(&fm, dt, Some(2.0 * dt), "control_period"),
        StepCheck::Ok
    );
}

#[test]
fn the_step_check_bound_means_something() {
    let fm = fast_mode(
        ControllerKind::Afsmc,
        &GainSpec::paper_defaults(),
        &ArmParams::paper(),
    );
    println!("afsmc fast mode: {fm:?}");
    // λ_fast = (A + fuzzy slope + robust slope) / λ_min(M) ≈ (150 + 50 + 25) / 0.0243.
    assert!((9000.0..9500.0).contains(&fm.rate), "{}", fm.rate);
    let check = |dt: f64| check_step(&fm, dt, None, "dt");
    // The paper's dt (dt·λ = 0.92) passes, 2e-4 (1.85) warns, 5e-4 (4.6) is refused.
    assert_eq!(check(1e-4), StepCheck::Ok);
    assert!(
        matches!(check(2e-4), StepCheck::Warn(_)),
        "{:?}",
        check(2e-4)
    );
    let refused = 5e-4;
    match check(refused) {
        StepCheck::Error(msg) => assert!(msg.starts_with("dt:"), "{msg}"),
        c => panic!("dt = {refused} not refused: {c:?}"),
    }
    // And a run at the refused step does go wrong: it diverges (measured at t ≈ 2 s) where
    // the same run at dt/4 tracks to 2.4e-4 m.
    let bad = run(&batch(ControllerKind::Afsmc, Mode::Continuous, refused));
    let good = run(&batch(
        ControllerKind::Afsmc,
        Mode::Continuous,
        refused / 4.0,
    ));
    assert_alive(&good, "dt/4");
    let (w, n) = worst(&bad, &good, HEADLINE);
    println!(
        "dt {refused}: diverged {} at {:?}; worst headline change vs dt/4: {w:.2e} ({n})",
        bad.diverged, bad.diverged_at
    );
    assert!(bad.diverged || w > 0.1, "refused dt ran fine: {w:e} ({n})");
    // The bound is conservative by about 1.5×: 3e-4 (dt·λ = 2.77, refused) still matches
    // dt/4 to 1.4e-5 on every metric (measured); the loop breaks between 3e-4 and 4e-4.
    // Just past the refusal line the damage is already there without a blow-up: at 4e-4
    // (dt·λ = 3.7) the velocity error is off by more than 10 % against dt/4.
    let edge = run(&batch(ControllerKind::Afsmc, Mode::Continuous, 4e-4));
    let edge4 = run(&batch(ControllerKind::Afsmc, Mode::Continuous, 1e-4));
    assert!(matches!(check(4e-4), StepCheck::Error(_)));
    let (we, ne) = worst(&edge, &edge4, HEADLINE);
    println!(
        "dt 4e-4: diverged {}; worst headline change vs 1e-4: {we:.2e} ({ne})",
        edge.diverged
    );
    assert!(edge.diverged || we > 0.1, "{we:e} ({ne})");
}
