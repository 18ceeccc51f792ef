// Elementwise kernels (after activation.wgsl): unary maps, broadcasting binary ops and comparisons, and `where`.
// Binding 0 holds the parameters, binding 1 the output, bindings 2.. the inputs.
// Broadcasting reads each input through strides of the output's shape (0 on repeated axes).

const MAX_RANK: u32 = 8u;
const WG: u32 = 256u;

// Selects the operation; see `UnaryOp` and `BinaryOp` in src/ops/elementwise.rs.
override OP: u32 = 0u;

@group(0) @binding(0) var<storage, read> params: array<u32>;
@group(0) @binding(1) var<storage, read_write> dst: array<f32>;
@group(0) @binding(2) var<storage, read> src0: array<f32>;
@group(0) @binding(3) var<storage, read> src1: array<f32>;
@group(0) @binding(4) var<storage, read> src2: array<f32>;

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

fn apply_unary(x: f32, alpha: f32, beta: f32) -> f32 {
    if (OP < 8u) {
        return activate(OP, x);
    }
    switch OP {
        case 8u: { return -x; }
        case 9u: { return exp(x); }
        case 10u: { return log(x); }
        case 11u: { return sqrt(x); }
        case 12u: { return inverseSqrt(x); }
        case 13u: { return abs(x); }
        case 14u: { return pow(x, alpha); }
        case 15u: { return clamp(x, alpha, beta); }
        case 16u: { return select(alpha * x, x, x >= 0.0); }
        case 17u: { return x * alpha + beta; }
        case 18u: { return 1.0 / x; }
        case 19u: { return x * x; }
        case 20u: { return sin(x); }
        case 21u: { return cos(x); }
        default: { return x; }
    }
}

// d apply_unary(x) / dx for the same codes (clamp passes the gradient inside [min, max] and at
// its ends, as PyTorch's; abs has derivative 0 at 0).
fn unary_derivative(x: f32, alpha: f32, beta: f32) -> f32 {
    if (OP < 8u) {
        return activate_derivative(OP, x);
    }
    switch OP {
        case 8u: { return -1.0; }
        case 9u: { return exp(x); }
        case 10u: { return 1.0 / x; }
        case 11u: { return 0.5 * inverseSqrt(x); }
        case 12u: { return -0.5 * inverseSqrt(x) / x; }
        case 13u: { return sign(x); }
        case 14u: { return alpha * pow(x, alpha - 1.0); }
        case 15u: { return select(0.0, 1.0, x >= alpha && x <= beta); }
        case 16u: { return select(alpha, 1.0, x >= 0.0); }
        case 17u: { return alpha; }
        case 18u: { return -1.0 / (x * x); }
        case 19u: { return 2.0 * x; }
        case 20u: { return cos(x); }
        case 21u: { return -sin(x); }
        default: { return 1.0; }
    }
}

// params: [n, alpha bits, beta bits] ; dst = grad (binding 3) * d op(x) / dx, x at binding 2
@compute @workgroup_size(256)
fn unary_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    dst[i] = src1[i] * unary_derivative(src0[i], bitcast<f32>(params[1]), bitcast<f32>(params[2]));
}

// params: [n, alpha bits, beta bits]
@compute @workgroup_size(256)
fn unary(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    dst[i] = apply_unary(src0[i], bitcast<f32>(params[1]), bitcast<f32>(params[2]));
}

fn apply_binary(a: f32, b: f32) -> f32 {
    switch OP {
        case 0u: { return a + b; }
        case 1u: { return a - b; }
        case 2u: { return a * b; }
        case 3u: { return a / b; }
        case 4u: { return pow(a, b); }
        case 5u: { return max(a, b); }
        case 6u: { return min(a, b); }
        case 7u: { return select(0.0, 1.0, a == b); }
        case 8u: { return select(0.0, 1.0, a != b); }
        case 9u: { return select(0.0, 1.0, a < b); }
        case 10u: { return select(0.0, 1.0, a <= b); }
        case 11u: { return select(0.0, 1.0, a > b); }
        case 12u: { return select(0.0, 1.0, a >= b); }
        default: { return a; }
    }
}

// Offsets of output element `i` in each input, given params laid out as
// [n, rank, dims[8], strides0[8], strides1[8], strides2[8]].
fn input_offsets(i: u32) -> vec3<u32> {
    let rank = params[1];
    var rest = i;
    var offsets = vec3<u32>(0u, 0u, 0u);
    for (var d = 0u; d < rank; d++) {
        let axis = rank - 1u - d;
        let dim = params[2u + axis];
        let coord = rest % dim;
        rest = rest / dim;
        offsets.x += coord * params[2u + MAX_RANK + axis];
        offsets.y += coord * params[2u + 2u * MAX_RANK + axis];
        offsets.z += coord * params[2u + 3u * MAX_RANK + axis];
    }
    return offsets;
}

@compute @workgroup_size(256)
fn binary(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let o = input_offsets(i);
    dst[i] = apply_binary(src0[o.x], src1[o.y]);
}

// dst = cond != 0 ? src1 : src2
@compute @workgroup_size(256)
fn where_select(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let o = input_offsets(i);
    dst[i] = select(src2[o.z], src1[o.y], src0[o.x] != 0.0);
}

// `gated`: dst[r, j] = src0[r, j] * act(src0[r, half + j]), each row of src0 a value half and
// a gate half (GEGLU with GELU), act the activation code OP. params: [output count, half]
@compute @workgroup_size(256)
fn gated(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let half = params[1];
    let at = (i / half) * 2u * half + i % half;
    dst[i] = src0[at] * activate(OP, src0[at + half]);
}

// `gated_backward`: the gradient of `gated` with respect to src0 from the output gradient src1,
// dst shaped like src0. params: [input count, half]
@compute @workgroup_size(256)
fn gated_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= params[0]) { return; }
    let half = params[1];
    let row = i / (2u * half);
    let j = i % half;
    let at = row * 2u * half + j;
    let g = src1[row * half + j];
    let gate = src0[at + half];
    if (i % (2u * half) < half) {
        dst[i] = g * activate(OP, gate);
    } else {
        dst[i] = g * src0[at] * activate_derivative(OP, gate);
    }
}
