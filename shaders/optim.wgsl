// Fused optimiser updates, in place on the parameter and its state, one element per thread.
// The arithmetic follows PyTorch's single-tensor Adam, AdamW and SGD step for step, so one step
// matches it to float rounding.

const WG: u32 = 256u;

// AdamW's decoupled weight decay (true) or Adam's L2 term added to the gradient (false).
override DECOUPLED: bool = false;

@group(0) @binding(0) var<storage, read> params: array<u32>;
@group(0) @binding(1) var<storage, read_write> param: array<f32>;
@group(0) @binding(2) var<storage, read> grad: array<f32>;
@group(0) @binding(3) var<storage, read_write> first_moment: array<f32>;
@group(0) @binding(4) var<storage, read_write> second_moment: array<f32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

fn float_param(i: u32) -> f32 {
    return bitcast<f32>(params[i]);
}

// params: [n, lr, beta1, beta2, eps, weight_decay, step_size = lr / (1 - beta1^t),
//          sqrt(1 - beta2^t)] (floats as bits)
@compute @workgroup_size(256)
fn adam_step(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let lr = float_param(1u);
    let beta1 = float_param(2u);
    let beta2 = float_param(3u);
    let eps = float_param(4u);
    let decay = float_param(5u);
    var p = param[i];
    var g = grad[i];
    if (DECOUPLED) {
        p = p * (1.0 - lr * decay);
    } else {
        g = g + decay * p;
    }
    let m = first_moment[i] + (1.0 - beta1) * (g - first_moment[i]);
    let v = second_moment[i] * beta2 + (1.0 - beta2) * g * g;
    first_moment[i] = m;
    second_moment[i] = v;
    let denom = sqrt(v) / float_param(7u) + eps;
    param[i] = p - float_param(6u) * (m / denom);
}

// params: [n, lr, momentum, dampening, weight_decay, first step (0/1)]; binding 3 is the momentum
// buffer (unused without momentum).
@compute @workgroup_size(256)
fn sgd_step(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let lr = float_param(1u);
    let momentum = float_param(2u);
    var d = grad[i] + float_param(4u) * param[i];
    if (momentum != 0.0) {
        var buf = d;
        if (params[5] == 0u) {
            buf = momentum * first_moment[i] + (1.0 - float_param(3u)) * d;
        }
        first_moment[i] = buf;
        d = buf;
    }
    param[i] = param[i] - lr * d;
}
