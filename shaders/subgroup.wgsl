// Workgroup-wide reductions over subgroup operations, the interface of `workgroup.wgsl`: each
// subgroup combines its values in registers, its first lane leaves one partial in workgroup
// memory, and every thread folds the partials in subgroup order (the same order everywhere, so
// every thread gets the same bits). Compiled only where the device has `SUBGROUP`.

const WG: u32 = 256u;

// The invocation builtins the reductions need.
struct Threads {
    @builtin(local_invocation_index) index: u32,
    @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_id) subgroup: u32,
    @builtin(num_subgroups) subgroups: u32,
}

var<workgroup> partial: array<f32, WG>;

fn workgroup_sum(threads: Threads, value: f32) -> f32 {
    let own = subgroupAdd(value);
    if (threads.lane == 0u) { partial[threads.subgroup] = own; }
    workgroupBarrier();
    var result = partial[0];
    for (var s = 1u; s < threads.subgroups; s++) { result += partial[s]; }
    workgroupBarrier();
    return result;
}

fn workgroup_max(threads: Threads, value: f32) -> f32 {
    let own = subgroupMax(value);
    if (threads.lane == 0u) { partial[threads.subgroup] = own; }
    workgroupBarrier();
    var result = partial[0];
    for (var s = 1u; s < threads.subgroups; s++) { result = max(result, partial[s]); }
    workgroupBarrier();
    return result;
}

fn workgroup_min(threads: Threads, value: f32) -> f32 {
    return -workgroup_max(threads, -value);
}
