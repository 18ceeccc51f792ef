// Normalisation over contiguous groups of a tensor (after activation.wgsl and workgroup.wgsl or
// subgroup.wgsl): group norm (a group = channels_per_group channels x spatial positions of one
// sample) and layer norm (a group = one row, channels = row length, spatial = 1). One workgroup
// per group; two-pass mean and variance (population variance, as PyTorch's group_norm and
// layer_norm use). The affine scale and shift apply per channel,
// then the activation ACT (e.g. the U-Net's GroupNorm + SiLU in one dispatch).

// Whether gamma and beta are applied.
override AFFINE: bool = true;
// Activation code (see activation.wgsl), applied after the affine.
override ACT: u32 = 0u;

struct NormParams {
    groups: u32,
    channels_per_group: u32,
    spatial: u32,
    groups_per_sample: u32,
    eps: f32,
}

@group(0) @binding(0) var<storage, read> params: NormParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src: array<ET>;
@group(0) @binding(3) var<storage, read> gamma: array<ET>;
@group(0) @binding(4) var<storage, read> beta: array<ET>;

@compute @workgroup_size(256)
fn normalize_groups(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                    threads: Threads) {
    let lid = threads.index;
    let group = wid.x + wid.y * nwg.x;
    if (group >= params.groups) { return; }
    let channels = params.channels_per_group;
    let spatial = params.spatial;
    let len = channels * spatial;
    let base = group * len;
    let eps = params.eps;
    var sum = 0.0;
    for (var j = lid; j < len; j += WG) { sum += f32(src[base + j]); }
    let mean = workgroup_sum(threads, sum) / f32(len);
    var squares = 0.0;
    for (var j = lid; j < len; j += WG) {
        let d = f32(src[base + j]) - mean;
        squares += d * d;
    }
    let rstd = inverseSqrt(workgroup_sum(threads, squares) / f32(len) + eps);
    let first_channel = (group % params.groups_per_sample) * channels;
    for (var j = lid; j < len; j += WG) {
        var y = (f32(src[base + j]) - mean) * rstd;
        if (AFFINE) {
            let c = first_channel + j / spatial;
            y = y * f32(gamma[c]) + f32(beta[c]);
        }
        dst[base + j] = ET(activate(ACT, y));
    }
}
