//! Activation functions, shared by the elementwise kernels and the fused epilogues of matmul and
//! conv.

/// An activation applied elementwise; codes match `activate` in shaders/activation.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Activation {
    /// No activation.
    #[default]
    Identity,
    /// max(x, 0).
    Relu,
    /// 1 / (1 + e^-x).
    Sigmoid,
    /// tanh(x).
    Tanh,
    /// x * sigmoid(x) (SiLU / swish), the U-Net's nonlinearity.
    Silu,
    /// x * Phi(x) with the exact erf (PyTorch's default GELU, used by GEGLU).
    GeluErf,
    /// GELU's tanh approximation.
    GeluTanh,
    /// x * sigmoid(1.702 x), CLIP's activation.
    QuickGelu,
}

impl Activation {
    /// The shader's code for this activation.
    pub fn code(self) -> u32 {
        match self {
            Activation::Identity => 0,
            Activation::Relu => 1,
            Activation::Sigmoid => 2,
            Activation::Tanh => 3,
            Activation::Silu => 4,
            Activation::GeluErf => 5,
            Activation::GeluTanh => 6,
            Activation::QuickGelu => 7,
        }
    }

    /// Every activation, for tests.
    pub const ALL: [Activation; 8] = [
        Activation::Identity,
        Activation::Relu,
        Activation::Sigmoid,
        Activation::Tanh,
        Activation::Silu,
        Activation::GeluErf,
        Activation::GeluTanh,
        Activation::QuickGelu,
    ];
}
