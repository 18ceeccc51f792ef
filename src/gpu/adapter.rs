//! Which adapter lfvoid runs on: hardware first, the software adapter when there is none or when
//! asked for.

use crate::{Error, Result};

/// The environment variable that picks the adapter: `software` for the CPU adapter, any other
/// text for the first adapter whose name contains it (case-insensitive).
pub const ADAPTER_ENV: &str = "LFVOID_ADAPTER";

/// How to choose among the adapters the system offers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdapterChoice {
    /// The best one: discrete, then integrated, then virtual GPUs, then the software adapter.
    Best,
    /// The CPU (software) adapter, e.g. Mesa's lavapipe.
    Software,
    /// The first adapter whose name contains this text (case-insensitive).
    Named(String),
}

impl AdapterChoice {
    /// Reads [`ADAPTER_ENV`]; unset or empty means [`AdapterChoice::Best`].
    pub fn from_env() -> Self {
        match std::env::var(ADAPTER_ENV) {
            Ok(value) => Self::parse(&value),
            Err(_) => Self::Best,
        }
    }

    /// Interprets a user's text: `software` (or `cpu`), a name fragment, or empty for the best.
    pub fn parse(text: &str) -> Self {
        let text = text.trim();
        match text.to_ascii_lowercase().as_str() {
            "" => Self::Best,
            "software" | "cpu" => Self::Software,
            _ => Self::Named(text.to_string()),
        }
    }

    fn describe(&self) -> String {
        match self {
            Self::Best => "any adapter".to_string(),
            Self::Software => format!("{ADAPTER_ENV}=software (a CPU adapter)"),
            Self::Named(name) => format!("{ADAPTER_ENV}={name}"),
        }
    }
}

/// Lower is preferred.
fn preference(device_type: wgpu::DeviceType) -> u8 {
    match device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// "name (backend, type)" for listings and errors.
pub(crate) fn describe_adapter(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// Picks an adapter according to `choice` from everything the instance can see.
pub(crate) fn choose_adapter(instance: &wgpu::Instance, choice: &AdapterChoice) -> Result<wgpu::Adapter> {
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    let found: Vec<String> = adapters.iter().map(|a| describe_adapter(&a.get_info())).collect();
    let mut candidates: Vec<wgpu::Adapter> = adapters
        .into_iter()
        .filter(|adapter| {
            let info = adapter.get_info();
            match choice {
                AdapterChoice::Best => true,
                AdapterChoice::Software => info.device_type == wgpu::DeviceType::Cpu,
                AdapterChoice::Named(name) => info.name.to_lowercase().contains(&name.to_lowercase()),
            }
        })
        .collect();
    // Stable sort: among equals the system's order (Vulkan before GL) is kept.
    candidates.sort_by_key(|a| preference(a.get_info().device_type));
    candidates.into_iter().next().ok_or_else(|| Error::NoAdapter { wanted: choice.describe(), found })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_user_text() {
        assert_eq!(AdapterChoice::parse(""), AdapterChoice::Best);
        assert_eq!(AdapterChoice::parse(" Software "), AdapterChoice::Software);
        assert_eq!(AdapterChoice::parse("cpu"), AdapterChoice::Software);
        assert_eq!(AdapterChoice::parse("H100"), AdapterChoice::Named("H100".into()));
    }

    #[test]
    fn hardware_is_preferred() {
        assert!(preference(wgpu::DeviceType::DiscreteGpu) < preference(wgpu::DeviceType::Cpu));
        assert!(preference(wgpu::DeviceType::IntegratedGpu) < preference(wgpu::DeviceType::Other));
    }
}
