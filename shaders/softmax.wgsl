// Softmax and log-softmax along the last axis (after workgroup.wgsl or subgroup.wgsl),
// max-subtracted so that large logits never overflow. `softmax_rows`: one workgroup per row.
// `softmax_short_rows`: one thread per row, for rows so short (a cross-attention map's 77 tokens)
// that a workgroup per row would leave most of its threads idle.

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

@compute @workgroup_size(64)
fn softmax_short_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                      @builtin(local_invocation_index) lid: u32) {
    let row = (wid.x + wid.y * nwg.x) * 64u + lid;
    if (row >= params.rows) { return; }
    let len = params.len;
    let base = row * len;
    var row_max = -3.4028235e38;
    for (var j = 0u; j < len; j++) { row_max = max(row_max, f32(src[base + j])); }
    var total = 0.0;
    for (var j = 0u; j < len; j++) { total += exp(f32(src[base + j]) - row_max); }
    if (LOG) {
        let log_total = log(total);
        for (var j = 0u; j < len; j++) { dst[base + j] = ET(f32(src[base + j]) - row_max - log_total); }
    } else {
        let inv = 1.0 / total;
        for (var j = 0u; j < len; j++) { dst[base + j] = ET(exp(f32(src[base + j]) - row_max) * inv); }
    }
}
