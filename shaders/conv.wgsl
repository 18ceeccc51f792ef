// 2-D convolution on NCHW tensors, after activation.wgsl.
// `conv2d`: implicit GEMM per group, C[cout, pixel] = sum_k W[cout, k] * X[k, pixel] with
// k = (cin, kh, kw) gathered on the fly (zero outside the padded input); each thread computes 4
// output channels x 4 output pixels in registers. The epilogue adds the bias per output channel
// and the bias per (sample, channel), applies the activation, then adds the residual; the output
// is NCHW, or [N, Ho * Wo, Cout] (pixels as tokens) with CHANNELS_LAST.
// `conv2d_tiled` (further down) is the same product staged through workgroup memory.
// `conv_transpose2d`: the adjoint gather, one output element per thread.

override WG_X: u32 = 16u;
override WG_Y: u32 = 8u;
override ACT: u32 = 0u;
override BIAS: bool = false;
// A bias per (sample, output channel), [N, Cout] (`conv2d` and `conv2d_tiled`).
override SAMPLE_BIAS: bool = false;
// A tensor shaped like the output added last (`conv2d` and `conv2d_tiled`).
override RESIDUAL: bool = false;
// Output [N, Ho * Wo, Cout] instead of [N, Cout, Ho, Wo] (`conv2d` and `conv2d_tiled`).
override CHANNELS_LAST: bool = false;

@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> input: array<ET>;
@group(0) @binding(3) var<storage, read> weight: array<ET>;
@group(0) @binding(4) var<storage, read> bias: array<ET>;
@group(0) @binding(7) var<storage, read> sample_bias: array<ET>;
@group(0) @binding(8) var<storage, read> residual: array<ET>;

// The geometry: input [n, cin, h, w], output [n, cout, ho, wo], a kh x kw kernel with stride
// (sh, sw), padding (ph, pw) and dilation (dh, dw).
struct ConvParams {
    n: u32,
    cin: u32,
    h: u32,
    w: u32,
    cout: u32,
    ho: u32,
    wo: u32,
    kh: u32,
    kw: u32,
    sh: i32,
    sw: i32,
    ph: i32,
    pw: i32,
    dh: i32,
    dw: i32,
    groups: u32,
}

// `conv2d_weight_grad`: the geometry, and the (sample, output row) pairs each split sums.
struct WeightGradParams {
    conv: ConvParams,
    chunk: u32,
}

@group(0) @binding(0) var<storage, read> params: ConvParams;
@group(0) @binding(0) var<storage, read> weight_grad: WeightGradParams;

// The epilogue of a thread's 4 output channels x 4 pixels from (co0, p0) of a (sample, group):
// biases, activation and residual, stored where in range.
fn store_block(c: ConvParams, sample: u32, group: u32, co0: u32, p0: u32, acc: array<vec4<f32>, 4>) {
    let cout_g = c.cout / c.groups;
    let pixels = c.ho * c.wo;
    for (var i = 0u; i < 4u; i++) {
        let co = co0 + i;
        if (co >= cout_g) { break; }
        let channel = group * cout_g + co;
        for (var j = 0u; j < 4u; j++) {
            let p = p0 + j;
            if (p >= pixels) { break; }
            var v = acc[i][j];
            if (BIAS) { v += f32(bias[channel]); }
            if (SAMPLE_BIAS) { v += f32(sample_bias[sample * c.cout + channel]); }
            v = activate(ACT, v);
            var at = (sample * c.cout + channel) * pixels + p;
            if (CHANNELS_LAST) { at = (sample * pixels + p) * c.cout + channel; }
            if (RESIDUAL) { v += f32(residual[at]); }
            dst[at] = ET(v);
        }
    }
}

@compute @workgroup_size(WG_X, WG_Y)
fn conv2d(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let c = params;
    let cin_g = c.cin / c.groups;
    let cout_g = c.cout / c.groups;
    let pixels = c.ho * c.wo;
    let p0 = (wid.x * WG_X + lid.x) * 4u;
    let co0 = (wid.y * WG_Y + lid.y) * 4u;
    if (p0 >= pixels || co0 >= cout_g) { return; }
    let sample = wid.z / c.groups;
    let group = wid.z % c.groups;

    var oh: vec4<i32>;
    var ow: vec4<i32>;
    var w_rows: vec4<u32>;
    for (var j = 0u; j < 4u; j++) {
        let p = min(p0 + j, pixels - 1u);
        oh[j] = i32(p / c.wo) * c.sh - c.ph;
        ow[j] = i32(p % c.wo) * c.sw - c.pw;
        w_rows[j] = (group * cout_g + min(co0 + j, cout_g - 1u)) * cin_g * c.kh * c.kw;
    }
    let plane = c.h * c.w;
    var acc: array<vec4<f32>, 4>;
    for (var ci = 0u; ci < cin_g; ci++) {
        let x_base = (sample * c.cin + group * cin_g + ci) * plane;
        let w_ci = ci * c.kh * c.kw;
        for (var ky = 0u; ky < c.kh; ky++) {
            let ih = oh + vec4<i32>(i32(ky) * c.dh);
            let row_ok = ih >= vec4<i32>(0) & ih < vec4<i32>(i32(c.h));
            for (var kx = 0u; kx < c.kw; kx++) {
                let iw = ow + vec4<i32>(i32(kx) * c.dw);
                let ok = row_ok & iw >= vec4<i32>(0) & iw < vec4<i32>(i32(c.w));
                let offsets = vec4<u32>(max(ih, vec4<i32>(0)) * i32(c.w) + max(iw, vec4<i32>(0)));
                let x = vec4<f32>(
                    select(0.0, f32(input[x_base + min(offsets.x, plane - 1u)]), ok.x),
                    select(0.0, f32(input[x_base + min(offsets.y, plane - 1u)]), ok.y),
                    select(0.0, f32(input[x_base + min(offsets.z, plane - 1u)]), ok.z),
                    select(0.0, f32(input[x_base + min(offsets.w, plane - 1u)]), ok.w));
                let k = w_ci + ky * c.kw + kx;
                acc[0] += f32(weight[w_rows.x + k]) * x;
                acc[1] += f32(weight[w_rows.y + k]) * x;
                acc[2] += f32(weight[w_rows.z + k]) * x;
                acc[3] += f32(weight[w_rows.w + k]) * x;
            }
        }
    }
    store_block(c, sample, group, co0, p0, acc);
}

// The tiled form (`conv2d_tiled`): the same implicit GEMM, each workgroup of 16 x 16 threads
// computing 64 output channels x 64 output pixels of one (sample, group) while stepping through
// k = (cin, kh, kw) 16 at a time. Every step stages a 64 x 16 tile of the weights and a 16 x 64
// tile of the gathered input (zeros for padding and past the ends) in workgroup memory, K-major,
// then each thread adds its 4 x 4 register block. With W_VEC4 the weight rows (Cin / groups *
// KH * KW long, a multiple of 4) load as vec4s through weight4, which aliases weight.

override W_VEC4: bool = false;

@group(0) @binding(6) var<storage, read> weight4: array<vec4<ET>>;

const TILE_CO: u32 = 64u;
const TILE_P: u32 = 64u;
const TILE_K: u32 = 16u;

// tile_w[k * 16 + co / 4][co % 4] holds W(co, k) of the current step; tile_x[k * 16 + p / 4][p % 4]
// holds X(k, p).
var<workgroup> tile_w: array<vec4<f32>, 256>;
var<workgroup> tile_x: array<vec4<f32>, 256>;

@compute @workgroup_size(16, 16)
fn conv2d_tiled(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
                @builtin(local_invocation_index) t: u32) {
    let c = params;
    let cin_g = c.cin / c.groups;
    let cout_g = c.cout / c.groups;
    let taps = c.kh * c.kw;
    let k_len = cin_g * taps;
    let pixels = c.ho * c.wo;
    let plane = c.h * c.w;
    let sample = wid.z / c.groups;
    let group = wid.z % c.groups;
    let co_first = wid.y * TILE_CO;
    let p_first = wid.x * TILE_P;
    let w_group = group * cout_g * k_len;
    let x_group = (sample * c.cin + group * cin_g) * plane;

    // Each thread gathers the same pixel of the input tile at every step (256 % TILE_P == 0).
    let pl = t % TILE_P;
    let p = p_first + pl;
    let p_ok = p < pixels;
    let oy = i32(min(p, pixels - 1u) / c.wo) * c.sh - c.ph;
    let ox = i32(min(p, pixels - 1u) % c.wo) * c.sw - c.pw;

    var acc: array<vec4<f32>, 4>;
    for (var k0 = 0u; k0 < k_len; k0 += TILE_K) {
        if (W_VEC4) {
            let col = t / 4u;
            let kl = (t % 4u) * 4u;
            var v = vec4<f32>(0.0);
            if (co_first + col < cout_g && k0 + kl < k_len) {
                v = vec4<f32>(weight4[(w_group + (co_first + col) * k_len + k0 + kl) / 4u]);
            }
            for (var j = 0u; j < 4u; j++) { tile_w[(kl + j) * 16u + col / 4u][col % 4u] = v[j]; }
        } else {
            for (var i = 0u; i < 4u; i++) {
                let e = t + i * 256u;
                let kl = e % TILE_K;
                let col = e / TILE_K;
                var v = 0.0;
                if (co_first + col < cout_g && k0 + kl < k_len) {
                    v = f32(weight[w_group + (co_first + col) * k_len + k0 + kl]);
                }
                tile_w[kl * 16u + col / 4u][col % 4u] = v;
            }
        }
        for (var i = 0u; i < 4u; i++) {
            let kl = t / TILE_P + i * (256u / TILE_P);
            let k = k0 + kl;
            let ci = k / taps;
            let tap = k % taps;
            let ih = oy + i32(tap / c.kw) * c.dh;
            let iw = ox + i32(tap % c.kw) * c.dw;
            var v = 0.0;
            if (p_ok && k < k_len && ih >= 0 && ih < i32(c.h) && iw >= 0 && iw < i32(c.w)) {
                v = f32(input[x_group + ci * plane + u32(ih) * c.w + u32(iw)]);
            }
            tile_x[kl * 16u + pl / 4u][pl % 4u] = v;
        }
        workgroupBarrier();
        for (var kl = 0u; kl < TILE_K; kl++) {
            let w = tile_w[kl * 16u + lid.y];
            let x = tile_x[kl * 16u + lid.x];
            acc[0] += w.x * x;
            acc[1] += w.y * x;
            acc[2] += w.z * x;
            acc[3] += w.w * x;
        }
        workgroupBarrier();
    }
    store_block(c, sample, group, co_first + lid.y * 4u, p_first + lid.x * 4u, acc);
}

// Weight layout [Cin, Cout / groups, KH, KW] as PyTorch's ConvTranspose2d.
@compute @workgroup_size(256)
fn conv_transpose2d(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                    @builtin(local_invocation_index) lid: u32) {
    let c = params;
    let index = (wid.x + wid.y * nwg.x) * 256u + lid;
    if (index >= c.n * c.cout * c.ho * c.wo) { return; }
    let ow = i32(index % c.wo);
    let oh = i32((index / c.wo) % c.ho);
    let channel = (index / (c.wo * c.ho)) % c.cout;
    let sample = index / (c.wo * c.ho * c.cout);
    let cin_g = c.cin / c.groups;
    let cout_g = c.cout / c.groups;
    let group = channel / cout_g;
    let co = channel % cout_g;
    var acc = 0.0;
    for (var ci = 0u; ci < cin_g; ci++) {
        let cin = group * cin_g + ci;
        let x_base = (sample * c.cin + cin) * c.h * c.w;
        let w_base = (cin * cout_g + co) * c.kh * c.kw;
        for (var ky = 0u; ky < c.kh; ky++) {
            let ty = oh + c.ph - i32(ky) * c.dh;
            if (ty < 0 || ty % c.sh != 0) { continue; }
            let ih = ty / c.sh;
            if (ih >= i32(c.h)) { continue; }
            for (var kx = 0u; kx < c.kw; kx++) {
                let tx = ow + c.pw - i32(kx) * c.dw;
                if (tx < 0 || tx % c.sw != 0) { continue; }
                let iw = tx / c.sw;
                if (iw >= i32(c.w)) { continue; }
                acc += f32(input[x_base + u32(ih) * c.w + u32(iw)]) * f32(weight[w_base + ky * c.kw + kx]);
            }
        }
    }
    if (BIAS) { acc += f32(bias[channel]); }
    dst[index] = ET(activate(ACT, acc));
}

// The output gradient for `conv2d_weight_grad` (the other entry points leave it out).
@group(0) @binding(5) var<storage, read> out_grad: array<ET>;

// `conv2d_weight_grad`: dW[cout, k] = sum over (sample, pixel) of G[cout, pixel] * X[k, pixel]
// with k = (cin, kh, kw) gathered as in `conv2d`; each thread computes 4 output channels x 4 taps.
// The (sample, output row) range is split into `splits` chunks (wid.z / groups), each writing
// its partial sums to its own [Cout, Cin / groups * KH * KW] slab, summed afterwards.
// dst is [splits, Cout, Cin / groups * KH * KW]
@compute @workgroup_size(WG_X, WG_Y)
fn conv2d_weight_grad(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let c = weight_grad.conv;
    let chunk = weight_grad.chunk;
    let cin_g = c.cin / c.groups;
    let cout_g = c.cout / c.groups;
    let taps = c.kh * c.kw;
    let k_len = cin_g * taps;
    let pixels = c.ho * c.wo;
    let k0 = (wid.x * WG_X + lid.x) * 4u;
    let co0 = (wid.y * WG_Y + lid.y) * 4u;
    if (k0 >= k_len || co0 >= cout_g) { return; }
    let split = wid.z / c.groups;
    let group = wid.z % c.groups;
    var channel_in: vec4<u32>;
    var tap_y: vec4<i32>;
    var tap_x: vec4<i32>;
    var g_rows: vec4<u32>;
    for (var j = 0u; j < 4u; j++) {
        let k = min(k0 + j, k_len - 1u);
        channel_in[j] = group * cin_g + k / taps;
        tap_y[j] = i32((k % taps) / c.kw) * c.dh;
        tap_x[j] = i32(k % c.kw) * c.dw;
        g_rows[j] = (group * cout_g + min(co0 + j, cout_g - 1u)) * pixels;
    }
    let plane = c.h * c.w;
    let start = split * chunk;
    let end = min(start + chunk, c.n * c.ho);
    var acc: array<vec4<f32>, 4>;
    for (var r = start; r < end; r++) {
        let sample = r / c.ho;
        let oy = r % c.ho;
        let ih = vec4<i32>(i32(oy) * c.sh - c.ph) + tap_y;
        let row_ok = (ih >= vec4<i32>(0)) & (ih < vec4<i32>(i32(c.h)));
        let x_row = (vec4<u32>(sample * c.cin) + channel_in) * plane + vec4<u32>(max(ih, vec4<i32>(0))) * c.w;
        let g_row = sample * c.cout * pixels + oy * c.wo;
        var iw = tap_x - vec4<i32>(c.pw);
        for (var ox = 0u; ox < c.wo; ox++) {
            let ok = row_ok & (iw >= vec4<i32>(0)) & (iw < vec4<i32>(i32(c.w)));
            let safe = select(vec4<u32>(0u), x_row + vec4<u32>(max(iw, vec4<i32>(0))), ok);
            let x = select(vec4<f32>(0.0), vec4<f32>(f32(input[safe.x]), f32(input[safe.y]), f32(input[safe.z]), f32(input[safe.w])), ok);
            let g_at = g_row + ox;
            acc[0] += f32(out_grad[g_at + g_rows.x]) * x;
            acc[1] += f32(out_grad[g_at + g_rows.y]) * x;
            acc[2] += f32(out_grad[g_at + g_rows.z]) * x;
            acc[3] += f32(out_grad[g_at + g_rows.w]) * x;
            iw += vec4<i32>(c.sw);
        }
    }
    for (var i = 0u; i < 4u; i++) {
        let co = co0 + i;
        if (co >= cout_g) { break; }
        let row = (split * c.cout + group * cout_g + co) * k_len;
        for (var j = 0u; j < 4u; j++) {
            if (k0 + j >= k_len) { break; }
            dst[row + k0 + j] = ET(acc[i][j]);
        }
    }
}
