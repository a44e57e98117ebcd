//! Contracts of the CPU backend: the SIMD lanes paths (`f32x8`, `f32x16`) against the scalar f32 path,
//! thread-count invariance, order invariance, and the `--samples` prefix property of a study.

use afsmc::control::ControllerKind;
use afsmc::mc::run_study;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{Backend, Batch, Metrics, Mode};
use afsmc::study::Study;
use std::sync::Arc;

const STUDY: &str = include_str!("../studies/paper-mc.toml");

/// `n` plants of the paper-mc study, `horizon` seconds.
fn batch(n: usize, horizon: f64, kind: ControllerKind, mode: Mode) -> Batch {
    let mut study = Study::from_toml(STUDY).unwrap();
    study.sim.horizon = horizon;
    study.sim.steps = (horizon / study.sim.dt).round() as u64;
    study.sim.mode = mode;
    let reference = Arc::new(study.reference().unwrap());
    let plants = study
        .sample_matrix(n)
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let mut c = study.controllers[0].clone();
    c.kind = kind;
    c.gains.k = [15.0, 15.0];
    study.batch(&c, plants, reference)
}

fn run(b: &Batch, p: Precision, threads: usize) -> Vec<Metrics> {
    CpuBackend {
        precision: p,
        threads: Some(threads),
        isa: None,
    }
    .run(b, &|_| {})
    .unwrap()
}

/// Worst relative difference over every metric and plant, with a floor `abs` below which
/// values count as equal (metrics near 0, e.g. a TV on a quiet joint).
fn worst(a: &[Metrics], b: &[Metrics], abs: f64) -> (f64, String) {
    assert_eq!(a.len(), b.len());
    let mut w = (0.0, String::new());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(
            x.diverged, y.diverged,
            "plant {i} diverged on one side only"
        );
        for (name, v) in x.all() {
            let u = y.get(name).unwrap();
            let r = (u - v).abs() / (v.abs().max(u.abs()) + abs);
            if r > w.0 {
                w = (r, format!("{name} of plant {i}: {v:e} vs {u:e}"));
            }
        }
    }
    w
}

#[test]
fn simd_lanes_match_scalar_f32() {
    // 61 plants: seven full packs and one padded pack of five.
    for kind in [
        ControllerKind::Afsmc,
        ControllerKind::SmcFuzzy,
        ControllerKind::SmcFixed,
    ] {
        let b = batch(61, 0.5, kind, Mode::Continuous);
        let s = run(&b, Precision::F32, 2);
        for p in [Precision::F32x8, Precision::F32x16] {
            let v = run(&b, p, 2);
            let (w, at) = worst(&s, &v, 1e-12);
            println!("{kind}: {p} vs scalar f32 worst relative difference {w:.2e} ({at})");
            // The lanes use wide's polynomial sin/cos/exp (within a few ulp of libm's): on
            // the smooth laws the difference stays at the f32 rounding level (~2e-6
            // measured). The sgn of smc-fixed flips on those ulps and each flip moves the
            // torque by 2K; none was seen over 0.5 s (8e-7), the bound allows for them.
            let tol = if kind == ControllerKind::SmcFixed {
                0.5
            } else {
                1e-4
            };
            assert!(w <= tol, "{kind} {p}: {w:e} > {tol:e} at {at}");
        }
    }
}

#[test]
fn simd_sampled_mode_matches_scalar() {
    let b = batch(20, 0.5, ControllerKind::Afsmc, Mode::Sampled { every: 2 });
    for p in [Precision::F32x8, Precision::F32x16] {
        let (w, at) = worst(&run(&b, Precision::F32, 1), &run(&b, p, 1), 1e-12);
        println!("sampled: {p} vs scalar f32 worst {w:.2e} ({at})");
        assert!(w <= 1e-4, "{p}: {w:e} at {at}");
    }
}

#[test]
fn thread_count_does_not_change_results() {
    let b = batch(20, 0.3, ControllerKind::Afsmc, Mode::Continuous);
    for p in [
        Precision::F32,
        Precision::F32x8,
        Precision::F32x16,
        Precision::F64,
    ] {
        let one = run(&b, p, 1);
        let two = run(&b, p, 2);
        let three = run(&b, p, 3);
        // Every plant is stepped alone from k = 0 (SIMD packs are fixed by index), so the
        // split across threads cannot change a bit.
        assert_eq!(one, two, "{p}: 1 vs 2 threads");
        assert_eq!(one, three, "{p}: 1 vs 3 threads");
    }
}

#[test]
fn permuting_the_batch_permutes_the_results() {
    let b = batch(24, 0.3, ControllerKind::Afsmc, Mode::Continuous);
    let perm: Vec<usize> = (0..24).map(|i| (i * 7 + 3) % 24).collect();
    let mut pb = b.clone();
    pb.plants = perm.iter().map(|&i| b.plants[i]).collect();
    for p in [Precision::F32, Precision::F64] {
        let a = run(&b, p, 2);
        let c = run(&pb, p, 2);
        for (j, &i) in perm.iter().enumerate() {
            assert_eq!(a[i], c[j], "{p}: plant {i} moved to {j}");
        }
    }
    // In SIMD packs a plant's neighbours change with the permutation; lanes are
    // independent, so its result must not.
    for p in [Precision::F32x8, Precision::F32x16] {
        let a = run(&b, p, 2);
        let c = run(&pb, p, 2);
        for (j, &i) in perm.iter().enumerate() {
            assert_eq!(a[i], c[j], "{p}: plant {i} moved to {j}");
        }
    }
}

#[test]
fn samples_prefix_property() {
    let mut study = Study::from_toml(STUDY).unwrap();
    study.sim.horizon = 0.2;
    study.sim.steps = 2000;
    let be = CpuBackend::new(Precision::F32);
    let small = run_study(&study, 5, &be, &|_, _| {}).unwrap();
    let large = run_study(&study, 12, &be, &|_, _| {}).unwrap();
    assert_eq!(small.rows[..], large.rows[..5]);
    assert_eq!(small.records[0][..], large.records[0][..5]);
}
