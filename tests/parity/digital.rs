//! The digital implementation on the GPU against cpu-f32, one effect at a time, on the
//! softened sampled loop of `parity_sampled` (every 5 steps, T = 0.5 ms), 0.5 s; and the
//! measurement noise the same on both backends and any split.

use super::*;

fn digital_parity(label: &str, b: &Batch, tol: f64) {
    let Some(ctx) = gpu() else { return };
    let g = run_gpu(&ctx, b, &GpuOptions::default());
    let c = run_cpu(b, Precision::F32);
    compare(
        &format!("gpu vs cpu-f32 (digital: {label})"),
        b,
        &g,
        &c,
        tol,
    );
}

#[test]
fn digital_parity_saturation_and_rate_limit() {
    // Limits that bind (the unlimited peak is ~8 N·m on joint 1).
    let b = digital_batch(21, |_, d| {
        d.tau_max = [5.0, 3.0];
        d.rate_max = [4000.0, 4000.0];
    });
    digital_parity("τ_max, rate limit", &b, 1e-5);
}

#[test]
fn digital_parity_quantization() {
    let b = digital_batch(22, |_, d| d.counts = [4096.0, 65536.0]);
    // The reading in deviation form needs the exact rounding error of Δ·n
    // (`digital::encoder_remainder`): the shader forms it with Dekker's two-product, since
    // llvmpipe's `fma` is not fused (with `fma` there this test parted at 4.3e-3).
    digital_parity("2^12 / 2^16 counts", &b, 1e-4);
}

#[test]
fn digital_parity_noise_and_velocity() {
    let b = digital_batch(23, |_, d| {
        d.noise_q = [1e-4, 1e-4];
        d.noise_qd = [1e-2, 1e-2];
    });
    // Noise makes the peaks (|ė|max, |τ|max) the most sensitive values of the suite. Seeds
    // 23..=30, both fuzzy bases (the general one forced by moving a centre 1e-7):
    // worst 2.7e-6..1.32e-5 with the factorized basis, 3.5e-6..1.38e-5 with the general
    // softmax (over 1e-5 in 4 of 8 seeds, the factorized in 2 of 8): the bound of 1e-5 held
    // for seed 23 by chance (6.0e-6 before, 1.32e-5 after the basis changed), so 2e-5.
    digital_parity("noise on q and q̇", &b, 2e-5);
    let b = digital_batch(24, |_, d| {
        d.velocity = afsmc::model::digital::VelocityEstimate::Difference;
        d.vel_cutoff = 400.0;
        d.noise_q = [5e-5, 5e-5];
    });
    // Measured worst 4.3e-6 (llvmpipe GL) since the sensor differences the measured
    // deviation; 1.3e-3 when it differenced q_d + e rounded in f32 (one ulp of q, 1.2e-7 rad,
    // is 2.4e-4 rad/s after the difference at T = 0.5 ms). The bound is kept from then.
    digital_parity("differenced, filtered velocity", &b, 1e-2);
}

#[test]
fn digital_parity_velocity_trackers() {
    use afsmc::model::digital::VelocityEstimate;
    // A 16-bit encoder with one quantum of noise under each tracker; plant i gets tracker
    // i % 3 (α-β by its bandwidth and by α, Levant, observer through the plants).
    let b = digital_batch(26, |i, d| {
        d.noise_q = [9.59e-5, 9.59e-5];
        match i % 4 {
            0 => {
                d.velocity = VelocityEstimate::AlphaBeta;
                d.vel_bandwidth = 120.0;
            }
            1 => {
                d.velocity = VelocityEstimate::AlphaBeta;
                d.vel_alpha = 0.3;
            }
            2 => {
                d.velocity = VelocityEstimate::Levant;
                d.vel_lipschitz = 300.0;
            }
            _ => {
                d.velocity = VelocityEstimate::Observer;
                d.vel_bandwidth = 80.0;
            }
        }
    });
    // Without an encoder each trajectory is followed: measured worst 4.4e-5 (α-β at α =
    // 0.3, task.y.vel.max), 2.2e-5 observer, 1.4e-5 α-β by bandwidth, 4.2e-6 Levant.
    digital_parity("alpha-beta, levant, observer", &b, 2e-4);
    // With a 16-bit encoder a count flips at a code boundary on one backend only (see the
    // "every effect" case), and the trackers carry the flip on: the batch must agree.
    let mut b = b;
    for p in &mut b.plants {
        p.digital.counts = [65536.0, 65536.0];
    }
    digital_batch_parity("trackers with a 16-bit encoder", &b, 0.02);
}

#[test]
fn digital_parity_delay_and_everything() {
    let b = digital_batch(25, |i, d| d.delay = (i % 3) as u32);
    digital_parity("delay 0, 1, 2", &b, 1e-5);
    let every = |counts: f64| {
        digital_batch(26, move |_, d| {
            d.tau_max = [6.0, 4.0];
            d.rate_max = [8000.0, 8000.0];
            d.counts = [counts, counts];
            d.noise_q = [1e-4, 1e-4];
            d.velocity = afsmc::model::digital::VelocityEstimate::Difference;
            d.vel_cutoff = 500.0;
            d.delay = 1;
        })
    };
    // Without the encoder: per plant. Measured worst 1.2e-2 on joint2.sat (a count of
    // saturated steps: 0.336 vs 0.332, a few ticks of 1000 that sit at the limit on one
    // side only), 2.5e-4 on Δθ: bound 5e-2.
    digital_parity("every effect but the encoder", &every(0.0), 5e-2);
    // With it, a reading within an ulp of a code boundary rounds to neighbouring codes on
    // the two backends: a quantum (9.6e-5 rad at 2^16) in q and Δ/T = 0.19 rad/s in the
    // differenced velocity for that tick, so single trajectories part (measured: up to 14 %
    // on a plant's mean |e2|). Both are valid runs of a discontinuous loop; what must agree
    // is the batch: the diverged flags exactly, each metric's mean over the 256 plants
    // within 2 %.
    digital_batch_parity("every effect", &every(65536.0), 0.02);
}

/// The batch-level agreement of a loop with an encoder (see the "every effect" case): the
/// diverged flags exactly, each metric's mean over the plants within `tol`.
fn digital_batch_parity(label: &str, b: &Batch, tol: f64) {
    let Some(ctx) = gpu() else { return };
    let g = run_gpu(&ctx, b, &GpuOptions::default());
    let c = run_cpu(b, Precision::F32);
    let mut worst = (0.0f64, String::new());
    for (i, (x, y)) in g.iter().zip(&c).enumerate() {
        assert_eq!(x.diverged, y.diverged, "{label}: plant {i}: diverged flag");
    }
    for (j, (name, _)) in g[0].all().into_iter().enumerate() {
        let mean = |m: &[Metrics]| m.iter().map(|r| r.all()[j].1).sum::<f64>() / m.len() as f64;
        let (a, b) = (mean(&g), mean(&c));
        let rel = (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
        if rel > worst.0 {
            worst = (rel, name.to_string());
        }
        assert!(
            rel <= tol || (a - b).abs() < FLOOR,
            "{label}: batch mean of {name}: gpu {a:e} vs cpu {b:e}"
        );
    }
    println!(
        "gpu vs cpu-f32 (digital: {label}): worst batch-mean difference {:.3e} ({})",
        worst.0, worst.1
    );
}

#[test]
fn digital_noise_is_the_same_on_both_backends_and_any_split() {
    let Some(ctx) = gpu() else { return };
    // The generator itself: the kernel's deviates equal sim::noise's, bit for bit.
    let draws: Vec<[u32; 3]> = (0..4096u32)
        .map(|i| [afsmc::sim::noise::key(7, (i / 64) as u64), i % 1000, i % 4])
        .collect();
    let g = ctx.noise_probe(&draws).expect("noise probe");
    for (d, z) in draws.iter().zip(&g) {
        let c = afsmc::sim::noise::normal(afsmc::sim::noise::tick_base(d[0], d[1]), d[2]);
        assert_eq!(z.to_bits(), c.to_bits(), "draw {d:?}: gpu {z} vs cpu {c}");
    }
    // The word-to-deviate map on every octave of the tail probability and every segment
    // end (the far tails included, which random draws never reach), ± one word, both signs.
    let words: Vec<u32> = (0..32u32)
        .flat_map(|o| (0..64u32).map(move |j| ((64 + j) << 25) >> o >> 1))
        .flat_map(|m| [m.wrapping_sub(1), m, m + 1])
        .flat_map(|m| [m & 0x7fff_ffff, m | 1 << 31])
        .chain([0, 1, 0x7fff_ffff, 1 << 31, u32::MAX])
        .collect();
    let raw: Vec<[u32; 3]> = words.iter().map(|&u| [u, 0, u32::MAX]).collect();
    let g = ctx.noise_probe(&raw).expect("noise probe (words)");
    for (u, z) in words.iter().zip(&g) {
        let c = afsmc::sim::noise::normal_word(*u);
        assert_eq!(z.to_bits(), c.to_bits(), "word {u:#x}: gpu {z} vs cpu {c}");
    }
    // In the step: noisy plants give bitwise the same results in chunks and sub-batches.
    let b = digital_batch(27, |_, d| {
        d.noise_q = [1e-4, 1e-4];
        d.noise_qd = [1e-2, 1e-2];
    });
    // The reference runs in the default chunks (2048 steps). A single dispatch of the whole
    // 5000-step horizon stopped short on llvmpipe (the driver's loop limit): the
    // host now caps the chunk there and checks every dispatch's step counts
    // (`long_dispatch_matches_cpu_f32`, `truncated_dispatch_is_an_error`).
    let reference = run_gpu(&ctx, &b, &GpuOptions::default());
    let split = GpuOptions {
        chunk_steps: 333,
        max_plants_per_dispatch: Some(100),
        ..Default::default()
    };
    identical(
        "noisy: chunks of 333, 3 sub-batches",
        &run_gpu(&ctx, &b, &split),
        &reference,
    );
}

// ---------------------------------------------------------------------------------------
// A [sensitivity] study (its Saltelli design) on both backends.
