//! What a run will take, said before it starts: the csv size from a calibration run against
//! the real run's samples.csv, the records counted, and `afsmc run --estimate`, which says it
//! and does no work.

use afsmc::mc::run_study;
use afsmc::mc::store::{resident_metrics, store_of, Keep};
use afsmc::run::estimate::{estimate, peak_bytes, store_bytes, BASE_BYTES};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::Study;

/// studies/digital.toml (two controllers, eight noise replicates) over 0.05 s.
fn study() -> Study {
    let src = include_str!("../studies/digital.toml").replace("horizon = 2.0", "horizon = 0.05");
    Study::from_toml(&src).unwrap()
}

#[test]
fn the_csv_estimate_is_the_real_runs_size_within_10_percent() {
    let mut s = study();
    let n = 40;
    s.samples = n;
    let be = CpuBackend::new(Precision::F32x8);
    let e = estimate(&s, n, &be).unwrap();
    let records = (n * s.replicates * s.controllers.len()) as u64;
    assert_eq!(e.records, records);
    assert_eq!(e.plant_steps, records as f64 * s.sim.steps as f64);
    assert_eq!(e.peak_bytes, peak_bytes(&s, n));
    assert!(e.rate > 0.0 && e.seconds > 0.0);
    let run = run_study(&s, n, &be, &|_, _| {}).unwrap();
    let csv = afsmc::results::samples::samples_csv(&s, &run);
    let body = csv.len() - afsmc::results::samples::samples_csv_header(&s).len();
    let r = e.csv_bytes / body as f64;
    println!(
        "{records} records: csv estimated {:.0} B, written {body} B (ratio {r:.3})",
        e.csv_bytes
    );
    assert!((r - 1.0).abs() < 0.1, "ratio {r}");
}

#[test]
fn the_store_estimate_is_what_a_store_holds() {
    let mut s = study();
    let n = 30;
    s.samples = n;
    let be = CpuBackend::new(Precision::F32);
    let run = run_study(&s, n, &be, &|_, _| {}).unwrap();
    let all = store_of(&s, &run, 0, &Keep::All).unwrap();
    assert_eq!(all.resident_bytes() as f64, store_bytes(&s, n));
    // Past the spill threshold only the resident metrics stay.
    let dir = std::env::temp_dir().join(format!("afsmc-estimate-spill-{}", std::process::id()));
    let resident = resident_metrics(&s);
    let spilled = store_of(
        &s,
        &run,
        0,
        &Keep::Spill {
            dir,
            resident: resident.clone(),
        },
    )
    .unwrap();
    let records = (n * s.replicates * s.controllers.len()) as f64;
    let varying = s.varying().len() as f64;
    assert_eq!(
        spilled.resident_bytes() as f64,
        records * (1.0 + 8.0 * resident.len() as f64) + n as f64 * 8.0 * varying
    );
}

#[test]
fn the_peak_of_a_long_run_is_bounded_by_its_chunk_and_its_store() {
    // paper-mc at 100 steps: 10⁷ samples hold a chunk of 2¹⁸ records and the resident
    // columns, not 10⁷ records whole (measured: 0.74 GB at 10⁶, 2.02 GB at 10⁷, where the
    // records whole took 2.52 GB at 10⁶).
    let s = Study::from_toml(
        &include_str!("../studies/paper-mc.toml").replace("horizon = 10.0", "horizon = 0.01"),
    )
    .unwrap();
    let (p6, p7) = (peak_bytes(&s, 1_000_000), peak_bytes(&s, 10_000_000));
    println!("paper-mc at 100 steps: peak about {p6:.3e} B at 10⁶ samples, {p7:.3e} B at 10⁷");
    assert!((p6 / 0.74e9 - 1.0).abs() < 0.1, "{p6}");
    assert!((p7 / 2.02e9 - 1.0).abs() < 0.1, "{p7}");
    // Ten times the samples, well under ten times the memory: the chunk does not grow.
    assert!(p7 - BASE_BYTES < 5.0 * (p6 - BASE_BYTES), "{p6} {p7}");
    assert!(store_bytes(&s, 10_000_000) < p7);
}

#[test]
fn run_estimate_says_it_and_does_no_work() {
    let d = std::env::temp_dir().join(format!("afsmc-estimate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("s.toml");
    std::fs::write(
        &p,
        include_str!("../studies/digital.toml").replace("horizon = 2.0", "horizon = 0.05"),
    )
    .unwrap();
    let out = d.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afsmc"))
        .args([
            "run",
            p.to_str().unwrap(),
            "--samples",
            "5000",
            "--estimate",
        ])
        .args(["--backend", "cpu", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // 5000 samples × 8 replicates × 2 controllers.
    assert!(err.contains("this run holds 80000 records"), "{err}");
    assert!(
        err.contains("samples.csv about ") && err.contains("peak memory about "),
        "{err}"
    );
    assert!(err.contains("on cpu-"), "{err}");
    assert!(!out.exists(), "--estimate wrote {}", out.display());
    let _ = std::fs::remove_dir_all(&d);
}
