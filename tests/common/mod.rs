//! Helpers shared by the integration tests (each test file that needs one says `mod common;`).

#[allow(dead_code)]
pub mod process;

use afsmc::sim::gpu::{GpuContext, GpuError};
use std::path::PathBuf;
use std::sync::Arc;

/// The binary under test.
#[allow(dead_code)]
pub fn afsmc() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_afsmc"))
}

/// A fresh, empty folder `afsmc-TAG-PID-NAME` in the temp folder (an old one removed).
#[allow(dead_code)]
pub fn tmp(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("afsmc-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The GPU context of the tests: `AFSMC_GPU_ADAPTER` picks the adapter; without one the
/// test prints `SKIPPED` and passes, unless `AFSMC_REQUIRE_GPU=1` (as in CI), where it fails.
#[allow(dead_code)]
pub fn gpu() -> Option<Arc<GpuContext>> {
    let require = std::env::var("AFSMC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    match GpuContext::new(std::env::var("AFSMC_GPU_ADAPTER").ok().as_deref()) {
        Ok(c) => Some(Arc::new(c)),
        Err(GpuError::NoAdapter(m)) => {
            assert!(!require, "no GPU adapter and AFSMC_REQUIRE_GPU=1{m}");
            println!("SKIPPED: no GPU adapter (set AFSMC_REQUIRE_GPU=1 to make this a failure)");
            None
        }
        Err(e) => panic!("GPU context: {e}"),
    }
}
