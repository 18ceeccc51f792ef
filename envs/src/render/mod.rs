//! The batched off-screen rasteriser: many envs' scenes drawn into one tiled target per pass, one
//! viewport each, read back as u8 [N, 3, H, W]. A shadow pass from the key light fills one tile of
//! a shadow atlas per env; the colour pass shades with Lambert plus ambient and the shadow map
//! (2×2 filtered, soft edges); 4× MSAA and finely cut round shapes for source images.

pub mod camera;
mod frames;
mod instances;
pub mod light;
mod mesh;
mod pipeline;

pub use camera::{Camera, CameraView, AGENTVIEW, FRONT, SIDEVIEW};
pub use frames::{interleave, Frames};

use std::ops::Range;

use rayon::prelude::*;

use crate::error::EnvError;
use crate::scene::{Scene, Shape};
use instances::Instance;
use mesh::Detail;
use pipeline::{GpuMesh, ScenePipeline, COLOUR_FORMAT, DEPTH_FORMAT};

/// Most viewports drawn in one pass: a pass and its readback have a fixed cost on the software
/// adapter that many viewports share, while the tiled target stays small (64 × 512² pixels).
pub const MAX_TILES_PER_PASS: u32 = 64;
/// Side of RL observations, pixels.
pub const RL_SIZE: u32 = 84;
/// Side of source images for goal generation, pixels.
pub const SOURCE_SIZE: u32 = 512;
/// Samples per pixel at [`SOURCE_SIZE`] and above: 4× MSAA, so the edges Stable Diffusion sees are
/// smooth. Smaller images (the RL observations) take one sample, which keeps them fast.
pub const SOURCE_SAMPLES: u32 = 4;
/// The shapes drawn into the shadow map: not the discs, flat on the table (Wipe's 100 markers,
/// Push's dot), whose shadows would fall under themselves.
const SHADOW_CASTERS: [Shape; 2] = [Shape::Box, Shape::Cylinder];
/// Background above the floor's horizon (a light grey wall), linear RGB.
const BACKGROUND: wgpu::Color = wgpu::Color { r: 0.72, g: 0.74, b: 0.76, a: 1.0 };

/// The tiled targets for a grid of `cols`×`rows` tiles: colour (with multisampling, the
/// multisampled target is resolved into `colour`, the one read back), depth, and the shadow atlas
/// with its bind group.
struct Target {
    cols: u32,
    rows: u32,
    colour: wgpu::Texture,
    colour_view: wgpu::TextureView,
    multisampled_view: Option<wgpu::TextureView>,
    depth_view: wgpu::TextureView,
    shadow_view: wgpu::TextureView,
    shadow_group: wgpu::BindGroup,
}

/// Bytes one pixel of one tile takes on the device: its colour and depth samples, the resolved
/// colour, its readback copy and its share of the shadow atlas.
fn bytes_per_pixel(samples: u32) -> u64 {
    let shadow = 4 * u64::from(light::SHADOW_TEXELS_PER_PIXEL.pow(2));
    u64::from(samples) * 8 + if samples > 1 { 4 } else { 0 } + 4 + shadow
}

/// The largest image side the device can render with `samples` samples per pixel: within its
/// largest texture (the shadow tile included), and with one tile's targets within its largest
/// buffer (the memory a single allocation may take), so a huge `--size` is refused instead of
/// exhausting memory.
pub fn size_cap(limits: &wgpu::Limits, samples: u32) -> u32 {
    let by_memory = (limits.max_buffer_size / bytes_per_pixel(samples)).isqrt();
    let by_texture = limits.max_texture_dimension_2d / light::SHADOW_TEXELS_PER_PIXEL;
    u32::try_from(by_memory).unwrap_or(u32::MAX).min(by_texture)
}

/// Draws each tile's instances of the meshes of `shapes` into its viewport of `side`×`side` in a
/// grid of `cols` columns.
fn draw_tiles(
    pass: &mut wgpu::RenderPass<'_>,
    meshes: &[GpuMesh],
    shapes: &[Shape],
    instances: &wgpu::Buffer,
    tiles: &[[Range<u32>; Shape::ALL.len()]],
    cols: u32,
    side: u32,
) {
    pass.set_vertex_buffer(1, instances.slice(..));
    for (shape_index, mesh) in meshes.iter().enumerate() {
        if !shapes.contains(&Shape::ALL[shape_index]) {
            continue;
        }
        pass.set_vertex_buffer(0, mesh.vertices.slice(..));
        pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
        for (tile, ranges) in tiles.iter().enumerate() {
            let range = ranges[shape_index].clone();
            if range.is_empty() {
                continue;
            }
            let (x, y) = ((tile as u32 % cols) * side, (tile as u32 / cols) * side);
            pass.set_viewport(x as f32, y as f32, side as f32, side as f32, 0.0, 1.0);
            pass.set_scissor_rect(x, y, side, side);
            pass.draw_indexed(0..mesh.index_count, 0, range);
        }
    }
}

/// Renders scenes of `size`×`size` pixels, each call's scenes through their camera.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    camera: CameraView,
    size: u32,
    samples: u32,
    pipelines: ScenePipeline,
    meshes: Vec<GpuMesh>,
    instances: Option<wgpu::Buffer>,
    readback: Option<wgpu::Buffer>,
    target: Option<Target>,
}

impl Renderer {
    /// A renderer for `size`×`size` images on the given device (wgpu handles are shared, not
    /// copied). Errors, naming the cap, when the device cannot hold one tile of that size.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, size: u32) -> Result<Self, EnvError> {
        let samples = if size >= SOURCE_SIZE { SOURCE_SAMPLES } else { 1 };
        let max = size_cap(&device.limits(), samples);
        if size == 0 || size > max {
            return Err(EnvError::ImageSize { size, max });
        }
        let camera = CameraView::Agentview;
        let pipelines =
            ScenePipeline::new(device, &camera.camera(), size, size * light::SHADOW_TEXELS_PER_PIXEL, samples);
        let detail = if size >= SOURCE_SIZE { Detail::Fine } else { Detail::Coarse };
        let meshes = pipeline::upload_meshes(device, detail);
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            camera,
            size,
            samples,
            pipelines,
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

    /// Sees the coming passes through `camera`.
    fn use_camera(&mut self, camera: CameraView) {
        if camera != self.camera {
            self.pipelines.set_camera(&self.queue, &camera.camera());
            self.camera = camera;
        }
    }

    fn shadow_side(&self) -> u32 {
        self.size * light::SHADOW_TEXELS_PER_PIXEL
    }

    /// Draws every scene through its camera and reads the frames back, in order; one call's
    /// scenes must share their camera.
    pub fn render(&mut self, scenes: &[Scene]) -> Result<Frames, EnvError> {
        let size = self.size as usize;
        let mut frames = Frames::zeros(scenes.len(), size);
        let Some(first) = scenes.first() else {
            return Ok(frames);
        };
        if let Some(other) = scenes.iter().find(|s| s.camera != first.camera) {
            return Err(EnvError::MixedCameras { first: first.camera, other: other.camera });
        }
        self.use_camera(first.camera);
        let max_side = self.device.limits().max_texture_dimension_2d / self.shadow_side();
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
        let multisampled = target.multisampled_view.is_some();

        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("envs render") });
        for pass_index in 0..passes {
            let first = (pass_index * per_pass) as usize;
            let tiles = &batch.ranges[first..scenes.len().min(first + per_pass as usize)];
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("envs shadow tiles"),
                    color_attachments: &[],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &target.shadow_view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&self.pipelines.shadow_pipeline);
                pass.set_bind_group(0, &self.pipelines.camera_group, &[]);
                draw_tiles(&mut pass, &self.meshes, &SHADOW_CASTERS, &instances, tiles, cols, self.shadow_side());
            }
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("envs tiles"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: target.multisampled_view.as_ref().unwrap_or(&target.colour_view),
                        depth_slice: None,
                        resolve_target: multisampled.then_some(&target.colour_view),
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(BACKGROUND),
                            store: if multisampled { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store },
                        },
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
                pass.set_pipeline(&self.pipelines.pipeline);
                pass.set_bind_group(0, &self.pipelines.camera_group, &[]);
                pass.set_bind_group(1, &target.shadow_group, &[]);
                draw_tiles(&mut pass, &self.meshes, &Shape::ALL, &instances, tiles, cols, self.size);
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
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| EnvError::Readback(e.into()))?;
        receiver.recv().map_err(|e| EnvError::Readback(e.into()))?.map_err(|e| EnvError::Readback(e.into()))?;
        {
            let mapped = used.get_mapped_range().map_err(|e| EnvError::Readback(e.into()))?;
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
        let texture = |label, side: u32, format, usage, sample_count| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: cols * side, height: rows * side, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let size = self.size;
        let colour = texture("envs tiled colour", size, COLOUR_FORMAT, attachment | wgpu::TextureUsages::COPY_SRC, 1);
        let multisampled = (self.samples > 1)
            .then(|| texture("envs tiled multisampled colour", size, COLOUR_FORMAT, attachment, self.samples));
        let depth = texture("envs tiled depth", size, DEPTH_FORMAT, attachment, self.samples);
        let shadow_usage = attachment | wgpu::TextureUsages::TEXTURE_BINDING;
        let shadow = texture("envs shadow atlas", self.shadow_side(), DEPTH_FORMAT, shadow_usage, 1);
        let shadow_view = shadow.create_view(&Default::default());
        let shadow_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("envs shadow map group"),
            layout: &self.pipelines.shadow_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&shadow_view) },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.pipelines.shadow_sampler),
                },
            ],
        });
        self.target = Some(Target {
            cols,
            rows,
            colour_view: colour.create_view(&Default::default()),
            multisampled_view: multisampled.map(|t| t.create_view(&Default::default())),
            depth_view: depth.create_view(&Default::default()),
            shadow_view,
            shadow_group,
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
