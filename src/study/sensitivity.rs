//! A validated `[sensitivity] method = "sobol"` study ([`SobolSpec`]): the size of its
//! Saltelli design, the design's rows, the table written back, the power-of-two warning.
//! (The table's checks are with the other tables' in `spec`.)

use super::dist::Dist;
use super::sobol::{count_warning, saltelli_design};

/// A validated `[sensitivity] method = "sobol"`: the Saltelli design of `base` rows and the
/// bootstrap of the indices.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SobolSpec {
    /// N, the number of base rows (rows of A and of B).
    pub base: usize,
    /// Bootstrap resamples of the base rows for the confidence intervals.
    pub resamples: usize,
}

/// Default and smallest bootstrap resample counts.
pub const DEFAULT_RESAMPLES: usize = 1000;
pub const MIN_RESAMPLES: usize = 500;
/// Largest bootstrap resample count.
pub(crate) const MAX_RESAMPLES: usize = 100_000;

impl SobolSpec {
    /// The number of plants of the design, `N·(d + 2)`.
    pub fn design_size(&self, dists: &[Dist]) -> usize {
        self.base * (dists.iter().filter(|d| !d.is_fixed()).count() + 2)
    }

    /// The first `n` rows of the design's sample matrix (see [`saltelli_design`]; the
    /// whole design is `n = design_size`). Rows past the design continue it with further
    /// base rows.
    ///
    /// # Panics
    /// If `dists` break the limits [`SobolSpec`] was validated against.
    pub fn design(&self, dists: &[Dist], n: usize, seed: u64) -> Vec<Vec<f64>> {
        let per = dists.iter().filter(|d| !d.is_fixed()).count() + 2;
        let mut rows =
            saltelli_design(dists, n.div_ceil(per), seed).unwrap_or_else(|e| panic!("design: {e}"));
        rows.truncate(n);
        rows
    }

    /// The `[sensitivity]` table of the resolved study.
    pub fn to_toml(&self) -> String {
        format!(
            "[sensitivity]\nmethod = \"sobol\"\nbase = {}\nresamples = {}\n",
            self.base, self.resamples
        )
    }

    /// The warning for a base count that is not a power of two.
    pub fn warning(&self) -> Option<String> {
        count_warning("sensitivity.base", self.base)
    }
}
