//! The structs shared with the kernel have the same size and field offsets on both sides:
//! the Rust `#[repr(C)]` layout against the layout naga computes for the WGSL struct of the
//! same name. No adapter needed.

use afsmc::control::Gains;
use afsmc::model::kinematics::RefSample;
use afsmc::model::{Dyn, Plant};
use afsmc::sim::gpu::{layout::Params, shader_source, validate_shader};
use afsmc::sim::State;
use std::mem::{offset_of, size_of};
use wgpu::naga;

/// `(size, [(field, offset)])` of the WGSL struct `name`.
fn wgsl_layout(name: &str) -> (u32, Vec<(String, u32)>) {
    let module = validate_shader(shader_source()).expect("shader validates");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layouts");
    for (h, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                assert_eq!(layouter[h].size, *span);
                let fields = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (*span, fields);
            }
        }
    }
    panic!("no struct {name} in the shader");
}

fn check(name: &str, size: usize, rust: &[(&str, usize)]) {
    let (wsize, wfields) = wgsl_layout(name);
    assert_eq!(
        wsize as usize, size,
        "{name}: WGSL size {wsize} vs Rust {size}"
    );
    let wnames: Vec<&str> = wfields.iter().map(|(n, _)| n.as_str()).collect();
    let rnames: Vec<&str> = rust.iter().map(|(n, _)| *n).collect();
    assert_eq!(wnames, rnames, "{name}: field names/order differ");
    for ((wn, wo), (rn, ro)) in wfields.iter().zip(rust) {
        assert_eq!(
            *wo as usize, *ro,
            "{name}.{rn}: WGSL offset {wo} vs Rust {ro} ({wn})"
        );
    }
    // No padding on the Rust side: the size is the sum of the fields, all f32/u32.
    assert_eq!(size % 4, 0);
    println!("{name}: {size} bytes, {} fields, layouts agree", rust.len());
}

macro_rules! fields {
    ($t:ty; $($f:ident),* $(,)?) => {
        &[$((stringify!($f), offset_of!($t, $f))),*]
    };
}

#[test]
fn dyn_layout() {
    check(
        "Dyn",
        size_of::<Dyn<f32>>(),
        fields!(Dyn<f32>; p1, p2, p3, ga, gb),
    );
}

#[test]
fn plant_layout() {
    check(
        "Plant",
        size_of::<Plant<f32>>(),
        fields!(Plant<f32>; dynamics, viscous, coulomb, coulomb_vs, dist_amp, dist_freq,
            dist_phase, e0, ed0, tau_max, sat_level, rate_step, quantum, inv_quantum,
            quantum_lo, noise_q, noise_qd, vel_kind, inv_t_ctrl, vel_alpha, t_ctrl, est_ge, est_gv,
            delay, noise_key,
            // Loads
            bias, step_load, step_time, carry, pick_time, drop_time, tone_count, tone_rms,
            tone_freq, tone_shape, tone_phase,
            // The real robot's lengths
            dl),
    );
}

#[test]
fn gains_layout() {
    check(
        "Gains",
        size_of::<Gains<f32>>(),
        fields!(Gains<f32>; model, lambda, a, k, centres, inv_sigma, theta0, eta, gamma, eps,
            mu0,
            // Equally spaced sets
            fz_fast, fz_rate, fz_c1, fz_c2,
            // Adaptation options
            dead_zone, leakage, mu_max, theta_max),
    );
}

#[test]
fn state_layout() {
    check(
        "State",
        size_of::<State<f32>>(),
        fields!(State<f32>; y, held, prev_tau, rev_last, flips, diverged, t_div, max, sum_hi, sum_lo, sq_hi,
            sq_lo, dist, meas_prev, vel_filt, delay_line),
    );
}

#[test]
fn ref_sample_layout() {
    check(
        "RefSample",
        size_of::<RefSample<f32>>(),
        fields!(RefSample<f32>; q, qd, qdd, trig, q_lo, qd_diff),
    );
}

#[test]
fn params_layout() {
    check(
        "Params",
        size_of::<Params>(),
        fields!(Params; kind, every, dt, half_dt, sixth_dt, t_ctrl, l1, l2, e_max, ed_max, k0,
            nsteps, n_plants, per_plant_gains, canary_loops, _pad1),
    );
    // Uniform buffers want a multiple of 16 bytes.
    assert_eq!(size_of::<Params>() % 16, 0);
}

#[test]
fn workgroup_size_is_substituted_and_validates() {
    let src = afsmc::sim::gpu::shader_with_workgroup_size(128);
    assert!(src.contains("const WORKGROUP_SIZE: u32 = 128u;"));
    assert!(!src.contains("const WORKGROUP_SIZE: u32 = 64u;"));
    let module = validate_shader(&src).expect("rewritten shader validates");
    let ep = module
        .entry_points
        .iter()
        .find(|e| e.name == "main")
        .unwrap();
    assert_eq!(ep.workgroup_size, [128, 1, 1]);
}

#[test]
fn shader_constants_match() {
    // The constants the kernel hard-codes are the library's.
    let src = shader_source();
    let has = |s: &str| assert!(src.contains(s), "shader lacks `{s}`");
    has(&format!("const NSETS: u32 = {}u;", afsmc::control::NSETS));
    has(&format!("const NY: u32 = {}u;", afsmc::sim::NY));
    has(&format!("const NQ: u32 = {}u;", afsmc::sim::NQ));
    has(&format!(
        "const MAX_DELAY: u32 = {}u;",
        afsmc::model::digital::MAX_DELAY
    ));
    has(&format!(
        "const Q_SAT1: u32 = {}u;",
        afsmc::sim::metrics::q::SAT1
    ));
    has(&format!(
        "const Q_SAT2: u32 = {}u;",
        afsmc::sim::metrics::q::SAT2
    ));
    has(&format!(
        "const MAX_TONES: u32 = {}u;",
        afsmc::model::MAX_TONES
    ));
    has(&format!(
        "tone_freq: array<f32, {}>,",
        afsmc::model::MAX_TONES
    ));
    has(&format!("const BLOCK: u32 = {}u;", afsmc::sim::BLOCK));
    has(&format!(
        "const WORKGROUP_SIZE: u32 = {}u;",
        afsmc::sim::gpu::WORKGROUP_SIZE
    ));
    use afsmc::control::ControllerKind as K;
    has(&format!(
        "const KIND_SMC_FIXED: u32 = {}u;",
        K::SmcFixed.code()
    ));
    has(&format!(
        "const KIND_SMC_FUZZY: u32 = {}u;",
        K::SmcFuzzy.code()
    ));
    has(&format!("const KIND_AFSMC: u32 = {}u;", K::Afsmc.code()));
}

// ---- the per-plant step counts the host checks after every dispatch.

#[test]
fn progress_layout() {
    use afsmc::sim::gpu::layout::Progress;
    check(
        "Progress",
        size_of::<Progress>(),
        fields!(Progress; steps, alive, intact),
    );
    assert_eq!(size_of::<Progress>(), 12);
}
