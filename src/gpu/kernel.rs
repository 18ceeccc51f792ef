//! Typed names for the WGSL kernels: a shader file and an entry point, never a built string.

use std::borrow::Cow;

use crate::DType;

const ACTIVATIONS: &str = include_str!("../../shaders/activation.wgsl");
const WORKGROUP_REDUCTIONS: &str = include_str!("../../shaders/workgroup.wgsl");
const SUBGROUP_REDUCTIONS: &str = include_str!("../../shaders/subgroup.wgsl");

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
    /// Conversion between f32 and f16 tensors.
    Cast,
    /// The cooperative-matrix matmul (`matmul.wgsl` plus `matmul_coopmat.wgsl`): f16 only, and
    /// only where the device has `EXPERIMENTAL_COOPERATIVE_MATRIX`, so not in [`Shader::ALL`].
    MatmulCoopmat,
}

impl Shader {
    /// Every shader that compiles on every adapter (at f16 where it has `SHADER_F16`), for the
    /// test that compiles them all.
    pub const ALL: [Shader; 15] = [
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
        Shader::Cast,
    ];

    /// The WGSL text for tensors of `precision` whose workgroup reductions take the form
    /// `reductions`, compiled into the binary: the precision's type names first, then
    /// `activation.wgsl` for kernels with fused activations, `workgroup.wgsl` or `subgroup.wgsl`
    /// for kernels with workgroup reductions, the norms both (WGSL has no includes).
    pub fn source(self, precision: Precision, reductions: Reductions) -> Cow<'static, str> {
        let own = self.own_source();
        let reduce = match reductions {
            Reductions::Workgroup => WORKGROUP_REDUCTIONS,
            Reductions::Subgroup => SUBGROUP_REDUCTIONS,
        };
        let shared = match self {
            Shader::Elementwise | Shader::Matmul | Shader::Conv => ACTIVATIONS.to_string(),
            Shader::MatmulCoopmat => format!("{ACTIVATIONS}\n{}", Shader::Matmul.own_source()),
            Shader::Norm => format!("{ACTIVATIONS}\n{reduce}"),
            _ if self.reduces() => reduce.to_string(),
            _ => String::new(),
        };
        // Enable directives come before every declaration.
        let enable = if self == Shader::MatmulCoopmat { "enable wgpu_cooperative_matrix;\n" } else { "" };
        Cow::Owned(format!("{enable}{}\n{shared}\n{own}", precision.prelude()))
    }

    /// Whether the shader's kernels combine values across a workgroup (so come in both
    /// [`Reductions`] forms).
    pub fn reduces(self) -> bool {
        matches!(self, Shader::Norm | Shader::Reduce | Shader::Softmax | Shader::AttentionEdit)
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
            Shader::Cast => include_str!("../../shaders/cast.wgsl"),
            Shader::MatmulCoopmat => include_str!("../../shaders/matmul_coopmat.wgsl"),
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
            Shader::Cast => "cast.wgsl",
            Shader::MatmulCoopmat => "matmul_coopmat.wgsl",
        }
    }
}

/// The float type a shader's tensor buffers hold. Every shader is written once over the alias
/// `ET` (its tensor element type; arithmetic stays f32: loads widen with `f32(..)`, stores round
/// with `ET(..)`) and `WORD` (the unit the layout copies move), and compiled once per precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Precision {
    /// f32 buffers; layout copies move 32-bit words, so they also serve u32 tensors.
    F32,
    /// f16 buffers (needs the adapter's `SHADER_F16`).
    F16,
}

impl Precision {
    /// The precision whose kernels read and write tensors of `dtype`.
    pub fn of(dtype: DType) -> Self {
        match dtype {
            DType::F16 => Precision::F16,
            DType::F32 | DType::U32 => Precision::F32,
        }
    }

    /// The WGSL declarations that define the aliases, and `word(bits)`, which turns a fill
    /// kernel's 32-bit pattern into one `WORD` (an f16's bits sit in the low half).
    fn prelude(self) -> &'static str {
        match self {
            Precision::F32 => "alias ET = f32;\nalias WORD = u32;\nfn word(bits: u32) -> WORD { return bits; }\n",
            Precision::F16 => {
                "enable f16;\nalias ET = f16;\nalias WORD = f16;\n\
                 fn word(bits: u32) -> WORD { return f16(unpack2x16float(bits).x); }\n"
            }
        }
    }

    /// A short name for labels and messages.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
        }
    }
}

/// How a kernel's threads combine one value each into a workgroup-wide sum or maximum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reductions {
    /// A tree in workgroup memory, one barrier per halving: runs on every adapter.
    Workgroup,
    /// Each subgroup reduces in registers (`subgroupAdd`, `subgroupMax`), then one partial per
    /// subgroup meets in workgroup memory: two barriers instead of nine. Needs the adapter's
    /// `SUBGROUP`.
    Subgroup,
}

impl Reductions {
    /// A short name for labels and messages.
    pub fn name(self) -> &'static str {
        match self {
            Reductions::Workgroup => "workgroup",
            Reductions::Subgroup => "subgroup",
        }
    }
}

/// An entry point of a shader, at one precision, with one form of workgroup reduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Kernel {
    /// The file it lives in.
    pub shader: Shader,
    /// The `@compute` function's name.
    pub entry: &'static str,
    /// The element type of the tensors it reads and writes.
    pub precision: Precision,
    /// How it reduces across its workgroup; always [`Reductions::Workgroup`] for shaders that
    /// do not (see [`Shader::reduces`]), so they compile once.
    pub reductions: Reductions,
}

impl Kernel {
    /// Names an entry point over f32 tensors; the pipeline cache compiles it on first use.
    pub const fn new(shader: Shader, entry: &'static str) -> Self {
        Self { shader, entry, precision: Precision::F32, reductions: Reductions::Workgroup }
    }

    /// The same entry point over tensors of `dtype`.
    pub fn at(self, dtype: DType) -> Self {
        Self { precision: Precision::of(dtype), ..self }
    }

    /// The same entry point reducing in the form `reductions`, where its shader reduces at all.
    pub fn reducing(self, reductions: Reductions) -> Self {
        if self.shader.reduces() {
            Self { reductions, ..self }
        } else {
            self
        }
    }
}
