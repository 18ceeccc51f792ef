//! Which form of the performance-critical kernels (matmul, 3x3 convolution) runs: one choice per
//! context, made when it opens from the adapter's type, or forced by `LFVOID_KERNELS`.

use crate::{Error, Result};

/// The environment variable that forces a kernel form: `portable` or `tiled`.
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

    /// The form [`KERNELS_ENV`] forces, if it is set and not empty.
    pub fn from_env() -> Result<Option<Self>> {
        match std::env::var(KERNELS_ENV) {
            Ok(value) => Self::parse(&value),
            Err(_) => Ok(None),
        }
    }

    /// Interprets a user's text: `portable`, `tiled` (any case), or empty for no preference.
    pub fn parse(text: &str) -> Result<Option<Self>> {
        match text.trim().to_ascii_lowercase().as_str() {
            "" => Ok(None),
            "portable" => Ok(Some(Self::Portable)),
            "tiled" => Ok(Some(Self::Tiled)),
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

    #[test]
    fn parses_user_text() {
        assert_eq!(KernelForm::parse("").unwrap(), None);
        assert_eq!(KernelForm::parse(" Tiled ").unwrap(), Some(KernelForm::Tiled));
        assert_eq!(KernelForm::parse("portable").unwrap(), Some(KernelForm::Portable));
        for form in [KernelForm::Portable, KernelForm::Tiled] {
            assert_eq!(KernelForm::parse(form.name()).unwrap(), Some(form));
        }
    }

    #[test]
    fn an_unknown_value_names_the_variable_and_the_choices() {
        let message = KernelForm::parse("coopmat").unwrap_err().to_string();
        assert!(message.contains(KERNELS_ENV) && message.contains("coopmat"), "{message}");
        assert!(message.contains("portable") && message.contains("tiled"), "{message}");
    }

    #[test]
    fn cpu_adapters_default_to_the_portable_form() {
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::Cpu), KernelForm::Portable);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::DiscreteGpu), KernelForm::Tiled);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::IntegratedGpu), KernelForm::Tiled);
    }
}
