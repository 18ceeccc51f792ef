// Counter-based random numbers: Philox4x32-10 keyed by the seed, counter = (element, stream lo,
// stream hi, 0). Uniform in [0, 1) from the top 24 bits of word 0; normal by Box-Muller from words
// 0 and 1. The integer stream is identical on every adapter; the normal's log/cos may differ in
// the last bits between adapters.

const WG: u32 = 256u;

// true: standard normal; false: uniform [0, 1).
override NORMAL: bool = false;

struct RandomParams {
    count: u32,
    seed_lo: u32,
    seed_hi: u32,
    stream_lo: u32,
    stream_hi: u32,
}

@group(0) @binding(0) var<storage, read> params: RandomParams;
@group(0) @binding(1) var<storage, read_write> dst: array<f32>;

fn mul_hi_lo(a: u32, b: u32) -> vec2<u32> {
    let a_lo = a & 0xffffu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xffffu;
    let b_hi = b >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xffffu) + (lo_hi & 0xffffu);
    let hi = hi_hi + (hi_lo >> 16u) + (lo_hi >> 16u) + (cross >> 16u);
    let lo = (cross << 16u) | (lo_lo & 0xffffu);
    return vec2<u32>(hi, lo);
}

fn philox(counter_in: vec4<u32>, key_in: vec2<u32>) -> vec4<u32> {
    var c = counter_in;
    var k = key_in;
    for (var round = 0u; round < 10u; round++) {
        let p0 = mul_hi_lo(0xD2511F53u, c.x);
        let p1 = mul_hi_lo(0xCD9E8D57u, c.z);
        c = vec4<u32>(p1.x ^ c.y ^ k.x, p1.y, p0.x ^ c.w ^ k.y, p0.y);
        k = k + vec2<u32>(0x9E3779B9u, 0xBB67AE85u);
    }
    return c;
}

@compute @workgroup_size(256)
fn random_fill(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let i = (wid.x + wid.y * nwg.x) * WG + lid;
    if (i >= params.count) { return; }
    let bits = philox(vec4<u32>(i, params.stream_lo, params.stream_hi, 0u), vec2<u32>(params.seed_lo, params.seed_hi));
    let u0 = f32(bits.x >> 8u) * 5.9604645e-8;
    if (!NORMAL) {
        dst[i] = u0;
        return;
    }
    let u1 = f32(bits.y >> 8u) * 5.9604645e-8;
    let radius = sqrt(-2.0 * log(1.0 - u0));
    dst[i] = radius * cos(6.2831853071795865 * u1);
}
