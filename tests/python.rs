//! The Python tests (tests/python/, pytest): afsmc's Sobol indices against SALib's on the
//! same design, SALib's design run through `afsmc simulate`, and the Python module
//! (python/: run, load, simulate, trace, errors, Ctrl-C) against the command line and
//! itself. They need a Python with SALib, pandas and pytest (`AFSMC_PYTHON`, default
//! `python3`), and for the module's tests the module installed in it (`pip install
//! ./python`, which builds it from this tree: install it again after a change to the Rust
//! code). Without them the tests say they were skipped, unless `AFSMC_REQUIRE_PYTHON=1` (CI,
//! which installs them) makes that a failure.

use std::process::Command;

#[test]
fn python_peer_tests() {
    let required = std::env::var("AFSMC_REQUIRE_PYTHON").as_deref() == Ok("1");
    let py = std::env::var("AFSMC_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&py)
        .args(["-c", "import SALib, pandas, pytest"])
        .output();
    if !matches!(&probe, Ok(o) if o.status.success()) {
        let why = match &probe {
            Ok(o) => String::from_utf8_lossy(&o.stderr).trim().to_string(),
            Err(e) => e.to_string(),
        };
        assert!(
            !required,
            "AFSMC_REQUIRE_PYTHON=1 but {py} lacks SALib/pandas/pytest: {why}"
        );
        println!(
            "skipped: {py} lacks SALib, pandas or pytest ({why}); pip install SALib pandas pytest"
        );
        return;
    }
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python");
    let o = Command::new(&py)
        // -rs: the reason of each skip in the output.
        .args(["-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", dir])
        .env("AFSMC", env!("CARGO_BIN_EXE_afsmc"))
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{text}");
    // pytest's exit code 5: it collected no tests, which here means they went missing.
    assert_ne!(
        o.status.code(),
        Some(5),
        "pytest collected no tests in {dir}"
    );
    assert!(o.status.success(), "pytest failed:\n{text}");
}
