// The cooperative-matrix form of matmul (`matmul_coopmat`), after matmul.wgsl (its parameters,
// bindings and epilogue), compiled at f16 only and only where the device has
// EXPERIMENTAL_COOPERATIVE_MATRIX. One workgroup is one subgroup of 32 invocations (the context
// runs this form only where every subgroup has 32) and computes a 32 x 32 block of C as 2 x 2
// f16 16x16x16 products accumulating in f32. Each 16-deep step stages the 32 x 16 tile of A and
// the 16 x 32 tile of B in workgroup memory, zero outside the matrices, so any M, N, K and
// strides tile; loads run along whichever axis of an operand is contiguous. The f32 block then
// meets the epilogue (alpha, bias, activation, residual) through workgroup memory, 4 x 4 blocks
// per invocation, as every other matmul kernel stores.

const COOP_M: u32 = 32u;
const COOP_N: u32 = 32u;
const COOP_K: u32 = 16u;
const COOP_THREADS: u32 = 32u;

// Row-major tiles: coop_a[m * COOP_K + k] = A(m_first + m, k0 + k) and
// coop_b[k * COOP_N + n] = B(k0 + k, n_first + n); coop_c[m * COOP_N + n] is the block of C.
var<workgroup> coop_a: array<f16, 512>;
var<workgroup> coop_b: array<f16, 512>;
var<workgroup> coop_c: array<f32, 1024>;

fn stage_coop_tiles(t: u32, bases: Tile, m_first: u32, n_first: u32, k0: u32) {
    let m = params.m;
    let n = params.n;
    let k = params.k;
    for (var i = 0u; i < COOP_M * COOP_K / COOP_THREADS; i++) {
        let e = t + i * COOP_THREADS;
        var ml = e / COOP_K;
        var ka = e % COOP_K;
        if (params.a.col != 1u) { ml = e % COOP_M; ka = e / COOP_M; }
        var a = 0.0;
        if (m_first + ml < m && k0 + ka < k) {
            a = f32(lhs[bases.a_base + (m_first + ml) * params.a.row + (k0 + ka) * params.a.col]);
        }
        coop_a[ml * COOP_K + ka] = f16(a);
        var nl = e % COOP_N;
        var kb = e / COOP_N;
        if (params.b.row == 1u && params.b.col != 1u) { nl = e / COOP_K; kb = e % COOP_K; }
        var b = 0.0;
        if (n_first + nl < n && k0 + kb < k) {
            b = f32(rhs[bases.b_base + (k0 + kb) * params.b.row + (n_first + nl) * params.b.col]);
        }
        coop_b[kb * COOP_N + nl] = f16(b);
    }
}

@compute @workgroup_size(32)
fn matmul_coopmat(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    // tile_of's per-thread origin is unused here; its batch bases are the operands'.
    let bases = tile_of(wid, vec3<u32>(0u));
    let m_first = wid.y * COOP_M;
    let n_first = wid.x * COOP_N;
    var c00 = coop_mat16x16<f32, C>();
    var c01 = coop_mat16x16<f32, C>();
    var c10 = coop_mat16x16<f32, C>();
    var c11 = coop_mat16x16<f32, C>();
    // Every invocation runs every step: cooperative operations need uniform control flow.
    for (var k0 = 0u; k0 < params.k; k0 += COOP_K) {
        stage_coop_tiles(t, bases, m_first, n_first, k0);
        workgroupBarrier();
        let a0 = coopLoadT<coop_mat16x16<f16, A>>(&coop_a[0], COOP_K);
        let a1 = coopLoadT<coop_mat16x16<f16, A>>(&coop_a[16u * COOP_K], COOP_K);
        let b0 = coopLoadT<coop_mat16x16<f16, B>>(&coop_b[0], COOP_N);
        let b1 = coopLoadT<coop_mat16x16<f16, B>>(&coop_b[16u], COOP_N);
        c00 = coopMultiplyAdd(a0, b0, c00);
        c01 = coopMultiplyAdd(a0, b1, c01);
        c10 = coopMultiplyAdd(a1, b0, c10);
        c11 = coopMultiplyAdd(a1, b1, c11);
        workgroupBarrier();
    }
    coopStoreT(c00, &coop_c[0], COOP_N);
    coopStoreT(c01, &coop_c[16u], COOP_N);
    coopStoreT(c10, &coop_c[16u * COOP_N], COOP_N);
    coopStoreT(c11, &coop_c[16u * COOP_N + 16u], COOP_N);
    workgroupBarrier();
    // 64 blocks of 4 x 4, two per invocation.
    for (var block = t; block < COOP_M * COOP_N / 16u; block += COOP_THREADS) {
        let row = (block / (COOP_N / 4u)) * 4u;
        let col = (block % (COOP_N / 4u)) * 4u;
        var acc: array<vec4<f32>, 4>;
        for (var i = 0u; i < 4u; i++) {
            let at = (row + i) * COOP_N + col;
            acc[i] = vec4<f32>(coop_c[at], coop_c[at + 1u], coop_c[at + 2u], coop_c[at + 3u]);
        }
        var tile = bases;
        tile.m0 = m_first + row;
        tile.n0 = n_first + col;
        store_block(tile, acc);
    }
}
