// Batched matrix multiply C = act(alpha * A @ B + bias) + residual, after activation.wgsl.
// A is [batch, M, K] and B [batch, K, N] read through strides, so transposed operands and
// (outer, inner) batch layouts such as [B, L, H, D] attention heads need no copy. C is contiguous
// [batch, M, N]. Each thread computes a 4x4 block of C in registers (no workgroup memory: on the
// software adapter that is the fastest form measured); a workgroup covers (4 WG_Y) x (4 WG_X).
// Loads are clamped to the last row/column instead of branching, and only in-range results store.

override WG_X: u32 = 16u;
override WG_Y: u32 = 16u;
// Activation code (see activation.wgsl), applied after the bias.
override ACT: u32 = 0u;
// Whether a bias is added: of length N to every row, or with BIAS_ROWS of length M
// to every column.
override BIAS: bool = false;
override BIAS_ROWS: bool = false;
// Whether a contiguous [batch, M, N] residual is added after the activation.
override RESIDUAL: bool = false;

// Element strides of an operand: between rows, columns, and (outer, inner) batch entries.
struct OperandStrides {
    row: u32,
    col: u32,
    batch_outer: u32,
    batch_inner: u32,
}

// A is M x K, B is K x N, wid.z walks the outer * batch_inner batch entries.
struct MatmulParams {
    m: u32,
    n: u32,
    k: u32,
    batch_inner: u32,
    a: OperandStrides,
    b: OperandStrides,
    alpha: f32,
}

@group(0) @binding(0) var<storage, read> params: MatmulParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> lhs: array<ET>;
@group(0) @binding(3) var<storage, read> rhs: array<ET>;
@group(0) @binding(4) var<storage, read> bias: array<ET>;
@group(0) @binding(5) var<storage, read> lhs4: array<vec4<ET>>;
@group(0) @binding(6) var<storage, read> rhs4: array<vec4<ET>>;
@group(0) @binding(7) var<storage, read> residual: array<ET>;

struct Tile {
    m0: u32,
    n0: u32,
    a_base: u32,
    b_base: u32,
    c_base: u32,
}

fn tile_of(wid: vec3<u32>, lid: vec3<u32>) -> Tile {
    let batch_inner = params.batch_inner;
    let outer = wid.z / batch_inner;
    let inner = wid.z % batch_inner;
    var t: Tile;
    t.m0 = (wid.y * WG_Y + lid.y) * 4u;
    t.n0 = (wid.x * WG_X + lid.x) * 4u;
    t.a_base = outer * params.a.batch_outer + inner * params.a.batch_inner;
    t.b_base = outer * params.b.batch_outer + inner * params.b.batch_inner;
    t.c_base = wid.z * params.m * params.n;
    return t;
}

// Indices in a vec4 view of rows first..first+3 (clamped to `count`) of an operand whose rows
// are `stride` apart from `base`.
fn vec4_rows(first: u32, count: u32, base: u32, stride: u32) -> vec4<u32> {
    var rows: vec4<u32>;
    for (var i = 0u; i < 4u; i++) {
        rows[i] = (base + min(first + i, count - 1u) * stride) / 4u;
    }
    return rows;
}

fn store_block(t: Tile, acc: array<vec4<f32>, 4>) {
    let m = params.m;
    let n = params.n;
    let alpha = params.alpha;
    for (var i = 0u; i < 4u; i++) {
        let row = t.m0 + i;
        if (row >= m) { break; }
        for (var j = 0u; j < 4u; j++) {
            let col = t.n0 + j;
            if (col >= n) { break; }
            var v = alpha * acc[i][j];
            if (BIAS) {
                if (BIAS_ROWS) { v += f32(bias[row]); } else { v += f32(bias[col]); }
            }
            v = activate(ACT, v);
            let at = t.c_base + row * n + col;
            if (RESIDUAL) { v += f32(residual[at]); }
            dst[at] = ET(v);
        }
    }
}

// Any strides.
@compute @workgroup_size(WG_X, WG_Y)
fn matmul_strided(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = tile_of(wid, lid);
    let m = params.m;
    let n = params.n;
    let k = params.k;
    if (t.m0 >= m || t.n0 >= n) { return; }
    var a_rows: vec4<u32>;
    var b_cols: vec4<u32>;
    for (var i = 0u; i < 4u; i++) {
        a_rows[i] = t.a_base + min(t.m0 + i, m - 1u) * params.a.row;
        b_cols[i] = t.b_base + min(t.n0 + i, n - 1u) * params.b.col;
    }
    let a_sk = params.a.col;
    let b_sk = params.b.row;
    var acc: array<vec4<f32>, 4>;
    for (var kk = 0u; kk < k; kk++) {
        let b = vec4<f32>(f32(rhs[b_cols.x + kk * b_sk]), f32(rhs[b_cols.y + kk * b_sk]),
                          f32(rhs[b_cols.z + kk * b_sk]), f32(rhs[b_cols.w + kk * b_sk]));
        acc[0] += f32(lhs[a_rows.x + kk * a_sk]) * b;
        acc[1] += f32(lhs[a_rows.y + kk * a_sk]) * b;
        acc[2] += f32(lhs[a_rows.z + kk * a_sk]) * b;
        acc[3] += f32(lhs[a_rows.w + kk * a_sk]) * b;
    }
    store_block(t, acc);
}

// A and B both contiguous along K (C = A @ Bt, e.g. a Linear layer's x @ W^T): vec4 loads along K.
// Needs K, the row strides and the batch strides to be multiples of 4.
@compute @workgroup_size(WG_X, WG_Y)
fn matmul_nt_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = tile_of(wid, lid);
    let m = params.m;
    let n = params.n;
    let k4 = params.k / 4u;
    if (t.m0 >= m || t.n0 >= n) { return; }
    let a_rows = vec4_rows(t.m0, m, t.a_base, params.a.row);
    let b_rows = vec4_rows(t.n0, n, t.b_base, params.b.col);
    var acc: array<vec4<f32>, 4>;
    for (var kk = 0u; kk < k4; kk++) {
        let b0 = vec4<f32>(rhs4[b_rows.x + kk]);
        let b1 = vec4<f32>(rhs4[b_rows.y + kk]);
        let b2 = vec4<f32>(rhs4[b_rows.z + kk]);
        let b3 = vec4<f32>(rhs4[b_rows.w + kk]);
        for (var i = 0u; i < 4u; i++) {
            let a = vec4<f32>(lhs4[a_rows[i] + kk]);
            acc[i] += vec4<f32>(dot(a, b0), dot(a, b1), dot(a, b2), dot(a, b3));
        }
    }
    store_block(t, acc);
}

// A contiguous along K and B contiguous along N (C = A @ B, row-major both): vec4 loads of A
// along K and of B along N. Needs K, N, the row strides and the batch strides to be multiples of 4.
@compute @workgroup_size(WG_X, WG_Y)
fn matmul_nn_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = tile_of(wid, lid);
    let m = params.m;
    let n = params.n;
    let k4 = params.k / 4u;
    if (t.m0 >= m || t.n0 >= n) { return; }
    let a_rows = vec4_rows(t.m0, m, t.a_base, params.a.row);
    let b_sk4 = params.b.row / 4u;
    let b_col4 = (t.b_base + t.n0) / 4u;
    var acc: array<vec4<f32>, 4>;
    for (var kk = 0u; kk < k4; kk++) {
        let b_row = b_col4 + kk * 4u * b_sk4;
        let b0 = vec4<f32>(rhs4[b_row]);
        let b1 = vec4<f32>(rhs4[b_row + b_sk4]);
        let b2 = vec4<f32>(rhs4[b_row + 2u * b_sk4]);
        let b3 = vec4<f32>(rhs4[b_row + 3u * b_sk4]);
        for (var i = 0u; i < 4u; i++) {
            let a = vec4<f32>(lhs4[a_rows[i] + kk]);
            acc[i] += a.x * b0 + a.y * b1 + a.z * b2 + a.w * b3;
        }
    }
    store_block(t, acc);
}

// A contiguous along M and B contiguous along N (C = At @ B, e.g. a weight gradient x^T @ dy):
// per step of K one vec4 of A's column and one of B's row, their outer product added to the
// block. Needs M, N, A's K stride, B's row stride and the batch strides to be multiples of 4.
@compute @workgroup_size(WG_X, WG_Y)
fn matmul_tn_vec4(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = tile_of(wid, lid);
    if (t.m0 >= params.m || t.n0 >= params.n) { return; }
    let a_sk4 = params.a.col / 4u;
    let b_sk4 = params.b.row / 4u;
    let a_col4 = (t.a_base + t.m0) / 4u;
    let b_row4 = (t.b_base + t.n0) / 4u;
    var acc: array<vec4<f32>, 4>;
    for (var kk = 0u; kk < params.k; kk++) {
        let a = vec4<f32>(lhs4[a_col4 + kk * a_sk4]);
        let b = vec4<f32>(rhs4[b_row4 + kk * b_sk4]);
        acc[0] += a.x * b;
        acc[1] += a.y * b;
        acc[2] += a.z * b;
        acc[3] += a.w * b;
    }
    store_block(t, acc);
}

// The tiled form (`matmul_tiled`): each workgroup of 16 x 16 threads computes a 64 x 64 block of
// C, stepping through K 16 at a time. Every step stages a 64 x 16 tile of A and a 16 x 64 tile of
// B in workgroup memory (K-major, so a thread reads 4 rows of A and 4 columns of B as two vec4s),
// then each thread adds its 4 x 4 register block. Out-of-range elements load as zero, so any M,
// N, K tiles; how a tile loads is chosen per operand by A_LOAD / B_LOAD from its layout:
//   A_LOAD: 0 scalar, M fastest; 1 scalar, K fastest; 2 vec4 along K; 3 vec4 along M
//   B_LOAD: 0 scalar, N fastest; 1 scalar, K fastest; 2 vec4 along K; 3 vec4 along N
// A vec4 load needs its axis contiguous, its length, the other stride and the batch strides
// multiples of 4 (lhs4 / rhs4 then alias lhs / rhs); scalar loads take any strides.

override A_LOAD: u32 = 0u;
override B_LOAD: u32 = 0u;

const TILE_M: u32 = 64u;
const TILE_N: u32 = 64u;
const TILE_K: u32 = 16u;
// Threads per workgroup: 16 x 16, each loading TILE_M * TILE_K / 256 = 4 elements per operand.
const TILE_THREADS: u32 = 256u;

// tile_a[k * TILE_M / 4 + m / 4][m % 4] holds A(m, k) of the current step; tile_b likewise for n.
var<workgroup> tile_a: array<vec4<f32>, 256>;
var<workgroup> tile_b: array<vec4<f32>, 256>;

fn load_tile_a(t: u32, base: u32, m_first: u32, k0: u32) {
    let m = params.m;
    let k = params.k;
    if (A_LOAD == 2u) {
        let ml = t / 4u;
        let kl = (t % 4u) * 4u;
        var v = vec4<f32>(0.0);
        if (m_first + ml < m && k0 + kl < k) {
            v = vec4<f32>(lhs4[(base + (m_first + ml) * params.a.row + k0 + kl) / 4u]);
        }
        for (var j = 0u; j < 4u; j++) { tile_a[(kl + j) * 16u + ml / 4u][ml % 4u] = v[j]; }
    } else if (A_LOAD == 3u) {
        let kl = t / 16u;
        let ml = (t % 16u) * 4u;
        var v = vec4<f32>(0.0);
        if (m_first + ml < m && k0 + kl < k) {
            v = vec4<f32>(lhs4[(base + m_first + ml + (k0 + kl) * params.a.col) / 4u]);
        }
        tile_a[kl * 16u + ml / 4u] = v;
    } else {
        for (var i = 0u; i < 4u; i++) {
            let e = t + i * TILE_THREADS;
            var ml = e % TILE_M;
            var kl = e / TILE_M;
            if (A_LOAD == 1u) { ml = e / TILE_K; kl = e % TILE_K; }
            var v = 0.0;
            if (m_first + ml < m && k0 + kl < k) {
                v = f32(lhs[base + (m_first + ml) * params.a.row + (k0 + kl) * params.a.col]);
            }
            tile_a[kl * 16u + ml / 4u][ml % 4u] = v;
        }
    }
}

fn load_tile_b(t: u32, base: u32, n_first: u32, k0: u32) {
    let n = params.n;
    let k = params.k;
    if (B_LOAD == 2u) {
        let nl = t / 4u;
        let kl = (t % 4u) * 4u;
        var v = vec4<f32>(0.0);
        if (n_first + nl < n && k0 + kl < k) {
            v = vec4<f32>(rhs4[(base + (n_first + nl) * params.b.col + k0 + kl) / 4u]);
        }
        for (var j = 0u; j < 4u; j++) { tile_b[(kl + j) * 16u + nl / 4u][nl % 4u] = v[j]; }
    } else if (B_LOAD == 3u) {
        let kl = t / 16u;
        let nl = (t % 16u) * 4u;
        var v = vec4<f32>(0.0);
        if (n_first + nl < n && k0 + kl < k) {
            v = vec4<f32>(rhs4[(base + n_first + nl + (k0 + kl) * params.b.row) / 4u]);
        }
        tile_b[kl * 16u + nl / 4u] = v;
    } else {
        for (var i = 0u; i < 4u; i++) {
            let e = t + i * TILE_THREADS;
            var nl = e % TILE_N;
            var kl = e / TILE_N;
            if (B_LOAD == 1u) { nl = e / TILE_K; kl = e % TILE_K; }
            var v = 0.0;
            if (n_first + nl < n && k0 + kl < k) {
                v = f32(rhs[base + (k0 + kl) * params.b.row + (n_first + nl) * params.b.col]);
            }
            tile_b[kl * 16u + nl / 4u][nl % 4u] = v;
        }
    }
}

@compute @workgroup_size(16, 16)
fn matmul_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
                @builtin(local_invocation_index) t: u32) {
    // tile_of's per-thread origin is unused here; its batch bases are the operands'.
    let bases = tile_of(wid, vec3<u32>(0u));
    let m_first = wid.y * TILE_M;
    let n_first = wid.x * TILE_N;
    var acc: array<vec4<f32>, 4>;
    for (var k0 = 0u; k0 < params.k; k0 += TILE_K) {
        load_tile_a(t, bases.a_base, m_first, k0);
        load_tile_b(t, bases.b_base, n_first, k0);
        workgroupBarrier();
        for (var kl = 0u; kl < TILE_K; kl++) {
            let a = tile_a[kl * 16u + lid.y];
            let b = tile_b[kl * 16u + lid.x];
            acc[0] += a.x * b;
            acc[1] += a.y * b;
            acc[2] += a.z * b;
            acc[3] += a.w * b;
        }
        workgroupBarrier();
    }
    var tile = bases;
    tile.m0 = m_first + lid.y * 4u;
    tile.n0 = n_first + lid.x * 4u;
    store_block(tile, acc);
}
