//! Choosing a shard: which contiguous slice of a study's sample range one job runs, the
//! rows of that slice, the study's fingerprint, and `--shard auto` from a scheduler's
//! environment. Writing and reading shard folders is `report::shard`'s business.
//!
//! A shard's rows are those of the whole design: random sampling computes row `i` from
//! `(seed, i)` alone; any other method (Latin hypercube: the design is a function of
//! `(seed, N)`) rebuilds the whole `N`-row design and keeps the shard's rows. So a shard's
//! records equal the same rows of an unsharded run on the same backend and precision.

use crate::study::Study;
use std::ops::Range;

/// Set the study's sample count to `n` (`--samples`, the Python module's `samples=`),
/// within the caps a study file has: at least 1, at most
/// [`MAX_SAMPLES`](crate::study::spec::MAX_SAMPLES) samples and as many runs per controller
/// (samples × noise replicates).
pub fn set_samples(study: &mut Study, n: usize) -> Result<(), String> {
    let cap = crate::study::spec::MAX_SAMPLES;
    if n == 0 {
        return Err("--samples: must be ≥ 1".into());
    }
    if n > cap {
        return Err(format!(
            "--samples: must be ≤ {cap} (got {n}); split a larger study into runs with other seeds"
        ));
    }
    let reps = study.replicates.max(1) as u64;
    if (n as u64).saturating_mul(reps) > cap as u64 {
        return Err(format!(
            "--samples: {n} × noise_replicates {reps} = {} runs per controller exceeds {cap}; lower one of them",
            n as u64 * reps
        ));
    }
    study.samples = n;
    Ok(())
}

/// Shard `k` of `n` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardId {
    pub k: usize,
    pub n: usize,
}

impl std::fmt::Display for ShardId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl std::str::FromStr for ShardId {
    type Err = String;

    /// `K/N` with `0 ≤ K < N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard: '{s}' is not K/N (e.g. 0/4; K counts from 0)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        ShardId::new(k, n).map_err(|e| format!("--shard: {e}"))
    }
}

impl ShardId {
    pub fn new(k: usize, n: usize) -> Result<ShardId, String> {
        if n == 0 {
            return Err("the shard count must be ≥ 1".into());
        }
        if k >= n {
            return Err(format!(
                "shard {k} of {n} does not exist (shards are 0..{})",
                n - 1
            ));
        }
        Ok(ShardId { k, n })
    }

    /// The contiguous sample range of this shard of `total` samples: the first
    /// `total mod n` shards get one sample more, so sizes differ by at most one and the
    /// shards tile `0..total` in order.
    pub fn range(&self, total: usize) -> Range<usize> {
        let (q, r) = (total / self.n, total % self.n);
        let start = self.k * q + self.k.min(r);
        let len = q + usize::from(self.k < r);
        start..start + len
    }

    /// `--shard auto`: the shard from a scheduler's environment (`get` reads a variable).
    ///
    /// - Slurm job array: `SLURM_ARRAY_TASK_ID`. With `shards = Some(N)` the task id *is*
    ///   the shard number (so `sbatch --array=2` reruns shard 2 alone); otherwise
    ///   `K = (ID − SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP` and
    ///   `N = SLURM_ARRAY_TASK_COUNT` (an array that does not start at 0, or has a step).
    /// - Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` with `shards = Some(N)` (the Job's
    ///   `completions`, which the pod does not see).
    pub fn from_env(
        shards: Option<usize>,
        get: &dyn Fn(&str) -> Option<String>,
    ) -> Result<ShardId, String> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            match get(name) {
                None => Ok(None),
                Some(v) if v.trim().is_empty() => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|_| {
                    format!("--shard auto: {name} = '{v}' is not a non-negative integer")
                }),
            }
        };
        let at = |what: &str, r: Result<ShardId, String>| {
            r.map_err(|e| format!("--shard auto ({what}): {e}"))
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            if let Some(n) = shards {
                return at("SLURM_ARRAY_TASK_ID with --shards", ShardId::new(id, n));
            }
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not \
                 (give --shards N)",
            )?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            if id < min || (id - min) % step != 0 {
                return Err(format!(
                    "--shard auto: SLURM_ARRAY_TASK_ID = {id} is not in the array \
                     (SLURM_ARRAY_TASK_MIN = {min}, step {step})"
                ));
            }
            return at("Slurm array", ShardId::new((id - min) / step, count));
        }
        if let Some(idx) = num("JOB_COMPLETION_INDEX")? {
            let n = shards.ok_or(
                "--shard auto: JOB_COMPLETION_INDEX is set; give the Job's completions as \
                 --shards N",
            )?;
            return at("JOB_COMPLETION_INDEX", ShardId::new(idx, n));
        }
        Err(
            "--shard auto: none of SLURM_ARRAY_TASK_ID (Slurm job array) or \
             JOB_COMPLETION_INDEX (Kubernetes Indexed Job) is set"
                .into(),
        )
    }
}

/// The study's fingerprint: FNV-1a (64 bit) of its resolved TOML (every default filled in,
/// seed and sample count included), as `fnv1a64:` + 16 hex digits. It tells shards of
/// different studies apart; it is not a cryptographic hash.
pub fn fingerprint(study: &Study) -> String {
    format!("fnv1a64:{:016x}", fnv1a64(study.resolved_toml().as_bytes()))
}

/// FNV-1a, 64 bit.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a64::default();
    h.update(bytes);
    h.0
}

/// [`fnv1a64`] over bytes that come a part at a time.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a64(pub u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Fnv1a64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a64 {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Plant-steps per checkpoint chunk of a long run (all controllers together): at a few
/// 10⁸ plant-steps/s a chunk takes some seconds to a minute, so a kill loses little, and
/// chunks stay large enough to fill a GPU.
pub const CHUNK_PLANT_STEPS: u64 = 20_000_000_000;

/// Records (runs × controllers) per checkpoint chunk at most: a chunk's batch holds its
/// records whole (plants, metrics, about 2.5 kB each), so a run of short horizons, whose
/// chunks [`CHUNK_PLANT_STEPS`] alone would make millions of samples long, stays within
/// about 650 MB while it steps.
pub const CHUNK_RECORDS: u64 = 1 << 18;

/// Split `range` into checkpoint chunks of `per` samples (the last one shorter); `per =
/// None` picks it from [`CHUNK_PLANT_STEPS`] and [`CHUNK_RECORDS`].
pub fn chunks(study: &Study, range: Range<usize>, per: Option<usize>) -> Vec<Range<usize>> {
    let records = study.replicates.max(1) as u64 * study.controllers.len().max(1) as u64;
    let cost = study.sim.steps.max(1) * records;
    let per = per
        .unwrap_or_else(|| {
            (CHUNK_PLANT_STEPS / cost)
                .min(CHUNK_RECORDS / records)
                .max(1) as usize
        })
        .max(1);
    let mut v = Vec::new();
    let mut a = range.start;
    while a < range.end {
        let b = (a + per).min(range.end);
        v.push(a..b);
        a = b;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::rows_in;
    use std::collections::HashMap;

    #[test]
    fn shard_ranges_tile_in_order_with_sizes_within_one() {
        for total in [0usize, 1, 5, 7, 100, 1001] {
            for n in [1usize, 2, 3, 7, 64] {
                let mut next = 0;
                let mut sizes = Vec::new();
                for k in 0..n {
                    let r = ShardId::new(k, n).unwrap().range(total);
                    assert_eq!(r.start, next, "total {total} n {n} k {k}");
                    next = r.end;
                    sizes.push(r.len());
                }
                assert_eq!(next, total);
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1, "{sizes:?}");
            }
        }
        assert_eq!(ShardId::new(2, 4).unwrap().range(10), 6..8);
    }

    #[test]
    fn parses_k_of_n_and_refuses_nonsense() {
        assert_eq!("3/8".parse::<ShardId>().unwrap(), ShardId { k: 3, n: 8 });
        for bad in ["8/8", "1/0", "x/2", "2", "-1/3", ""] {
            let e = bad.parse::<ShardId>().unwrap_err();
            assert!(e.starts_with("--shard"), "{bad}: {e}");
        }
    }

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        move |k: &str| m.get(k).cloned()
    }

    #[test]
    fn auto_reads_slurm_and_kubernetes_variables() {
        let s = |p: &[(&str, &str)], n| ShardId::from_env(n, &env(p));
        // An array 0-3.
        let a = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
        ];
        assert_eq!(s(&a, None).unwrap(), ShardId { k: 2, n: 4 });
        // An array 1-4 (K counts from the array's first id).
        let b = [
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ];
        assert_eq!(s(&b, None).unwrap(), ShardId { k: 0, n: 4 });
        // An array 10-16:3 → ids 10, 13, 16.
        let c = [
            ("SLURM_ARRAY_TASK_ID", "16"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "10"),
            ("SLURM_ARRAY_TASK_STEP", "3"),
        ];
        assert_eq!(s(&c, None).unwrap(), ShardId { k: 2, n: 3 });
        // A rerun of task 2 alone (`--array=2`): COUNT = 1, MIN = 2; --shards makes the id
        // the shard number.
        let r = [
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "1"),
            ("SLURM_ARRAY_TASK_MIN", "2"),
        ];
        assert_eq!(s(&r, Some(4)).unwrap(), ShardId { k: 2, n: 4 });
        assert_eq!(s(&r, None).unwrap(), ShardId { k: 0, n: 1 });
        // Kubernetes.
        let k = [("JOB_COMPLETION_INDEX", "5")];
        assert_eq!(s(&k, Some(8)).unwrap(), ShardId { k: 5, n: 8 });
        assert!(s(&k, None).unwrap_err().contains("--shards"));
        assert!(s(&k, Some(5)).unwrap_err().contains("does not exist"));
        // Nothing set: names what it looked for.
        let e = s(&[], Some(4)).unwrap_err();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID") && e.contains("JOB_COMPLETION_INDEX"),
            "{e}"
        );
        let e = s(&[("SLURM_ARRAY_TASK_ID", "x")], None).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID = 'x'"), "{e}");
    }

    #[test]
    fn fnv1a64_known_values() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn shard_rows_equal_the_rows_of_the_whole_design() {
        for method in ["random", "lhs"] {
            let src = format!(
                "name = \"r\"\n[sim]\nhorizon = 0.01\ndt = 1e-4\n[controller]\nkind = \"afsmc\"\n[plant]\nm2 = {{ pct = 20 }}\n\
                 dist_amp1 = {{ uniform = [0.5, 2.0] }}\n[monte_carlo]\nsamples = 10\n\
                 seed = 3\nmethod = \"{method}\"\n"
            );
            let study = Study::from_toml(&src).expect("valid study");
            let all = study.sample_matrix(10);
            for r in [0..3, 3..10, 4..4, 0..10] {
                assert_eq!(rows_in(&study, 10, r.clone()), all[r.clone()].to_vec());
            }
        }
    }

    #[test]
    fn chunks_tile_the_range() {
        let study = Study::from_toml(
            "name = \"c\"\n[sim]\nhorizon = 0.01\ndt = 1e-4\n[controller]\nkind = \"afsmc\"\n",
        )
        .unwrap();
        assert_eq!(chunks(&study, 5..17, Some(5)), vec![5..10, 10..15, 15..17]);
        assert_eq!(chunks(&study, 0..3, None), vec![0..3]);
        assert!(chunks(&study, 4..4, Some(2)).is_empty());
    }
}
