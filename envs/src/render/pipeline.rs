//! The render pipelines (the shadow pass from the key light, then Lambert shading of instanced
//! unit meshes through the renderer's camera) and the unit meshes' GPU buffers: what a renderer
//! creates once.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::camera::Camera;
use super::instances::Instance;
use super::light;
use super::mesh::{self, Detail, Vertex};
use crate::scene::Shape;

/// Colour target format: plain 8-bit RGBA, so shaded colours are the bytes read back.
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth target format, of the image and of the shadow map.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Depth bias of the shadow pass (constant, in depth units, and per unit of slope): keeps lit
/// surfaces from shadowing themselves.
const SHADOW_DEPTH_BIAS: wgpu::DepthBiasState = wgpu::DepthBiasState { constant: 4, slope_scale: 4.0, clamp: 0.0 };

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_projection: [[f32; 4]; 4],
    light_view_projection: [[f32; 4]; 4],
    light_direction: [f32; 4],
    light_strength: [f32; 4],
}

/// One unit mesh on the GPU.
pub struct GpuMesh {
    /// Vertex buffer.
    pub vertices: wgpu::Buffer,
    /// Index buffer (u32).
    pub indices: wgpu::Buffer,
    /// Number of indices.
    pub index_count: u32,
}

/// The shadow and scene pipelines, the camera bind group and the layout of the shadow map's.
pub struct ScenePipeline {
    /// Draws colour through the camera, reading the shadow map.
    pub pipeline: wgpu::RenderPipeline,
    /// Draws depth from the key light into the shadow map.
    pub shadow_pipeline: wgpu::RenderPipeline,
    /// Group 0: the camera and light uniform.
    pub camera_group: wgpu::BindGroup,
    /// The buffer behind group 0, rewritten when the camera changes.
    camera_buffer: wgpu::Buffer,
    /// Image and shadow-tile sides the uniform carries, pixels.
    sides: [u32; 2],
    /// Layout of group 1: the shadow map and its comparison sampler.
    pub shadow_layout: wgpu::BindGroupLayout,
    /// The comparison sampler (linear filtering, so each tap is itself a 2×2 filter).
    pub shadow_sampler: wgpu::Sampler,
}

fn uniform_entry() -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn shadow_entries() -> [wgpu::BindGroupLayoutEntry; 2] {
    [
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Depth,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: 1,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
            count: None,
        },
    ]
}

/// The uniform for `camera`, tiles of `size` pixels and shadow tiles of `shadow_side` texels.
fn camera_uniform(camera: &Camera, [size, shadow_side]: [u32; 2]) -> CameraUniform {
    let [lx, ly, lz] = light::DIRECTION;
    CameraUniform {
        view_projection: camera.view_projection().to_cols_array_2d(),
        light_view_projection: light::view_projection().to_cols_array_2d(),
        light_direction: [lx, ly, lz, 0.0],
        light_strength: [light::AMBIENT, light::DIFFUSE, size as f32, shadow_side as f32],
    }
}

impl ScenePipeline {
    /// Builds the pipelines for `size`-pixel tiles (and shadow tiles of `shadow_side` texels) seen
    /// through `camera`, drawing colour into targets of `samples` samples per pixel.
    pub fn new(device: &wgpu::Device, camera: &Camera, size: u32, shadow_side: u32, samples: u32) -> Self {
        let shader = device.create_shader_module(wgpu::include_wgsl!("scene.wgsl"));
        let sides = [size, shadow_side];
        let camera_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("envs camera"),
            contents: bytemuck::bytes_of(&camera_uniform(camera, sides)),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("envs camera layout"),
            entries: &[uniform_entry()],
        });
        let shadow_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("envs shadow map layout"),
            entries: &shadow_entries(),
        });
        let camera_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("envs camera group"),
            layout: &camera_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: camera_buffer.as_entire_binding() }],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("envs scene pipeline layout"),
            bind_group_layouts: &[Some(&camera_layout), Some(&shadow_layout)],
            immediate_size: 0,
        });
        let shadow_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("envs shadow pipeline layout"),
            bind_group_layouts: &[Some(&camera_layout)],
            immediate_size: 0,
        });
        let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
            6 => Float32x4, 7 => Float32x4, 8 => Float32x4, 9 => Float32x4
        ];
        let buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &vertex_attributes,
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Instance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &instance_attributes,
            }),
        ];
        let depth = |bias| {
            Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias,
            })
        };
        let primitive = wgpu::PrimitiveState { cull_mode: Some(wgpu::Face::Back), ..Default::default() };
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("envs scene pipeline"),
            layout: Some(&scene_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive,
            depth_stencil: depth(Default::default()),
            multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(COLOUR_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let shadow_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("envs shadow pipeline"),
            layout: Some(&shadow_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive,
            depth_stencil: depth(SHADOW_DEPTH_BIAS),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("envs shadow sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        Self { pipeline, shadow_pipeline, camera_group, camera_buffer, sides, shadow_layout, shadow_sampler }
    }

    /// Sees the next passes through `camera`.
    pub fn set_camera(&self, queue: &wgpu::Queue, camera: &Camera) {
        queue.write_buffer(&self.camera_buffer, 0, bytemuck::bytes_of(&camera_uniform(camera, self.sides)));
    }
}

/// Uploads every unit mesh at `detail`, in [`Shape::ALL`] order.
pub fn upload_meshes(device: &wgpu::Device, detail: Detail) -> Vec<GpuMesh> {
    Shape::ALL
        .iter()
        .map(|&shape| {
            let data = mesh::unit_mesh(shape, detail);
            let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("envs mesh vertices"),
                contents: bytemuck::cast_slice(&data.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
            let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("envs mesh indices"),
                contents: bytemuck::cast_slice(&data.indices),
                usage: wgpu::BufferUsages::INDEX,
            });
            GpuMesh { vertices, indices, index_count: data.indices.len() as u32 }
        })
        .collect()
}
