//! afsmc: robustness studies of the AFSMC controller on batches of perturbed two-link arms.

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
