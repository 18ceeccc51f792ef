// Reductions along one axis of a tensor viewed as [outer, len, inner] (after workgroup.wgsl or
// subgroup.wgsl).
// `reduce_rows` (inner = 1): one workgroup per row, a workgroup reduction.
// `reduce_strided` (inner > 1): one thread per output, walking the axis.
// Variance is two-pass (mean first, then squared deviations) for accuracy.

// 0 sum, 1 mean, 2 max, 3 min, 4 variance, 5 argmax (see `ReduceOp` in src/ops/reduce.rs).
override OP: u32 = 0u;

// The source viewed as [outer, len, inner], outputs = outer * inner (the rows kernels take
// inner = 1); correction is the variance's divisor offset (len - correction).
struct ReduceParams {
    outputs: u32,
    len: u32,
    inner: u32,
    correction: f32,
}

@group(0) @binding(0) var<storage, read> params: ReduceParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src: array<ET>;
@group(0) @binding(3) var<storage, read_write> indices: array<u32>;

var<workgroup> partial_index: array<u32, WG>;

fn identity() -> f32 {
    switch OP {
        case 2u, 5u: { return -3.4028235e38; }
        case 3u: { return 3.4028235e38; }
        default: { return 0.0; }
    }
}

// Workgroup-wide sum, max or min of each thread's `value`, by OP.
fn workgroup_combine(threads: Threads, value: f32) -> f32 {
    switch OP {
        case 2u: { return workgroup_max(threads, value); }
        case 3u: { return workgroup_min(threads, value); }
        default: { return workgroup_sum(threads, value); }
    }
}

fn combine(a: f32, b: f32) -> f32 {
    switch OP {
        case 2u: { return max(a, b); }
        case 3u: { return min(a, b); }
        default: { return a + b; }
    }
}

fn row_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

// sum/mean/max/min/variance
@compute @workgroup_size(256)
fn reduce_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               threads: Threads) {
    let lid = threads.index;
    let row = row_index(wid, nwg);
    if (row >= params.outputs) { return; }
    let len = params.len;
    let base = row * len;
    var acc = identity();
    for (var j = lid; j < len; j += WG) {
        acc = combine(acc, f32(src[base + j]));
    }
    let total = workgroup_combine(threads, acc);
    if (OP != 4u) {
        if (lid == 0u) {
            dst[row] = ET(select(total, total / f32(len), OP == 1u));
        }
        return;
    }
    let mean = total / f32(len);
    var squares = 0.0;
    for (var j = lid; j < len; j += WG) {
        let d = f32(src[base + j]) - mean;
        squares += d * d;
    }
    let sum_squares = workgroup_combine(threads, squares);
    if (lid == 0u) {
        dst[row] = ET(sum_squares / (f32(len) - params.correction));
    }
}

// the first index of the maximum, like torch.argmax
@compute @workgroup_size(256)
fn argmax_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let row = row_index(wid, nwg);
    if (row >= params.outputs) { return; }
    let len = params.len;
    let base = row * len;
    var best = -3.4028235e38;
    var best_index = 0xffffffffu;
    for (var j = lid; j < len; j += WG) {
        let v = f32(src[base + j]);
        if (v > best || best_index == 0xffffffffu) {
            best = v;
            best_index = j;
        }
    }
    partial[lid] = best;
    partial_index[lid] = best_index;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            let other = partial[lid + stride];
            let other_index = partial_index[lid + stride];
            let mine_index = partial_index[lid];
            let better = other_index != 0xffffffffu && (mine_index == 0xffffffffu
                || other > partial[lid] || (other == partial[lid] && other_index < mine_index));
            if (better) {
                partial[lid] = other;
                partial_index[lid] = other_index;
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        indices[row] = partial_index[0];
    }
}

fn thread_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// Offset of the first element reduced into output `i` of [outer, len, inner].
fn strided_base(i: u32) -> u32 {
    let inner = params.inner;
    return (i / inner) * params.len * inner + i % inner;
}

// sum/mean/max/min/variance
@compute @workgroup_size(256)
fn reduce_strided(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = thread_index(wid, nwg, lid);
    if (i >= params.outputs) { return; }
    let len = params.len;
    let inner = params.inner;
    let base = strided_base(i);
    var acc = identity();
    for (var j = 0u; j < len; j++) {
        acc = combine(acc, f32(src[base + j * inner]));
    }
    if (OP != 4u) {
        dst[i] = ET(select(acc, acc / f32(len), OP == 1u));
        return;
    }
    let mean = acc / f32(len);
    var squares = 0.0;
    for (var j = 0u; j < len; j++) {
        let d = f32(src[base + j * inner]) - mean;
        squares += d * d;
    }
    dst[i] = ET(squares / (f32(len) - params.correction));
}

@compute @workgroup_size(256)
fn argmax_strided(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = thread_index(wid, nwg, lid);
    if (i >= params.outputs) { return; }
    let len = params.len;
    let inner = params.inner;
    let base = strided_base(i);
    var best = f32(src[base]);
    var best_index = 0u;
    for (var j = 1u; j < len; j++) {
        let v = f32(src[base + j * inner]);
        if (v > best) {
            best = v;
            best_index = j;
        }
    }
    indices[i] = best_index;
}
