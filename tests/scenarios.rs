//! Scenarios: the user's own paths (point-to-point minimum-jerk moves, task- and
//! joint-space waypoint splines) and loads (bias, step load, payload pick/drop, multi-tone
//! load), each against a closed form or an independent run; the default path's results
//! against fingerprints minted before scenarios existed; and the scenario errors.

use afsmc::model::kinematics::{
    fk, ik, reference_at, Geometry, PathEval, PointToPoint, Reference, Spline, Target, Trajectory,
};
use afsmc::model::paths::min_jerk;
use afsmc::model::{Loads, PlantSpec, ToneSpec, MAX_TONES};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{step_on, Backend, Batch, Mode, State, StepConsts};
use afsmc::study::Study;
use std::sync::Arc;

const GEO: Geometry = Geometry { l1: 0.25, l2: 0.25 };

// ---------------------------------------------------------------------------------------
// Paths.

#[test]
fn min_jerk_move_matches_the_closed_form() {
    let (a, b) = ([0.30, 0.10], [0.10, 0.30]);
    let (dwell, t_move) = (0.4, 1.2);
    let p = PointToPoint {
        points: vec![a, b],
        move_time: vec![t_move],
        dwell: vec![dwell, 0.0],
    };
    // Rest at the endpoints, before and after the move.
    for t in [0.0, 0.2, dwell] {
        let (x, v, acc) = p.eval(t);
        assert_eq!((x, v, acc), (a, [0.0; 2], [0.0; 2]), "t = {t}");
    }
    for t in [dwell + t_move, 3.0] {
        let (x, v, acc) = p.eval(t);
        assert_eq!((x, v, acc), (b, [0.0; 2], [0.0; 2]), "t = {t}");
    }
    // Velocity and acceleration tend to 0 at both ends of the move (no jump).
    let eps = 1e-6;
    for t in [dwell + eps, dwell + t_move - eps] {
        let (_, v, acc) = p.eval(t);
        assert!(v[0].abs() < 1e-9 && v[1].abs() < 1e-9, "{v:?}");
        assert!(acc[0].abs() < 1e-3 && acc[1].abs() < 1e-3, "{acc:?}");
    }
    // Peak speed 1.875·D/T at mid-move, and nowhere higher.
    let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let speed = |t: f64| {
        let v = p.eval(t).1;
        (v[0] * v[0] + v[1] * v[1]).sqrt()
    };
    let peak = 1.875 * d / t_move;
    assert!((speed(dwell + 0.5 * t_move) - peak).abs() < 1e-12 * peak);
    let max = (0..=10_000)
        .map(|i| speed(dwell + t_move * i as f64 / 10_000.0))
        .fold(0.0, f64::max);
    assert!((max - peak).abs() < 1e-12 * peak, "{max} vs {peak}");
    // The profile itself: s(½) = ½, s'(½) = 15/8, s'' = 0 there and at the ends.
    assert_eq!(min_jerk(0.5), (0.5, 1.875, 0.0));
    assert_eq!(min_jerk(0.0), (0.0, 0.0, 0.0));
    assert_eq!(min_jerk(1.0), (1.0, 0.0, 0.0));
    // Position on the straight line at the quarter point: s(¼) = 0.103515625.
    let x = p.eval(dwell + 0.25 * t_move).0;
    let s = 0.103_515_625;
    assert!((x[0] - (a[0] + s * (b[0] - a[0]))).abs() < 1e-15);
    assert!((x[1] - (a[1] + s * (b[1] - a[1]))).abs() < 1e-15);
}

fn sweep() -> (Vec<f64>, Vec<[f64; 2]>) {
    (
        vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
        vec![
            [0.30, 0.00],
            [0.32, 0.08],
            [0.28, 0.18],
            [0.18, 0.26],
            [0.05, 0.30],
            [-0.08, 0.28],
        ],
    )
}

/// The joint reference of `traj` tabulated at dt = 1 ms over 0..3 s; between the first and
/// the last row (0.5..3 s): `q̈_d` continuous (neighbouring half-step samples within 2 % of
/// its range) and equal to the central difference of `q̇_d` (a jump would show as a gap of
/// the jump's size). Returns the table.
fn assert_continuous_accel(traj: &Trajectory) -> Reference {
    let dt = 1e-3;
    let full = Reference::build(&GEO, traj, dt, 3000, 0.05).unwrap();
    let inner = &full.points[1001..=5999];
    let h = 0.5 * dt;
    let (mut jump, mut fd, mut scale) = (0.0f64, 0.0f64, 0.0f64);
    for w in inner.windows(3) {
        for c in 0..2 {
            scale = scale.max(w[1].qdd[c].abs());
            jump = jump.max((w[1].qdd[c] - w[0].qdd[c]).abs());
            let d = (w[2].qd[c] - w[0].qd[c]) / (2.0 * h);
            fd = fd.max((d - w[1].qdd[c]).abs());
        }
    }
    assert!(scale > 0.1, "the path accelerates ({scale})");
    assert!(jump < 0.02 * scale, "q̈_d jumps by {jump} (scale {scale})");
    assert!(
        fd < 1e-3 * scale,
        "q̈_d vs finite difference of q̇_d: {fd} (scale {scale})"
    );
    full
}

#[test]
fn waypoint_spline_passes_through_every_point_with_continuous_acceleration() {
    let (t, y) = sweep();
    let s = Spline::new(t.clone(), y.clone());
    for (ti, yi) in t.iter().zip(&y) {
        let p = s.eval(*ti).0;
        assert!((p[0] - yi[0]).abs() < 1e-15 && (p[1] - yi[1]).abs() < 1e-15);
    }
    // Clamped: at rest at both ends.
    assert!(s.eval(0.5 + 1e-9).1.iter().all(|v| v.abs() < 1e-7));
    assert!(s.eval(3.0 - 1e-9).1.iter().all(|v| v.abs() < 1e-7));
    let dt = 1e-3;
    let full = assert_continuous_accel(&Trajectory::Waypoints(s.clone()));
    // IK/FK round trip along the path: FK(q_d(t)) is the spline's point, and J q̇_d its
    // velocity.
    for j in (0..full.points.len()).step_by(37) {
        let tt = j as f64 * 0.5 * dt;
        let (x, v, _) = s.eval(tt);
        let r = full.points[j];
        let p = fk(&GEO, r.q);
        assert!(
            (p[0] - x[0]).abs() < 1e-12 && (p[1] - x[1]).abs() < 1e-12,
            "t = {tt}"
        );
        let jac = afsmc::model::kinematics::jacobian(&GEO, r.q);
        for c in 0..2 {
            let jv = jac[c][0] * r.qd[0] + jac[c][1] * r.qd[1];
            assert!((jv - v[c]).abs() < 1e-10, "t = {tt}: {jv} vs {}", v[c]);
        }
    }
}

#[test]
fn joint_space_waypoints_round_trip() {
    // Joint waypoints made from the task-space sweep by IK: the joint reference passes
    // through them exactly, and FK/IK of it round-trips.
    let (t, y) = sweep();
    let q: Vec<[f64; 2]> = y.iter().map(|p| ik(&GEO, *p).unwrap()).collect();
    let traj = Trajectory::JointWaypoints(Spline::new(t.clone(), q.clone()));
    for (ti, qi) in t.iter().zip(&q) {
        let r = reference_at(&GEO, &traj, *ti, 0.05).unwrap();
        assert_eq!(r.q, *qi);
        let p = fk(&GEO, r.q);
        let back = ik(&GEO, p).unwrap();
        assert!((back[0] - qi[0]).abs() < 1e-12 && (back[1] - qi[1]).abs() < 1e-12);
    }
    // Between the knots the reference is the spline itself (no IK involved).
    let Target::Joint((q_mid, qd_mid, qdd_mid)) = traj.target(1.25) else {
        panic!("joint target")
    };
    let r = reference_at(&GEO, &traj, 1.25, 0.05).unwrap();
    assert_eq!((r.q, r.qd, r.qdd), (q_mid, qd_mid, qdd_mid));
    assert_continuous_accel(&traj);
}

#[test]
fn the_whole_path_is_checked_before_simulation() {
    // Both endpoints are reachable, but the straight move between them passes through the
    // base (r = 0, where l1 = l2 makes the arm fold: sin q2 → 0).
    let src = study_with(
        "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.0], [-0.3, 0.0]]\nmove_time = 1.0\ndwell = 0.5\n",
        "",
    );
    let e = Study::from_toml(&src).unwrap_err().to_string();
    assert!(
        e.starts_with("reference: reference reaches a singularity at t = "),
        "{e}"
    );
    // The first violation lies in the move, on the line y = 0, before the base.
    let t: f64 = e["reference: reference reaches a singularity at t = ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(t > 0.5 && t < 1.0, "{e}");
    assert!(e.contains("point (") && e.contains(", 0.0000) m"), "{e}");
}

// ---------------------------------------------------------------------------------------
// The default path and no loads: the same results as before scenarios.

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

fn fingerprint(src: &str, mode: Mode, p: Precision) -> u64 {
    let mut study = Study::from_toml(src).unwrap();
    study.sim.horizon = 0.5;
    study.sim.steps = (0.5 / study.sim.dt).round() as u64;
    study.sim.mode = mode;
    let reference = Arc::new(study.reference().unwrap());
    let plants = study
        .sample_matrix(9)
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let b = study.batch(&study.controllers[0], plants, reference);
    let m = CpuBackend::new(p).run(&b, &|_| {}).unwrap();
    fnv(&without_switching(&format!("{m:?}")))
}

/// The `Debug` text without the switching metrics' fields (`, switching: 0.01` of each
/// joint, `, switching: Switching { … }` of the record): the fingerprints predate them and
/// pin every other metric; `tests/switching.rs` checks the reversal counts.
fn without_switching(text: &str) -> String {
    let key = ", switching: ";
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find(key) {
        out.push_str(&rest[..i]);
        let value = &rest[i + key.len()..];
        let end = if value.starts_with("Switching {") {
            value.find('}').map(|j| j + 1)
        } else {
            value.find([',', ' ', '}'])
        };
        rest = &value[end.expect("a field value ends")..];
    }
    out.push_str(rest);
    assert!(!out.contains("switching"), "{out}");
    out
}

/// Minted at f86a973 (before scenarios) with this same function: the `Debug` text of every
/// metrics record, hashed. A change to `Metrics` itself (new fields) changes the text too:
/// re-mint then from the commit before the change, and say so. Re-minted at the merge of
/// the report, digital, shard, scenario, Sobol and subset work, where the digital implementation added the saturation metrics to `Metrics`: the bit-identity
/// of every pre-existing metric to f86a973 is then held by `tests/digital.rs`'s goldens
/// (checked against f86a973's values at that merge, with the worst-case report work's t = 0 seeding off).
/// Re-minted for the speed work (the factorized fuzzy basis rounds differently); with that basis
/// switched off (`fz_fast = 0`) the tree reproduced the previous 12 values exactly.
/// Re-minted (paper-mc, F64, both modes) by the report documentation round, where a `pct` bound became the
/// shortest decimal within 2 ulps of nominal·(1 ± p) (0.64, not 0.6400000000000001): the
/// sampled plants move by at most 2 ulps. With that rounding off (`PCT_ULPS = 0`) all twelve
/// values were checked to be the ones above it, unchanged; the f32 runs do not see it.
/// At the merge of the two, exactly the entries each re-mint predicts moved: the 10 that only
/// the fuzzy basis touches equal the speed work's values, and the two paper-mc F64 entries carry both.
/// Re-minted for the speed work's second step (fused multiply-adds, `Real::mul_add`, move all 12);
/// with `mul_add` as `a * b + c` the tree reproduced the previous 12 values exactly.
/// Re-minted again there for the law's rearranged order of operations (shorter critical path).
/// Re-minted in the speed work's fourth round (K̂ in set order, the factorized basis' `exp2`; both
/// studies run afsmc, so all 12 move; `tests/digital.rs` shows smc-fixed untouched), and
/// for the lanes' `sin_turns` disturbance (3 of the 4 f32x8 values moved, no scalar one).
/// The switching metrics' fields are left out of the hashed text (`without_switching`), so
/// the values above still pin every metric that existed before them.
#[test]
fn default_path_results_are_bit_identical_to_before_scenarios() {
    // In the minting loop's order: study × mode × precision.
    let golden: [u64; 12] = [
        0xb6d3cdf5d2c590fb,
        0xab371cac45fe28fe,
        0xd9dfc5e3a9fa696d,
        0x5e8733c1f747e40e,
        0xe37bcf7b3c6f7abc,
        0x035fd9fecca857ae,
        0xdfe068c20cb85bd0,
        0x3c019bceee384abd,
        0x87d118c2f2234fe6,
        0x9b8a3aebd70f6d4f,
        0x021fac6af6b2bc7d,
        0xb9d8cd622d39329a,
    ];
    let mut want = golden.iter();
    for (name, src) in [
        ("paper-mc", include_str!("../studies/paper-mc.toml")),
        ("friction", include_str!("../studies/friction.toml")),
    ] {
        for mode in [Mode::Continuous, Mode::Sampled { every: 10 }] {
            for p in [Precision::F64, Precision::F32, Precision::F32x8] {
                let got = fingerprint(src, mode, p);
                let want = *want.next().unwrap();
                assert_eq!(
                    got, want,
                    "{name} {mode:?} {p:?}: {got:#018x} vs {want:#018x}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Loads.

/// Step one plant in f64 from `st` over steps `k0..k1` of `batch`'s reference.
fn advance(batch: &Batch, plant: &PlantSpec, st: &mut State<f64>, k0: u64, k1: u64) {
    let c = StepConsts::<f64>::of(batch);
    let p = plant.to::<f64>();
    let g = batch.controllers[0].to::<f64>();
    let r = &batch.reference;
    for k in k0..k1 {
        step_on(&c, &p, &g, st, r, k);
    }
}

#[test]
fn payload_pick_up_switches_the_plant_not_the_controller() {
    for mode in [Mode::Continuous, Mode::Sampled { every: 5 }] {
        let batch = Batch::paper(afsmc::control::ControllerKind::Afsmc, mode, 1e-4, 0.3).unwrap();
        let k_pick = 1700u64;
        let bare = PlantSpec::paper();
        let mut picking = bare;
        picking.loads.carried = 0.4;
        picking.loads.pick_time = k_pick as f64 * batch.dt;
        picking.loads.drop_time = afsmc::model::NEVER;
        let mut loaded = bare;
        loaded.arm.payload = 0.4;
        let g = batch.controllers[0].to::<f64>();
        let st0 = State::initial(&picking.to::<f64>(), &g);
        // Before the switch: bit-identical to the run without the payload.
        let (mut a, mut b) = (st0, st0);
        advance(&batch, &picking, &mut a, 0, k_pick);
        advance(&batch, &bare, &mut b, 0, k_pick);
        assert_eq!(a, b, "{mode:?}: before the pick");
        // After it: the run that started with the payload from the same state.
        let mut c = a;
        advance(&batch, &picking, &mut a, k_pick, batch.steps);
        advance(&batch, &loaded, &mut c, k_pick, batch.steps);
        assert_eq!(a, c, "{mode:?}: after the pick");
        // And the payload does change the motion (the test can fail).
        advance(&batch, &bare, &mut b, k_pick, batch.steps);
        assert!(
            (a.y[0] - b.y[0]).abs() > 1e-9,
            "{mode:?}: payload had no effect"
        );
    }
}

#[test]
fn payload_drop_returns_to_the_bare_arm() {
    let batch = Batch::paper(
        afsmc::control::ControllerKind::Afsmc,
        Mode::Continuous,
        1e-4,
        0.3,
    )
    .unwrap();
    let k_drop = 1300u64;
    let mut carrying = PlantSpec::paper();
    carrying.loads.carried = 0.3;
    carrying.loads.pick_time = 0.0;
    // Carried by every step starting at t ≤ drop_time: steps 0..k_drop.
    carrying.loads.drop_time = (k_drop as f64 - 0.25) * batch.dt;
    let mut loaded = PlantSpec::paper();
    loaded.arm.payload = 0.3;
    let g = batch.controllers[0].to::<f64>();
    let st0 = State::initial(&carrying.to::<f64>(), &g);
    let (mut a, mut b) = (st0, st0);
    advance(&batch, &carrying, &mut a, 0, k_drop);
    advance(&batch, &loaded, &mut b, 0, k_drop);
    assert_eq!(a, b, "carrying = started with the payload");
    let mut c = a;
    advance(&batch, &carrying, &mut a, k_drop, batch.steps);
    advance(&batch, &PlantSpec::paper(), &mut c, k_drop, batch.steps);
    assert_eq!(a, c, "after the drop = the bare arm");
    advance(&batch, &loaded, &mut b, k_drop, batch.steps);
    assert!((a.y[0] - b.y[0]).abs() > 1e-9, "the drop had no effect");
}

#[test]
fn bias_and_step_load_add_to_the_disturbance() {
    let mut p = PlantSpec::paper();
    p.loads.bias = [0.3, -0.2];
    p.loads.step_load = [1.5, 0.0];
    p.loads.step_time = 0.75;
    let plant = p.to::<f64>();
    for t in [0.0, 0.5, 0.7499, 0.75, 1.3] {
        let d = plant.load(t);
        let sin = plant.disturbance(t);
        let on = if t >= 0.75 { 1.5 } else { 0.0 };
        assert_eq!(d, [sin[0] + (0.3 + on), sin[1] + -0.2], "t = {t}");
    }
    // With no loads the load is the paper's sinusoid, bit for bit.
    let bare = PlantSpec::paper().to::<f64>();
    for t in [0.0, 0.123, 1.0, 7.77] {
        assert_eq!(bare.load(t), bare.disturbance(t));
    }
}

fn multitone_plant(rms: [f64; 2], spec: ToneSpec, seed: u64, sample: usize) -> PlantSpec {
    let mut p = PlantSpec::paper();
    p.dist_amp = [0.0; 2];
    p.loads = Loads {
        tone_rms: rms,
        tones: Some(spec),
        tone_phase: std::array::from_fn(|j| {
            std::array::from_fn(|k| afsmc::study::sample::tone_phase(seed, sample, j, k))
        }),
        ..Loads::none()
    };
    p
}

#[test]
fn multitone_rms_and_line_amplitudes_follow_the_spectrum() {
    // 8 tones on 0.5..4 Hz (spacing 0.5 Hz): every tone has a whole number of cycles in 2 s,
    // so over that period the mean square is Σ a_k²/2 exactly and each line is recovered by
    // projection onto sin and cos.
    let spec = ToneSpec {
        count: 8,
        band: [0.5, 4.0],
        slope: 1.0,
    };
    let (f, a) = spec.tones();
    let power: f64 = a.iter().map(|x| 0.5 * x * x).sum();
    assert!((power - 1.0).abs() < 1e-14);
    // Pink: amplitude ∝ f^(−1/2).
    assert!((a[0] / a[7] - (f[7] / f[0]).sqrt()).abs() < 1e-12);
    assert_eq!(a[8..], [0.0; MAX_TONES - 8]);
    let rms = [0.7, 0.2];
    let p = multitone_plant(rms, spec, 42, 3).to::<f64>();
    let n = 20_000;
    let period = 2.0;
    let mut ms = [0.0; 2];
    let mut proj = vec![[[0.0; 2]; 2]; 8];
    for i in 0..n {
        let t = period * i as f64 / n as f64;
        let d = p.load(t);
        for j in 0..2 {
            ms[j] += d[j] * d[j] / n as f64;
            for (k, fk) in f.iter().take(8).enumerate() {
                let (s, c) = (std::f64::consts::TAU * fk * t).sin_cos();
                proj[k][j][0] += 2.0 * d[j] * s / n as f64;
                proj[k][j][1] += 2.0 * d[j] * c / n as f64;
            }
        }
    }
    for j in 0..2 {
        assert!(
            (ms[j].sqrt() - rms[j]).abs() < 1e-9 * rms[j],
            "joint {j}: RMS {} vs {}",
            ms[j].sqrt(),
            rms[j]
        );
        for k in 0..8 {
            let amp = (proj[k][j][0].powi(2) + proj[k][j][1].powi(2)).sqrt();
            assert!(
                (amp - rms[j] * a[k]).abs() < 1e-9,
                "joint {j} tone {k}: {amp} vs {}",
                rms[j] * a[k]
            );
            // The phase is the drawn one: d = A sin(2π(f t + φ)) → projections (cos 2πφ, sin 2πφ)·A.
            let phi = afsmc::study::sample::tone_phase(42, 3, j, k);
            let (s, c) = (std::f64::consts::TAU * phi).sin_cos();
            assert!(
                (proj[k][j][0] - amp * c).abs() < 1e-9 && (proj[k][j][1] - amp * s).abs() < 1e-9
            );
        }
    }
}

#[test]
fn multitone_phases_are_a_function_of_seed_and_sample() {
    let src = study_with(
        "",
        "tones = { count = 6, band = [1.0, 6.0] }\ntone_rms1 = { uniform = [0.1, 0.5] }\n",
    );
    let s = Study::from_toml(&src).unwrap();
    let rows = s.sample_matrix(8);
    let a: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| s.plant(i, r))
        .collect();
    let again = Study::from_toml(&src).unwrap();
    // A batch split or shard that builds sample 5 alone gets the same plant.
    assert_eq!(again.plant(5, &rows[5]), a[5]);
    assert_ne!(a[4].loads.tone_phase, a[5].loads.tone_phase);
    assert_eq!(a[5].loads.tone_phase[0][6..], [0.0; MAX_TONES - 6]);
    let other = Study::from_toml(&src.replace("seed = 11", "seed = 12")).unwrap();
    assert_ne!(
        other.plant(5, &rows[5]).loads.tone_phase,
        a[5].loads.tone_phase
    );
    // A batch split does not change a plant's result: the SIMD lanes regrouped (sample 3
    // moves from lane 3 to lane 0) give the same bits (GPU against CPU, f32 against f64 with
    // these loads: tests/parity/main.rs parity_loads and cpu_f32_vs_f64_with_loads).
    let mut b = small_batch(&s, a.clone());
    b.steps = 3000;
    let simd = CpuBackend::new(Precision::F32x8).run(&b, &|_| {}).unwrap();
    let mut b2 = b.clone();
    b2.plants = a[3..].to_vec();
    let part = CpuBackend::new(Precision::F32x8).run(&b2, &|_| {}).unwrap();
    assert_eq!(part, simd[3..].to_vec());
}

fn small_batch(s: &Study, plants: Vec<PlantSpec>) -> Batch {
    let reference = Arc::new(s.reference().unwrap());
    s.batch(&s.controllers[0], plants, reference)
}

// ---------------------------------------------------------------------------------------
// Study files.

/// A small study: `reference` replaces the default [reference], `plant` goes into [plant].
fn study_with(reference: &str, plant: &str) -> String {
    format!(
        "[sim]\nhorizon = 2.0\ndt = 1e-4\n\n{reference}\n[plant]\nm1 = {{ pct = 10 }}\n{plant}\n[controller]\nkind = \"afsmc\"\n\n[monte_carlo]\nsamples = 8\nseed = 11\n"
    )
}

#[test]
fn shipped_scenario_studies_parse_and_round_trip() {
    for name in ["pick-and-place", "waypoints"] {
        let path = std::path::PathBuf::from(format!("studies/{name}.toml"));
        let s = Study::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_ne!(s.trajectory.kind(), "cosine", "{name}");
        // The resolved echo is self-contained (waypoints inline) and parses back the same.
        let echo = s.resolved_toml();
        let back = Study::from_toml(&echo).unwrap_or_else(|e| panic!("{name} echo: {e}"));
        assert_eq!(back.resolved_toml(), echo, "{name}");
        assert_eq!(back.trajectory, s.trajectory, "{name}");
        assert_eq!(back.dists, s.dists, "{name}");
        let rows = s.sample_matrix(2);
        assert_eq!(back.plant(1, &rows[1]), s.plant(1, &rows[1]), "{name}");
    }
}

#[test]
fn pick_and_place_runs_end_to_end_on_the_cpu() {
    let mut s = Study::from_file(std::path::Path::new("studies/pick-and-place.toml")).unwrap();
    s.sim.horizon = 3.0;
    s.sim.steps = 30_000;
    let rows = s.sample_matrix(4);
    let plants: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| s.plant(i, r))
        .collect();
    assert!(plants
        .iter()
        .all(|p| p.loads.carried >= 0.2 && p.loads.tones.is_some()));
    let b = small_batch(&s, plants);
    let m = CpuBackend::new(Precision::F64).run(&b, &|_| {}).unwrap();
    for x in &m {
        assert!(!x.diverged, "{x:?}");
        let e = x.task[2].pos.max;
        assert!(e > 0.0 && e < 0.02, "task error {e}");
    }
}

#[test]
fn bad_scenarios_give_one_line_errors_naming_the_field_or_row() {
    let dir = std::env::temp_dir().join(format!("afsmc-scenarios-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = |name: &str, body: &str| {
        std::fs::write(dir.join(name), body).unwrap();
        format!("[reference]\nkind = \"waypoints\"\nfile = \"{name}\"\n")
    };
    let cases: Vec<(String, &str, &str)> = vec![
        (
            csv("unsorted.csv", "t, x, y\n0.0, 0.3, 0.0\n1.0, 0.2, 0.1\n0.5, 0.1, 0.2\n"),
            "",
            "unsorted.csv: row 4: t = 0.5 is not after the previous row's t = 1",
        ),
        (
            csv("nan.csv", "0.0, 0.3, 0.0\n1.0, NaN, 0.1\n"),
            "",
            "nan.csv: row 2: column 2 is not a finite number (got 'NaN')",
        ),
        (
            csv("one.csv", "# only one\n0.0, 0.3, 0.0\n"),
            "",
            "one.csv: needs at least two waypoint rows (got 1)",
        ),
        (
            csv("far.csv", "0.0, 0.3, 0.0\n1.0, 0.6, 0.1\n"),
            "",
            "far.csv: row 2: point (0.6, 0.1) m is outside the workspace (reach 0..0.5 m)",
        ),
        (
            csv("cols.csv", "0.0, 0.3\n"),
            "",
            "cols.csv: row 1: expected 3 columns",
        ),
        (
            "[reference]\nkind = \"waypoints\"\nfile = \"missing.csv\"\n".into(),
            "",
            "reference.file: ",
        ),
        (
            "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.1], [0.1, 0.3]]\n".into(),
            "",
            "reference.move_time: kind = \"point-to-point\" needs move_time",
        ),
        (
            "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.1], [0.9, 0.3]]\nmove_time = 1.0\n".into(),
            "",
            "reference.points[1]: point (0.9, 0.3) m is outside the workspace",
        ),
        (
            "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.1], [0.1, 0.3]]\nmove_time = [1.0, 2.0]\n".into(),
            "",
            "reference.move_time: expected 1 numbers (got 2)",
        ),
        (
            "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.1], [0.1, 0.3]]\nmove_time = 1.0\ndwell = -1.0\n".into(),
            "",
            "reference.dwell[0]: must be a finite number ≥ 0 (got -1)",
        ),
        (
            "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.1], [0.1, 0.3]]\nmove_time = 1.0\nax = 0.1\n".into(),
            "",
            "reference.ax: not used by kind = \"point-to-point\"",
        ),
        (
            "[reference]\nkind = \"spiral\"\n".into(),
            "",
            "reference.kind: unknown kind 'spiral'",
        ),
        (
            "[reference]\nkind = \"joint-waypoints\"\npoints = [[0.0, 0.1, 1.0], [0.0, 0.2, 1.1]]\n".into(),
            "",
            "reference.points: entry 2: t = 0 is not after",
        ),
        (
            String::new(),
            "tone_rms1 = 0.3\n",
            "plant.tone_rms1: needs a spectrum",
        ),
        (
            String::new(),
            "tones = { count = 40, band = [1.0, 2.0] }\n",
            "plant.tones.count: must be an integer in 1..=16 (got 40)",
        ),
        (
            String::new(),
            "tones = { count = 4, band = [2.0, 1.0] }\n",
            "plant.tones.band: must be [lo, hi] Hz with 0 < lo ≤ hi",
        ),
        (
            String::new(),
            "tones = { count = 4, band = [1.0, 2.0], colour = 1 }\n",
            "plant.tones.colour: unknown key",
        ),
        (
            String::new(),
            "payload_carried = -0.1\n",
            "plant.payload_carried: ",
        ),
        (
            String::new(),
            "pick_time = { uniform = [-1.0, 1.0] }\n",
            "plant.pick_time: ",
        ),
    ];
    for (reference, plant, want) in cases {
        let src = study_with(&reference, plant);
        let e = match Study::from_toml_in(&src, Some(&dir)) {
            Ok(_) => panic!("accepted:\n{src}"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(want), "error `{e}` lacks `{want}`");
        assert!(!e.contains('\n'), "not one line: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tune_accepts_a_waypoint_file_and_writes_a_self_contained_study() {
    let dir = std::env::temp_dir().join(format!("afsmc-tune-wp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy("studies/waypoints.csv", dir.join("sweep.csv")).unwrap();
    let src = include_str!("../studies/tune-afsmc.toml").replacen(
        "[sim]",
        "[reference]\nkind = \"waypoints\"\nfile = \"sweep.csv\"\n\n[sim]",
        1,
    );
    std::fs::write(dir.join("tune.toml"), &src).unwrap();
    let ts = afsmc::tune::TuneStudy::from_file(&dir.join("tune.toml")).unwrap();
    assert_eq!(ts.study.trajectory.kind(), "waypoints");
    let own = Study::from_file(std::path::Path::new("studies/waypoints.toml")).unwrap();
    assert_eq!(ts.study.trajectory, own.trajectory);
    // The study written from it (tuned.toml) parses anywhere: the waypoints are inline.
    let g = ts.study.controllers[0].gains;
    let text = ts.study_toml_with("tuned", &g, &[], "# tuned\n");
    let back = Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back.trajectory, own.trajectory);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn readme_scenario_examples_parse() {
    // Every [reference] example and the [plant] loads example of README.md's Scenarios
    // section, each in a small study (the waypoint file as shipped in studies/).
    let readme = include_str!("../README.md");
    let sec = &readme[readme.find("### Scenarios").expect("Scenarios section")..];
    let sec = &sec[..sec.find("\n## ").unwrap_or(sec.len())];
    let blocks: Vec<&str> = sec
        .split("```toml\n")
        .skip(1)
        .map(|b| &b[..b.find("```").unwrap()])
        .collect();
    assert_eq!(blocks.len(), 2);
    let refs: Vec<String> = blocks[0]
        .split("[reference]")
        .skip(1)
        .map(|r| format!("[reference]{r}"))
        .collect();
    assert_eq!(refs.len(), 3);
    let dir = std::path::Path::new("studies");
    let mut kinds = vec![];
    for r in &refs {
        let s = Study::from_toml_in(&study_with(r, ""), Some(dir))
            .unwrap_or_else(|e| panic!("{e}\n{r}"));
        kinds.push(s.trajectory.kind());
    }
    assert_eq!(kinds, ["point-to-point", "waypoints", "joint-waypoints"]);
    let plant = blocks[1].replacen("[plant]\n", "", 1);
    // A horizon past the example's switch times (step at 2 s, drop at 2.75 s): a switch at or
    // after the horizon is refused.
    let src = study_with("", &plant).replace("horizon = 2.0", "horizon = 3.0");
    let s = Study::from_toml(&src).unwrap_or_else(|e| panic!("{e}"));
    let p = s.plant(0, &s.sample_matrix(1)[0]);
    assert_eq!(p.loads.bias[0], 0.5);
    assert_eq!(p.loads.tones.map(|t| t.count), Some(12));
    assert_eq!(p.loads.tone_rms[1], 0.2);
}

#[test]
fn a_reference_that_needs_more_than_the_torque_limit_is_a_warning() {
    // 0.28 m in 10 ms: the minimum-jerk move peaks at 1.875·D/T = 52 m/s.
    let fast = "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.0], [0.3, 0.28]]\nmove_time = 0.01\n";
    let s = Study::from_toml(&study_with(fast, "tau_max1 = 30.0\ntau_max2 = 30.0\n")).unwrap();
    let w = s.warnings();
    assert_eq!(w.len(), 2, "{w:?}");
    for (j, w) in w.iter().enumerate() {
        let head = "the reference needs ";
        assert!(w.starts_with(head), "{w}");
        let peak: f64 = w[head.len()..].split(' ').next().unwrap().parse().unwrap();
        assert!(peak > 1000.0, "{w}");
        let t: f64 = w
            .split("at t = ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((0.0..=0.01).contains(&t), "{w}");
        let tail = format!(
            " N·m on joint {} at t = {t} s on the [model] robot, above plant.tau_max{} = 30 N·m",
            j + 1,
            j + 1
        );
        assert!(w.contains(&tail), "{w}");
    }
    // The peak is the model's inverse dynamics along the reference, at its largest |τ1|.
    let r = s.reference().unwrap();
    let d = s.model.dyn_coeffs().to::<f64>();
    let peak1 = r
        .points
        .iter()
        .map(|p| d.torque(&afsmc::model::Pose::new(p.q), p.qd, p.qd, p.qdd)[0].abs())
        .fold(0.0, f64::max);
    assert!(
        w[0].starts_with(&format!("the reference needs {peak1:.1} N·m on joint 1")),
        "{}",
        w[0]
    );
    // Only the joint whose limit is exceeded; no limit (0, the default), no warning.
    let s = Study::from_toml(&study_with(fast, &format!("tau_max1 = {}\n", peak1 + 1.0))).unwrap();
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    let s = Study::from_toml(&study_with(fast, "")).unwrap();
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    // A slow move stays far below the limit.
    let slow = "[reference]\nkind = \"point-to-point\"\npoints = [[0.3, 0.0], [0.3, 0.28]]\nmove_time = 1.0\n";
    let s = Study::from_toml(&study_with(slow, "tau_max1 = 30.0\n")).unwrap();
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
}

// The link lengths of the real robot could not be perturbed, although a calibration error
// is one of the first uncertainties of a real arm.
#[test]
fn link_lengths_of_the_real_robot_vary_and_the_task_error_is_its_true_tip() {
    let src = r#"
name = "lengths"
description = "±5 % link lengths"
[sim]
horizon = 0.5
dt = 1e-4
[plant]
l1 = { pct = 5 }
l2 = { uniform = [0.24, 0.26] }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 6
seed = 4
"#;
    let study = Study::from_toml(src).unwrap_or_else(|e| panic!("{e}"));
    let j1 = afsmc::study::PARAMS
        .iter()
        .position(|p| p.0 == "l1")
        .unwrap();
    let rows = study.sample_matrix(6);
    assert!(rows.iter().all(|r| (0.2375..=0.2625).contains(&r[j1])));
    assert!(rows.iter().any(|r| (r[j1] - 0.25).abs() > 1e-3));
    // The resolved study writes them, and reads back the same.
    let echo = study.resolved_toml();
    assert!(echo.contains("l1 = ") && echo.contains("l2 = "), "{echo}");
    assert_eq!(Study::from_toml(&echo).unwrap().dists, study.dists);
    // Not perturbed: not written (fingerprints of existing studies unchanged).
    let plain = Study::from_toml(&src.replace(
        "l1 = { pct = 5 }\nl2 = { uniform = [0.24, 0.26] }\n",
        "m1 = { pct = 5 }\n",
    ))
    .unwrap();
    assert!(!plain.resolved_toml().contains("length of the real robot"));
    assert!(echo.contains("link 1 length of the real robot"));
    // Each plant's task error is its true tip (its own lengths at q) against the reference
    // (the model's at q_d): the batch metric against a brute force over every step.
    let plants: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let reference = Arc::new(study.reference().unwrap());
    let batch = study.batch(&study.controllers[0], plants.clone(), reference);
    let be = CpuBackend::new(Precision::F64);
    let metrics = be.run(&batch, &|_| {}).unwrap();
    let model = afsmc::model::kinematics::Geometry { l1: 0.25, l2: 0.25 };
    for (i, p) in plants.iter().enumerate() {
        let real = afsmc::model::kinematics::Geometry {
            l1: p.arm.l1,
            l2: p.arm.l2,
        };
        let (m, trace) = afsmc::sim::run_single::<f64>(&batch, i, Some(1));
        let brute = trace
            .iter()
            .map(|t| {
                let a = afsmc::model::kinematics::fk(&real, t.q);
                let b = afsmc::model::kinematics::fk(&model, t.q_ref);
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .fold(0.0, f64::max);
        let got = metrics[i].get("task.pos.max").unwrap();
        assert_eq!(got, m.get("task.pos.max").unwrap());
        assert!(
            (got - brute).abs() <= 1e-12 + 1e-9 * brute,
            "plant {i}: {got} vs {brute}"
        );
        // A longer or shorter link shows in the tip error: at least the joint error's share
        // plus most of the length error (the model's IK puts the real tip off the path).
        let dl = (p.arm.l1 - 0.25).abs().max((p.arm.l2 - 0.25).abs());
        if dl > 2e-3 {
            assert!(got > 0.3 * dl, "plant {i}: δl {dl}, task.pos.max {got}");
        }
    }
}
