//! The structs the kernel reads and writes, byte for byte (checked by `tests/layout.rs`
//! against the layout naga computes for the WGSL structs of the same names), and the value
//! the host writes into the uniform's canary count ([`CANARY_LOOPS`]).

use crate::control::Gains;
use crate::model::kinematics::RefSample;
use crate::model::{Dyn, Plant};
use crate::sim::{State, StepConsts};

// SAFETY (all five): `#[repr(C)]` structs whose fields are all `f32` or arrays of `f32` or
// of such structs, so every bit pattern is valid, the all-zero pattern included, and with
// 4-byte alignment throughout there is no padding (tests/layout.rs checks the size and every
// field offset). `Copy + 'static` hold by derive.
unsafe impl bytemuck::Zeroable for Dyn<f32> {}
unsafe impl bytemuck::Pod for Dyn<f32> {}
unsafe impl bytemuck::Zeroable for Plant<f32> {}
unsafe impl bytemuck::Pod for Plant<f32> {}
unsafe impl bytemuck::Zeroable for Gains<f32> {}
unsafe impl bytemuck::Pod for Gains<f32> {}
unsafe impl bytemuck::Zeroable for State<f32> {}
unsafe impl bytemuck::Pod for State<f32> {}
unsafe impl bytemuck::Zeroable for RefSample<f32> {}
unsafe impl bytemuck::Pod for RefSample<f32> {}

/// Iterations of the kernel's canary loop (`Params::canary_loops`): two, so that a budget
/// already spent shows as one (see [`super::guard`]).
pub const CANARY_LOOPS: u32 = 2;

/// The kernel's uniform: [`StepConsts<f32>`] and the dispatch's bookkeeping.
/// Twin: `struct Params` in `shaders/afsmc.wgsl`. 64 bytes (a multiple of 16, as uniform
/// buffers want), all 4-byte scalars.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    /// `ControllerKind::code()`.
    pub kind: u32,
    /// `Mode::code()`: 0 continuous, n sampled every n steps.
    pub every: u32,
    pub dt: f32,
    pub half_dt: f32,
    pub sixth_dt: f32,
    pub t_ctrl: f32,
    pub l1: f32,
    pub l2: f32,
    pub e_max: f32,
    pub ed_max: f32,
    /// Global index of the chunk's first step (`refs[0]` is half-step sample `2·k0`).
    pub k0: u32,
    /// Steps in the chunk.
    pub nsteps: u32,
    /// Plants in this dispatch.
    pub n_plants: u32,
    /// 1: one `Gains` per plant; 0: `gains[0]` shared.
    pub per_plant_gains: u32,
    /// Iterations of the kernel's canary loop ([`CANARY_LOOPS`]).
    pub canary_loops: u32,
    pub _pad1: u32,
}

impl Params {
    /// The step constants exactly as the CPU path rounds them (`StepConsts::<f32>::of`).
    pub fn new(c: &StepConsts<f32>, k0: u32, nsteps: u32, n_plants: u32, per_plant: bool) -> Self {
        Params {
            kind: c.kind.code(),
            every: c.every,
            dt: c.dt,
            half_dt: c.half_dt,
            sixth_dt: c.sixth_dt,
            t_ctrl: c.t_ctrl,
            l1: c.l1,
            l2: c.l2,
            e_max: c.e_max,
            ed_max: c.ed_max,
            k0,
            nsteps,
            n_plants,
            per_plant_gains: per_plant as u32,
            canary_loops: CANARY_LOOPS,
            _pad1: 0,
        }
    }
}

// ---- The step count of every plant, checked by the host after each dispatch.

/// What the kernel's invocation for one plant has done, written at the end of every dispatch
/// and checked by [`super::guard::check_progress`]. Twin: `struct Progress` in
/// `shaders/afsmc.wgsl`. 12 bytes, three `u32`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Progress {
    /// RK4 steps stepped in all dispatches so far; for a live plant, the end of the last
    /// chunk (`k0 + nsteps`).
    pub steps: u32,
    /// 1 while the plant is alive after the dispatch, 0 once it diverged.
    pub alive: u32,
    /// 1 when the canary loop after the chunk ran all its iterations, 0 when the driver's
    /// loop budget had run out (the chunk's last step may have been cut short).
    pub intact: u32,
}
