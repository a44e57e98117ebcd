//! CMA-ES on functions with a known minimum, away from any simulator: the sphere, an
//! ill-conditioned ellipsoid, a noisy sphere and a minimum beyond a bound of the cube.

use super::*;

/// Run `gens` generations on `f` (evaluated at the clipped offspring) from `x0`; the seed of
/// generation `g` is `seed + g`. Returns the state and, per generation, the best value.
fn minimize(
    f: &mut dyn FnMut(&[f64]) -> f64,
    x0: &[f64],
    lambda: usize,
    gens: usize,
    seed: u64,
) -> (Cmaes, Vec<f64>) {
    let mut es = Cmaes::new(x0, SIGMA0, lambda);
    let mut best = vec![];
    for g in 0..gens {
        let xs = es.ask(seed + g as u64);
        let fs: Vec<f64> = xs.iter().map(|x| f(&clip(x))).collect();
        let mut order: Vec<usize> = (0..xs.len()).collect();
        order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
        best.push(fs[order[0]]);
        let ranked = penalized_order(&xs, &order, es.sigma());
        es.tell(&xs, &ranked);
    }
    (es, best)
}

const CENTRE: [f64; 4] = [0.3, 0.7, 0.45, 0.6];

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn default_parameters_are_the_tutorials() {
    // n = 4, λ = 8 (the tutorial's default population for n = 4): μ = 4, μ_eff ≈ 2.6.
    let es = Cmaes::new(&[0.5; 4], SIGMA0, 8);
    assert_eq!((es.lambda(), es.mu()), (8, 4));
    let w: Vec<f64> = (1..=4).map(|i| (4.5f64).ln() - (i as f64).ln()).collect();
    let s: f64 = w.iter().sum();
    let mueff = s * s / w.iter().map(|x| x * x).sum::<f64>();
    assert!((es.mueff - mueff).abs() < 1e-12 && (es.mueff - 2.60018).abs() < 1e-5);
    assert!((es.cs - (mueff + 2.0) / (4.0 + mueff + 5.0)).abs() < 1e-15);
    assert!((es.c1 - 2.0 / (5.3f64.powi(2) + mueff)).abs() < 1e-15);
    assert!((es.chi_n - 2.0 * (1.0 - 1.0 / 16.0 + 1.0 / 336.0)).abs() < 1e-15);
    assert!((es.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
}

#[test]
fn converges_on_a_shifted_sphere() {
    let mut f = |x: &[f64]| x.iter().zip(CENTRE).map(|(a, c)| (a - c).powi(2)).sum();
    let (es, best) = minimize(&mut f, &[0.5; 4], 8, 120, 7);
    let d = dist(&es.mean(), &CENTRE);
    assert!(d < 1e-6, "mean {:?} at {d} from the minimum", es.mean());
    assert!(best[119] < 1e-12, "best {}", best[119]);
    let hit = best.iter().position(|b| *b < 1e-8);
    assert!(
        hit.is_some_and(|g| g < 80),
        "f < 10⁻⁸ first at generation {hit:?}"
    );
    // Step-size adaptation: σ shrank by orders of magnitude with the distance.
    assert!(es.sigma() < 1e-5, "σ = {}", es.sigma());
    // Deterministic from the seed.
    let (again, _) = minimize(&mut f, &[0.5; 4], 8, 120, 7);
    assert_eq!(again.mean(), es.mean());
    assert_eq!(again.sigma(), es.sigma());
}

#[test]
fn learns_the_axes_of_an_ill_conditioned_ellipsoid() {
    // Condition number 10⁴: coordinate i weighs 10^(4i/3).
    let scale: Vec<f64> = (0..4).map(|i| 10f64.powf(4.0 * i as f64 / 3.0)).collect();
    let mut f = |x: &[f64]| {
        x.iter()
            .zip(CENTRE)
            .zip(&scale)
            .map(|((a, c), s)| s * (a - c).powi(2))
            .sum()
    };
    let (es, best) = minimize(&mut f, &[0.5; 4], 8, 300, 21);
    let d = dist(&es.mean(), &CENTRE);
    assert!(d < 1e-5, "mean {:?} at {d}", es.mean());
    assert!(best[299] < 1e-10, "best {}", best[299]);
    // C approaches the inverse Hessian: diag(C) ∝ 1/scale, so C₀₀/C₃₃ ≈ 10⁴.
    let c = es.covariance();
    let ratio = c[(0, 0)] / c[(3, 3)];
    assert!(
        (1e3..1e5).contains(&ratio),
        "C₀₀/C₃₃ = {ratio} (the Hessian's ratio is 10⁴)"
    );
}

#[test]
fn gets_close_on_a_noisy_sphere() {
    // Additive Gaussian noise of sd 10⁻³ on values that are 0.04 at the start.
    let mut rng = StdRng::seed_from_u64(99);
    let mut f = |x: &[f64]| {
        let v: f64 = x.iter().zip(CENTRE).map(|(a, c)| (a - c).powi(2)).sum();
        v + 1e-3 * rng.sample::<f64, _>(StandardNormal)
    };
    let (es, _) = minimize(&mut f, &[0.5; 4], 12, 80, 3);
    let d = dist(&es.mean(), &CENTRE);
    // The noise floor: f differences below ~10⁻³ are noise, i.e. ‖x − c‖ ≈ 0.03.
    assert!(d < 0.05, "mean {:?} at {d}", es.mean());
    assert!(d < 0.25 * dist(&[0.5; 4], &CENTRE), "{d}");
}

#[test]
fn a_minimum_beyond_a_bound_is_found_on_the_bound_and_the_mean_stays_near_it() {
    // The unconstrained minimum has x₀ = 1.4: in the cube it is at x₀ = 1.
    let c = [1.4, 0.5, 0.3, 0.6];
    let mut f = |x: &[f64]| x.iter().zip(c).map(|(a, c)| (a - c).powi(2)).sum();
    let (es, _) = minimize(&mut f, &[0.5; 4], 8, 150, 5);
    let m = es.mean();
    assert!(clip(&m)[0] > 1.0 - 1e-4, "mean {m:?}");
    // The penalty holds the mean within a few σ of the face instead of letting it drift.
    assert!(
        m[0] < 1.0 + 5.0 * es.sigma() + 1e-9,
        "mean {m:?}, σ {}",
        es.sigma()
    );
    assert!(dist(&m[1..], &c[1..]) < 1e-4, "mean {m:?}");
}

#[test]
fn the_penalty_ranks_an_offspring_outside_behind_the_ones_inside() {
    let xs = vec![vec![1.5, 0.5], vec![0.5, 0.5], vec![0.9, 0.9]];
    // By value the outside one is best; 0.5 outside at σ = 0.3 costs 3·2.8 ranks.
    assert_eq!(penalized_order(&xs, &[0, 1, 2], 0.3), vec![1, 2, 0]);
    // Inside the cube there is no penalty: the order is kept.
    assert_eq!(penalized_order(&xs[1..], &[1, 0], 0.3), vec![1, 0]);
    assert_eq!(clip(&xs[0]), vec![1.0, 0.5]);
}
