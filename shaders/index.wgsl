// Gathers: rows of a tensor picked by u32 ids (embedding lookup and index-select along any axis,
// the tensor viewed as [outer, axis, inner]), and one-hot encoding. An id outside the axis gives
// NaN, so a bad id shows in the result instead of reading stray memory.

const WG: u32 = 256u;

@group(0) @binding(0) var<storage, read> params: array<u32>;
@group(0) @binding(1) var<storage, read_write> dst: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<f32>;
@group(0) @binding(3) var<storage, read> ids: array<u32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// params: [outer, axis_len, inner, ids_len]; dst is [outer, ids_len, inner]
@compute @workgroup_size(256)
fn index_select(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let axis_len = params[1];
    let inner = params[2];
    let count = params[3];
    if (i >= params[0] * count * inner) { return; }
    let c = i % inner;
    let slot = (i / inner) % count;
    let o = i / (inner * count);
    let id = ids[slot];
    if (id >= axis_len) {
        dst[i] = bitcast<f32>(0x7fc00000u);
        return;
    }
    dst[i] = src[(o * axis_len + id) * inner + c];
}

// params: [ids_len, classes]; dst is [ids_len, classes]
@compute @workgroup_size(256)
fn one_hot(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let classes = params[1];
    if (i >= params[0] * classes) { return; }
    dst[i] = select(0.0, 1.0, ids[i / classes] == i % classes);
}

// The adjoint of `index_select`: dst [outer, axis_len, inner] gets, at each entry, the sum of the
// gradient rows (binding 2, [outer, ids_len, inner]) whose id picks it. One thread per output
// element walks the ids, so the sum's order is fixed and the result deterministic.
// params: [outer, axis_len, inner, ids_len]
@compute @workgroup_size(256)
fn index_add(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let axis_len = params[1];
    let inner = params[2];
    let count = params[3];
    if (i >= params[0] * axis_len * inner) { return; }
    let c = i % inner;
    let row = (i / inner) % axis_len;
    let o = i / (inner * axis_len);
    var acc = 0.0;
    for (var slot = 0u; slot < count; slot++) {
        if (ids[slot] == row) {
            acc += src[(o * count + slot) * inner + c];
        }
    }
    dst[i] = acc;
}
