//! Elementwise maps: unary functions, broadcasting binary arithmetic and comparisons, `where`.

use bytemuck::{Pod, Zeroable};

use super::activation::Activation;
use super::layout::full;
use super::params::{check_rank, count, padded, MAX_RANK};
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Result, Shape, Tensor};

const UNARY: Kernel = Kernel::new(Shader::Elementwise, "unary");
const UNARY_BACKWARD: Kernel = Kernel::new(Shader::Elementwise, "unary_backward");
const BINARY: Kernel = Kernel::new(Shader::Elementwise, "binary");
const WHERE: Kernel = Kernel::new(Shader::Elementwise, "where_select");
const WG: u64 = 256;

/// `unary`'s and `unary_backward`'s parameters, mirrored by `UnaryParams` in elementwise.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct UnaryParams {
    count: u32,
    alpha: f32,
    beta: f32,
}

/// `binary`'s and `where_select`'s parameters, mirrored by `BroadcastParams` in elementwise.wgsl:
/// the output's dims and each input's strides over them (0 on repeated axes), `rank` entries used.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct BroadcastParams {
    count: u32,
    rank: u32,
    dims: [u32; MAX_RANK],
    strides: [[u32; MAX_RANK]; 3],
}

impl BroadcastParams {
    /// Up to three inputs broadcast to `out`.
    fn new(out: &Shape, inputs: &[&Shape]) -> Result<Self> {
        check_rank("broadcast", out.rank())?;
        let mut strides = [[0; MAX_RANK]; 3];
        for (input_strides, input) in strides.iter_mut().zip(inputs) {
            *input_strides = padded(&input.broadcast_strides(out))?;
        }
        Ok(Self { count: count(out.numel())?, rank: count(out.rank())?, dims: padded(out.dims())?, strides })
    }
}

/// elementwise.wgsl's buffer bindings: the output, then up to three inputs.
pub(super) mod slot {
    pub(in crate::ops) const DST: u32 = 1;
    pub(in crate::ops) const SRC0: u32 = 2;
    pub(in crate::ops) const SRC1: u32 = 3;
    pub(in crate::ops) const SRC2: u32 = 4;
}

/// A function of one element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnaryOp {
    /// An activation function.
    Activation(Activation),
    /// -x.
    Neg,
    /// e^x.
    Exp,
    /// Natural logarithm.
    Log,
    /// Square root.
    Sqrt,
    /// 1 / sqrt(x).
    Rsqrt,
    /// |x|.
    Abs,
    /// x^p for a constant p.
    Pow(f32),
    /// x clamped to [min, max].
    Clamp {
        /// Lower bound.
        min: f32,
        /// Upper bound.
        max: f32,
    },
    /// x for x >= 0, slope * x otherwise.
    LeakyRelu(f32),
    /// x * mul + add: scaling and shifting by constants.
    Affine {
        /// Factor.
        mul: f32,
        /// Offset.
        add: f32,
    },
    /// 1 / x.
    Recip,
    /// x * x.
    Square,
    /// sin(x).
    Sin,
    /// cos(x).
    Cos,
}

impl UnaryOp {
    /// The shader's operation code and its two constant arguments.
    fn code(self) -> (u32, f32, f32) {
        match self {
            UnaryOp::Activation(a) => (a.code(), 0.0, 0.0),
            UnaryOp::Neg => (8, 0.0, 0.0),
            UnaryOp::Exp => (9, 0.0, 0.0),
            UnaryOp::Log => (10, 0.0, 0.0),
            UnaryOp::Sqrt => (11, 0.0, 0.0),
            UnaryOp::Rsqrt => (12, 0.0, 0.0),
            UnaryOp::Abs => (13, 0.0, 0.0),
            UnaryOp::Pow(p) => (14, p, 0.0),
            UnaryOp::Clamp { min, max } => (15, min, max),
            UnaryOp::LeakyRelu(slope) => (16, slope, 0.0),
            UnaryOp::Affine { mul, add } => (17, mul, add),
            UnaryOp::Recip => (18, 0.0, 0.0),
            UnaryOp::Square => (19, 0.0, 0.0),
            UnaryOp::Sin => (20, 0.0, 0.0),
            UnaryOp::Cos => (21, 0.0, 0.0),
        }
    }
}

/// An arithmetic function of two elements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinaryOp {
    /// a + b.
    Add,
    /// a - b.
    Sub,
    /// a * b.
    Mul,
    /// a / b.
    Div,
    /// a^b.
    Pow,
    /// max(a, b).
    Maximum,
    /// min(a, b).
    Minimum,
}

/// A comparison giving 1.0 where it holds and 0.0 elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompareOp {
    /// a == b.
    Eq,
    /// a != b.
    Ne,
    /// a < b.
    Lt,
    /// a <= b.
    Le,
    /// a > b.
    Gt,
    /// a >= b.
    Ge,
}

impl BinaryOp {
    fn code(self) -> u32 {
        self as u32
    }
}

impl CompareOp {
    fn code(self) -> u32 {
        7 + self as u32
    }
}

/// Applies `op` to every element.
pub fn unary(x: &Tensor, op: UnaryOp) -> Result<Tensor> {
    record(
        "unary",
        &[x],
        || unary_kernel(UNARY, x, None, op),
        move |s| Ok(vec![Some(unary_backward(&s.inputs[0], s.grad, op)?)]),
    )
}

/// grad * d op(x) / dx elementwise: the backward of [`unary`] in one kernel.
pub fn unary_backward(x: &Tensor, grad: &Tensor, op: UnaryOp) -> Result<Tensor> {
    if x.shape() != grad.shape() {
        return Err(crate::Error::ShapeMismatch {
            op: "unary_backward",
            lhs: x.shape().clone(),
            rhs: grad.shape().clone(),
            why: "the gradient needs the input's shape".into(),
        });
    }
    unary_kernel(UNARY_BACKWARD, x, Some(grad), op)
}

fn unary_kernel(kernel: Kernel, x: &Tensor, grad: Option<&Tensor>, op: UnaryOp) -> Result<Tensor> {
    let dtype = x.expect_float("unary")?;
    let (code, alpha, beta) = op.code();
    let out = Tensor::empty(x.gpu(), x.shape().clone(), dtype)?;
    let params = UnaryParams { count: count(x.numel())?, alpha, beta };
    let mut bindings = vec![(slot::DST, out.buffer()), (slot::SRC0, x.buffer())];
    if let Some(grad) = grad {
        grad.expect_dtype("unary_backward", dtype)?;
        bindings.push((slot::SRC1, grad.buffer()));
    }
    x.gpu().dispatch(
        kernel.at(dtype),
        &[("OP", code as f64)],
        &params,
        &bindings,
        Grid::covering(x.numel() as u64, WG),
    )?;
    Ok(out)
}

fn binary_code(a: &Tensor, b: &Tensor, code: u32, op: &'static str) -> Result<Tensor> {
    let dtype = a.expect_float(op)?;
    b.expect_dtype(op, dtype)?;
    let shape = Shape::broadcast(op, a.shape(), b.shape())?;
    let params = BroadcastParams::new(&shape, &[a.shape(), b.shape()])?;
    let out = Tensor::empty(a.gpu(), shape, dtype)?;
    a.gpu().dispatch(
        BINARY.at(dtype),
        &[("OP", code as f64)],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC0, a.buffer()), (slot::SRC1, b.buffer())],
        Grid::covering(out.numel() as u64, WG),
    )?;
    Ok(out)
}

/// `op(a, b)` with numpy broadcasting.
pub fn binary(a: &Tensor, b: &Tensor, op: BinaryOp) -> Result<Tensor> {
    record("binary", &[a, b], || binary_code(a, b, op.code(), "binary"), move |s| binary_backward(op, s))
}

/// Gradients of both operands in the output's (broadcast) shape; the engine sums them back.
fn binary_backward(op: BinaryOp, s: crate::autograd::Saved<'_>) -> Result<Vec<Option<Tensor>>> {
    let (g, a, b, out) = (s.grad, &s.inputs[0], &s.inputs[1], s.output);
    let (ga, gb) = match op {
        BinaryOp::Add => (g.clone(), g.clone()),
        BinaryOp::Sub => (g.clone(), g.neg()?),
        BinaryOp::Mul => (g.mul(b)?, g.mul(a)?),
        BinaryOp::Div => (g.div(b)?, g.mul(out)?.div(b)?.neg()?),
        BinaryOp::Pow => {
            let a_pow = binary(a, &b.affine(1.0, -1.0)?, BinaryOp::Pow)?;
            let log_a = unary(a, UnaryOp::Log)?;
            (g.mul(&a_pow)?.mul(b)?, g.mul(out)?.mul(&log_a)?)
        }
        BinaryOp::Maximum | BinaryOp::Minimum => {
            // The winner takes the gradient; ties split it evenly (as torch.maximum).
            let wins = if op == BinaryOp::Maximum { CompareOp::Gt } else { CompareOp::Lt };
            let share_a = compare(a, b, wins)?.add(&compare(a, b, CompareOp::Eq)?.scale(0.5)?)?;
            let share_b = share_a.affine(-1.0, 1.0)?;
            (g.mul(&share_a)?, g.mul(&share_b)?)
        }
    };
    Ok(vec![s.needs[0].then_some(ga), s.needs[1].then_some(gb)])
}

/// 1.0 where `op(a, b)` holds, 0.0 elsewhere, with broadcasting.
pub fn compare(a: &Tensor, b: &Tensor, op: CompareOp) -> Result<Tensor> {
    binary_code(a, b, op.code(), "compare")
}

/// `on_true` where `condition` is non-zero, `on_false` elsewhere, all three broadcast together.
/// The condition gets no gradient.
pub fn where_(condition: &Tensor, on_true: &Tensor, on_false: &Tensor) -> Result<Tensor> {
    record(
        "where",
        &[condition, on_true, on_false],
        || where_kernel(condition, on_true, on_false),
        |s| {
            let zero = full(s.grad.gpu(), [1], 0.0, s.grad.dtype())?;
            let cond = &s.inputs[0];
            let on_true = s.needs[1].then(|| where_(cond, s.grad, &zero)).transpose()?;
            let on_false = s.needs[2].then(|| where_(cond, &zero, s.grad)).transpose()?;
            Ok(vec![None, on_true, on_false])
        },
    )
}

fn where_kernel(condition: &Tensor, on_true: &Tensor, on_false: &Tensor) -> Result<Tensor> {
    let dtype = condition.expect_float("where")?;
    for t in [on_true, on_false] {
        t.expect_dtype("where", dtype)?;
    }
    let shape = Shape::broadcast("where", condition.shape(), on_true.shape())?;
    let shape = Shape::broadcast("where", &shape, on_false.shape())?;
    let params = BroadcastParams::new(&shape, &[condition.shape(), on_true.shape(), on_false.shape()])?;
    let out = Tensor::empty(condition.gpu(), shape, dtype)?;
    condition.gpu().dispatch(
        WHERE.at(dtype),
        &[],
        &params,
        &[
            (slot::DST, out.buffer()),
            (slot::SRC0, condition.buffer()),
            (slot::SRC1, on_true.buffer()),
            (slot::SRC2, on_false.buffer()),
        ],
        Grid::covering(out.numel() as u64, WG),
    )?;
    Ok(out)
}

/// Elementwise methods, so model code reads like the maths.
impl Tensor {
    /// self + other (broadcasting).
    pub fn add(&self, other: &Tensor) -> Result<Tensor> {
        binary(self, other, BinaryOp::Add)
    }

    /// self - other (broadcasting).
    pub fn sub(&self, other: &Tensor) -> Result<Tensor> {
        binary(self, other, BinaryOp::Sub)
    }

    /// self * other (broadcasting).
    pub fn mul(&self, other: &Tensor) -> Result<Tensor> {
        binary(self, other, BinaryOp::Mul)
    }

    /// self / other (broadcasting).
    pub fn div(&self, other: &Tensor) -> Result<Tensor> {
        binary(self, other, BinaryOp::Div)
    }

    /// self * mul + add for constants.
    pub fn affine(&self, mul: f32, add: f32) -> Result<Tensor> {
        unary(self, UnaryOp::Affine { mul, add })
    }

    /// self * factor.
    pub fn scale(&self, factor: f32) -> Result<Tensor> {
        self.affine(factor, 0.0)
    }

    /// An activation function of every element.
    pub fn activate(&self, activation: Activation) -> Result<Tensor> {
        unary(self, UnaryOp::Activation(activation))
    }

    /// e^self.
    pub fn exp(&self) -> Result<Tensor> {
        unary(self, UnaryOp::Exp)
    }

    /// -self.
    pub fn neg(&self) -> Result<Tensor> {
        unary(self, UnaryOp::Neg)
    }

    /// sqrt(self).
    pub fn sqrt(&self) -> Result<Tensor> {
        unary(self, UnaryOp::Sqrt)
    }

    /// 1 / self.
    pub fn recip(&self) -> Result<Tensor> {
        unary(self, UnaryOp::Recip)
    }

    /// self * self.
    pub fn square(&self) -> Result<Tensor> {
        unary(self, UnaryOp::Square)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(UnaryParams, [UNARY, UNARY_BACKWARD], [count, alpha, beta]);
        assert_params_mirror!(BroadcastParams, [BINARY, WHERE], [count, rank, dims, strides]);
    }
}
