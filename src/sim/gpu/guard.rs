//! The host's guard against a dispatch that did not do what it was asked.
//!
//! Mesa's software rasterizers (llvmpipe for GL, lavapipe for Vulkan, both built on
//! gallivm) end every loop of a shader invocation once 65535 loop iterations of that
//! invocation have run, all loops together (`LP_MAX_TGSI_LOOP_ITERATIONS`, a guard against
//! infinite loops: `lp_exec_endloop` in `gallivm/lp_bld_ir_common.c` decrements one counter
//! per function and stops looping at 0). The kernel's chunk loop runs one iteration per RK4
//! step, and the driver's inner loops that it does not unroll count too, so one dispatch of
//! llvmpipe GL stops after 4096 steps in continuous mode (16 counted iterations per step),
//! 3948 sampled every 5 steps (16.6), 3449 sampled every step (19); lavapipe stops after 2048
//! (32 per step) and, with 16 tones of load, after 662 (99 per step: its path does not unroll
//! the tone loop). The dispatch returns as if complete: the state stops where the count ran
//! out, so the means and RMS of the horizon come out low (the maxima are usually reached
//! early and agree). Measured with Mesa 22.3.6 / LLVM 15 on the merged kernel (see
//! BENCHMARKS.md, "A long dispatch on Mesa stops at 65535 loop iterations").
//!
//! Two defences:
//! - [`loop_limited_chunk`]: on those adapters the host never asks one dispatch for more
//!   steps than keep the count well under the limit;
//! - [`check_progress`]: the kernel counts the steps each plant has done
//!   ([`Progress`]) and, after every dispatch, a live plant that did not reach the chunk's
//!   end is an error naming the chunk, never a silent wrong mean. A canary loop of
//!   [`CANARY_LOOPS`](super::layout::CANARY_LOOPS) iterations after the chunk catches a
//!   budget that ran out inside the chunk's last step (the count complete, that step's
//!   inner loops cut short): it then ends after one iteration, and the plant's `intact` flag
//!   is 0.

use super::layout::Progress;
use super::{AdapterRecord, GpuError};

/// Loop iterations an invocation may run on Mesa's gallivm drivers before every loop ends.
pub const MESA_LOOP_LIMIT: u32 = 65535;
/// Steps per dispatch on llvmpipe (GL): at most 19 counted iterations per step measured
/// (sampled every step), so 1024 steps use under 20 000 of the [`MESA_LOOP_LIMIT`].
pub const LLVMPIPE_GL_CHUNK_STEPS: u32 = 1024;
/// Steps per dispatch on lavapipe (Vulkan): up to 99 counted iterations per step measured
/// (16 tones of load, sampled every step), so 256 steps use under 26 000.
pub const LAVAPIPE_CHUNK_STEPS: u32 = 256;

// The caps keep the measured worst use per step (above) under a third (GL) and a half
// (Vulkan) of the limit.
const _: () = assert!(LLVMPIPE_GL_CHUNK_STEPS * 19 < MESA_LOOP_LIMIT / 3);
const _: () = assert!(LAVAPIPE_CHUNK_STEPS * 99 < MESA_LOOP_LIMIT / 2);

/// The most steps one dispatch may run on this adapter because of a known per-invocation
/// loop limit of its driver, or `None` when none is known.
pub fn loop_limited_chunk(adapter: &AdapterRecord) -> Option<u32> {
    let mesa_software = adapter.name.to_lowercase().contains("llvmpipe")
        || adapter.driver.to_lowercase().contains("llvmpipe");
    match (mesa_software, adapter.backend.as_str()) {
        (false, _) => None,
        (true, "Vulkan") => Some(LAVAPIPE_CHUNK_STEPS),
        (true, _) => Some(LLVMPIPE_GL_CHUNK_STEPS),
    }
}

/// Which dispatch a [`check_progress`] is about, for its error message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Chunk {
    /// Position of the dispatch in its sub-batch (0-based).
    pub index: usize,
    /// Global index of the chunk's first step.
    pub k0: u32,
    /// Steps asked of the dispatch.
    pub nsteps: u32,
    /// Global index of the sub-batch's first plant.
    pub first_plant: usize,
}

/// After a dispatch of `chunk`: every plant alive must have done exactly `chunk.k0 +
/// chunk.nsteps` steps in all, a diverged one no more than that, and every canary must be
/// intact. The error names the chunk, how many plants fell short and the first of them.
pub fn check_progress(progress: &[Progress], chunk: &Chunk) -> Result<(), GpuError> {
    let want = chunk.k0 as u64 + chunk.nsteps as u64;
    let bad = |p: &Progress| {
        let steps = p.steps as u64;
        steps > want || (p.alive != 0 && steps != want) || p.intact == 0
    };
    let n_bad = progress.iter().filter(|p| bad(p)).count();
    let Some(first) = progress.iter().position(bad) else {
        return Ok(());
    };
    let p = progress[first];
    Err(GpuError::Incomplete(format!(
        "dispatch {} (steps {}..{}, plants {}..{}): {n_bad} of {} plants did not step to {want} \
         (plant {} {} after {} steps in all{}); the driver ended the dispatch early \
         (Mesa's llvmpipe/lavapipe end an invocation's loops after {MESA_LOOP_LIMIT} \
         iterations) — ask for fewer steps per dispatch (GpuOptions::chunk_steps)",
        chunk.index,
        chunk.k0,
        want,
        chunk.first_plant,
        chunk.first_plant + progress.len(),
        progress.len(),
        chunk.first_plant + first,
        if p.alive != 0 { "alive" } else { "diverged" },
        p.steps,
        if p.intact == 0 {
            ", its loop canary cut short"
        } else {
            ""
        },
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk() -> Chunk {
        Chunk {
            index: 2,
            k0: 2048,
            nsteps: 1024,
            first_plant: 100,
        }
    }

    #[test]
    fn complete_dispatch_passes() {
        // Live plants at the chunk's end; a diverged one stopped earlier.
        let p = [
            Progress {
                steps: 3072,
                alive: 1,
                intact: 1,
            },
            Progress {
                steps: 2500,
                alive: 0,
                intact: 1,
            },
            Progress {
                steps: 3072,
                alive: 0,
                intact: 1,
            },
        ];
        check_progress(&p, &chunk()).expect("complete");
    }

    #[test]
    fn short_live_plant_is_an_error_naming_the_chunk() {
        let mut p = vec![
            Progress {
                steps: 3072,
                alive: 1,
                intact: 1,
            };
            4
        ];
        p[1].steps = 3000;
        p[3].steps = 2048;
        let e = check_progress(&p, &chunk()).unwrap_err().to_string();
        assert!(
            e.contains("dispatch 2 (steps 2048..3072, plants 100..104): 2 of 4 plants"),
            "{e}"
        );
        assert!(e.contains("plant 101 alive after 3000 steps"), "{e}");
    }

    #[test]
    fn a_cut_canary_is_an_error_even_with_the_count_complete() {
        let mut p = vec![
            Progress {
                steps: 3072,
                alive: 1,
                intact: 1,
            };
            3
        ];
        p[2].intact = 0;
        let e = check_progress(&p, &chunk()).unwrap_err().to_string();
        assert!(e.contains("1 of 3 plants"), "{e}");
        assert!(
            e.contains("plant 102 alive after 3072 steps in all, its loop canary cut short"),
            "{e}"
        );
    }

    #[test]
    fn overshoot_is_an_error_even_when_diverged() {
        let p = [Progress {
            steps: 3073,
            alive: 0,
            intact: 1,
        }];
        let e = check_progress(&p, &chunk()).unwrap_err().to_string();
        assert!(e.contains("plant 100 diverged after 3073 steps"), "{e}");
    }

    #[test]
    fn only_mesa_software_adapters_are_capped() {
        let rec = |name: &str, backend: &str, driver: &str| AdapterRecord {
            index: 0,
            name: name.into(),
            backend: backend.into(),
            device_type: "Cpu".into(),
            driver: driver.into(),
            driver_info: String::new(),
            compute: true,
            selected: false,
        };
        let gl = rec("llvmpipe (LLVM 15.0.6, 256 bits)", "Gl", "");
        let vk = rec("llvmpipe (LLVM 15.0.6, 256 bits)", "Vulkan", "llvmpipe");
        let h100 = rec("NVIDIA H100 80GB HBM3", "Vulkan", "NVIDIA");
        assert_eq!(loop_limited_chunk(&gl), Some(LLVMPIPE_GL_CHUNK_STEPS));
        assert_eq!(loop_limited_chunk(&vk), Some(LAVAPIPE_CHUNK_STEPS));
        assert_eq!(loop_limited_chunk(&h100), None);
    }
}
