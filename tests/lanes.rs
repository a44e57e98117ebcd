//! One binary for every x86-64: the lane types of each instruction set this CPU has give the
//! portable lanes' bits, lane function by lane function and on whole batches of plants, and
//! `AFSMC_CPU_ISA` picks a narrower set (on an AVX-512 machine, this runs the AVX2 and the
//! portable paths too; here it runs those this CPU has and says which it skipped).

use afsmc::control::ControllerKind;
use afsmc::real::{Isa, Portable, Real};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{Backend, Batch, Mode};
use afsmc::study::Study;
use std::sync::Arc;

/// Inputs for the lane functions: a grid over [−70, 70], the quadrant edges of sin/cos, the
/// exponent ranges of the softmax and of the basis, large and tiny values, signed zeros,
/// subnormals, infinities and NaN.
fn inputs() -> Vec<f32> {
    let mut xs: Vec<f32> = (-70 * 256..=70 * 256).map(|i| i as f32 / 256.0).collect();
    for k in -40..=40 {
        let x = k as f32 * std::f32::consts::FRAC_PI_4;
        xs.extend([x, f32::from_bits(x.to_bits() + 1)]);
    }
    let mut big = 70.0f32;
    while big < 1e30 {
        xs.extend([big, -big]);
        big *= 1.7;
    }
    xs.extend([
        0.0,
        -0.0,
        1e-45,
        -1e-45,
        1e-38,
        -130.0,
        -126.5,
        -87.5,
        f32::MAX,
        f32::MIN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ]);
    xs
}

/// The same bits, or both NaN (NaN payloads are not part of the contract).
fn same(a: f64, b: f64) -> bool {
    let (a, b) = (a as f32, b as f32);
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Every lane function of `W` against the portable lanes `P` of the same width, on packs of
/// `xs` and of `xs` shifted by one (so each pack mixes small and large values differently).
fn check<W: Real, P: Real>(name: &str, xs: &[f32]) -> usize {
    assert_eq!(W::LANES, P::LANES);
    let n = W::LANES;
    let mut compared = 0;
    let mut cmp = |what: &str, x: &[f64], w: W, p: P| {
        for (l, x) in x.iter().enumerate() {
            assert!(
                same(w.lane(l), p.lane(l)),
                "{name} {what} at x = {x:e}: {:e} vs portable {:e}",
                w.lane(l),
                p.lane(l)
            );
        }
        compared += n;
    };
    let v: Vec<f64> = xs.iter().map(|&x| x as f64).collect();
    for chunk in v.chunks_exact(n).chain(v[1..].chunks_exact(n)) {
        let y: Vec<f64> = chunk.iter().rev().map(|x| x * 0.37 - 1.0).collect();
        let (wx, px) = (W::from_lanes(chunk), P::from_lanes(chunk));
        let (wy, py) = (W::from_lanes(&y), P::from_lanes(&y));
        let (ws, wc) = wx.sin_cos();
        let (ps, pc) = px.sin_cos();
        cmp("sin_cos.0", chunk, ws, ps);
        cmp("sin_cos.1", chunk, wc, pc);
        let (ws, wc) = wx.sin_cos_small();
        let (ps, pc) = px.sin_cos_small();
        cmp("sin_cos_small.0", chunk, ws, ps);
        cmp("sin_cos_small.1", chunk, wc, pc);
        cmp("sin", chunk, wx.sin(), px.sin());
        cmp("cos", chunk, wx.cos(), px.cos());
        let (wu, pu) = (wx * W::c(0.01), px * P::c(0.01));
        cmp(
            "sin_turns",
            chunk,
            wu.fract().sin_turns(),
            pu.fract().sin_turns(),
        );
        let (wn, pn) = (-wx.abs(), -px.abs());
        cmp("exp_nonpos", chunk, wn.exp_nonpos(), pn.exp_nonpos());
        cmp("exp2_nonpos", chunk, wn.exp2_nonpos(), pn.exp2_nonpos());
        cmp("sqrt", chunk, wx.abs().sqrt(), px.abs().sqrt());
        cmp("mul_add", chunk, wx.mul_add(wy, wx), px.mul_add(py, px));
        cmp("add", chunk, wx + wy, px + py);
        cmp("sub", chunk, wx - wy, px - py);
        cmp("mul", chunk, wx * wy, px * py);
        cmp("div", chunk, wx / wy, px / py);
        cmp("neg", chunk, -wx, -px);
        cmp("floor", chunk, wx.floor(), px.floor());
        cmp("fract", chunk, wx.fract(), px.fract());
        cmp("max", chunk, wx.max(wy), px.max(py));
        cmp("min", chunk, wx.min(wy), px.min(py));
        cmp("sgn", chunk, wx.sgn(), px.sgn());
        let (one_w, zero_w, one_p, zero_p) = (W::c(1.0), W::c(0.0), P::c(1.0), P::c(0.0));
        let sel_w = |m| W::select(m, one_w, zero_w);
        let sel_p = |m| P::select(m, one_p, zero_p);
        cmp("lt", chunk, sel_w(wx.lt(wy)), sel_p(px.lt(py)));
        cmp("gt", chunk, sel_w(wx.gt(wy)), sel_p(px.gt(py)));
        cmp("ge", chunk, sel_w(wx.ge(wy)), sel_p(px.ge(py)));
        cmp("finite", chunk, sel_w(wx.finite()), sel_p(px.finite()));
        let (mw, mp) = (wx.lt(wy), px.lt(py));
        let (fw, fp) = (wx.finite(), px.finite());
        cmp("and", chunk, sel_w(W::and(mw, fw)), sel_p(P::and(mp, fp)));
        cmp("or", chunk, sel_w(W::or(mw, fw)), sel_p(P::or(mp, fp)));
        cmp("not", chunk, sel_w(W::not(mw)), sel_p(P::not(mp)));
        assert_eq!(W::all(mw), P::all(mp), "{name} all");
        assert_eq!(W::any(mw), P::any(mp), "{name} any");
        assert_eq!(W::all(fw), P::all(fp), "{name} all finite");
    }
    compared
}

#[test]
fn every_lane_type_gives_the_portable_lanes_bits() {
    let xs = inputs();
    let have = Isa::hardware();
    println!("this CPU: {}", have.name());
    #[cfg(target_arch = "x86_64")]
    {
        use afsmc::real::x86;
        if have >= Isa::Avx2 {
            let n = check::<x86::f32x8, Portable<8>>("avx2 f32x8", &xs);
            println!("avx2 f32x8: {n} lane results equal to the portable lanes'");
        } else {
            println!("skipped on this CPU: avx2 f32x8");
        }
        if have >= Isa::Avx512 {
            let n = check::<x86::f32x16, Portable<16>>("avx512 f32x16", &xs);
            println!("avx512 f32x16: {n} lane results equal to the portable lanes'");
        } else {
            println!("skipped on this CPU: avx512 f32x16");
        }
    }
    // The two portable widths agree with each other lane for lane as well.
    let mut v8 = Vec::new();
    let mut v16 = Vec::new();
    for c in xs.chunks_exact(16) {
        let x: Vec<f64> = c.iter().map(|&x| x as f64).collect();
        let p16 = Portable::<16>::from_lanes(&x).sin_cos().0;
        let lo = Portable::<8>::from_lanes(&x[..8]).sin_cos().0;
        let hi = Portable::<8>::from_lanes(&x[8..]).sin_cos().0;
        v16.extend((0..16).map(|l| p16.lane(l)));
        v8.extend((0..8).map(|l| lo.lane(l)).chain((0..8).map(|l| hi.lane(l))));
    }
    assert!(v8.iter().zip(&v16).all(|(a, b)| same(*a, *b)));
}

const STUDY: &str = include_str!("../studies/digital.toml");

/// `n` plants of the digital study (sampled control, quantized and noisy sensors, a
/// differenced velocity), `horizon` seconds, under `kind`.
fn batch(n: usize, horizon: f64, kind: ControllerKind, mode: Option<Mode>) -> Batch {
    let mut study = Study::from_toml(STUDY).unwrap();
    study.sim.horizon = horizon;
    study.sim.steps = (horizon / study.sim.dt).round() as u64;
    if let Some(m) = mode {
        study.sim.mode = m;
    }
    let reference = Arc::new(study.reference().unwrap());
    let plants = study
        .sample_matrix(n)
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let mut c = study.controllers[0].clone();
    c.kind = kind;
    study.batch(&c, plants, reference)
}

#[test]
fn every_instruction_set_steps_a_batch_to_the_same_bits() {
    let have = Isa::hardware();
    let isas: Vec<Isa> = [Isa::Portable, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| {
            let ok = *i <= have;
            if !ok {
                println!("skipped on this CPU: {}", i.name());
            }
            ok
        })
        .collect();
    for (kind, mode) in [
        (ControllerKind::Afsmc, None),
        (ControllerKind::SmcFixed, None),
        (ControllerKind::Afsmc, Some(Mode::Continuous)),
    ] {
        // 21 plants: two full packs of eight and a padded one, one full pack of sixteen and
        // a padded one.
        let b = batch(21, 0.3, kind, mode);
        let mut runs = Vec::new();
        for &isa in &isas {
            for p in [Precision::F32x8, Precision::F32x16, Precision::F32] {
                let m = CpuBackend::new(p).on(isa).run(&b, &|_| {}).unwrap();
                runs.push((format!("{p} on {}", isa.name()), p, format!("{m:?}")));
            }
        }
        // Every lane type and instruction set: one set of bits. The scalar f32 path (libm's
        // sin, cos and exp) is its own, the same on every instruction set.
        for (name, p, got) in &runs {
            let want = runs
                .iter()
                .find(|r| (r.1 == Precision::F32) == (*p == Precision::F32))
                .unwrap();
            assert!(
                *got == want.2,
                "{kind:?} {mode:?}: {name} differs from {}",
                want.0
            );
        }
        println!(
            "{kind:?} {mode:?}: {} runs, two sets of bits (lanes, scalar)",
            runs.len()
        );
    }
}

#[test]
fn an_instruction_set_the_cpu_lacks_is_refused() {
    let b = batch(3, 0.01, ControllerKind::Afsmc, None);
    if Isa::hardware() == Isa::Avx512 {
        println!("skipped: this CPU has every instruction set");
        return;
    }
    let e = CpuBackend::new(Precision::F32x8)
        .on(Isa::Avx512)
        .run(&b, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("this CPU has no avx512"), "{e}");
}

/// `afsmc run` of 40 plants of the digital study at 0.2 s on the CPU into `out`, with
/// `AFSMC_CPU_ISA` set to `isa` when given.
fn run_cli(out: &std::path::Path, isa: Option<&str>) -> std::process::Output {
    let dir = out.parent().unwrap();
    let study = dir.join("small.toml");
    std::fs::write(
        &study,
        STUDY
            .replace("horizon = 2.0", "horizon = 0.2")
            .replace("samples = 200", "samples = 40"),
    )
    .unwrap();
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_afsmc"));
    cmd.args(["run", study.to_str().unwrap(), "--backend", "cpu", "--out"])
        .arg(out);
    if let Some(isa) = isa {
        cmd.env("AFSMC_CPU_ISA", isa);
    }
    cmd.output().unwrap()
}

#[test]
fn afsmc_cpu_isa_picks_the_instructions_and_the_samples_stay() {
    let dir = std::env::temp_dir().join(format!("afsmc-lanes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let native = dir.join("native");
    let o = run_cli(&native, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = std::fs::read(native.join("samples.csv")).unwrap();
    for isa in ["portable", "avx2"] {
        if Isa::parse(isa).unwrap() > Isa::hardware() {
            println!("skipped on this CPU: {isa}");
            continue;
        }
        let out = dir.join(isa);
        let o = run_cli(&out, Some(isa));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = std::fs::read(out.join("samples.csv")).unwrap();
        assert!(
            got == want,
            "samples.csv on {isa} differs from the default run's"
        );
    }
    // A value that is no instruction set, or one this CPU lacks: one line, exit 1, no work.
    let mut bad = vec!["sse9"];
    if Isa::hardware() < Isa::Avx512 {
        bad.push("avx512");
    }
    for isa in bad {
        let out = dir.join(format!("bad-{isa}"));
        let o = run_cli(&out, Some(isa));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("afsmc: AFSMC_CPU_ISA: "), "{err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
