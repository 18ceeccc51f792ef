//! Reference Philox4x32-10 and the draws derived from it, bit-for-bit the kernel's integers.

/// Ten Philox rounds of `counter` under `key`.
pub fn philox(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for _ in 0..10 {
        let p0 = 0xD251_1F53u64 * c[0] as u64;
        let p1 = 0xCD9E_8D57u64 * c[2] as u64;
        c = [((p1 >> 32) as u32) ^ c[1] ^ k[0], p1 as u32, ((p0 >> 32) as u32) ^ c[3] ^ k[1], p0 as u32];
        k = [k[0].wrapping_add(0x9E37_79B9), k[1].wrapping_add(0xBB67_AE85)];
    }
    c
}

/// Word 0 and 1 of element `i`'s block.
fn words(i: u32, seed: u64, stream: u64) -> [u32; 4] {
    philox([i, stream as u32, (stream >> 32) as u32, 0], [seed as u32, (seed >> 32) as u32])
}

/// Uniform [0, 1) draw for element `i`.
pub fn uniform(i: u32, seed: u64, stream: u64) -> f32 {
    (words(i, seed, stream)[0] >> 8) as f32 * 5.960_464_5e-8
}

/// Standard normal draw for element `i` (Box-Muller on words 0 and 1).
pub fn normal(i: u32, seed: u64, stream: u64) -> f32 {
    let w = words(i, seed, stream);
    let u0 = (w[0] >> 8) as f64 * 5.960_464_477_539_063e-8;
    let u1 = (w[1] >> 8) as f64 * 5.960_464_477_539_063e-8;
    ((-2.0 * (1.0 - u0).ln()).sqrt() * (std::f64::consts::TAU * u1).cos()) as f32
}
