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

// One query row's place: which (batch, head, query) it is and where its operands start.
struct QueryRow {
    valid: bool,
    qi: u32,
    q_base: u32,
    k_base: u32,
    v_base: u32,
    m_base: u32,
    o_base: u32,
    keys: u32,
}

fn query_row(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> QueryRow {
    let heads = params[1];
    let lq = params[2];
    let row = (wid.x + wid.y * nwg.x) * WG + lid;
    var r: QueryRow;
    r.valid = row < params[0] * heads * lq;
    r.qi = row % lq;
    let h = (row / lq) % heads;
    let b = row / (lq * heads);
    r.q_base = b * params[6] + h * params[7] + r.qi * params[8];
    r.k_base = b * params[9] + h * params[10];
    r.v_base = b * params[12] + h * params[13];
    r.m_base = b * params[18] + h * params[19] + r.qi * params[20];
    r.o_base = b * params[15] + h * params[16] + r.qi * params[17];
    r.keys = params[3];
    if (CAUSAL) { r.keys = min(r.keys, r.qi + 1u); }
    return r;
}

// The online-softmax update for one key's logit `s`: returns (correction for the old state, p).
fn online_update(s: f32, running_max: ptr<function, f32>, normaliser: ptr<function, f32>) -> vec2<f32> {
    let new_max = max(*running_max, s);
    let correction = exp(*running_max - new_max);
    let p = exp(s - new_max);
    *normaliser = *normaliser * correction + p;
    *running_max = new_max;
    return vec2<f32>(correction, p);
}

@compute @workgroup_size(64)
fn attention_fused(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32) {
    let r = query_row(wid, nwg, lid);
    if (!r.valid) { return; }
    let d = params[4];
    let scale = bitcast<f32>(params[5]);
    var q: array<f32, MAX_D>;
    var acc: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        q[c] = query[r.q_base + c] * scale;
        acc[c] = 0.0;
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    for (var j = 0u; j < r.keys; j++) {
        let k_row = r.k_base + j * params[11];
        var s = 0.0;
        for (var c = 0u; c < d; c++) { s += q[c] * key[k_row + c]; }
        if (HAS_MASK) { s += mask[r.m_base + j * params[21]]; }
        let w = online_update(s, &running_max, &normaliser);
        let v_row = r.v_base + j * params[14];
        for (var c = 0u; c < d; c++) { acc[c] = acc[c] * w.x + w.y * value[v_row + c]; }
    }
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d; c++) { dst[r.o_base + c] = acc[c] * inv; }
}

// The same with D a multiple of 4 and K/V strides multiples of 4: K and V rows are read as vec4
// and the running state lives in D/4 vec4 registers. Q and O stay scalar (read/written once).
@compute @workgroup_size(64)
fn attention_fused_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                        @builtin(local_invocation_index) lid: u32) {
    let r = query_row(wid, nwg, lid);
    if (!r.valid) { return; }
    let d4 = HEAD_DIM / 4u;
    let scale = bitcast<f32>(params[5]);
    let k_step = params[11] / 4u;
    let v_step = params[14] / 4u;
    var q: array<vec4<f32>, MAX_D / 4u>;
    var acc: array<vec4<f32>, MAX_D / 4u>;
    for (var c = 0u; c < d4; c++) {
        let at = r.q_base + 4u * c;
        q[c] = vec4<f32>(query[at], query[at + 1u], query[at + 2u], query[at + 3u]) * scale;
        acc[c] = vec4<f32>(0.0);
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    for (var j = 0u; j < r.keys; j++) {
        let k_row = r.k_base / 4u + j * k_step;
        var s = 0.0;
        for (var c = 0u; c < d4; c++) { s += dot(q[c], key4[k_row + c]); }
        if (HAS_MASK) { s += mask[r.m_base + j * params[21]]; }
        let w = online_update(s, &running_max, &normaliser);
        let v_row = r.v_base / 4u + j * v_step;
        for (var c = 0u; c < d4; c++) { acc[c] = acc[c] * w.x + w.y * value4[v_row + c]; }
    }
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d4; c++) {
        let out = acc[c] * inv;
        let at = r.o_base + 4u * c;
        dst[at] = out.x;
        dst[at + 1u] = out.y;
        dst[at + 2u] = out.z;
        dst[at + 3u] = out.w;
    }
}
