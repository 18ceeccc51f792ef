// Softmax and log-softmax along the last axis (after workgroup.wgsl or subgroup.wgsl): one workgroup per row, max-subtracted so that
// large logits never overflow.

// true: log-softmax; false: softmax.
override LOG: bool = false;

struct SoftmaxParams {
    rows: u32,
    len: u32,
}

@group(0) @binding(0) var<storage, read> params: SoftmaxParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src: array<ET>;

@compute @workgroup_size(256)
fn softmax_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                threads: Threads) {
    let lid = threads.index;
    let row = wid.x + wid.y * nwg.x;
    if (row >= params.rows) { return; }
    let len = params.len;
    let base = row * len;
    var local_max = -3.4028235e38;
    for (var j = lid; j < len; j += WG) { local_max = max(local_max, f32(src[base + j])); }
    let row_max = workgroup_max(threads, local_max);
    var local_sum = 0.0;
    for (var j = lid; j < len; j += WG) { local_sum += exp(f32(src[base + j]) - row_max); }
    let total = workgroup_sum(threads, local_sum);
    if (LOG) {
        let log_total = log(total);
        for (var j = lid; j < len; j += WG) { dst[base + j] = ET(f32(src[base + j]) - row_max - log_total); }
    } else {
        let inv = 1.0 / total;
        for (var j = lid; j < len; j += WG) { dst[base + j] = ET(exp(f32(src[base + j]) - row_max) * inv); }
    }
}
