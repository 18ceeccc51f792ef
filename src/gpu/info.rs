//! What `lfvoid info` prints: the adapter and the features and limits in use.

use super::{Gpu, KERNELS_ENV};

/// A printable summary of the GPU context.
pub struct GpuReport<'a>(pub &'a Gpu);

impl std::fmt::Display for GpuReport<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let gpu = self.0;
        let info = gpu.adapter_info();
        let features = gpu.features();
        let limits = gpu.limits();
        let yes_no = |feature| if features.contains(feature) { "yes" } else { "no" };
        writeln!(f, "adapter      {}", info.name)?;
        writeln!(f, "backend      {:?}", info.backend)?;
        writeln!(f, "device type  {:?}", info.device_type)?;
        writeln!(f, "driver       {} {}", info.driver, info.driver_info)?;
        writeln!(
            f,
            "kernels      {} with {} reductions ({KERNELS_ENV}=portable|tiled|coopmat forces one)",
            gpu.kernel_form().name(),
            gpu.reductions().name()
        )?;
        let coopmat = match gpu.coopmat_support() {
            Ok(()) => "yes".to_string(),
            Err(why) => format!("no ({why})"),
        };
        writeln!(
            f,
            "features     shader-f16: {}, subgroup: {}, timestamp-query: {}, cooperative-matrix: {coopmat}",
            yes_no(wgpu::Features::SHADER_F16),
            yes_no(wgpu::Features::SUBGROUP),
            yes_no(wgpu::Features::TIMESTAMP_QUERY),
        )?;
        let precision = if features.contains(wgpu::Features::SHADER_F16) { "f16" } else { "f32 (no shader-f16)" };
        writeln!(f, "precision    {precision} for diffusion models by default (--dtype f16|f32 chooses)")?;
        writeln!(f, "limits")?;
        let rows: [(&str, u64); 9] = [
            ("max_buffer_size", limits.max_buffer_size),
            ("max_storage_buffer_binding_size", limits.max_storage_buffer_binding_size),
            ("max_storage_buffers_per_shader_stage", limits.max_storage_buffers_per_shader_stage as u64),
            ("max_compute_workgroup_storage_size", limits.max_compute_workgroup_storage_size as u64),
            ("max_compute_invocations_per_workgroup", limits.max_compute_invocations_per_workgroup as u64),
            ("max_compute_workgroup_size_x", limits.max_compute_workgroup_size_x as u64),
            ("max_compute_workgroup_size_y", limits.max_compute_workgroup_size_y as u64),
            ("max_compute_workgroup_size_z", limits.max_compute_workgroup_size_z as u64),
            ("max_compute_workgroups_per_dimension", limits.max_compute_workgroups_per_dimension as u64),
        ];
        for (name, value) in rows {
            writeln!(f, "  {name:<40} {value}")?;
        }
        Ok(())
    }
}
