//! `sim::stop`: a stop requested while a batch runs ends it within a pack of plants (CPU) or
//! a dispatch (GPU) with `SimError::Interrupted`, and after `stop::clear` the same backend
//! runs normally. (The Python module's Ctrl-C goes through this; tests/python/ checks that
//! end.) One test in a binary of its own: the request is process-wide.

mod common;

use afsmc::control::ControllerKind;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{stop, Backend, SimError};
use std::time::{Duration, Instant};

/// Run `batch` on `be`, asking for a stop after `after`; returns the result and how long
/// the run took past the request.
fn interrupted(
    be: &dyn Backend,
    batch: &afsmc::sim::Batch,
    after: Duration,
) -> (Result<Vec<afsmc::sim::Metrics>, SimError>, Duration) {
    let asked = std::sync::Mutex::new(None);
    let r = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(after);
            *asked.lock().unwrap() = Some(Instant::now());
            stop::request();
        });
        be.run(batch, &|_| {})
    });
    let late = asked
        .lock()
        .unwrap()
        .map_or(Duration::ZERO, |t| t.elapsed());
    stop::clear();
    (r, late)
}

#[test]
fn a_stop_ends_the_batch_and_clearing_it_lets_batches_run() {
    // 4096 plants × 100 000 steps: about 20 s on two cores, if nothing stopped it.
    let long = afsmc::bench::bench_batch(4096, 100_000, ControllerKind::Afsmc).unwrap();
    let short = afsmc::bench::bench_batch(16, 200, ControllerKind::Afsmc).unwrap();
    for p in [Precision::simd(), Precision::F32, Precision::F64] {
        let be = CpuBackend::new(p);
        let (r, late) = interrupted(&be, &long, Duration::from_millis(300));
        assert!(matches!(r, Err(SimError::Interrupted)), "{p}: {r:?}");
        assert!(
            late < Duration::from_secs(3),
            "{p}: stopped {late:?} after the request"
        );
        assert_eq!(be.run(&short, &|_| {}).unwrap().len(), 16, "{p}");
    }
    let Some(ctx) = common::gpu() else { return };
    let be = afsmc::sim::gpu::GpuBackend::new(ctx);
    let long = afsmc::bench::bench_batch(1024, 100_000, ControllerKind::Afsmc).unwrap();
    let (r, late) = interrupted(&be, &long, Duration::from_millis(300));
    assert!(matches!(r, Err(SimError::Interrupted)), "gpu: {r:?}");
    assert!(
        late < Duration::from_secs(10),
        "gpu: stopped {late:?} after the request"
    );
    assert_eq!(be.run(&short, &|_| {}).unwrap().len(), 16, "gpu");
}
