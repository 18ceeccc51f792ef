// Fused optimiser updates, in place on the parameter and its state, one element per thread.
// The arithmetic follows PyTorch's single-tensor Adam, AdamW and SGD step for step, so one step
// matches it to float rounding.

const WG: u32 = 256u;

// AdamW's decoupled weight decay (true) or Adam's L2 term added to the gradient (false).
override DECOUPLED: bool = false;

// `adam_step`'s parameters; step_size = lr / (1 - beta1^t), root_correction2 = sqrt(1 - beta2^t).
struct AdamParams {
    count: u32,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    weight_decay: f32,
    step_size: f32,
    root_correction2: f32,
}

// `sgd_step`'s parameters; first is 1 on the first step (the momentum buffer starts as the
// gradient), else 0.
struct SgdParams {
    count: u32,
    lr: f32,
    momentum: f32,
    dampening: f32,
    weight_decay: f32,
    first: u32,
}

@group(0) @binding(0) var<storage, read> adam: AdamParams;
@group(0) @binding(0) var<storage, read> sgd: SgdParams;
@group(0) @binding(1) var<storage, read_write> param: array<f32>;
@group(0) @binding(2) var<storage, read> grad: array<f32>;
@group(0) @binding(3) var<storage, read_write> first_moment: array<f32>;
@group(0) @binding(4) var<storage, read_write> second_moment: array<f32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

@compute @workgroup_size(256)
fn adam_step(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= adam.count) { return; }
    let lr = adam.lr;
    let beta1 = adam.beta1;
    let beta2 = adam.beta2;
    let eps = adam.eps;
    let decay = adam.weight_decay;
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
    let denom = sqrt(v) / adam.root_correction2 + eps;
    param[i] = p - adam.step_size * (m / denom);
}

// The momentum buffer is first_moment (unused without momentum).
@compute @workgroup_size(256)
fn sgd_step(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= sgd.count) { return; }
    let lr = sgd.lr;
    let momentum = sgd.momentum;
    var d = grad[i] + sgd.weight_decay * param[i];
    if (momentum != 0.0) {
        var buf = d;
        if (sgd.first == 0u) {
            buf = momentum * first_moment[i] + (1.0 - sgd.dampening) * d;
        }
        first_moment[i] = buf;
        d = buf;
    }
    param[i] = param[i] - lr * d;
}
