// Conversions between f32 and f16 tensors. Compiled at f16 precision only, where `ET` is f16.

const WG: u32 = 256u;

// `to_half` and `to_single`: count elements.
struct CastParams {
    count: u32,
}

@group(0) @binding(0) var<storage, read> params: CastParams;
@group(0) @binding(1) var<storage, read_write> half_dst: array<ET>;
@group(0) @binding(2) var<storage, read> single_src: array<f32>;
@group(0) @binding(1) var<storage, read_write> single_dst: array<f32>;
@group(0) @binding(2) var<storage, read> half_src: array<ET>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// f32 to f16, rounding to nearest; magnitudes beyond f16's range become infinities.
@compute @workgroup_size(256)
fn to_half(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params.count) { return; }
    half_dst[i] = ET(single_src[i]);
}

// f16 to f32, exactly.
@compute @workgroup_size(256)
fn to_single(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params.count) { return; }
    single_dst[i] = f32(half_src[i]);
}
