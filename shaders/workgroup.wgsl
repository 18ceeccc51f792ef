// Workgroup-wide reductions shared by the reduce, softmax and norm kernels (prepended to each),
// as a tree in workgroup memory; `subgroup.wgsl` is the same interface over subgroup operations.
// Every kernel using them runs 256 threads per workgroup, takes its `Threads` as an entry-point
// argument and calls them in uniform control flow; every thread gets the result.

const WG: u32 = 256u;

// The invocation builtins the reductions need.
struct Threads {
    @builtin(local_invocation_index) index: u32,
}

var<workgroup> partial: array<f32, WG>;

fn workgroup_sum(threads: Threads, value: f32) -> f32 {
    let lid = threads.index;
    partial[lid] = value;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) { partial[lid] = partial[lid] + partial[lid + stride]; }
        workgroupBarrier();
    }
    let result = partial[0];
    workgroupBarrier();
    return result;
}

fn workgroup_max(threads: Threads, value: f32) -> f32 {
    let lid = threads.index;
    partial[lid] = value;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) { partial[lid] = max(partial[lid], partial[lid + stride]); }
        workgroupBarrier();
    }
    let result = partial[0];
    workgroupBarrier();
    return result;
}

fn workgroup_min(threads: Threads, value: f32) -> f32 {
    return -workgroup_max(threads, -value);
}
