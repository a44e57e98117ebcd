//! The digital implementation: torque saturation and rate limit, encoder
//! quantization, measurement noise, velocity estimate and computation delay, each off by
//! default and then bit-identical to the runs before the stage existed. CPU only; the
//! GPU twin is checked in `tests/parity/digital.rs`.

use afsmc::control::ControllerKind;
use afsmc::model::digital::{DigitalSpec, VelocityEstimate};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{run_single, Backend, Batch, Metrics, Mode};
use afsmc::study::spec::Study;

const DT: f64 = 1e-4;

/// Five plants of the paper's case that differ in e0, disturbance phase and friction.
fn batch(kind: ControllerKind, mode: Mode, horizon: f64) -> Batch {
    let mut b = Batch::paper(kind, mode, DT, horizon).unwrap();
    let p0 = b.plants[0];
    b.plants = (0..5)
        .map(|i| {
            let mut p = p0;
            p.e0 = [0.01 * i as f64, -0.005 * i as f64];
            p.dist_phase = [0.1 * i as f64, 0.3];
            p.viscous = [0.02 * i as f64, 0.01];
            p
        })
        .collect();
    b
}

/// A sampled batch whose loop is stable at `every` (the paper's gains softened as in
/// `tests/parity/main.rs::parity_sampled`: fast mode ≈ 1200/s).
fn soft(every: u32, horizon: f64) -> Batch {
    let mut b = batch(ControllerKind::Afsmc, Mode::Sampled { every }, horizon);
    let g = &mut b.controllers[0].gains;
    g.a = [20.0, 20.0];
    g.theta0 = g.theta0.map(|r| r.map(|x| 0.1 * x));
    g.mu0 = 0.2;
    b
}

fn with(mut b: Batch, f: impl Fn(usize, &mut DigitalSpec)) -> Batch {
    for (i, p) in b.plants.iter_mut().enumerate() {
        f(i, &mut p.digital);
    }
    b
}

fn run(b: &Batch, p: Precision) -> Vec<Metrics> {
    CpuBackend::new(p).run(b, &|_| {}).expect("CPU run")
}

/// FNV-1a over the bits of the metrics that existed before the digital implementation (the first 36 names),
/// θ, diverged and steps.
fn fingerprint(m: &[Metrics]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for r in m {
        let mut xs: Vec<f64> = r.all().into_iter().take(36).map(|x| x.1).collect();
        xs.extend(r.theta.iter().flatten());
        xs.push(r.diverged as u8 as f64);
        xs.push(r.steps as f64);
        for x in xs {
            h = (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

fn assert_identical(label: &str, a: &[Metrics], b: &[Metrics]) {
    assert_eq!(
        fingerprint(a),
        fingerprint(b),
        "{label}: not bitwise identical"
    );
    for (x, y) in a.iter().zip(b) {
        for ((n, p), (_, q)) in x.all().iter().zip(y.all()) {
            assert_eq!(p.to_bits(), q.to_bits(), "{label}: {n}: {p:e} vs {q:e}");
        }
    }
}

#[test]
fn every_effect_off_is_bit_identical_to_the_runs_before_the_stage() {
    // Fingerprints of the same batches and hash: every bit of every pre-existing metric, θ
    // and the step counts, on f64, f32 and SIMD lanes, continuous and sampled, for the three
    // laws. First minted on the commit before the digital implementation (f86a973, `examples/golden11.rs` on
    // an unmodified copy). Re-minted at the merge of the report, digital, shard, scenario, Sobol and subset work: the worst-case report work starts the error
    // maxima at t = 0 (these plants have initial offsets, so their maxima changed on
    // purpose); with that seeding switched off the merged tree reproduced the f86a973
    // values exactly, i.e. the digital stage and the scenario loads changed no bit.
    // Re-minted for the speed work: the factorized fuzzy basis of equally spaced sets rounds
    // differently (the 12 afsmc and smc-fuzzy values; smc-fixed's 6 unchanged); with that
    // basis switched off (`fz_fast = 0`) the tree reproduced the previous 18 values exactly.
    // Re-minted for the speed work's second step: the step's multiply-adds became fused
    // (`Real::mul_add`), which moves every value; with `mul_add` as `a * b + c` the tree
    // reproduced the previous 18 values exactly (the rewrite changed nothing but the fusion).
    // Re-minted again in that step: the law's order of operations was rearranged for a
    // shorter critical path (the fuzzy gain as `(Σ w θ)/Σw`, the switching term and the
    // torque added last, the mass inverse's entries before `b`): all 18 move.
    // Re-minted in the speed work's fourth round: K̂ summed with the weights in set order, and the
    // factorized basis' exponential taken as `exp2` (the rate in log₂ units): exactly the 12
    // afsmc and smc-fuzzy values moved, smc-fixed's 6 (no fuzzy term) are unchanged. Then the
    // SIMD lanes' disturbance became `sin_turns` (the phase reduced in turns): of smc-fixed's
    // values exactly the two f32x8 ones moved; the scalar paths compute `sin(2π u)` as before.
    let golden = GOLDEN;
    let mut i = 0;
    for kind in [
        ControllerKind::Afsmc,
        ControllerKind::SmcFuzzy,
        ControllerKind::SmcFixed,
    ] {
        for mode in [Mode::Continuous, Mode::Sampled { every: 5 }] {
            for prec in [Precision::F64, Precision::F32, Precision::F32x8] {
                let b = batch(kind, mode, 0.2);
                let h = fingerprint(&run(&b, prec));
                assert_eq!(
                    h, golden[i],
                    "{kind} {mode:?} {prec}: results changed with every effect off"
                );
                i += 1;
            }
        }
    }
}

const GOLDEN: [u64; 18] = [
    0x6e6faf0a59bfe1e6,
    0x90d4d7636c730a50,
    0x01cbc5336c3a09ff,
    0x4d94530b73b7bc3d,
    0xc9b6267e37a36bb0,
    0x41d183e6e074e587,
    0x90a2965841a424ce,
    0x4f8e8c91a540267d,
    0x49625b847721c232,
    0x4d4a8168368afdf5,
    0xd1bbdb961ef47539,
    0xc1bb2b55a81e3152,
    0xcfd1625c8e131ca8,
    0x7736678a47eabedf,
    0xd55fbab27469eb05,
    0x2a1a891f771bc635,
    0xb6e336d90b151573,
    0x236152d4a1d41425,
];

#[test]
fn non_binding_limits_and_zero_noise_are_bit_identical() {
    for mode in [Mode::Continuous, Mode::Sampled { every: 5 }] {
        let b = batch(ControllerKind::Afsmc, mode, 0.2);
        let base = run(&b, Precision::F32);
        let peak = base
            .iter()
            .map(|m| m.joint[0].tau.max.max(m.joint[1].tau.max))
            .fold(0.0, f64::max);
        // A limit above the unsaturated peak never binds.
        let lim = with(b.clone(), |_, d| d.tau_max = [2.0 * peak, 2.0 * peak]);
        let m = run(&lim, Precision::F32);
        assert_identical(&format!("{mode:?}: τ_max above the peak"), &m, &base);
        assert!(m
            .iter()
            .all(|r| r.joint[0].sat == 0.0 && r.joint[1].sat == 0.0));
        if mode != Mode::Continuous {
            // Zero σ with a key, delay 0, exact velocity: identical too.
            let z = with(b.clone(), |i, d| {
                d.noise_key = afsmc::sim::noise::key(9, i as u64);
                d.delay = 0;
            });
            assert_identical("zero σ, delay 0", &run(&z, Precision::F32), &base);
        }
    }
}

#[test]
fn saturation_bounds_the_torque_and_its_time_fraction_is_measured() {
    for mode in [Mode::Continuous, Mode::Sampled { every: 5 }] {
        let b = batch(ControllerKind::Afsmc, mode, 0.2);
        let base = run(&b, Precision::F64);
        let peak = base[0].joint[0].tau.max;
        let lim = 0.5 * (peak + base[0].joint[0].tau.rms);
        let m = run(
            &with(b.clone(), |_, d| d.tau_max = [lim, 1e9]),
            Precision::F64,
        );
        for r in &m {
            println!(
                "{mode:?}: saturated {:.4} of the time at τ_max = {lim:.3}",
                r.joint[0].sat
            );
            assert!(
                r.joint[0].tau.max <= lim,
                "{mode:?}: {} > {lim}",
                r.joint[0].tau.max
            );
            assert!(r.joint[0].sat > 0.0);
            assert_eq!(r.joint[1].sat, 0.0);
        }
        assert!(m[0].joint[0].sat > 0.1 && m[0].joint[0].sat < 0.9);
        // Known answer: a limit far below what gravity needs binds at every step.
        let tiny = with(b.clone(), |_, d| d.tau_max = [1e-3, 1e-3]);
        let mut short = tiny.clone();
        short.steps = 500;
        for r in run(&short, Precision::F64) {
            assert_eq!(r.joint[0].sat, 1.0, "{mode:?}");
            assert_eq!(r.joint[1].sat, 1.0, "{mode:?}");
            assert!(r.joint[0].tau.max <= 1e-3);
        }
    }
}

#[test]
fn rate_limit_is_respected_sample_to_sample() {
    let every = 5;
    let b = soft(every, 0.3);
    let r_max = 2000.0; // N·m/s: 1 N·m per 0.5 ms control period
    let tau_max = 4.0;
    let b = with(b, |_, d| {
        d.rate_max = [r_max, r_max];
        d.tau_max = [tau_max, tau_max];
    });
    let step = r_max * every as f64 * DT;
    let (m, trace) = run_single::<f64>(&b, 0, Some(1));
    assert!(!m.diverged);
    let mut moved = 0.0f64;
    for w in trace[1..].windows(2) {
        for i in 0..2 {
            let d = (w[1].tau[i] - w[0].tau[i]).abs();
            assert!(
                d <= step * (1.0 + 1e-12),
                "Δτ {d} > {step} at t = {}",
                w[1].t
            );
            assert!(w[1].tau[i].abs() <= tau_max);
            moved = moved.max(d);
        }
    }
    // The limit binds (the unlimited law jumps by more than one step somewhere).
    assert!(
        (moved - step).abs() < 1e-9,
        "largest Δτ {moved} vs limit {step}"
    );
}

#[test]
fn quantization_converges_and_a_coarse_encoder_raises_the_error_floor() {
    let b = soft(5, 0.5);
    let ideal = run(&b, Precision::F64);
    let fine = run(
        &with(b.clone(), |_, d| d.counts = [2f64.powi(30), 2f64.powi(30)]),
        Precision::F64,
    );
    for (a, c) in ideal.iter().zip(&fine) {
        let (x, y) = (a.joint[0].pos.rms, c.joint[0].pos.rms);
        assert!((x - y).abs() <= 1e-3 * x, "2^30 counts: {y} vs ideal {x}");
    }
    // A coarse encoder: the held torque acts on an error known to ±Δ/2, so the true error
    // wanders inside that band on top of the ideal one. Measured (plant 0, mean |e1|):
    // ideal 1.65e-3; 2^6 counts (Δ = 0.098) 8.60e-3, +0.071 Δ; 2^8 (Δ = 0.025) 2.40e-3,
    // +0.031 Δ; 2^12 +0.006 Δ; max |e1| stays within the ideal max + Δ/2. The rise is a
    // fraction of the quantum, not all of it: the disturbance and the path dither the
    // reading across code boundaries.
    for c in [6, 8] {
        let quantum = std::f64::consts::TAU / 2f64.powi(c);
        let coarse = run(
            &with(b.clone(), |_, d| d.counts = [2f64.powi(c), 2f64.powi(c)]),
            Precision::F64,
        );
        for (a, q) in ideal.iter().zip(&coarse) {
            let rise = q.joint[0].pos.mean - a.joint[0].pos.mean;
            println!(
                "2^{c} counts: mean |e1| {:e} (ideal {:e}): +{:.3} Δ",
                q.joint[0].pos.mean,
                a.joint[0].pos.mean,
                rise / quantum
            );
            assert!(!q.diverged);
            // 2^6: every plant's floor rises; 2^8: within the band (a plant can gain a little).
            let floor = if c == 6 { 0.02 } else { -0.02 };
            assert!(
                rise > floor * quantum && rise < 0.5 * quantum,
                "2^{c}: rise {rise} vs Δ {quantum}"
            );
            assert!(q.joint[0].pos.max <= a.joint[0].pos.max + 0.5 * quantum);
        }
    }
}

#[test]
fn noise_statistics_match_sigma() {
    use afsmc::model::kinematics::RefSample;
    use afsmc::sim::digital::measure;
    use afsmc::sim::State;
    let mut b = soft(5, 0.1);
    let sigma = 1e-3;
    b.plants[0].digital.noise_q = [sigma, 2.0 * sigma];
    b.plants[0].digital.noise_key = afsmc::sim::noise::key(3, 0);
    let plant = b.plant::<f64>(0);
    let gains = b.controller_for(0).to::<f64>();
    let st = State::initial(&plant, &gains);
    let r = RefSample::<f64>::from_point(&b.reference.points[0]);
    let n = 200_000;
    let mut s = [[0.0f64; 2]; 2];
    let mut lag = 0.0;
    let mut prev = 0.0;
    for t in 0..n {
        let m = measure(&plant, &gains, &st, &r, [0.0, 0.0], [0.0, 0.0], t);
        for (acc, e) in s.iter_mut().zip(m.e) {
            acc[0] += e;
            acc[1] += e * e;
        }
        lag += m.e[0] * prev;
        prev = m.e[0];
    }
    let nf = n as f64;
    for (i, want) in [sigma, 2.0 * sigma].into_iter().enumerate() {
        let mean = s[i][0] / nf;
        let sd = (s[i][1] / nf - mean * mean).sqrt();
        assert!(
            mean.abs() < 5.0 * want / nf.sqrt(),
            "joint {i}: mean {mean}"
        );
        assert!(
            (sd / want - 1.0).abs() < 0.01,
            "joint {i}: σ {sd} vs {want}"
        );
    }
    let rho = lag / nf / (sigma * sigma);
    assert!(rho.abs() < 0.01, "lag-1 correlation across ticks {rho}");
}

#[test]
fn noise_is_a_function_of_seed_and_sample_not_of_the_batch() {
    let b = soft(5, 0.2);
    let noisy = with(b, |i, d| {
        d.noise_q = [2e-4, 2e-4];
        d.noise_qd = [5e-3, 5e-3];
        d.noise_key = afsmc::sim::noise::key(1, 100 + i as u64);
    });
    let all = run(&noisy, Precision::F32);
    // A permuted batch permutes the results, bit for bit: the noise follows the plant's key,
    // not its position.
    let mut rev = noisy.clone();
    rev.plants.reverse();
    let mut back = run(&rev, Precision::F32);
    back.reverse();
    assert_identical("reversed batch with noise", &back, &all);
    // SIMD lanes draw the same noise: within the f32 SIMD-vs-scalar tolerance (their sin/cos
    // differ by ulps), far closer than another noise sequence would be.
    let simd = run(&noisy, Precision::F32x8);
    for (a, b) in simd.iter().zip(&all) {
        let (x, y) = (a.joint[0].pos.rms, b.joint[0].pos.rms);
        assert!((x - y).abs() <= 1e-4 * y, "f32x8 {x} vs f32 {y}");
    }
    // A plant alone gives what it gave in the batch.
    let mut one = noisy.clone();
    one.plants = vec![noisy.plants[3]];
    assert_identical("plant 3 alone", &run(&one, Precision::F32), &all[3..4]);
    // Noise changes the run; another sample index changes it again.
    let quiet = run(&soft(5, 0.2), Precision::F32);
    assert_ne!(fingerprint(&all), fingerprint(&quiet));
    let other = with(noisy.clone(), |i, d| {
        d.noise_key = afsmc::sim::noise::key(1, 200 + i as u64)
    });
    assert_ne!(fingerprint(&run(&other, Precision::F32)), fingerprint(&all));
}

#[test]
fn study_keys_the_noise_by_global_sample_index() {
    let s = Study::from_toml(&digital_study("noise_q1 = 1e-4")).expect("study");
    let rows = s.sample_matrix(10);
    let whole: Vec<u32> = (0..10)
        .map(|i| s.plant(i, &rows[i]).digital.noise_key)
        .collect();
    assert_eq!(s.plant(7, &rows[7]).digital.noise_key, whole[7]);
    let distinct: std::collections::BTreeSet<u32> = whole.iter().copied().collect();
    assert_eq!(distinct.len(), 10);
    assert_eq!(whole[7], afsmc::sim::noise::key(s.seed, 7));
}

#[test]
fn velocity_difference_tracks_the_exact_velocity_on_a_fine_encoder() {
    let b = soft(1, 0.3);
    let exact = run(&b, Precision::F64);
    let diff = run(
        &with(b.clone(), |_, d| {
            d.velocity = VelocityEstimate::Difference;
            d.counts = [2f64.powi(24), 2f64.powi(24)];
        }),
        Precision::F64,
    );
    let filt = run(
        &with(b.clone(), |_, d| {
            d.velocity = VelocityEstimate::Difference;
            d.counts = [2f64.powi(16), 2f64.powi(16)];
            d.vel_cutoff = 500.0;
        }),
        Precision::F64,
    );
    for ((a, c), f) in exact.iter().zip(&diff).zip(&filt) {
        assert!(!c.diverged && !f.diverged);
        let (x, y) = (a.task[2].pos.rms, c.task[2].pos.rms);
        println!(
            "task.pos.rms exact {x:e}, difference {y:e}, filtered 2^16 {:e}",
            f.task[2].pos.rms
        );
        assert!((x - y).abs() < 0.05 * x, "difference {y} vs exact {x}");
    }
}

#[test]
fn delay_zero_is_identical_and_a_long_delay_diverges() {
    let b = soft(10, 1.0);
    let base = run(&b, Precision::F32);
    assert!(
        base.iter().all(|m| !m.diverged),
        "the undelayed loop is stable"
    );
    let one = run(&with(b.clone(), |_, d| d.delay = 1), Precision::F32);
    assert_ne!(fingerprint(&one), fingerprint(&base));
    let long = run(&with(b.clone(), |_, d| d.delay = 4), Precision::F32);
    for m in &long {
        assert!(
            m.diverged,
            "4 periods (4 ms) of delay should destabilize the loop"
        );
        assert!(m.diverged_at.unwrap() < 1.0);
    }
}

// ---------------------------------------------------------------------------------------
// Study fields.

fn digital_study(plant: &str) -> String {
    format!(
        "[sim]\nhorizon = 0.1\ndt = 1e-4\nmode = \"sampled\"\ncontrol_rate = 10000.0\n\n[plant]\n{plant}\n\n[controller]\nkind = \"afsmc\"\n\n[monte_carlo]\nsamples = 10\nseed = 5\n"
    )
}

fn err(src: &str) -> String {
    match Study::from_toml(src) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e.to_string(),
    }
}

/// Each `(plant lines, field)` study is refused with one line that names the field.
fn one_line_errors(cases: &[(&str, &str)]) {
    for (plant, field) in cases {
        let e = err(&digital_study(plant));
        assert!(e.contains(field), "{plant}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}

#[test]
fn digital_study_fields_are_validated_with_one_line_errors() {
    let cases = [
        ("counts1 = 0.5", "plant.counts1"),
        ("noise_q2 = -1e-3", "plant.noise_q2"),
        ("tau_max1 = -1.0", "plant.tau_max1"),
        ("delay = 7", "plant.delay"),
        ("velocity = \"guess\"", "plant.velocity"),
        ("vel_cutoff = 100.0", "plant.vel_cutoff"),
        (
            "velocity = \"difference\"\nnoise_qd1 = 1e-3",
            "plant.noise_qd1",
        ),
    ];
    one_line_errors(&cases);
    // Sampled-only effects without a digital controller.
    let cont = |p: &str| {
        format!(
            "[sim]\nhorizon = 0.1\ndt = 1e-4\n\n[plant]\n{p}\n\n[controller]\nkind = \"afsmc\"\n"
        )
    };
    for (p, field) in [
        ("delay = 1", "plant.delay"),
        ("counts1 = 65536", "plant.counts1"),
        ("noise_q1 = 1e-4", "plant.noise_q1"),
        ("velocity = \"difference\"", "plant.velocity"),
    ] {
        let e = err(&cont(p));
        assert!(e.contains(field) && e.contains("sampled"), "{p}: {e}");
    }
    // Torque saturation is fine in continuous mode; a distribution of counts is fine.
    Study::from_toml(&cont("tau_max1 = 20.0")).expect("continuous saturation");
    let s = Study::from_toml(&digital_study(
        "counts1 = { uniform = [16384.0, 262144.0] }\nvelocity = \"difference\"\nvel_cutoff = 300.0\ndelay = 1",
    ))
    .expect("a sampled digital study");
    let p = s.plant(0, &s.sample_matrix(1)[0]);
    assert!(p.digital.counts[0] >= 16384.0 && p.digital.counts[0] <= 262144.0);
    assert_eq!(p.digital.delay, 1);
    assert_eq!(p.digital.velocity, VelocityEstimate::Difference);
    // The resolved study reads back to the same digital settings.
    let again = Study::from_toml(&s.resolved_toml()).expect("resolved toml parses");
    assert_eq!(
        again.plant(0, &again.sample_matrix(1)[0]).digital,
        p.digital
    );
}

/// Every effect on, with noise: 2¹⁶-count encoders, one-quantum noise on q and a little on
/// q̇, the differenced velocity through a 500 Hz low-pass, one period of delay, the torque
/// and slew limits; each plant its own noise key (seed 11, its index).
fn noisy_as_built(every: u32) -> Batch {
    with(soft(every, 0.2), |i, d| {
        d.tau_max = [30.0, 30.0];
        d.rate_max = [1e5, 1e5];
        d.counts = [65536.0, 65536.0];
        d.noise_q = [9.59e-5, 9.59e-5];
        d.noise_qd = [1e-3, 1e-3];
        d.velocity = VelocityEstimate::Difference;
        d.vel_cutoff = 500.0;
        d.delay = 1;
        d.noise_key = afsmc::sim::noise::replicate_key(11, i as u64, (i % 2) as u64);
    })
}

#[test]
fn a_noisy_as_built_run_is_pinned_on_every_cpu_path() {
    // Fingerprints (every bit of the pre-existing metrics, θ, flags and steps) of a batch
    // with every effect and the noise on, minted with the true-normal noise, the
    // deviation-form sensor and the replicate keys: a change to the noise generator, its
    // keys, the sensor stage or their order of operations moves them. Control every step
    // and every second step.
    let mut got = Vec::new();
    for every in [1, 2] {
        for prec in [Precision::F64, Precision::F32, Precision::F32x8] {
            got.push(fingerprint(&run(&noisy_as_built(every), prec)));
        }
    }
    let want = NOISY_GOLDEN;
    assert_eq!(got, want, "noisy fingerprints: got {got:#018x?}");
}

const NOISY_GOLDEN: [u64; 6] = [
    0xcb18e4691d39c63f,
    0x2f5018bb791df790,
    0x5bccbebd9b43376c,
    0x891becde1b78c69e,
    0x17cf60f79600da45,
    0xb94025a336d9f590,
];

// The velocity trackers (their known answers: `tests/velocity_estimators.rs`).

#[test]
fn tracker_study_keys_are_validated_with_one_line_errors_and_resolve_back() {
    let cases = [
        ("velocity = \"alpha-beta\"", "plant.vel_bandwidth"),
        (
            "velocity = \"alpha-beta\"\nvel_bandwidth = 50.0\nvel_alpha = 0.1",
            "plant.vel_bandwidth",
        ),
        (
            "velocity = \"alpha-beta\"\nvel_bandwidth = 50.0\nvel_beta = 0.01",
            "plant.vel_beta",
        ),
        (
            "velocity = \"alpha-beta\"\nvel_alpha = 1.5",
            "plant.vel_alpha",
        ),
        (
            "velocity = \"alpha-beta\"\nvel_alpha = 0.5\nvel_beta = 3.5",
            "plant.vel_beta",
        ),
        ("velocity = \"levant\"", "plant.vel_lipschitz"),
        (
            "velocity = \"levant\"\nvel_lipschitz = -3.0",
            "plant.vel_lipschitz",
        ),
        ("velocity = \"observer\"", "plant.vel_bandwidth"),
        (
            "velocity = \"observer\"\nvel_bandwidth = 0.0",
            "plant.vel_bandwidth",
        ),
        ("vel_lipschitz = 100.0", "plant.vel_lipschitz"),
        (
            "velocity = \"difference\"\nvel_bandwidth = 50.0",
            "plant.vel_bandwidth",
        ),
        (
            "velocity = \"observer\"\nvel_bandwidth = 50.0\nvel_cutoff = 100.0",
            "plant.vel_cutoff",
        ),
        (
            "velocity = \"levant\"\nvel_lipschitz = 100.0\nnoise_qd1 = 1e-3",
            "plant.noise_qd1",
        ),
    ];
    one_line_errors(&cases);
    let cont = "[sim]\nhorizon = 0.1\ndt = 1e-4\n\n[plant]\nvelocity = \"observer\"\nvel_bandwidth = 50.0\n\n[controller]\nkind = \"afsmc\"\n";
    let e = err(cont);
    assert!(e.contains("plant.vel") && e.contains("sampled"), "{e}");
    for plant in [
        "velocity = \"alpha-beta\"\nvel_bandwidth = { uniform = [20.0, 200.0] }",
        "velocity = \"alpha-beta\"\nvel_alpha = 0.2\nvel_beta = 0.02",
        "velocity = \"alpha-beta\"\nvel_alpha = 0.2",
        "velocity = \"levant\"\nvel_lipschitz = 400.0",
        "velocity = \"observer\"\nvel_bandwidth = 60.0\ncounts1 = 65536.0",
    ] {
        let s = Study::from_toml(&digital_study(plant)).unwrap_or_else(|e| panic!("{plant}: {e}"));
        let p = s.plant(0, &s.sample_matrix(1)[0]);
        let again = Study::from_toml(&s.resolved_toml()).expect("resolved toml parses");
        assert_eq!(
            again.plant(0, &again.sample_matrix(1)[0]).digital,
            p.digital,
            "{plant}"
        );
        assert!(s.digital_summary().contains("velocity: "), "{plant}");
    }
    // A study without the trackers resolves without their keys (its fingerprint is kept).
    let plain = Study::from_toml(&digital_study("velocity = \"difference\"")).unwrap();
    assert!(!plain.resolved_toml().contains("vel_bandwidth"));
}

/// The trackers on the noisy as-built batch: plant i gets estimator i % 5 (exact velocity
/// for the first, whose noise_qd stays; the others read only positions).
fn with_tracker(b: Batch, kind: impl Fn(usize) -> usize) -> Batch {
    with(b, |i, d| {
        let k = kind(i);
        d.velocity = VelocityEstimate::ALL[k];
        d.vel_cutoff = if k == 1 { 500.0 } else { 0.0 };
        if k != 0 {
            d.noise_qd = [0.0, 0.0];
        }
        match d.velocity {
            VelocityEstimate::AlphaBeta => d.vel_bandwidth = 150.0,
            VelocityEstimate::Levant => d.vel_lipschitz = 300.0,
            VelocityEstimate::Observer => d.vel_bandwidth = 100.0,
            _ => {}
        }
    })
}

#[test]
fn each_tracker_in_a_mixed_simd_pack_gives_the_bits_of_a_pack_of_its_own() {
    // 10 plants, estimators 0..5 twice: every 8-lane pack holds several estimators, so the
    // lane selects (and the observer's model, computed for the pack, masked per lane) are
    // what keeps them apart.
    let mut base = noisy_as_built(2);
    base.plants = (0..10).map(|i| base.plants[i % 5]).collect();
    for (i, p) in base.plants.iter_mut().enumerate() {
        p.digital.noise_key = afsmc::sim::noise::key(31, i as u64);
    }
    let mixed = with_tracker(base.clone(), |i| i % 5);
    for prec in [Precision::F32x8, Precision::F32, Precision::F64] {
        let got = run(&mixed, prec);
        for k in 0..5 {
            let alone = run(&with_tracker(base.clone(), |_| k), prec);
            for i in (k..10).step_by(5) {
                assert_identical(
                    &format!("{prec:?}: estimator {k}, plant {i}"),
                    &got[i..i + 1],
                    &alone[i..i + 1],
                );
            }
        }
        for (i, m) in got.iter().enumerate() {
            assert!(!m.diverged, "{prec:?} plant {i} diverged");
        }
    }
}

#[test]
fn trackers_change_the_run_and_keep_the_as_built_loop_stable() {
    let b = noisy_as_built(1);
    let tv = |b: &Batch| -> Vec<f64> {
        run(b, Precision::F64)
            .iter()
            .map(|m| {
                assert!(!m.diverged);
                m.joint[0].tv + m.joint[1].tv
            })
            .collect()
    };
    let diff = tv(&with_tracker(b.clone(), |_| 1));
    for k in 2..5 {
        let t = tv(&with_tracker(b.clone(), |_| k));
        println!("estimator {k}: tv {t:?} (difference + 500 Hz low-pass {diff:?})");
        assert!(
            t.iter().zip(&diff).all(|(a, b)| a != b),
            "estimator {k} changed nothing"
        );
    }
}

#[test]
fn a_compared_controller_carries_its_own_tracker_setting_on_the_same_plants() {
    let src = |extra: &str| {
        format!(
            "[sim]\nhorizon = 0.05\ndt = 1e-4\nmode = \"sampled\"\ncontrol_rate = 10000.0\n\n[plant]\nm1 = {{ pct = 20 }}\ncounts1 = 65536.0\ncounts2 = 65536.0\nnoise_q1 = 9.59e-5\nnoise_q2 = 9.59e-5\nvelocity = \"observer\"\nvel_bandwidth = 100.0\n\n[controller]\nkind = \"afsmc\"\n\n[[compare]]\nname = \"plants' 100 Hz\"\n\n[[compare]]\nname = \"own 300 Hz\"\n{extra}\n[monte_carlo]\nsamples = 3\nseed = 5\n"
        )
    };
    let s = Study::from_toml(&src("vel_bandwidth = 300.0\n")).expect("study");
    assert_eq!(s.controllers[0].sensor, vec![]);
    assert_eq!(s.controllers[1].sensor, vec![("vel_bandwidth", 300.0)]);
    let again = Study::from_toml(&s.resolved_toml()).expect("resolved parses");
    assert_eq!(again.controllers, s.controllers);
    let plants: Vec<_> = (0..3).map(|i| s.plant(i, &s.sample_matrix(3)[i])).collect();
    let reference = std::sync::Arc::new(s.reference().unwrap());
    let b0 = s.batch(&s.controllers[0], plants.clone(), reference.clone());
    let b1 = s.batch(&s.controllers[1], plants, reference);
    assert!(b0.plants.iter().all(|p| p.digital.vel_bandwidth == 100.0));
    assert!(b1.plants.iter().all(|p| p.digital.vel_bandwidth == 300.0));
    // Same plants, same noise keys; only the setting differs.
    for (p, q) in b0.plants.iter().zip(&b1.plants) {
        assert_eq!(p.digital.noise_key, q.digital.noise_key);
        assert_eq!(p.arm, q.arm);
    }
    let (m0, m1) = (run(&b0, Precision::F64), run(&b1, Precision::F64));
    assert!(m0
        .iter()
        .zip(&m1)
        .all(|(a, b)| a.joint[0].tv != b.joint[0].tv));
    let e = err(&src("vel_lipschitz = 300.0\n"));
    assert!(
        e.contains("compare[1].vel_lipschitz") && e.contains("observer"),
        "{e}"
    );
    let e = err(&src("vel_bandwidth = -3.0\n"));
    assert!(e.contains("compare[1].vel_bandwidth"), "{e}");
}
