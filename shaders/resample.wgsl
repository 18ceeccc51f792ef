// Resampling of NCHW tensors: nearest upsampling by an integer factor, and 2-D average and max
// pooling (average counts padded cells, as PyTorch's default count_include_pad does).
// One output element per thread.

const WG: u32 = 256u;

// true: max pooling; false: average pooling.
override MAX_POOL: bool = false;

// planes = N * C.
struct UpsampleParams {
    planes: u32,
    h: u32,
    w: u32,
    factor: u32,
}

// planes = N * C; the output is ho x wo.
struct PoolParams {
    planes: u32,
    h: u32,
    w: u32,
    ho: u32,
    wo: u32,
    kh: u32,
    kw: u32,
    stride_h: u32,
    stride_w: u32,
    pad_h: u32,
    pad_w: u32,
}

@group(0) @binding(0) var<storage, read> upsample: UpsampleParams;
@group(0) @binding(0) var<storage, read> pool: PoolParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src: array<ET>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

@compute @workgroup_size(256)
fn upsample_nearest(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                    @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let h = upsample.h;
    let w = upsample.w;
    let f = upsample.factor;
    let wo = w * f;
    let ho = h * f;
    if (i >= upsample.planes * ho * wo) { return; }
    let x = i % wo;
    let y = (i / wo) % ho;
    let plane = i / (wo * ho);
    dst[i] = ET(f32(src[(plane * h + y / f) * w + x / f]));
}

@compute @workgroup_size(256)
fn pool2d(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let h = pool.h;
    let w = pool.w;
    let ho = pool.ho;
    let wo = pool.wo;
    if (i >= pool.planes * ho * wo) { return; }
    let kh = pool.kh;
    let kw = pool.kw;
    let ox = i % wo;
    let oy = (i / wo) % ho;
    let plane = i / (wo * ho);
    let y0 = i32(oy * pool.stride_h) - i32(pool.pad_h);
    let x0 = i32(ox * pool.stride_w) - i32(pool.pad_w);
    var best = -3.4028235e38;
    var sum = 0.0;
    for (var ky = 0u; ky < kh; ky++) {
        let y = y0 + i32(ky);
        if (y < 0 || y >= i32(h)) { continue; }
        for (var kx = 0u; kx < kw; kx++) {
            let x = x0 + i32(kx);
            if (x < 0 || x >= i32(w)) { continue; }
            let v = f32(src[(plane * h + u32(y)) * w + u32(x)]);
            best = max(best, v);
            sum += v;
        }
    }
    dst[i] = ET(select(sum / f32(kh * kw), best, MAX_POOL));
}

// The output gradient for `pool2d_backward`.
@group(0) @binding(3) var<storage, read> out_grad: array<ET>;

// The gradient of `pool2d`'s input: each input element (one per thread) gathers from every window
// that covers it. Average: grad / (KH * KW). Max: the grad of each window whose first maximum
// (in row-major order, as the forward scans) is this element.
@compute @workgroup_size(256)
fn pool2d_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let h = pool.h;
    let w = pool.w;
    let ho = pool.ho;
    let wo = pool.wo;
    if (i >= pool.planes * h * w) { return; }
    let kh = pool.kh;
    let kw = pool.kw;
    let sh = pool.stride_h;
    let sw = pool.stride_w;
    let ph = pool.pad_h;
    let pw = pool.pad_w;
    let x = i % w;
    let y = (i / w) % h;
    let plane = i / (w * h);
    // Windows oy with oy * sh - ph <= y < oy * sh - ph + kh.
    let oy_lo = select(0u, (y + ph + 1u - kh + sh - 1u) / sh, y + ph + 1u > kh);
    let oy_hi = min((y + ph) / sh + 1u, ho);
    let ox_lo = select(0u, (x + pw + 1u - kw + sw - 1u) / sw, x + pw + 1u > kw);
    let ox_hi = min((x + pw) / sw + 1u, wo);
    var acc = 0.0;
    for (var oy = oy_lo; oy < oy_hi; oy++) {
        for (var ox = ox_lo; ox < ox_hi; ox++) {
            let g = f32(out_grad[(plane * ho + oy) * wo + ox]);
            if (!MAX_POOL) {
                acc += g / f32(kh * kw);
                continue;
            }
            let y0 = i32(oy * sh) - i32(ph);
            let x0 = i32(ox * sw) - i32(pw);
            var best = -3.4028235e38;
            var best_at = 0xffffffffu;
            for (var ky = 0u; ky < kh; ky++) {
                let yy = y0 + i32(ky);
                if (yy < 0 || yy >= i32(h)) { continue; }
                for (var kx = 0u; kx < kw; kx++) {
                    let xx = x0 + i32(kx);
                    if (xx < 0 || xx >= i32(w)) { continue; }
                    let at = u32(yy) * w + u32(xx);
                    let v = f32(src[plane * h * w + at]);
                    if (v > best || best_at == 0xffffffffu) {
                        best = v;
                        best_at = at;
                    }
                }
            }
            if (best_at == y * w + x) { acc += g; }
        }
    }
    dst[i] = ET(acc);
}
