// Fused attention O = softmax(Q K^T * scale + mask) V with an online softmax: no probability
// tensor is ever written. One thread per query row keeps its running max, normaliser and output
// accumulator in registers. Q, K, V, O are [B, H, L, D] read through (b, h, l) strides with D
// contiguous, so both [B, H, L, D] and [B, L, H, D] layouts work without a copy.

const MAX_D: u32 = 256u;
const WG: u32 = 64u;

// An additive mask broadcast through its strides.
override HAS_MASK: bool = false;
// Keys after the query's position are masked (causal language models).
override CAUSAL: bool = false;
// The head width, for the vec4 kernel: a constant loop bound lets the compiler keep the running
// state in registers.
override HEAD_DIM: u32 = 64u;

// Element strides of a [B, H, L, D] operand between batches, heads and rows.
struct HeadStrides {
    batch: u32,
    head: u32,
    row: u32,
}

// The mask's strides broadcast to [B, H, Lq, Lk].
struct MaskStrides {
    batch: u32,
    head: u32,
    query: u32,
    key: u32,
}

// The backward kernels leave `o` unused.
struct AttentionParams {
    batch: u32,
    heads: u32,
    q_len: u32,
    k_len: u32,
    head_dim: u32,
    scale: f32,
    q: HeadStrides,
    k: HeadStrides,
    v: HeadStrides,
    o: HeadStrides,
    mask: MaskStrides,
}

@group(0) @binding(0) var<storage, read> params: AttentionParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> query: array<ET>;
@group(0) @binding(3) var<storage, read> key: array<ET>;
@group(0) @binding(4) var<storage, read> value: array<ET>;
@group(0) @binding(5) var<storage, read> mask: array<ET>;
@group(0) @binding(6) var<storage, read> key4: array<vec4<ET>>;
@group(0) @binding(7) var<storage, read> value4: array<vec4<ET>>;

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
    let heads = params.heads;
    let lq = params.q_len;
    let row = (wid.x + wid.y * nwg.x) * WG + lid;
    var r: QueryRow;
    r.valid = row < params.batch * heads * lq;
    r.qi = row % lq;
    let h = (row / lq) % heads;
    let b = row / (lq * heads);
    r.q_base = b * params.q.batch + h * params.q.head + r.qi * params.q.row;
    r.k_base = b * params.k.batch + h * params.k.head;
    r.v_base = b * params.v.batch + h * params.v.head;
    r.m_base = b * params.mask.batch + h * params.mask.head + r.qi * params.mask.query;
    r.o_base = b * params.o.batch + h * params.o.head + r.qi * params.o.row;
    r.keys = params.k_len;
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
    let d = params.head_dim;
    let scale = params.scale;
    var q: array<f32, MAX_D>;
    var acc: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        q[c] = f32(query[r.q_base + c]) * scale;
        acc[c] = 0.0;
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    for (var j = 0u; j < r.keys; j++) {
        let k_row = r.k_base + j * params.k.row;
        var s = 0.0;
        for (var c = 0u; c < d; c++) { s += q[c] * f32(key[k_row + c]); }
        if (HAS_MASK) { s += f32(mask[r.m_base + j * params.mask.key]); }
        let w = online_update(s, &running_max, &normaliser);
        let v_row = r.v_base + j * params.v.row;
        for (var c = 0u; c < d; c++) { acc[c] = acc[c] * w.x + w.y * f32(value[v_row + c]); }
    }
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d; c++) { dst[r.o_base + c] = ET(acc[c] * inv); }
}

// The same with D a multiple of 4 and K/V strides multiples of 4: K and V rows are read as vec4
// and the running state lives in D/4 vec4 registers. Q and O stay scalar (read/written once).
@compute @workgroup_size(64)
fn attention_fused_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                        @builtin(local_invocation_index) lid: u32) {
    let r = query_row(wid, nwg, lid);
    if (!r.valid) { return; }
    let d4 = HEAD_DIM / 4u;
    let scale = params.scale;
    let k_step = params.k.row / 4u;
    let v_step = params.v.row / 4u;
    var q: array<vec4<f32>, MAX_D / 4u>;
    var acc: array<vec4<f32>, MAX_D / 4u>;
    for (var c = 0u; c < d4; c++) {
        let at = r.q_base + 4u * c;
        q[c] = vec4<f32>(f32(query[at]), f32(query[at + 1u]), f32(query[at + 2u]), f32(query[at + 3u])) * scale;
        acc[c] = vec4<f32>(0.0);
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    for (var j = 0u; j < r.keys; j++) {
        let k_row = r.k_base / 4u + j * k_step;
        var s = 0.0;
        for (var c = 0u; c < d4; c++) { s += dot(q[c], vec4<f32>(key4[k_row + c])); }
        if (HAS_MASK) { s += f32(mask[r.m_base + j * params.mask.key]); }
        let w = online_update(s, &running_max, &normaliser);
        let v_row = r.v_base / 4u + j * v_step;
        for (var c = 0u; c < d4; c++) { acc[c] = acc[c] * w.x + w.y * vec4<f32>(value4[v_row + c]); }
    }
    let inv = 1.0 / normaliser;
    for (var c = 0u; c < d4; c++) {
        let out = acc[c] * inv;
        let at = r.o_base + 4u * c;
        dst[at] = ET(out.x);
        dst[at + 1u] = ET(out.y);
        dst[at + 2u] = ET(out.z);
        dst[at + 3u] = ET(out.w);
    }
}

// Keys per tile of the workgroup-tiled kernel: its K and V tiles take 2 × 8 × MAX_D f32, 16 KiB
// of workgroup memory (every adapter offers at least that).
const TILE_KEYS: u32 = 8u;
var<workgroup> key_tile: array<f32, TILE_KEYS * MAX_D>;
var<workgroup> value_tile: array<f32, TILE_KEYS * MAX_D>;

// Loads keys and values first .. first + TILE_KEYS - 1 of one head (zero past the last) into the
// tiles, each thread a share.
fn stage_keys_and_values(lid: u32, first: u32, k_base: u32, v_base: u32) {
    let d = params.head_dim;
    for (var e = lid; e < TILE_KEYS * d; e += WG) {
        let j = first + e / d;
        let c = e % d;
        var k_value = 0.0;
        var v_value = 0.0;
        if (j < params.k_len) {
            k_value = f32(key[k_base + j * params.k.row + c]);
            v_value = f32(value[v_base + j * params.v.row + c]);
        }
        key_tile[e] = k_value;
        value_tile[e] = v_value;
    }
}

// The same online softmax with K and V shared through workgroup memory: a workgroup takes 64
// consecutive queries of one (batch, head) (workgroup (x, y) = (query block, b · H + h)), loads
// each tile of TILE_KEYS keys and values once for all of them, and every thread runs its query
// against the tile. Threads past the last query still load and meet the barriers.
@compute @workgroup_size(64)
fn attention_fused_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let h = wid.y % params.heads;
    let b = wid.y / params.heads;
    let qi = wid.x * WG + lid;
    let valid = qi < params.q_len;
    let d = params.head_dim;
    let k_len = params.k_len;
    let k_base = b * params.k.batch + h * params.k.head;
    let v_base = b * params.v.batch + h * params.v.head;
    let m_base = b * params.mask.batch + h * params.mask.head + qi * params.mask.query;
    var keys = k_len;
    if (CAUSAL) { keys = min(keys, qi + 1u); }
    var q: array<f32, MAX_D>;
    var acc: array<f32, MAX_D>;
    if (valid) {
        let q_base = b * params.q.batch + h * params.q.head + qi * params.q.row;
        for (var c = 0u; c < d; c++) {
            q[c] = f32(query[q_base + c]) * params.scale;
            acc[c] = 0.0;
        }
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    for (var first = 0u; first < k_len; first += TILE_KEYS) {
        stage_keys_and_values(lid, first, k_base, v_base);
        workgroupBarrier();
        if (valid && first < keys) {
            let count = min(TILE_KEYS, keys - first);
            for (var t = 0u; t < count; t++) {
                var s = 0.0;
                for (var c = 0u; c < d; c++) { s += q[c] * key_tile[t * d + c]; }
                if (HAS_MASK) { s += f32(mask[m_base + (first + t) * params.mask.key]); }
                let w = online_update(s, &running_max, &normaliser);
                for (var c = 0u; c < d; c++) { acc[c] = acc[c] * w.x + w.y * value_tile[t * d + c]; }
            }
        }
        workgroupBarrier();
    }
    if (valid) {
        let o_base = b * params.o.batch + h * params.o.head + qi * params.o.row;
        let inv = 1.0 / normaliser;
        for (var c = 0u; c < d; c++) { dst[o_base + c] = ET(acc[c] * inv); }
    }
}

// The fused backward: the gradients of Q, K and V from the output gradient G (binding 8,
// contiguous [B, H, Lq, D]) without any [Lq, Lk] map, recomputing the probabilities
// P = exp(s - max) / normaliser one logit at a time. `attention_backward_query` (one thread per
// query) makes a first pass for the softmax statistics and D = sum_j P dP (dP = G . V_j), a second
// for dQ = scale sum_j P (dP - D) K_j, and stores (max, normaliser, D) per query row in `row_stats`.
// One thread per key then sums over the queries that see it: `attention_backward_value`
// dV = sum_i P G_i, `attention_backward_key` dK = scale sum_i P (dP - D_i) Q_i (two kernels so
// that neither binds more than eight storage buffers). Each gradient is written to `dst`
// through its operand's own strides, in a tensor shaped like that operand.

@group(0) @binding(8) var<storage, read> out_grad: array<ET>;
@group(0) @binding(9) var<storage, read_write> row_stats: array<f32>;

// Key j's logit for query row `r` (its scaled query in `q`, summed in the forward's order) and
// dP = G . V_j (the row's output gradient in `g`).
fn logit_and_dp(r: QueryRow, j: u32, q: ptr<function, array<f32, MAX_D>>,
                g: ptr<function, array<f32, MAX_D>>) -> vec2<f32> {
    let k_row = r.k_base + j * params.k.row;
    let v_row = r.v_base + j * params.v.row;
    var s = 0.0;
    var dp = 0.0;
    for (var c = 0u; c < params.head_dim; c++) {
        s += (*q)[c] * f32(key[k_row + c]);
        dp += (*g)[c] * f32(value[v_row + c]);
    }
    if (HAS_MASK) { s += f32(mask[r.m_base + j * params.mask.key]); }
    return vec2<f32>(s, dp);
}

@compute @workgroup_size(64)
fn attention_backward_query(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                            @builtin(local_invocation_index) lid: u32) {
    let r = query_row(wid, nwg, lid);
    if (!r.valid) { return; }
    let d = params.head_dim;
    let scale = params.scale;
    let row = (wid.x + wid.y * nwg.x) * WG + lid;
    var q: array<f32, MAX_D>;
    var g: array<f32, MAX_D>;
    var dq: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        q[c] = f32(query[r.q_base + c]) * scale;
        g[c] = f32(out_grad[row * d + c]);
        dq[c] = 0.0;
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    var weighted = 0.0;
    for (var j = 0u; j < r.keys; j++) {
        let sd = logit_and_dp(r, j, &q, &g);
        let w = online_update(sd.x, &running_max, &normaliser);
        weighted = weighted * w.x + w.y * sd.y;
    }
    let mean_dp = weighted / normaliser;
    for (var j = 0u; j < r.keys; j++) {
        let sd = logit_and_dp(r, j, &q, &g);
        let ds = exp(sd.x - running_max) / normaliser * (sd.y - mean_dp) * scale;
        let k_row = r.k_base + j * params.k.row;
        for (var c = 0u; c < d; c++) { dq[c] += ds * f32(key[k_row + c]); }
    }
    for (var c = 0u; c < d; c++) { dst[r.q_base + c] = ET(dq[c]); }
    row_stats[3u * row] = running_max;
    row_stats[3u * row + 1u] = normaliser;
    row_stats[3u * row + 2u] = mean_dp;
}

// One key's place: which (batch, head, key) it is, where its K and V rows start, and the first
// query that sees it.
struct KeyColumn {
    valid: bool,
    kj: u32,
    head: u32,
    k_row: u32,
    v_row: u32,
    first: u32,
}

fn key_column(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> KeyColumn {
    let heads = params.heads;
    let lk = params.k_len;
    let slot = (wid.x + wid.y * nwg.x) * WG + lid;
    var c: KeyColumn;
    c.valid = slot < params.batch * heads * lk;
    c.kj = slot % lk;
    c.head = slot / lk;
    let h = c.head % heads;
    let b = c.head / heads;
    c.k_row = b * params.k.batch + h * params.k.head + c.kj * params.k.row;
    c.v_row = b * params.v.batch + h * params.v.head + c.kj * params.v.row;
    c.first = 0u;
    if (CAUSAL) { c.first = c.kj; }
    return c;
}

// Query i's statistics row, where its Q row starts, and the logit s it gives key `c` (scaled,
// masked, summed in the forward's order so that P matches the statistics).
struct QueryLogit {
    row: u32,
    q_row: u32,
    s: f32,
}

fn query_logit(c: KeyColumn, i: u32, k: ptr<function, array<f32, MAX_D>>) -> QueryLogit {
    let heads = params.heads;
    let h = c.head % heads;
    let b = c.head / heads;
    let scale = params.scale;
    var l: QueryLogit;
    l.row = c.head * params.q_len + i;
    l.q_row = b * params.q.batch + h * params.q.head + i * params.q.row;
    var s = 0.0;
    for (var d = 0u; d < params.head_dim; d++) { s += f32(query[l.q_row + d]) * scale * (*k)[d]; }
    if (HAS_MASK) { s += f32(mask[b * params.mask.batch + h * params.mask.head + i * params.mask.query + c.kj * params.mask.key]); }
    l.s = s;
    return l;
}

fn probability(l: QueryLogit) -> f32 {
    return exp(l.s - row_stats[3u * l.row]) / row_stats[3u * l.row + 1u];
}

@compute @workgroup_size(64)
fn attention_backward_value(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                            @builtin(local_invocation_index) lid: u32) {
    let col = key_column(wid, nwg, lid);
    if (!col.valid) { return; }
    let d = params.head_dim;
    var k: array<f32, MAX_D>;
    var dv: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        k[c] = f32(key[col.k_row + c]);
        dv[c] = 0.0;
    }
    for (var i = col.first; i < params.q_len; i++) {
        let l = query_logit(col, i, &k);
        let p = probability(l);
        for (var c = 0u; c < d; c++) { dv[c] += p * f32(out_grad[l.row * d + c]); }
    }
    for (var c = 0u; c < d; c++) { dst[col.v_row + c] = ET(dv[c]); }
}

@compute @workgroup_size(64)
fn attention_backward_key(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                          @builtin(local_invocation_index) lid: u32) {
    let col = key_column(wid, nwg, lid);
    if (!col.valid) { return; }
    let d = params.head_dim;
    let scale = params.scale;
    var k: array<f32, MAX_D>;
    var v: array<f32, MAX_D>;
    var dk: array<f32, MAX_D>;
    for (var c = 0u; c < d; c++) {
        k[c] = f32(key[col.k_row + c]);
        v[c] = f32(value[col.v_row + c]);
        dk[c] = 0.0;
    }
    for (var i = col.first; i < params.q_len; i++) {
        let l = query_logit(col, i, &k);
        var dp = 0.0;
        for (var c = 0u; c < d; c++) { dp += f32(out_grad[l.row * d + c]) * v[c]; }
        let ds = probability(l) * (dp - row_stats[3u * l.row + 2u]) * scale;
        for (var c = 0u; c < d; c++) { dk[c] += ds * f32(query[l.q_row + c]); }
    }
    for (var c = 0u; c < d; c++) { dst[col.k_row + c] = ET(dk[c]); }
}

// The tiled form of the backward: the forward's tiling applied to each pass. A workgroup takes 64
// consecutive queries (`attention_backward_query_tiled`) or keys (`..._key_tiled`,
// `..._value_tiled`) of one (batch, head), workgroup (x, y) = (block, b · H + h), and stages the
// rows its threads all sweep TILE_KEYS at a time in workgroup memory: keys and values for the
// query kernel; queries (unscaled, in key_tile), output gradients (in value_tile) and their
// statistics for the key kernels. Every sum runs over the same products in the same order as in
// the untiled kernels, so both forms give the same gradients. Threads past the last row still
// load and meet the barriers.

var<workgroup> stats_tile: array<f32, 3u * TILE_KEYS>;

// Key `t` of the staged tile: its logit for the query `q` (scaled) and dP = G . V (`g`).
fn tile_logit_and_dp(t: u32, q: ptr<function, array<f32, MAX_D>>, g: ptr<function, array<f32, MAX_D>>,
                     mask_at: u32) -> vec2<f32> {
    var s = 0.0;
    var dp = 0.0;
    for (var c = 0u; c < params.head_dim; c++) {
        s += (*q)[c] * key_tile[t * params.head_dim + c];
        dp += (*g)[c] * value_tile[t * params.head_dim + c];
    }
    if (HAS_MASK) { s += f32(mask[mask_at]); }
    return vec2<f32>(s, dp);
}

@compute @workgroup_size(64)
fn attention_backward_query_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let h = wid.y % params.heads;
    let b = wid.y / params.heads;
    let qi = wid.x * WG + lid;
    let valid = qi < params.q_len;
    let d = params.head_dim;
    let scale = params.scale;
    let k_len = params.k_len;
    let k_base = b * params.k.batch + h * params.k.head;
    let v_base = b * params.v.batch + h * params.v.head;
    let m_base = b * params.mask.batch + h * params.mask.head + qi * params.mask.query;
    let q_base = b * params.q.batch + h * params.q.head + qi * params.q.row;
    let row = wid.y * params.q_len + qi;
    var keys = k_len;
    if (CAUSAL) { keys = min(keys, qi + 1u); }
    var q: array<f32, MAX_D>;
    var g: array<f32, MAX_D>;
    var dq: array<f32, MAX_D>;
    if (valid) {
        for (var c = 0u; c < d; c++) {
            q[c] = f32(query[q_base + c]) * scale;
            g[c] = f32(out_grad[row * d + c]);
            dq[c] = 0.0;
        }
    }
    var running_max = -3.4028235e38;
    var normaliser = 0.0;
    var weighted = 0.0;
    for (var first = 0u; first < k_len; first += TILE_KEYS) {
        stage_keys_and_values(lid, first, k_base, v_base);
        workgroupBarrier();
        if (valid && first < keys) {
            for (var t = 0u; t < min(TILE_KEYS, keys - first); t++) {
                let sd = tile_logit_and_dp(t, &q, &g, m_base + (first + t) * params.mask.key);
                let w = online_update(sd.x, &running_max, &normaliser);
                weighted = weighted * w.x + w.y * sd.y;
            }
        }
        workgroupBarrier();
    }
    let mean_dp = weighted / normaliser;
    for (var first = 0u; first < k_len; first += TILE_KEYS) {
        stage_keys_and_values(lid, first, k_base, v_base);
        workgroupBarrier();
        if (valid && first < keys) {
            for (var t = 0u; t < min(TILE_KEYS, keys - first); t++) {
                let sd = tile_logit_and_dp(t, &q, &g, m_base + (first + t) * params.mask.key);
                let ds = exp(sd.x - running_max) / normaliser * (sd.y - mean_dp) * scale;
                for (var c = 0u; c < d; c++) { dq[c] += ds * key_tile[t * d + c]; }
            }
        }
        workgroupBarrier();
    }
    if (valid) {
        for (var c = 0u; c < d; c++) { dst[q_base + c] = ET(dq[c]); }
        row_stats[3u * row] = running_max;
        row_stats[3u * row + 1u] = normaliser;
        row_stats[3u * row + 2u] = mean_dp;
    }
}

// Loads queries first .. first + TILE_KEYS - 1 of head `head` (= b · H + h; zero past the last):
// their Q rows into key_tile, their output gradients into value_tile, their statistics into
// stats_tile.
fn stage_queries(lid: u32, first: u32, head: u32) {
    let d = params.head_dim;
    let h = head % params.heads;
    let b = head / params.heads;
    let q_base = b * params.q.batch + h * params.q.head;
    for (var e = lid; e < TILE_KEYS * d; e += WG) {
        let i = first + e / d;
        let c = e % d;
        var q_value = 0.0;
        var g_value = 0.0;
        if (i < params.q_len) {
            q_value = f32(query[q_base + i * params.q.row + c]);
            g_value = f32(out_grad[(head * params.q_len + i) * d + c]);
        }
        key_tile[e] = q_value;
        value_tile[e] = g_value;
    }
    for (var e = lid; e < 3u * TILE_KEYS; e += WG) {
        let i = first + e / 3u;
        var stat = 0.0;
        if (i < params.q_len) { stat = row_stats[3u * (head * params.q_len + i) + e % 3u]; }
        stats_tile[e] = stat;
    }
}

// One key of a key-column workgroup: its column, and whether it exists.
fn tiled_key_column(wid: vec3<u32>, lid: u32) -> KeyColumn {
    let kj = wid.x * WG + lid;
    let h = wid.y % params.heads;
    let b = wid.y / params.heads;
    var c: KeyColumn;
    c.valid = kj < params.k_len;
    c.kj = kj;
    c.head = wid.y;
    c.k_row = b * params.k.batch + h * params.k.head + kj * params.k.row;
    c.v_row = b * params.v.batch + h * params.v.head + kj * params.v.row;
    c.first = 0u;
    if (CAUSAL) { c.first = kj; }
    return c;
}

// Staged query `t`'s (query i = first + t) logit for key column `col` (its K row in `k`) and
// probability, as query_logit and probability compute them.
fn tile_probability(col: KeyColumn, i: u32, t: u32, k: ptr<function, array<f32, MAX_D>>) -> f32 {
    var s = 0.0;
    for (var c = 0u; c < params.head_dim; c++) { s += key_tile[t * params.head_dim + c] * params.scale * (*k)[c]; }
    if (HAS_MASK) {
        let h = col.head % params.heads;
        let b = col.head / params.heads;
        s += f32(mask[b * params.mask.batch + h * params.mask.head + i * params.mask.query + col.kj * params.mask.key]);
    }
    return exp(s - stats_tile[3u * t]) / stats_tile[3u * t + 1u];
}

@compute @workgroup_size(64)
fn attention_backward_value_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let col = tiled_key_column(wid, lid);
    let d = params.head_dim;
    var k: array<f32, MAX_D>;
    var dv: array<f32, MAX_D>;
    if (col.valid) {
        for (var c = 0u; c < d; c++) {
            k[c] = f32(key[col.k_row + c]);
            dv[c] = 0.0;
        }
    }
    for (var first = 0u; first < params.q_len; first += TILE_KEYS) {
        stage_queries(lid, first, col.head);
        workgroupBarrier();
        if (col.valid) {
            for (var t = 0u; t < min(TILE_KEYS, params.q_len - first); t++) {
                let i = first + t;
                if (i < col.first) { continue; }
                let p = tile_probability(col, i, t, &k);
                for (var c = 0u; c < d; c++) { dv[c] += p * value_tile[t * d + c]; }
            }
        }
        workgroupBarrier();
    }
    if (col.valid) {
        for (var c = 0u; c < d; c++) { dst[col.v_row + c] = ET(dv[c]); }
    }
}

@compute @workgroup_size(64)
fn attention_backward_key_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let col = tiled_key_column(wid, lid);
    let d = params.head_dim;
    let scale = params.scale;
    var k: array<f32, MAX_D>;
    var v: array<f32, MAX_D>;
    var dk: array<f32, MAX_D>;
    if (col.valid) {
        for (var c = 0u; c < d; c++) {
            k[c] = f32(key[col.k_row + c]);
            v[c] = f32(value[col.v_row + c]);
            dk[c] = 0.0;
        }
    }
    for (var first = 0u; first < params.q_len; first += TILE_KEYS) {
        stage_queries(lid, first, col.head);
        workgroupBarrier();
        if (col.valid) {
            for (var t = 0u; t < min(TILE_KEYS, params.q_len - first); t++) {
                let i = first + t;
                if (i < col.first) { continue; }
                var dp = 0.0;
                for (var c = 0u; c < d; c++) { dp += value_tile[t * d + c] * v[c]; }
                let ds = tile_probability(col, i, t, &k) * (dp - stats_tile[3u * t + 2u]) * scale;
                for (var c = 0u; c < d; c++) { dk[c] += ds * key_tile[t * d + c]; }
            }
        }
        workgroupBarrier();
    }
    if (col.valid) {
        for (var c = 0u; c < d; c++) { dst[col.k_row + c] = ET(dk[c]); }
    }
}
