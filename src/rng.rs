//! The deterministic keyed streams every random number of a study comes from.
//!
//! A stream is a `rand::rngs::StdRng` seeded (via `SeedableRng::seed_from_u64`) with a
//! 64-bit `key` hashed from a word sequence: a domain tag, the study seed and the
//! indices that name the value (sample, parameter, level, chain, step, …). Nothing then
//! depends on thread scheduling, draw order or how a batch is split. Users: the sample
//! matrix and the multi-tone phases (`study::sample`), the Sobol scrambling keys
//! (`study::sobol`), the bootstrap of the Sobol indices (`mc::sobol`) and the
//! subset-simulation chains (`stats::subset`).

/// The SplitMix64 output function (a bijection on u64 with good avalanche).
fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hashes a word sequence into one 64-bit key. Each step is a bijection of the next
/// word for a fixed prefix, so keys differing in one word never collide.
pub(crate) fn key(words: &[u64]) -> u64 {
    const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
    words.iter().fold(0x243F_6A88_85A3_08D3, |h, &w| {
        splitmix64(h ^ splitmix64(w.wrapping_add(1).wrapping_mul(GOLDEN)))
    })
}
