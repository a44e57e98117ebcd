//! The velocity trackers of the sensor stage (`plant.velocity = "alpha-beta" | "levant" |
//! "observer"`) against what theory says they give: a sine through a 16-bit encoder with one
//! quantum of Gaussian noise, fed tick by tick to `sim::digital::measure` (the function the
//! CPU step calls), the estimate's error against the true velocity.
//!
//! - α-β: the error is the linear tracker's steady-state response to the sine (its transfer
//!   function, computed here from the recursion) plus its noise gain `2β²/(T²α(4 − 2α − β))`
//!   (Kalata) times the measurement variance `σ² + Δ²/12`; the closed form is checked against
//!   the impulse response's sum of squares.
//! - observer: given the torque that moves the arm along the sine, the model removes the lag
//!   and only the noise term is left.
//! - Levant: the differentiator's accuracy laws: the error of exact samples scales with
//!   `L·T`, the error under noise of size `ε` with `√(ε L)`.
//!
//! The trackers' GPU twin is compared with the CPU in `tests/parity/digital.rs`, their study keys
//! in `tests/digital.rs`.

use afsmc::control::Gains;
use afsmc::model::digital::{alpha_beta_of_bandwidth, kalman_beta, VelocityEstimate};
use afsmc::model::kinematics::RefSample;
use afsmc::model::{Plant, PlantSpec, Pose};
use afsmc::sim::digital::measure;
use afsmc::sim::State;

const COUNTS: f64 = 65536.0;

/// The reference at rest at q_d = 0: the deviations are the joint angles.
fn at_rest() -> RefSample<f64> {
    RefSample {
        q: [0.0; 2],
        qd: [0.0; 2],
        qdd: [0.0; 2],
        trig: [0.0, 1.0, 0.0, 1.0],
        q_lo: [0.0; 2],
        qd_diff: [0.0; 2],
    }
}

/// The joint motion: `q_i = a_i sin(ω t + φ_i)` and its derivatives.
#[derive(Clone, Copy)]
struct Sine {
    a: [f64; 2],
    w: f64,
    phi: [f64; 2],
}

impl Sine {
    fn q(&self, t: f64) -> [f64; 2] {
        [0, 1].map(|i| self.a[i] * (self.w * t + self.phi[i]).sin())
    }
    fn qd(&self, t: f64) -> [f64; 2] {
        [0, 1].map(|i| self.a[i] * self.w * (self.w * t + self.phi[i]).cos())
    }
    fn qdd(&self, t: f64) -> [f64; 2] {
        [0, 1].map(|i| -self.a[i] * self.w * self.w * (self.w * t + self.phi[i]).sin())
    }
}

/// A 3 Hz sine, 0.3 and 0.2 rad on the two joints.
const SINE: Sine = Sine {
    a: [0.3, 0.2],
    w: 2.0 * std::f64::consts::PI * 3.0,
    phi: [0.0, 1.0],
};

struct Setup {
    velocity: VelocityEstimate,
    bandwidth: f64,
    lipschitz: f64,
    counts: f64,
    sigma: f64,
    t: f64,
}

/// The velocity error `v̂ − q̇` of joint 0 and 1 at every tick after `warm` seconds of a
/// `secs` run; the observer is handed the torque of the controller's model along the sine at
/// each period's midpoint (the held torque it predicts with).
fn errors(s: &Setup, sine: Sine, secs: f64, warm: f64) -> Vec<[f64; 2]> {
    let mut spec = PlantSpec::paper();
    let d = &mut spec.digital;
    d.velocity = s.velocity;
    d.vel_bandwidth = s.bandwidth;
    d.vel_lipschitz = s.lipschitz;
    d.counts = [s.counts; 2];
    d.noise_q = [s.sigma; 2];
    d.noise_key = afsmc::sim::noise::key(2026, 7);
    spec.validate("plant").expect("a valid plant");
    let plant: Plant<f64> = spec.to_at(s.t);
    let gains: Gains<f64> =
        afsmc::control::GainSpec::paper_defaults().to(spec.arm.dyn_coeffs().to());
    let mut st = State::initial(&plant, &gains);
    let r = at_rest();
    let ticks = (secs / s.t).round() as u32;
    let mut out = Vec::new();
    for k in 0..ticks {
        let t = k as f64 * s.t;
        if k > 0 {
            // The torque applied over the last period [t − T, t), at its midpoint.
            let tm = t - 0.5 * s.t;
            let (q, qd, qdd) = (sine.q(tm), sine.qd(tm), sine.qdd(tm));
            st.held = gains.model.torque(&Pose::new(q), qd, qd, qdd);
        }
        let m = measure(&plant, &gains, &st, &r, sine.q(t), sine.qd(t), k);
        st.meas_prev = m.em;
        st.vel_filt = m.v;
        if t >= warm {
            let v = sine.qd(t);
            out.push([m.v[0] - v[0], m.v[1] - v[1]]);
        }
    }
    out
}

/// A linear tracker at bandwidth `fb` on the 16-bit encoder with one quantum of noise, 10 kHz.
fn on_the_encoder(velocity: VelocityEstimate, fb: f64) -> Setup {
    Setup {
        velocity,
        bandwidth: fb,
        lipschitz: 0.0,
        counts: COUNTS,
        sigma: std::f64::consts::TAU / COUNTS,
        t: 1e-4,
    }
}

/// The theory of [`on_the_encoder`] at `fb` on [`SINE`]: the velocity lag per radian of
/// amplitude, and the RMS noise the tracker passes (its noise gain times the measurement
/// variance `σ² + Δ²/12`, σ = Δ).
fn on_the_encoder_theory(fb: f64) -> (f64, f64) {
    let s = on_the_encoder(VelocityEstimate::AlphaBeta, fb);
    let (a, b) = alpha_beta_of_bandwidth(fb, s.t);
    let (lag, gain) = linear_theory(a, b, s.t, SINE.w);
    let quantum = std::f64::consts::TAU / COUNTS;
    (lag, (gain * quantum * quantum * (1.0 + 1.0 / 12.0)).sqrt())
}

fn rms(e: &[[f64; 2]], j: usize) -> f64 {
    (e.iter().map(|x| x[j] * x[j]).sum::<f64>() / e.len() as f64).sqrt()
}

fn max_abs(e: &[[f64; 2]], j: usize) -> f64 {
    e.iter().map(|x| x[j].abs()).fold(0.0, f64::max)
}

/// `(α, β)` of a linear tracker at the period `t`, the amplitude of its steady-state
/// velocity error on a unit-amplitude sine of frequency `w` (from the recursion
/// `x_k = (I − K H) F x_{k−1} + K y_k`, `F = [[1, T], [0, 1]]`, `K = (α, β/T)`), and its
/// velocity noise gain as the impulse response's sum of squares.
fn linear_theory(alpha: f64, beta: f64, t: f64, w: f64) -> (f64, f64) {
    // A_c = (I − K H) F.
    let k = [alpha, beta / t];
    let a = [[1.0 - k[0], t * (1.0 - k[0])], [-k[1], 1.0 - k[1] * t]];
    // Steady state of y_k = Re(Y e^{iωkT}), Y = −i (a sine): x = (zI − A)^{-1} z K Y.
    let (c, s) = ((w * t).cos(), (w * t).sin());
    type C = (f64, f64);
    let mul = |x: C, y: C| (x.0 * y.0 - x.1 * y.1, x.0 * y.1 + x.1 * y.0);
    let sub = |x: C, y: C| (x.0 - y.0, x.1 - y.1);
    let div = |x: C, y: C| {
        let n = y.0 * y.0 + y.1 * y.1;
        ((x.0 * y.0 + x.1 * y.1) / n, (x.1 * y.0 - x.0 * y.1) / n)
    };
    let z: C = (c, s);
    let m = [
        [sub(z, (a[0][0], 0.0)), (-a[0][1], 0.0)],
        [(-a[1][0], 0.0), sub(z, (a[1][1], 0.0))],
    ];
    let det = sub(mul(m[0][0], m[1][1]), mul(m[0][1], m[1][0]));
    let y: C = (0.0, -1.0);
    let b = [mul(mul(z, (k[0], 0.0)), y), mul(mul(z, (k[1], 0.0)), y)];
    // Cramer: the velocity component.
    let xv = div(sub(mul(m[0][0], b[1]), mul(m[1][0], b[0])), det);
    // The true velocity of sin(ωt) is Re(ω e^{iωt}).
    let lag = ((xv.0 - w).powi(2) + xv.1 * xv.1).sqrt();
    // Noise gain: Σ h_k², h the velocity response to a unit impulse of the measurement.
    let mut x = [k[0], k[1]];
    let mut gain = x[1] * x[1];
    for _ in 0..2_000_000 {
        x = [
            a[0][0] * x[0] + a[0][1] * x[1],
            a[1][0] * x[0] + a[1][1] * x[1],
        ];
        gain += x[1] * x[1];
        if x[1].abs() < 1e-14 * k[1] {
            break;
        }
    }
    (lag, gain)
}

#[test]
fn alpha_beta_gains_of_a_bandwidth_are_the_kalman_tracker_and_its_noise_gain_is_kalatas() {
    let t = 1e-4;
    for fb in [5.0, 20.0, 100.0, 1000.0] {
        let (a, b) = alpha_beta_of_bandwidth(fb, t);
        assert!(
            (b - kalman_beta(a)).abs() < 1e-12,
            "fb {fb}: β {b} vs Kalman {}",
            kalman_beta(a)
        );
        let closed = 2.0 * b * b / (t * t * a * (4.0 - 2.0 * a - b));
        let (_, summed) = linear_theory(a, b, t, 1.0);
        assert!(
            (summed / closed - 1.0).abs() < 1e-6,
            "fb {fb}: Σh² {summed} vs closed form {closed}"
        );
    }
    // For ωT ≪ 1 the poles are a Butterworth pair at ω_b (ζ = 1/√2), and the velocity
    // estimate is `ω_b² s / (s² + 2ζω_b s + ω_b²)` of the position: on a slow sine its error
    // is first order, `2ζ (ω/ω_b)` of the velocity amplitude (the position's is second order).
    let (a, b) = alpha_beta_of_bandwidth(20.0, t);
    let w = 2.0 * std::f64::consts::PI * 1.0;
    let (lag, _) = linear_theory(a, b, t, w);
    let wb = 2.0 * std::f64::consts::PI * 20.0;
    let approx = w * std::f64::consts::SQRT_2 * (w / wb);
    assert!(
        (lag / approx - 1.0).abs() < 0.05,
        "lag {lag} vs 2ζ(ω/ω_b)·ω = {approx}"
    );
}

#[test]
fn alpha_beta_on_a_quantized_noisy_sine_has_the_error_of_its_transfer_function_and_noise_gain() {
    let sine = SINE;
    for fb in [20.0, 80.0] {
        let e = errors(
            &on_the_encoder(VelocityEstimate::AlphaBeta, fb),
            sine,
            2.0,
            0.5,
        );
        let (lag, noise) = on_the_encoder_theory(fb);
        for j in 0..2 {
            let want = ((lag * sine.a[j]).powi(2) / 2.0 + noise * noise).sqrt();
            let got = rms(&e, j);
            println!(
                "alpha-beta {fb} Hz joint {j}: rms error {got:.4e} rad/s, theory {want:.4e} (lag {:.3e}, noise {noise:.3e})",
                lag * sine.a[j] / 2f64.sqrt(),
            );
            assert!(
                (got / want - 1.0).abs() < 0.1,
                "{fb} Hz joint {j}: {got} vs theory {want}"
            );
        }
    }
}

#[test]
fn the_observer_removes_the_trackers_lag_given_the_applied_torque() {
    let fb = 20.0;
    let run = |velocity| errors(&on_the_encoder(velocity, fb), SINE, 2.0, 0.5);
    let obs = run(VelocityEstimate::Observer);
    let ab = run(VelocityEstimate::AlphaBeta);
    let (_, noise) = on_the_encoder_theory(fb);
    for j in 0..2 {
        let (o, x) = (rms(&obs, j), rms(&ab, j));
        println!("joint {j}: observer {o:.4e}, alpha-beta {x:.4e}, noise alone {noise:.4e} rad/s");
        assert!(
            (o / noise - 1.0).abs() < 0.1,
            "joint {j}: observer {o} vs the noise term {noise}"
        );
        assert!(x > 20.0 * o, "joint {j}: alpha-beta {x} vs observer {o}");
    }
}

#[test]
fn levant_error_scales_with_l_t_on_exact_samples_and_with_the_root_of_the_noise() {
    let sine = SINE;
    // L: twice the largest |q̈|.
    let l = 2.0 * sine.a[0] * sine.w * sine.w;
    let setup = |t: f64, counts: f64, sigma: f64| Setup {
        velocity: VelocityEstimate::Levant,
        bandwidth: 0.0,
        lipschitz: l,
        counts,
        sigma,
        t,
    };
    // Exact samples: the error is of the order of L·T, and a period 4× as long gives an
    // error about 4× as large.
    let fine = max_abs(&errors(&setup(1e-4, 0.0, 0.0), sine, 1.0, 0.3), 0);
    let coarse = max_abs(&errors(&setup(4e-4, 0.0, 0.0), sine, 1.0, 0.3), 0);
    println!(
        "levant exact samples: max error {fine:.3e} at T = 0.1 ms ({:.2} L·T), {coarse:.3e} at 0.4 ms ({:.2} L·T)",
        fine / (l * 1e-4),
        coarse / (l * 4e-4)
    );
    let ratio = coarse / fine;
    assert!((2.5..6.0).contains(&ratio), "L·T scaling: ratio {ratio}");
    assert!(
        fine < 3.0 * l * 1e-4,
        "max error {fine} vs L·T = {}",
        l * 1e-4
    );
    // Noise of size ε: the error grows like √(ε L), 16× the noise about 4× the error.
    let small = rms(&errors(&setup(1e-4, 0.0, 1e-4), sine, 1.0, 0.3), 0);
    let large = rms(&errors(&setup(1e-4, 0.0, 1.6e-3), sine, 1.0, 0.3), 0);
    println!(
        "levant under noise: rms error {small:.3e} (σ = 1e-4: {:.2} √(σL)), {large:.3e} (σ = 1.6e-3: {:.2} √(σL))",
        small / (1e-4 * l).sqrt(),
        large / (1.6e-3 * l).sqrt()
    );
    let ratio = large / small;
    assert!((2.8..5.0).contains(&ratio), "√ε scaling: ratio {ratio}");
}
