use afsmc::control::ControllerKind;
use afsmc::sim::{run_single, Batch, Mode};
fn main() {
    let dt: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-4);
    for kind in [
        ControllerKind::Afsmc,
        ControllerKind::SmcFuzzy,
        ControllerKind::SmcFixed,
    ] {
        let b = Batch::paper(kind, Mode::Continuous, dt, 10.0).unwrap();
        let t = std::time::Instant::now();
        let (m64, _) = run_single::<f64>(&b, 0, None);
        let el = t.elapsed().as_secs_f64();
        let (m32, _) = run_single::<f32>(&b, 0, None);
        println!("{kind} dt={dt} steps/s f64 {:.3e}", b.steps as f64 / el);
        for (n, v) in m64.all() {
            let w = m32.get(n).unwrap();
            println!(
                "  {n:18} {v:12.5e}  f32 {w:12.5e} rel {:.1e}",
                (w - v).abs() / v.abs().max(1e-300)
            );
        }
        println!(
            "  diverged {:?} theta {:?} mu {}",
            m64.diverged_at, m64.theta, m64.mu
        );
    }
}
