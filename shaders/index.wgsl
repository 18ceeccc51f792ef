// Gathers: rows of a tensor picked by u32 ids (embedding lookup and index-select along any axis,
// the tensor viewed as [outer, axis, inner]), and one-hot encoding. An id outside the axis gives
// NaN, so a bad id shows in the result instead of reading stray memory.

const WG: u32 = 256u;

// `index_select` and `index_add`: src and dst viewed as [outer, axis_len or ids_len, inner].
struct GatherParams {
    outer: u32,
    axis_len: u32,
    inner: u32,
    ids_len: u32,
}

struct OneHotParams {
    ids_len: u32,
    classes: u32,
}

@group(0) @binding(0) var<storage, read> gather: GatherParams;
@group(0) @binding(0) var<storage, read> encoding: OneHotParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src: array<ET>;
@group(0) @binding(3) var<storage, read> ids: array<u32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// dst is [outer, ids_len, inner]
@compute @workgroup_size(256)
fn index_select(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let axis_len = gather.axis_len;
    let inner = gather.inner;
    let count = gather.ids_len;
    if (i >= gather.outer * count * inner) { return; }
    let c = i % inner;
    let slot = (i / inner) % count;
    let o = i / (inner * count);
    let id = ids[slot];
    if (id >= axis_len) {
        dst[i] = ET(bitcast<f32>(0x7fc00000u));
        return;
    }
    dst[i] = ET(f32(src[(o * axis_len + id) * inner + c]));
}

// dst is [ids_len, classes]
@compute @workgroup_size(256)
fn one_hot(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let classes = encoding.classes;
    if (i >= encoding.ids_len * classes) { return; }
    dst[i] = ET(select(0.0, 1.0, ids[i / classes] == i % classes));
}

// The adjoint of `index_select`: dst [outer, axis_len, inner] gets, at each entry, the sum of the
// gradient rows (src, [outer, ids_len, inner]) whose id picks it. One thread per output
// element walks the ids, so the sum's order is fixed and the result deterministic.
@compute @workgroup_size(256)
fn index_add(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    let axis_len = gather.axis_len;
    let inner = gather.inner;
    let count = gather.ids_len;
    if (i >= gather.outer * axis_len * inner) { return; }
    let c = i % inner;
    let row = (i / inner) % axis_len;
    let o = i / (inner * axis_len);
    var acc = 0.0;
    for (var slot = 0u; slot < count; slot++) {
        if (ids[slot] == row) {
            acc += f32(src[(o * count + slot) * inner + c]);
        }
    }
    dst[i] = ET(acc);
}
