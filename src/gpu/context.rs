//! The GPU context: one device and queue, the pipeline cache, the buffer pool and the command
//! encoder that consecutive ops share.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt;

use super::adapter::{choose_adapter, describe_adapter, AdapterChoice};
use super::form::{CoopmatSupport, KernelForm, KERNELS_ENV};
use super::grid::Grid;
use super::kernel::{Kernel, Reductions};
use super::pipeline::{Constants, PipelineCache};
use super::pool::{BufferPool, PoolStats};
use crate::{Error, Result};

/// Optional device features lfvoid uses where the adapter has them; none is required.
pub const WANTED_FEATURES: wgpu::Features =
    wgpu::Features::SHADER_F16.union(wgpu::Features::SUBGROUP).union(wgpu::Features::TIMESTAMP_QUERY);

/// How to open the GPU context.
#[derive(Debug, Clone)]
pub struct GpuOptions {
    /// Which adapter (default: [`AdapterChoice::from_env`], i.e. `LFVOID_ADAPTER` or the best).
    pub adapter: AdapterChoice,
    /// Dispatches recorded before the encoder is submitted even without a readback
    /// (default: 256). Larger batches amortise submission; smaller ones start the GPU sooner.
    pub dispatches_per_submit: u32,
    /// The kernel form (default `None`: the one `LFVOID_KERNELS` forces, else
    /// [`KernelForm::default_for`] the adapter's type).
    pub kernel_form: Option<KernelForm>,
    /// The optional features to ask for, of [`WANTED_FEATURES`] (default all of them); the
    /// device gets those the adapter has. Fewer run the paths of an adapter that lacks them,
    /// e.g. f32 models where there is no `SHADER_F16`.
    pub features: wgpu::Features,
    /// Allocate every tensor and count every dispatch, but run no kernel (default: false): the
    /// memory and dispatch profile of a workload at sizes whose compute would take hours on the
    /// software adapter, with bindings as large as buffers (see [`Gpu::limits`]). Every result
    /// reads back as zeros, so nothing computed is meaningful.
    pub dry_run: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        Self {
            adapter: AdapterChoice::from_env(),
            dispatches_per_submit: 256,
            kernel_form: None,
            features: WANTED_FEATURES,
            dry_run: false,
        }
    }
}

/// A handle to the one GPU context; cheap to clone, shared by every tensor made on it. The
/// handle carries the kernel form its ops use, so tensors made from a handle of another form
/// (see [`Gpu::with_kernel_form`]) run that form on the same device.
#[derive(Clone)]
pub struct Gpu {
    inner: Arc<GpuInner>,
    form: KernelForm,
}

struct GpuInner {
    adapter_info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipelines: PipelineCache,
    pool: BufferPool,
    recorder: Mutex<Recorder>,
    dispatches_per_submit: u32,
    device_error: Arc<Mutex<Option<String>>>,
    /// Kernel dispatches recorded since the context opened, by kernel.
    dispatched: Mutex<HashMap<Kernel, u64>>,
    /// Whether the adapter can run the cooperative-matrix form.
    coopmat: CoopmatSupport,
    /// Kernels are compiled and counted but not run (see [`GpuOptions::dry_run`]).
    dry_run: bool,
}

#[derive(Default)]
struct Recorder {
    encoder: Option<wgpu::CommandEncoder>,
    dispatches: u32,
}

impl std::fmt::Debug for Gpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Gpu({}, {} kernels)", describe_adapter(&self.inner.adapter_info), self.form.name())
    }
}

impl Gpu {
    /// Opens the adapter chosen by `options` with its real limits and the optional features it has,
    /// and settles the kernel form; an `LFVOID_KERNELS` that is unknown, or names a form this
    /// adapter cannot run, is an error.
    pub fn new(options: &GpuOptions) -> Result<Self> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = choose_adapter(&instance, &options.adapter)?;
        let adapter_info = adapter.get_info();
        let coopmat = KernelForm::coopmat_support(&adapter);
        let forced = match options.kernel_form {
            Some(form) => Some(form),
            None => KernelForm::from_env(coopmat)?,
        };
        let form = forced.unwrap_or_else(|| KernelForm::default_for(adapter_info.device_type));
        let mut features = adapter.features() & WANTED_FEATURES & options.features;
        let mut experimental_features = wgpu::ExperimentalFeatures::disabled();
        if form == KernelForm::Coopmat {
            coopmat.map_err(|why| Error::Unavailable { variable: KERNELS_ENV, value: form.name().into(), why })?;
            features |= wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX | wgpu::Features::SHADER_F16;
            // SAFETY: wgpu's experimental features may have bugs of their own; the cooperative
            // matrix form runs only where a user forces it, and `lfvoid info` and
            // tests/kernels/coopmat.rs check its kernel against the reference on the device.
            experimental_features = unsafe { wgpu::ExperimentalFeatures::enabled() };
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("lfvoid"),
            required_features: features,
            required_limits: adapter.limits(),
            experimental_features,
            ..Default::default()
        }))
        .map_err(|source| Error::DeviceRequest { adapter: adapter_info.name.clone(), source })?;
        let device_error = Arc::new(Mutex::new(None));
        let sink = device_error.clone();
        device.on_uncaptured_error(Arc::new(move |error: wgpu::Error| {
            let mut slot = sink.lock().expect("device error slot poisoned");
            slot.get_or_insert_with(|| error.to_string());
        }));
        Ok(Self {
            inner: Arc::new(GpuInner {
                adapter_info,
                device,
                queue,
                pipelines: PipelineCache::default(),
                pool: BufferPool::default(),
                recorder: Mutex::new(Recorder::default()),
                dispatches_per_submit: options.dispatches_per_submit.max(1),
                device_error,
                dispatched: Mutex::new(HashMap::new()),
                coopmat,
                dry_run: options.dry_run,
            }),
            form,
        })
    }

    /// Opens the adapter named by `LFVOID_ADAPTER`, or the best one.
    pub fn from_env() -> Result<Self> {
        Self::new(&GpuOptions::default())
    }

    /// The kernel form ops on this handle's tensors use.
    pub fn kernel_form(&self) -> KernelForm {
        self.form
    }

    /// How kernels on this handle reduce across a workgroup: through subgroup operations where
    /// the device has `SUBGROUP` and the form is one of the GPU forms ([`KernelForm::tiles`]),
    /// through a tree in workgroup memory otherwise.
    pub fn reductions(&self) -> Reductions {
        if self.form.tiles() && self.features().contains(wgpu::Features::SUBGROUP) {
            Reductions::Subgroup
        } else {
            Reductions::Workgroup
        }
    }

    /// A handle to the same device, pipelines and buffers whose ops use `form`: lets a test or a
    /// benchmark run both forms side by side without touching the process environment.
    pub fn with_kernel_form(&self, form: KernelForm) -> Self {
        Self { inner: self.inner.clone(), form }
    }

    /// The wgpu device, for code that brings its own pipelines (e.g. the renderer).
    pub fn device(&self) -> &wgpu::Device {
        &self.inner.device
    }

    /// The wgpu queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.inner.queue
    }

    /// Name, backend, device type and driver of the adapter in use.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.inner.adapter_info
    }

    /// Whether the adapter can run [`KernelForm::Coopmat`], and if not, why.
    pub fn coopmat_support(&self) -> CoopmatSupport {
        self.inner.coopmat
    }

    /// The optional features that were turned on.
    pub fn features(&self) -> wgpu::Features {
        self.inner.device.features()
    }

    /// The limits in force: the adapter's own, except that a dry run's bindings hold whole
    /// buffers (no kernel binds anything), so it measures the work as a GPU with large bindings
    /// runs it rather than as this adapter would split or refuse it.
    pub fn limits(&self) -> wgpu::Limits {
        let mut limits = self.inner.device.limits();
        if self.inner.dry_run {
            limits.max_storage_buffer_binding_size = limits.max_buffer_size;
        }
        limits
    }

    /// Current and peak device memory held by tensors.
    pub fn memory(&self) -> PoolStats {
        self.inner.pool.stats()
    }

    /// Starts the peak of [`Self::memory`] afresh from what is held now: the next peak is then
    /// that of the work that follows (one model of several, one phase of a job).
    pub fn reset_peak_memory(&self) {
        self.inner.pool.reset_peak()
    }

    /// Kernel dispatches recorded since the context opened (a measure of per-call overhead:
    /// each costs a bind group and a pass whatever its size).
    pub fn dispatch_count(&self) -> u64 {
        self.dispatches_by_kernel().iter().map(|(_, count)| count).sum()
    }

    /// Kernel dispatches recorded since the context opened, per kernel, most frequent first: where
    /// a model's dispatch budget goes.
    pub fn dispatches_by_kernel(&self) -> Vec<(Kernel, u64)> {
        let counts = self.inner.dispatched.lock().expect("dispatch counts poisoned");
        let mut counts: Vec<(Kernel, u64)> = counts.iter().map(|(kernel, count)| (*kernel, *count)).collect();
        counts.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.entry.cmp(b.0.entry)));
        counts
    }

    /// Frees buffers kept for reuse.
    pub fn trim_memory(&self) {
        self.inner.pool.trim()
    }

    pub(crate) fn pool(&self) -> &BufferPool {
        &self.inner.pool
    }

    /// The pipeline cache, e.g. to compile every shader up front.
    pub fn pipelines(&self) -> &PipelineCache {
        &self.inner.pipelines
    }

    /// Records one dispatch of `kernel`: binding 0 gets `params` (the kernel's parameter struct,
    /// laid out as its WGSL twin), each `(binding, buffer)` pair its buffer. Nothing runs until a
    /// readback or a full batch submits.
    pub fn dispatch<P: bytemuck::Pod>(
        &self,
        kernel: Kernel,
        constants: &Constants,
        params: &P,
        bindings: &[(u32, &wgpu::Buffer)],
        grid: Grid,
    ) -> Result<()> {
        let workgroups = grid.dims()?;
        if workgroups[0] == 0 {
            return Ok(());
        }
        let kernel = kernel.reducing(self.reductions());
        let device = &self.inner.device;
        let pipeline = self.inner.pipelines.get(device, kernel, constants)?;
        *self.inner.dispatched.lock().expect("dispatch counts poisoned").entry(kernel).or_default() += 1;
        if self.inner.dry_run {
            return Ok(());
        }
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(params),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let mut entries = vec![wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }];
        entries.extend(
            bindings.iter().map(|(binding, buffer)| wgpu::BindGroupEntry {
                binding: *binding,
                resource: buffer.as_entire_binding(),
            }),
        );
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(kernel.entry),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        self.record(|encoder| {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(kernel.entry), timestamp_writes: None });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(workgroups[0], workgroups[1], workgroups[2]);
        });
        self.check_device_error("dispatch")
    }

    /// Records commands into the shared encoder (copies, clears), submitting when the batch is full.
    pub fn record(&self, commands: impl FnOnce(&mut wgpu::CommandEncoder)) {
        let mut recorder = self.inner.recorder.lock().expect("recorder poisoned");
        let encoder = recorder.encoder.get_or_insert_with(|| {
            self.inner.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("lfvoid ops") })
        });
        commands(encoder);
        recorder.dispatches += 1;
        if recorder.dispatches >= self.inner.dispatches_per_submit {
            self.submit_locked(&mut recorder);
        }
    }

    /// Submits everything recorded so far.
    pub fn flush(&self) {
        let mut recorder = self.inner.recorder.lock().expect("recorder poisoned");
        self.submit_locked(&mut recorder);
    }

    fn submit_locked(&self, recorder: &mut Recorder) {
        if let Some(encoder) = recorder.encoder.take() {
            self.inner.queue.submit([encoder.finish()]);
        }
        recorder.dispatches = 0;
    }

    /// Waits for all submitted work.
    pub fn synchronize(&self) -> Result<()> {
        self.flush();
        self.inner
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu { during: "synchronize", source: e.into() })?;
        self.check_device_error("synchronize")
    }

    /// Copies the first `bytes` of `buffer` back to the CPU, running everything recorded before.
    pub fn read_buffer(&self, buffer: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>> {
        let padded = bytes.div_ceil(wgpu::COPY_BUFFER_ALIGNMENT) * wgpu::COPY_BUFFER_ALIGNMENT;
        let staging = self.inner.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded.max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if padded > 0 {
            self.record(|encoder| encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, padded));
        }
        self.flush();
        let (sender, receiver) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |result| {
            let _ = sender.send(result);
        });
        self.synchronize()?;
        receiver
            .recv()
            .map_err(|e| Error::Gpu { during: "readback", source: e.into() })?
            .map_err(|e| Error::Gpu { during: "readback", source: e.into() })?;
        let view = staging.get_mapped_range(..).map_err(|e| Error::Gpu { during: "readback", source: e.into() })?;
        let data = view[..bytes as usize].to_vec();
        drop(view);
        staging.unmap();
        Ok(data)
    }

    fn check_device_error(&self, during: &'static str) -> Result<()> {
        match self.inner.device_error.lock().expect("device error slot poisoned").take() {
            Some(reason) => Err(Error::Gpu { during, source: reason.into() }),
            None => Ok(()),
        }
    }
}
