// Elementwise kernels (after activation.wgsl): unary maps, broadcasting binary ops and comparisons, and `where`.
// Broadcasting reads each input through strides of the output's shape (0 on repeated axes).

const MAX_RANK: u32 = 8u;
const WG: u32 = 256u;

// Selects the operation; see `UnaryOp` and `BinaryOp` in src/ops/elementwise.rs.
override OP: u32 = 0u;

// `unary` and `unary_backward`: alpha and beta parametrise the op (see `UnaryOp::code`).
struct UnaryParams {
    count: u32,
    alpha: f32,
    beta: f32,
}

// `binary` and `where_select`: the output's first rank dims, and strides[k] of input k (src0,
// src1, src2) over them (0 on repeated axes).
struct BroadcastParams {
    count: u32,
    rank: u32,
    dims: array<u32, MAX_RANK>,
    strides: array<array<u32, MAX_RANK>, 3>,
}

// `gated` and `gated_backward`: count is the dispatch's elements (output for `gated`, input for
// its backward), half the width of each half.
struct GatedParams {
    count: u32,
    half: u32,
}

@group(0) @binding(0) var<storage, read> map: UnaryParams;
@group(0) @binding(0) var<storage, read> broadcast: BroadcastParams;
@group(0) @binding(0) var<storage, read> gating: GatedParams;
@group(0) @binding(1) var<storage, read_write> dst: array<ET>;
@group(0) @binding(2) var<storage, read> src0: array<ET>;
@group(0) @binding(3) var<storage, read> src1: array<ET>;
@group(0) @binding(4) var<storage, read> src2: array<ET>;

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

// dst = grad (src1) * d op(x) / dx, x in src0
@compute @workgroup_size(256)
fn unary_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= map.count) { return; }
    dst[i] = ET(f32(src1[i]) * unary_derivative(f32(src0[i]), map.alpha, map.beta));
}

@compute @workgroup_size(256)
fn unary(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= map.count) { return; }
    dst[i] = ET(apply_unary(f32(src0[i]), map.alpha, map.beta));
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

// Offsets of output element `i` in each input.
fn input_offsets(i: u32) -> vec3<u32> {
    let rank = broadcast.rank;
    var rest = i;
    var offsets = vec3<u32>(0u, 0u, 0u);
    for (var d = 0u; d < rank; d++) {
        let axis = rank - 1u - d;
        let dim = broadcast.dims[axis];
        let coord = rest % dim;
        rest = rest / dim;
        offsets.x += coord * broadcast.strides[0][axis];
        offsets.y += coord * broadcast.strides[1][axis];
        offsets.z += coord * broadcast.strides[2][axis];
    }
    return offsets;
}

@compute @workgroup_size(256)
fn binary(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= broadcast.count) { return; }
    let o = input_offsets(i);
    dst[i] = ET(apply_binary(f32(src0[o.x]), f32(src1[o.y])));
}

// dst = cond != 0 ? src1 : src2
@compute @workgroup_size(256)
fn where_select(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= broadcast.count) { return; }
    let o = input_offsets(i);
    dst[i] = ET(select(f32(src2[o.z]), f32(src1[o.y]), f32(src0[o.x]) != 0.0));
}

// `gated`: dst[r, j] = src0[r, j] * act(src0[r, half + j]), each row of src0 a value half and
// a gate half (GEGLU with GELU), act the activation code OP.
@compute @workgroup_size(256)
fn gated(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= gating.count) { return; }
    let half = gating.half;
    let at = (i / half) * 2u * half + i % half;
    dst[i] = ET(f32(src0[at]) * activate(OP, f32(src0[at + half])));
}

// `gated_backward`: the gradient of `gated` with respect to src0 from the output gradient src1,
// dst shaped like src0.
@compute @workgroup_size(256)
fn gated_backward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if (i >= gating.count) { return; }
    let half = gating.half;
    let row = i / (2u * half);
    let j = i % half;
    let at = row * 2u * half + j;
    let g = f32(src1[row * half + j]);
    let gate = f32(src0[at + half]);
    if (i % (2u * half) < half) {
        dst[i] = ET(g * activate(OP, gate));
    } else {
        dst[i] = ET(g * f32(src0[at]) * activate_derivative(OP, gate));
    }
}
