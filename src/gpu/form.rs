//! Which form of the performance-critical kernels (matmul, 3x3 convolution, attention) runs:
//! one choice per context, made when it opens from the adapter's type, or forced by
//! `LFVOID_KERNELS`.

use crate::{Error, Result};

/// The environment variable that forces a kernel form: `portable`, `tiled` or `coopmat` (see
/// [`KernelForm::parse`]).
pub const KERNELS_ENV: &str = "LFVOID_KERNELS";

/// The values [`KERNELS_ENV`] accepts, for messages.
const ACCEPTED: &str = "`portable`, `tiled` or `coopmat`";

/// Whether an adapter can run the [`KernelForm::Coopmat`] kernels, and if not, why.
pub type CoopmatSupport = std::result::Result<(), &'static str>;

/// A family of kernel implementations; every form computes the same results within the tests'
/// tolerances, they differ only in speed on a given adapter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KernelForm {
    /// Register blocks without workgroup memory: the fastest measured on a CPU adapter (Mesa's
    /// lavapipe), where workgroup memory is ordinary memory plus barriers.
    Portable,
    /// Tiles of the operands staged in workgroup memory plus register blocks, vec4 loads where
    /// the layout allows, reductions in subgroups where the device has them: the usual form on
    /// GPUs, where it saves global-memory traffic.
    Tiled,
    /// [`KernelForm::Tiled`] with f16 matrix products on the tensor cores, through wgpu's
    /// `EXPERIMENTAL_COOPERATIVE_MATRIX`; only where forced, as it is experimental in wgpu.
    Coopmat,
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

    /// The form [`KERNELS_ENV`] forces on an adapter with `coopmat` support, if it is set and
    /// not empty.
    pub fn from_env(coopmat: CoopmatSupport) -> Result<Option<Self>> {
        match std::env::var(KERNELS_ENV) {
            Ok(value) => Self::parse(&value, coopmat),
            Err(_) => Ok(None),
        }
    }

    /// Interprets a user's text for an adapter with `coopmat` support: `portable`, `tiled`,
    /// `coopmat` (any case), or empty for no preference. `coopmat` where the adapter cannot run
    /// it is an error that says why.
    pub fn parse(text: &str, coopmat: CoopmatSupport) -> Result<Option<Self>> {
        match text.trim().to_ascii_lowercase().as_str() {
            "" => Ok(None),
            "portable" => Ok(Some(Self::Portable)),
            "tiled" => Ok(Some(Self::Tiled)),
            "coopmat" => match coopmat {
                Ok(()) => Ok(Some(Self::Coopmat)),
                Err(why) => Err(Error::Unavailable { variable: KERNELS_ENV, value: text.trim().to_string(), why }),
            },
            _ => Err(Error::Environment { variable: KERNELS_ENV, value: text.to_string(), accepted: ACCEPTED }),
        }
    }

    /// Whether `adapter` can run the [`KernelForm::Coopmat`] kernels: it needs wgpu's
    /// `EXPERIMENTAL_COOPERATIVE_MATRIX` with f16 16x16x16 products accumulating in f32,
    /// `SHADER_F16`, and subgroups of exactly 32 invocations (one workgroup is one subgroup).
    pub fn coopmat_support(adapter: &wgpu::Adapter) -> CoopmatSupport {
        let features = adapter.features();
        if !features.contains(wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX) {
            return Err("this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled");
        }
        let f16_16x16x16 = adapter.cooperative_matrix_properties().iter().any(|p| {
            (p.m_size, p.n_size, p.k_size) == (16, 16, 16)
                && p.ab_type == wgpu::CooperativeScalarType::F16
                && p.cr_type == wgpu::CooperativeScalarType::F32
        });
        if !f16_16x16x16 {
            return Err("this adapter's cooperative matrices have no f16 16x16x16 product into f32; use tiled");
        }
        if !features.contains(wgpu::Features::SHADER_F16) {
            return Err("this adapter has no SHADER_F16; use tiled");
        }
        let info = adapter.get_info();
        if (info.subgroup_min_size, info.subgroup_max_size) != (32, 32) {
            return Err("this adapter's subgroups are not all 32 invocations wide; use tiled");
        }
        Ok(())
    }

    /// Whether the form stages tiles in workgroup memory (the tiled kernels; the cooperative
    /// matrix form uses them for everything but its f16 matrix products).
    pub fn tiles(self) -> bool {
        matches!(self, Self::Tiled | Self::Coopmat)
    }

    /// The lowercase name [`KernelForm::parse`] accepts.
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Tiled => "tiled",
            Self::Coopmat => "coopmat",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ABSENT: CoopmatSupport =
        Err("this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled");

    #[test]
    fn parses_user_text() {
        assert_eq!(KernelForm::parse("", ABSENT).unwrap(), None);
        assert_eq!(KernelForm::parse(" Tiled ", ABSENT).unwrap(), Some(KernelForm::Tiled));
        assert_eq!(KernelForm::parse("portable", Ok(())).unwrap(), Some(KernelForm::Portable));
        for form in [KernelForm::Portable, KernelForm::Tiled, KernelForm::Coopmat] {
            assert_eq!(KernelForm::parse(form.name(), Ok(())).unwrap(), Some(form));
        }
    }

    #[test]
    fn an_unknown_value_names_the_variable_and_the_choices() {
        let message = KernelForm::parse("fastest", ABSENT).unwrap_err().to_string();
        assert!(message.contains(KERNELS_ENV) && message.contains("fastest"), "{message}");
        assert!(message.contains("portable") && message.contains("tiled") && message.contains("coopmat"), "{message}");
    }

    #[test]
    fn coopmat_is_refused_with_the_reason_where_the_adapter_lacks_it() {
        let absent = KernelForm::parse(" CoopMat ", ABSENT).unwrap_err().to_string();
        assert!(
            absent.contains("LFVOID_KERNELS=CoopMat")
                && absent
                    .contains("this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled"),
            "{absent}"
        );
    }

    #[test]
    fn cpu_adapters_default_to_the_portable_form() {
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::Cpu), KernelForm::Portable);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::DiscreteGpu), KernelForm::Tiled);
        assert_eq!(KernelForm::default_for(wgpu::DeviceType::IntegratedGpu), KernelForm::Tiled);
    }

    #[test]
    fn both_gpu_forms_tile() {
        assert!(!KernelForm::Portable.tiles());
        assert!(KernelForm::Tiled.tiles() && KernelForm::Coopmat.tiles());
    }
}
