//! Typed names for the WGSL kernels: a shader file and an entry point, never a built string.

use std::borrow::Cow;

const ACTIVATIONS: &str = include_str!("../../shaders/activation.wgsl");
const WORKGROUP_REDUCTIONS: &str = include_str!("../../shaders/workgroup.wgsl");

/// One WGSL source file in `shaders/`, one op family each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shader {
    /// Unary, binary (broadcasting), ternary `where`, comparisons.
    Elementwise,
    /// Strided copies: permute, slice, concat, broadcast, fill.
    Layout,
    /// Reductions along an axis.
    Reduce,
    /// Softmax and log-softmax along the last axis.
    Softmax,
    /// Batched matrix multiply with bias and activation epilogue.
    Matmul,
    /// 2-D convolution (implicit GEMM) and transposed convolution.
    Conv,
    /// Group norm and layer norm, with a fused activation.
    Norm,
    /// Fused attention with online softmax.
    Attention,
    /// Nearest upsampling and pooling.
    Resample,
    /// Gathers: embedding, index-select, one-hot.
    Index,
    /// Counter-based random numbers.
    Random,
    /// Image augmentation: replicate padding and bilinear translation, with backward.
    Augment,
    /// Fused optimiser updates (Adam, AdamW, SGD).
    Optim,
    /// Attention-map editing: prompt-to-prompt, Directed Diffusion, LocalBlend.
    AttentionEdit,
}

impl Shader {
    /// Every shader, for the test that compiles them all.
    pub const ALL: [Shader; 14] = [
        Shader::Elementwise,
        Shader::Layout,
        Shader::Reduce,
        Shader::Softmax,
        Shader::Matmul,
        Shader::Conv,
        Shader::Norm,
        Shader::Attention,
        Shader::Resample,
        Shader::Index,
        Shader::Random,
        Shader::Augment,
        Shader::Optim,
        Shader::AttentionEdit,
    ];

    /// The WGSL text, compiled into the binary; kernels with fused activations get
    /// `activation.wgsl` in front, kernels with workgroup reductions `workgroup.wgsl`, the norms
    /// both (WGSL has no includes).
    pub fn source(self) -> Cow<'static, str> {
        let own = self.own_source();
        match self {
            Shader::Elementwise | Shader::Matmul | Shader::Conv => Cow::Owned(format!("{ACTIVATIONS}\n{own}")),
            Shader::Norm => Cow::Owned(format!("{ACTIVATIONS}\n{WORKGROUP_REDUCTIONS}\n{own}")),
            Shader::Reduce | Shader::Softmax | Shader::AttentionEdit => {
                Cow::Owned(format!("{WORKGROUP_REDUCTIONS}\n{own}"))
            }
            _ => Cow::Borrowed(own),
        }
    }

    fn own_source(self) -> &'static str {
        match self {
            Shader::Elementwise => include_str!("../../shaders/elementwise.wgsl"),
            Shader::Layout => include_str!("../../shaders/layout.wgsl"),
            Shader::Reduce => include_str!("../../shaders/reduce.wgsl"),
            Shader::Softmax => include_str!("../../shaders/softmax.wgsl"),
            Shader::Matmul => include_str!("../../shaders/matmul.wgsl"),
            Shader::Conv => include_str!("../../shaders/conv.wgsl"),
            Shader::Norm => include_str!("../../shaders/norm.wgsl"),
            Shader::Attention => include_str!("../../shaders/attention.wgsl"),
            Shader::Resample => include_str!("../../shaders/resample.wgsl"),
            Shader::Index => include_str!("../../shaders/index.wgsl"),
            Shader::Random => include_str!("../../shaders/random.wgsl"),
            Shader::Augment => include_str!("../../shaders/augment.wgsl"),
            Shader::Optim => include_str!("../../shaders/optim.wgsl"),
            Shader::AttentionEdit => include_str!("../../shaders/attention_edit.wgsl"),
        }
    }

    /// The file name, for labels and messages.
    pub fn file_name(self) -> &'static str {
        match self {
            Shader::Elementwise => "elementwise.wgsl",
            Shader::Layout => "layout.wgsl",
            Shader::Reduce => "reduce.wgsl",
            Shader::Softmax => "softmax.wgsl",
            Shader::Matmul => "matmul.wgsl",
            Shader::Conv => "conv.wgsl",
            Shader::Norm => "norm.wgsl",
            Shader::Attention => "attention.wgsl",
            Shader::Resample => "resample.wgsl",
            Shader::Index => "index.wgsl",
            Shader::Random => "random.wgsl",
            Shader::Augment => "augment.wgsl",
            Shader::Optim => "optim.wgsl",
            Shader::AttentionEdit => "attention_edit.wgsl",
        }
    }
}

/// An entry point of a shader.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Kernel {
    /// The file it lives in.
    pub shader: Shader,
    /// The `@compute` function's name.
    pub entry: &'static str,
}

impl Kernel {
    /// Names an entry point; the pipeline cache compiles it on first use.
    pub const fn new(shader: Shader, entry: &'static str) -> Self {
        Self { shader, entry }
    }
}
