//! afsmc: robustness studies of the AFSMC controller on batches of perturbed two-link arms.
//!
//! The modules follow the flow of a run, one stage each; a stage uses only those before it:
//!
//! 1. [`study`]: a study file (TOML) → a validated [`study::Study`] (it cannot hold a bad
//!    value); its designs (random, Latin hypercube, Sobol, Saltelli) fix every random number
//!    before any backend runs.
//! 2. [`mc`]: the study's plants as [`sim::Batch`]es on a [`sim::Backend`] (CPU: [`sim::cpu`],
//!    GPU: [`sim::gpu`], the WGSL twin of [`model`] + [`control`] + the step) → one
//!    [`sim::Metrics`] per plant and controller; the drivers that need several batches
//!    (step-size check, Sobol, subset simulation, the paper's section 4).
//! 3. [`results`]: the data model of a finished run — the summary and its `summary.json`,
//!    `samples.csv` and its columns file — that `merge` and the reports read.
//! 4. [`report`]: the documents (study, worst cases, Sobol, subset, reproduce, tune) as blocks
//!    of one document model, which [`render`] turns into markdown, html and figures.
//! 5. [`run`]: a command from start to end: plan, checkpoint chunks, shards and merge, the
//!    output folder written and swapped in as one set. [`tune`] searches gains on [`mc`].
//!
//! Below them: [`real`] (the scalar: f32, f64, SIMD lanes), [`model`] (the arm), [`control`]
//! (the laws), [`sim`] (the RK4 step and the backends), [`stats`] (plain estimators),
//! [`rng`], [`atomic`].
//!
//! A small study on the CPU, from the file to its summary:
//!
//! ```
//! use afsmc::sim::cpu::{CpuBackend, Precision};
//! use afsmc::study::Study;
//!
//! let toml = r#"
//! name = "example"
//! [sim]
//! horizon = 0.2
//! dt = 1e-4
//! [plant]
//! m2 = { pct = 20 }
//! [controller]
//! kind = "afsmc"
//! [monte_carlo]
//! samples = 8
//! seed = 1
//! [[spec]]
//! metric = "task.pos.max"
//! max = 5e-4
//! "#;
//! let study = Study::from_toml(toml).unwrap();
//! let run = afsmc::mc::run_study(&study, 8, &CpuBackend::new(Precision::F64), &|_, _| {}).unwrap();
//! let summary = afsmc::results::summary::summarize(&study, &run);
//! let spec = &summary.controllers[0].specs[0];
//! assert_eq!((summary.samples, spec.metric.as_str()), (8, "task.pos.max"));
//! println!("P(fail) = {} of 8 plants", spec.failures);
//! ```

pub mod atomic;
pub mod backend;
pub mod bench;
pub mod control;
pub mod mc;
pub mod model;
pub mod real;
pub mod render;
pub mod report;
pub mod results;
pub mod rng;
pub mod run;
pub mod sim;
pub mod stats;
pub mod study;
pub mod tune;
