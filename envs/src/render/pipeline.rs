//! The render pipeline (Lambert shading of instanced unit meshes, seen through the front camera)
//! and the unit meshes' GPU buffers: what a renderer creates once.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::camera;
use super::instances::Instance;
use super::mesh::{self, Vertex};
use crate::scene::Shape;

/// Unit vector towards the light (from the front, the right and above).
const LIGHT_DIRECTION: [f32; 3] = [0.45, 0.3, 0.84];
/// Ambient and diffuse strengths.
const AMBIENT: f32 = 0.35;
const DIFFUSE: f32 = 0.7;
/// Colour target format: plain 8-bit RGBA, so shaded colours are the bytes read back.
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth target format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_projection: [[f32; 4]; 4],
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

/// The scene pipeline and its camera bind group.
pub struct ScenePipeline {
    /// The pipeline.
    pub pipeline: wgpu::RenderPipeline,
    /// Group 0: the camera and light uniform.
    pub camera_group: wgpu::BindGroup,
}

impl ScenePipeline {
    /// Builds the pipeline for the front camera.
    pub fn new(device: &wgpu::Device) -> Self {
        let shader = device.create_shader_module(wgpu::include_wgsl!("scene.wgsl"));
        let camera = camera::FRONT;
        let [lx, ly, lz] = LIGHT_DIRECTION;
        let uniform = CameraUniform {
            view_projection: camera.view_projection().to_cols_array_2d(),
            light_direction: [lx, ly, lz, 0.0],
            light_strength: [AMBIENT, DIFFUSE, 0.0, 0.0],
        };
        let camera_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("envs camera"),
            contents: bytemuck::bytes_of(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("envs camera layout"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let camera_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("envs camera group"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: camera_buffer.as_entire_binding() }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("envs pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
            6 => Float32x4, 7 => Float32x4, 8 => Float32x4, 9 => Float32x4
        ];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("envs scene pipeline"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[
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
                ],
            },
            primitive: wgpu::PrimitiveState { cull_mode: Some(wgpu::Face::Back), ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(COLOUR_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self { pipeline, camera_group }
    }
}

/// Uploads every unit mesh, in [`Shape::ALL`] order.
pub fn upload_meshes(device: &wgpu::Device) -> Vec<GpuMesh> {
    Shape::ALL
        .iter()
        .map(|&shape| {
            let data = mesh::unit_mesh(shape);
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
