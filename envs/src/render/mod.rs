//! The batched off-screen rasteriser: many envs' scenes drawn into one tiled target per pass, one
//! viewport each, read back as u8 [N, 3, H, W]. Lambert shading under one directional light.

pub mod camera;
mod frames;
mod instances;
mod mesh;
mod pipeline;

pub use camera::{Camera, FRONT};
pub use frames::{interleave, Frames};

use rayon::prelude::*;

use crate::error::EnvError;
use crate::scene::Scene;
use instances::Instance;
use pipeline::{GpuMesh, ScenePipeline, COLOUR_FORMAT, DEPTH_FORMAT};

/// Most viewports drawn in one pass: a pass and its readback have a fixed cost on the software
/// adapter that many viewports share, while the tiled target stays small (64 × 512² pixels).
pub const MAX_TILES_PER_PASS: u32 = 64;
/// Side of RL observations, pixels.
pub const RL_SIZE: u32 = 84;
/// Side of source images for goal generation, pixels.
pub const SOURCE_SIZE: u32 = 512;
/// Background behind the table, linear RGB. No floor is drawn: every triangle costs on the
/// software rasteriser.
const BACKGROUND: wgpu::Color = wgpu::Color { r: 0.55, g: 0.6, b: 0.66, a: 1.0 };

/// The tiled colour and depth targets for a grid of `cols`×`rows` tiles.
struct Target {
    cols: u32,
    rows: u32,
    colour: wgpu::Texture,
    colour_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

/// Renders scenes of `size`×`size` pixels through the front camera.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    size: u32,
    pipeline: wgpu::RenderPipeline,
    camera_group: wgpu::BindGroup,
    meshes: Vec<GpuMesh>,
    instances: Option<wgpu::Buffer>,
    readback: Option<wgpu::Buffer>,
    target: Option<Target>,
}

impl Renderer {
    /// A renderer for `size`×`size` images on the given device (wgpu handles are shared, not
    /// copied). Errors when the device cannot hold even one tile of that size.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, size: u32) -> Result<Self, EnvError> {
        let max = device.limits().max_texture_dimension_2d;
        if size == 0 || size > max {
            return Err(EnvError::ImageSize { size, max });
        }
        let ScenePipeline { pipeline, camera_group } = ScenePipeline::new(device);
        let meshes = pipeline::upload_meshes(device);
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            size,
            pipeline,
            camera_group,
            meshes,
            instances: None,
            readback: None,
            target: None,
        })
    }

    /// Side of the rendered images, pixels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Draws every scene and reads the frames back, in order.
    pub fn render(&mut self, scenes: &[Scene]) -> Result<Frames, EnvError> {
        let size = self.size as usize;
        let mut frames = Frames::zeros(scenes.len(), size);
        if scenes.is_empty() {
            return Ok(frames);
        }
        let max_side = self.device.limits().max_texture_dimension_2d / self.size;
        let per_pass = (scenes.len() as u32).min(MAX_TILES_PER_PASS).min(max_side * max_side);
        let cols = (per_pass as f64).sqrt().ceil() as u32;
        let rows = per_pass.div_ceil(cols);
        self.ensure_target(cols, rows);
        let batch = instances::batch(scenes);
        let instances = self.upload_instances(&batch.instances);

        let row_bytes = (cols * self.size * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let pass_bytes = u64::from(row_bytes) * u64::from(rows * self.size);
        let passes = (scenes.len() as u32).div_ceil(per_pass);
        let readback = self.ensure_readback(pass_bytes * u64::from(passes));
        let target = self.target.as_ref().expect("ensured above");

        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("envs render") });
        for pass_index in 0..passes {
            let first = (pass_index * per_pass) as usize;
            let tiles = &batch.ranges[first..scenes.len().min(first + per_pass as usize)];
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("envs tiles"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &target.colour_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(BACKGROUND), store: wgpu::StoreOp::Store },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &target.depth_view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Discard,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &self.camera_group, &[]);
                pass.set_vertex_buffer(1, instances.slice(..));
                for (shape_index, mesh) in self.meshes.iter().enumerate() {
                    pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                    pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                    for (tile, ranges) in tiles.iter().enumerate() {
                        let range = ranges[shape_index].clone();
                        if range.is_empty() {
                            continue;
                        }
                        let (x, y) = ((tile as u32 % cols) * self.size, (tile as u32 / cols) * self.size);
                        pass.set_viewport(x as f32, y as f32, self.size as f32, self.size as f32, 0.0, 1.0);
                        pass.set_scissor_rect(x, y, self.size, self.size);
                        pass.draw_indexed(0..mesh.index_count, 0, range);
                    }
                }
            }
            encoder.copy_texture_to_buffer(
                target.colour.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &readback,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: pass_bytes * u64::from(pass_index),
                        bytes_per_row: Some(row_bytes),
                        rows_per_image: Some(rows * self.size),
                    },
                },
                wgpu::Extent3d { width: cols * self.size, height: rows * self.size, depth_or_array_layers: 1 },
            );
        }
        self.queue.submit([encoder.finish()]);

        let used = readback.slice(..pass_bytes * u64::from(passes));
        let (sender, receiver) = std::sync::mpsc::channel();
        used.map_async(wgpu::MapMode::Read, move |result| {
            let _ = sender.send(result);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| EnvError::Readback(e.to_string()))?;
        receiver
            .recv()
            .map_err(|e| EnvError::Readback(e.to_string()))?
            .map_err(|e| EnvError::Readback(e.to_string()))?;
        {
            let mapped = used.get_mapped_range().map_err(|e| EnvError::Readback(e.to_string()))?;
            let plane = size * size;
            let (per_pass, cols) = (per_pass as usize, cols as usize);
            frames.pixels.par_chunks_mut(3 * plane).enumerate().for_each(|(i, out)| {
                let tile = i % per_pass;
                let origin = (i / per_pass) * pass_bytes as usize
                    + (tile / cols) * size * row_bytes as usize
                    + (tile % cols) * size * 4;
                for row in 0..size {
                    let src = &mapped[origin + row * row_bytes as usize..][..size * 4];
                    for (col, rgba) in src.chunks_exact(4).enumerate() {
                        for c in 0..3 {
                            out[c * plane + row * size + col] = rgba[c];
                        }
                    }
                }
            });
        }
        readback.unmap();
        Ok(frames)
    }

    fn ensure_target(&mut self, cols: u32, rows: u32) {
        if self.target.as_ref().is_some_and(|t| t.cols == cols && t.rows == rows) {
            return;
        }
        let extent = wgpu::Extent3d { width: cols * self.size, height: rows * self.size, depth_or_array_layers: 1 };
        let texture = |label, format, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: extent,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let colour = texture(
            "envs tiled colour",
            COLOUR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = texture("envs tiled depth", DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
        self.target = Some(Target {
            cols,
            rows,
            colour_view: colour.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            colour,
        });
    }

    /// Writes the instances into a buffer at least that large (grown by doubling) and returns it.
    fn upload_instances(&mut self, instances: &[Instance]) -> wgpu::Buffer {
        let bytes: &[u8] = bytemuck::cast_slice(instances);
        let needed = (bytes.len() as u64).max(std::mem::size_of::<Instance>() as u64);
        if self.instances.as_ref().is_none_or(|b| b.size() < needed) {
            self.instances = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("envs instances"),
                size: needed.next_power_of_two(),
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let buffer = self.instances.clone().expect("ensured above");
        self.queue.write_buffer(&buffer, 0, bytes);
        buffer
    }

    fn ensure_readback(&mut self, bytes: u64) -> wgpu::Buffer {
        if self.readback.as_ref().is_none_or(|b| b.size() < bytes) {
            self.readback = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("envs readback"),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        self.readback.clone().expect("ensured above")
    }
}
