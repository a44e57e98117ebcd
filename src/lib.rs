//! afsmc: robustness studies of the AFSMC controller on batches of perturbed two-link arms.

pub mod report;
