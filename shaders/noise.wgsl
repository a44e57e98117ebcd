// noise.wgsl — the measurement-noise generator of the kernel (twin: `src/sim/noise.rs`).
// The GPU backend compiles it after `afsmc.wgsl` as one module (`sim::gpu::SHADER_SOURCE`;
// WGSL declarations may come in any order).

// ---------------------------------------------------------------------------------------
// Measurement noise (twin: `sim::noise`): 32-bit integer operations only, so both sides
// draw the same bits. The section between the markers is also compiled alone, with a
// probe entry point, by `sim::gpu::probe` (the CPU/GPU bit-equality test).
// NOISE BEGIN

// Twin: `noise::mix` (lowbias32).
fn noise_mix(x0: u32) -> u32 {
    var x = x0;
    x ^= x >> 16u;
    x = x * 0x7feb352du;
    x ^= x >> 15u;
    x = x * 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

// Twin: `noise::tick_base`.
fn noise_tick_base(key: u32, tick: u32) -> u32 {
    return noise_mix(key ^ noise_mix(tick + 0x2c1b3c6du));
}

// Twin: `noise::normal_fixed`: the deviate of one 32-bit uniform word in units of 2^-21.
// The top bit is the sign; w = (2(u mod 2^31) + 1)·2^-33 is the tail probability, in
// (0, 1/2); its octave (leading zeros) and the next 6 bits pick a segment of the table,
// the next 16 bits interpolate linearly inside it (difference < 2^15, so the product fits).
fn noise_normal_fixed(u: u32) -> i32 {
    let w = (u << 1u) | 1u;
    let lz = countLeadingZeros(w);
    let x = w << lz;
    let i = ((31u - lz) << 6u) | ((x >> 25u) & 63u);
    let f = i32((x >> 9u) & 0xffffu);
    let t0 = NOISE_NORMAL_TABLE[i];
    let t1 = NOISE_NORMAL_TABLE[i + 1u];
    let a = t0 - (((t0 - t1) * f + 32768i) >> 16u);
    return select(-a, a, (u >> 31u) == 1u);
}

// Twin: `noise::normal_word`: that deviate as f32 (|value| < 2^24: exact), times 2^-21.
fn noise_normal_word(u: u32) -> f32 {
    return f32(noise_normal_fixed(u)) * 4.76837158203125e-7;
}

// Twin: `noise::normal`: a true standard normal from one word of the tick's stream.
fn noise_normal(base: u32, ch: u32) -> f32 {
    return noise_normal_word(noise_mix(base + (ch + 1u) * 0x9e3779b9u));
}

// Twin: `sim::normal_table::NORMAL_TABLE`. The host writes `const NOISE_NORMAL_TABLE` after
// the next line when it builds the kernel source (`sim::gpu::shader_source`), so the numbers
// exist once, in the Rust file.
// NORMAL TABLE BEGIN
// NORMAL TABLE END
// NOISE END
