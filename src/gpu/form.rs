//! Which form of the performance-critical kernels (matmul, 3x3 convolution) runs: one choice per
//! context, made when it opens from the adapter's type, or forced by `LFVOID_KERNELS`.

use crate::{Error, Result};

/// The environment variable that forces a kernel form: `portable` or `tiled`. `coopmat` is
/// understood and refused with the reason (see [`KernelForm::parse`]).
pub const KERNELS_ENV: &str = "LFVOID_KERNELS";

/// The values [`KERNELS_ENV`] accepts, for messages.
const ACCEPTED: &str = "`portable` or `tiled`";

/// A family of kernel implementations; every form computes the same results within the tests'
/// tolerances, they differ only in speed on a given adapter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KernelForm {
    /// Register blocks without workgroup memory: the fastest measured on a CPU adapter (Mesa's
    /// lavapipe), where workgroup memory is ordinary memory plus barriers.
    Portable,
    /// Tiles of the operands staged in workgroup memory plus register blocks, vec4 loads where
    /// the layout allows: the usual form on GPUs, where it saves global-memory traffic.
    Tiled,
}

impl KernelForm {
    /// The default for an adapter of this type: [`KernelForm::Portable`] on CPU adapters,
    /// [`KernelForm::Tiled`] on everything else.
    pub fn default_for(device_type: wgpu::DeviceType) -> Self {
        match device_type {
            wgpu::DeviceType::Cpu => Self::Portable,
            _ => Self::Tiled,
        }
    }

    /// The form [`KERNELS_ENV`] forces on an adapter with `features`, if it is set and not empty.
    pub fn from_env(features: wgpu::Features) -> Result<Option<Self>> {
        match std::env::var(KERNELS_ENV) {
            Ok(value) => Self::parse(&value, features),
            Err(_) => Ok(None),
        }
    }

    /// Interprets a user's text for an adapter with `features`: `portable`, `tiled` (any case),
    /// or empty for no preference. `coopmat` (cooperative-matrix kernels) is an error that says
    /// why it cannot run: the adapter lacks wgpu's `EXPERIMENTAL_COOPERATIVE_MATRIX`, or, where
    /// it has it, there is no such kernel yet (none can be tested on the adapters at hand).
    pub fn parse(text: &str, features: wgpu::Features) -> Result<Option<Self>> {
        match text.trim().to_ascii_lowercase().as_str() {
            "" => Ok(None),
            "portable" => Ok(Some(Self::Portable)),
            "tiled" => Ok(Some(Self::Tiled)),
            "coopmat" => {
                let why = if features.contains(wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX) {
                    "this adapter exposes EXPERIMENTAL_COOPERATIVE_MATRIX, but lfvoid has no \
                     cooperative-matrix kernels yet; use portable or tiled"
                } else {
                    "this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled"
                };
                Err(Error::Unavailable { variable: KERNELS_ENV, value: text.trim().to_string(), why })
            }
            _ => Err(Error::Environment { variable: KERNELS_ENV, value: text.to_string(), accepted: ACCEPTED }),
        }
    }

    /// The lowercase name [`KernelForm::parse`] accepts.
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Tiled => "tiled",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NONE: wgpu::Features = wgpu::Features::empty();
    const COOPMAT: wgpu::Features = wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX;

    #[test]
    fn parses_user_text() {
        assert_eq!(KernelForm::parse("", NONE).unwrap(), None);
        assert_eq!(KernelForm::parse(" Tiled ", NONE).unwrap(), Some(KernelForm::Tiled));
        assert_eq!(KernelForm::parse("portable", COOPMAT).unwrap(), Some(KernelForm::Portable));
        for form in [KernelForm::Portable, KernelForm::Tiled] {
            assert_eq!(KernelForm::parse(form.name(), NONE).unwrap(), Some(form));
        }
    }

    #[test]
    fn an_unknown_value_names_the_variable_and_the_choices() {
        let message = KernelForm::parse("fastest", NONE).unwrap_err().to_string();
        assert!(message.contains(KERNELS_ENV) && message.contains("fastest"), "{message}");
        assert!(message.contains("portable") && message.contains("tiled"), "{message}");
    }

    #[test]
    fn coopmat_is_refused_with_the_reason() {
        let absent = KernelForm::parse(" CoopMat ", NONE).unwrap_err().to_string();
        assert!(
            absent.contains("LFVOID_KERNELS=CoopMat")
                && absent
                    .contains("this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled"),
            "{absent}"
        );
        let present = KernelForm::parse("coopmat", COOPMAT).unwrap_err().to_string();
        assert!(
            present.contains("no cooperative-matrix kernels yet") && present.contains("use portable or tiled"),
            "{present}"
        );
    }

    #[test]
    fn cpu_adapters_default_to_the_portable_form() {
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::Cpu), KernelForm::Portable);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::DiscreteGpu), KernelForm::Tiled);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::IntegratedGpu), KernelForm::Tiled);
    }
}
