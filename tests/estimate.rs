//! What a run will take, said before it starts: the csv size from a calibration run against
//! the real run's samples.csv, the records counted, and `afsmc run --estimate`, which says it
//! and does no work.

use afsmc::mc::run_study;
use afsmc::run::estimate::{estimate, PEAK_BYTES_PER_RECORD};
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
    assert_eq!(e.peak_bytes, PEAK_BYTES_PER_RECORD * records as f64);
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
