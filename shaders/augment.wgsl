// Image augmentation on NCHW tensors, after DrQ-v2: replicate padding, and translation by a
// per-sample offset sampled bilinearly (zeros outside), which with integer offsets is DrQ-v2's
// random shift (its grid_sample lands exactly on pixel centres). Each forward has a gather-form
// backward: one thread per input element sums what it contributed to, so results are
// deterministic. One element per thread.

const WG: u32 = 256u;

// planes = N * C.
struct PadParams {
    planes: u32,
    h: u32,
    w: u32,
    pad: u32,
}

// The input is [n, c, h, w], the output [n, c, ho, wo].
struct TranslateParams {
    n: u32,
    c: u32,
    h: u32,
    w: u32,
    ho: u32,
    wo: u32,
}

@group(0) @binding(0) var<storage, read> padding: PadParams;
@group(0) @binding(0) var<storage, read> shift: TranslateParams;
@group(0) @binding(1) var<storage, read_write> dst: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<f32>;
// Per-sample (y, x) offsets in pixels, [N, 2].
@group(0) @binding(3) var<storage, read> offsets: array<f32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// dst is [N*C, H + 2 pad, W + 2 pad]
@compute @workgroup_size(256)
fn pad_replicate(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                 @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let h = padding.h;
    let w = padding.w;
    let pad = padding.pad;
    let hp = h + 2u * pad;
    let wp = w + 2u * pad;
    if (i >= padding.planes * hp * wp) { return; }
    let x = i % wp;
    let y = (i / wp) % hp;
    let plane = i / (wp * hp);
    let sy = u32(clamp(i32(y) - i32(pad), 0, i32(h) - 1));
    let sx = u32(clamp(i32(x) - i32(pad), 0, i32(w) - 1));
    dst[i] = src[(plane * h + sy) * w + sx];
}

// src is the padded gradient, dst [N*C, H, W]
@compute @workgroup_size(256)
fn pad_replicate_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let h = padding.h;
    let w = padding.w;
    let pad = padding.pad;
    if (i >= padding.planes * h * w) { return; }
    let x = i % w;
    let y = (i / w) % h;
    let plane = i / (w * h);
    let wp = w + 2u * pad;
    let hp = h + 2u * pad;
    // Edge pixels also own the padding beyond them.
    let y_lo = select(y + pad, 0u, y == 0u);
    let y_hi = select(y + pad, h - 1u + 2u * pad, y == h - 1u);
    let x_lo = select(x + pad, 0u, x == 0u);
    let x_hi = select(x + pad, w - 1u + 2u * pad, x == w - 1u);
    var acc = 0.0;
    for (var yy = y_lo; yy <= y_hi; yy++) {
        for (var xx = x_lo; xx <= x_hi; xx++) {
            acc += src[(plane * hp + yy) * wp + xx];
        }
    }
    dst[i] = acc;
}

// src at (y, x) of an h x w plane, 0 outside it.
fn tap(plane: u32, h: u32, w: u32, y: i32, x: i32) -> f32 {
    if (y < 0 || x < 0 || y >= i32(h) || x >= i32(w)) { return 0.0; }
    return src[(plane * h + u32(y)) * w + u32(x)];
}

// dst[n, c, i, j] = bilinear sample of src at (i + oy[n], j + ox[n])
@compute @workgroup_size(256)
fn translate_bilinear(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                      @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let c = shift.c;
    let h = shift.h;
    let w = shift.w;
    let ho = shift.ho;
    let wo = shift.wo;
    if (i >= shift.n * c * ho * wo) { return; }
    let ox = i % wo;
    let oy = (i / wo) % ho;
    let plane = i / (wo * ho);
    let sample = plane / c;
    let py = f32(oy) + offsets[2u * sample];
    let px = f32(ox) + offsets[2u * sample + 1u];
    let y0 = floor(py);
    let x0 = floor(px);
    let fy = py - y0;
    let fx = px - x0;
    let yi = i32(y0);
    let xi = i32(x0);
    dst[i] = (1.0 - fy) * ((1.0 - fx) * tap(plane, h, w, yi, xi) + fx * tap(plane, h, w, yi, xi + 1))
        + fy * ((1.0 - fx) * tap(plane, h, w, yi + 1, xi) + fx * tap(plane, h, w, yi + 1, xi + 1));
}

// src is the output gradient [N, C, Ho, Wo], dst [N, C, H, W].
// Input row r receives from output rows r - floor(oy) (weight 1 - fy) and r - floor(oy) - 1 (fy).
@compute @workgroup_size(256)
fn translate_bilinear_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                               @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let c = shift.c;
    let h = shift.h;
    let w = shift.w;
    let ho = shift.ho;
    let wo = shift.wo;
    if (i >= shift.n * c * h * w) { return; }
    let x = i32(i % w);
    let y = i32((i / w) % h);
    let plane = i / (w * h);
    let sample = plane / c;
    let oy = offsets[2u * sample];
    let ox = offsets[2u * sample + 1u];
    let fy = oy - floor(oy);
    let fx = ox - floor(ox);
    let r = y - i32(floor(oy));
    let q = x - i32(floor(ox));
    dst[i] = (1.0 - fy) * ((1.0 - fx) * tap(plane, ho, wo, r, q) + fx * tap(plane, ho, wo, r, q - 1))
        + fy * ((1.0 - fx) * tap(plane, ho, wo, r - 1, q) + fx * tap(plane, ho, wo, r - 1, q - 1));
}
