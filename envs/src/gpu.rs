//! A headless wgpu device for standalone use (tests, benches, examples). Deliberately thin: the
//! root crate has the real adapter chooser and hands its own device to the renderer.

use crate::error::EnvError;

/// Opens the default adapter's device, or the fallback (software) adapter's when there is no
/// other.
pub fn headless_device() -> Result<(wgpu::Device, wgpu::Queue), EnvError> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let request = |force_fallback_adapter| {
        pollster::block_on(
            instance.request_adapter(&wgpu::RequestAdapterOptions { force_fallback_adapter, ..Default::default() }),
        )
    };
    let adapter = request(false).or_else(|_| request(true)).map_err(|_| EnvError::NoAdapter)?;
    let descriptor = wgpu::DeviceDescriptor { label: Some("lfvoid-envs headless device"), ..Default::default() };
    pollster::block_on(adapter.request_device(&descriptor)).map_err(EnvError::RequestDevice)
}
