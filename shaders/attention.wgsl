// Fused attention O = softmax(Q K^T * scale + mask) V with an online softmax: no probability
// tensor is ever written. One thread per query row keeps its running max, normaliser and output
// accumulator in registers. Q, K, V, O are [B, H, L, D] read through (b, h, l) strides with D
// contiguous, so both [B, H, L, D] and [B, L, H, D] layouts work without a copy.
//
// params: [B, H, Lq, Lk, D, scale bits, q_sb, q_sh, q_sl, k_sb, k_sh, k_sl, v_sb, v_sh, v_sl,
//          o_sb, o_sh, o_sl, m_sb, m_sh, m_sq, m_sk]

const MAX_D: u32 = 256u;
const WG: u32 = 64u;

// An additive mask (binding 5) broadcast through its strides.
override HAS_MASK: bool = false;
// Keys after the query's position are masked (causal language models).
override CAUSAL: bool = false;
// The head width, for the vec4 kernel: a constant loop bound lets the compiler keep the running
// state in registers.
override HEAD_DIM: u32 = 64u;

@group(0) @binding(0) var<storage, read> params: array<u32>;
@group(0) @binding(1) var<storage, read_write> dst: array<f32>;
@group(0) @binding(2) var<storage, read> query: array<f32>;
@group(0) @binding(3) var<storage, read> key: array<f32>;
@group(0) @binding(4) var<storage, read> value: array<f32>;
@group(0) @binding(5) var<storage, read> mask: array<f32>;
@group(0) @binding(6) var<storage, read> key4: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> value4: array<vec4<f32>>;

@compute @workgroup_size(64)
fn attention_fused(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32) {
    let heads = params[1];
    let lq = params[2];
    let lk = params[3];
    let d = params[4];
    let scale = bitcast<f32>(params[5]);
    let row = (wid.x + wid.y * nwg.x) * WG + lid;
    if (row >= params[0] * heads * lq) { return; }
    let qi = row % lq;
    let h = (row / lq) % heads;
    let b = row / (lq * heads);
    let q_base = b * params[6] + h * params[7] + qi * params[8];
    let k_base = b * params[9] + h * params[10];
    let v_base = b * params[12] + h * params[13];
    let m_base = b * params[18] + h * params[19] + qi * params[20];

    var q: array<f32, MAX_D>;
    var acc: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        q[c] = query[q_base + c] * scale;
        acc[c] = 0.0;
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    var keys = lk;
    if (CAUSAL) { keys = min(lk, qi + 1u); }
    for (var j = 0u; j < keys; j++) {
        let k_row = k_base + j * params[11];
        var s = 0.0;
        for (var c = 0u; c < d; c++) { s += q[c] * key[k_row + c]; }
        if (HAS_MASK) { s += mask[m_base + j * params[21]]; }
        let new_max = max(running_max, s);
        let correction = exp(running_max - new_max);
        let p = exp(s - new_max);
        normaliser = normaliser * correction + p;
        let v_row = v_base + j * params[14];
        for (var c = 0u; c < d; c++) { acc[c] = acc[c] * correction + p * value[v_row + c]; }
        running_max = new_max;
    }
    let o_base = b * params[15] + h * params[16] + qi * params[17];
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d; c++) { dst[o_base + c] = acc[c] * inv; }
}

// The same with D a multiple of 4 and K/V strides multiples of 4: K and V rows are read as vec4
// and the running state lives in D/4 vec4 registers. Q and O stay scalar (read/written once).
@compute @workgroup_size(64)
fn attention_fused_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                        @builtin(local_invocation_index) lid: u32) {
    let heads = params[1];
    let lq = params[2];
    let lk = params[3];
    let d4 = HEAD_DIM / 4u;
    let scale = bitcast<f32>(params[5]);
    let row = (wid.x + wid.y * nwg.x) * WG + lid;
    if (row >= params[0] * heads * lq) { return; }
    let qi = row % lq;
    let h = (row / lq) % heads;
    let b = row / (lq * heads);
    let q_base = b * params[6] + h * params[7] + qi * params[8];
    let k_base = (b * params[9] + h * params[10]) / 4u;
    let v_base = (b * params[12] + h * params[13]) / 4u;
    let k_step = params[11] / 4u;
    let v_step = params[14] / 4u;
    let m_base = b * params[18] + h * params[19] + qi * params[20];

    var q: array<vec4<f32>, MAX_D / 4u>;
    var acc: array<vec4<f32>, MAX_D / 4u>;
    for (var c = 0u; c < d4; c++) {
        let at = q_base + 4u * c;
        q[c] = vec4<f32>(query[at], query[at + 1u], query[at + 2u], query[at + 3u]) * scale;
        acc[c] = vec4<f32>(0.0);
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    var keys = lk;
    if (CAUSAL) { keys = min(lk, qi + 1u); }
    for (var j = 0u; j < keys; j++) {
        let k_row = k_base + j * k_step;
        var s = 0.0;
        for (var c = 0u; c < d4; c++) { s += dot(q[c], key4[k_row + c]); }
        if (HAS_MASK) { s += mask[m_base + j * params[21]]; }
        let new_max = max(running_max, s);
        let correction = exp(running_max - new_max);
        let p = exp(s - new_max);
        normaliser = normaliser * correction + p;
        let v_row = v_base + j * v_step;
        for (var c = 0u; c < d4; c++) { acc[c] = acc[c] * correction + p * value4[v_row + c]; }
        running_max = new_max;
    }
    let o_base = b * params[15] + h * params[16] + qi * params[17];
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d4; c++) {
        let out = acc[c] * inv;
        let at = o_base + 4u * c;
        dst[at] = out.x;
        dst[at + 1u] = out.y;
        dst[at + 2u] = out.z;
        dst[at + 3u] = out.w;
    }
}
