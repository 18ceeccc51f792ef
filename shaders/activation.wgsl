// Activation functions shared by the elementwise, matmul and conv kernels (prepended to each).
// Codes match `Activation` in src/ops/activation.rs.

// Abramowitz & Stegun 7.1.26: max abs error 1.5e-7.
fn erf_approx(x: f32) -> f32 {
    let s = sign(x);
    let a = abs(x);
    let t = 1.0 / (1.0 + 0.3275911 * a);
    let poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    return s * (1.0 - poly * exp(-a * a));
}

// tanh without overflow for large |x|.
fn tanh_stable(x: f32) -> f32 {
    let e = exp(-2.0 * abs(x));
    return sign(x) * (1.0 - e) / (1.0 + e);
}

fn sigmoid(x: f32) -> f32 {
    if (x >= 0.0) {
        return 1.0 / (1.0 + exp(-x));
    }
    let e = exp(x);
    return e / (1.0 + e);
}

fn activate(kind: u32, x: f32) -> f32 {
    switch kind {
        case 1u: { return max(x, 0.0); }
        case 2u: { return sigmoid(x); }
        case 3u: { return tanh_stable(x); }
        case 4u: { return x * sigmoid(x); }
        case 5u: { return 0.5 * x * (1.0 + erf_approx(x * 0.70710678118654752)); }
        case 6u: { return 0.5 * x * (1.0 + tanh_stable(0.79788456080286536 * (x + 0.044715 * x * x * x))); }
        case 7u: { return x * sigmoid(1.702 * x); }
        default: { return x; }
    }
}

// d activate(kind, x) / dx, for backward passes. Relu's derivative at 0 is 0 (as PyTorch's).
fn activate_derivative(kind: u32, x: f32) -> f32 {
    switch kind {
        case 1u: { return select(0.0, 1.0, x > 0.0); }
        case 2u: { let s = sigmoid(x); return s * (1.0 - s); }
        case 3u: { let t = tanh_stable(x); return 1.0 - t * t; }
        case 4u: { let s = sigmoid(x); return s * (1.0 + x * (1.0 - s)); }
        case 5u: {
            return 0.5 * (1.0 + erf_approx(x * 0.70710678118654752)) + x * 0.39894228040143268 * exp(-0.5 * x * x);
        }
        case 6u: {
            let inner = 0.79788456080286536 * (x + 0.044715 * x * x * x);
            let t = tanh_stable(inner);
            return 0.5 * (1.0 + t) + 0.5 * x * (1.0 - t * t) * 0.79788456080286536 * (1.0 + 0.134145 * x * x);
        }
        case 7u: { let s = sigmoid(1.702 * x); return s * (1.0 + 1.702 * x * (1.0 - s)); }
        default: { return 1.0; }
    }
}
