//! The GPU backend: `shaders/afsmc.wgsl` (the twin of [`crate::sim::step`]) driven by wgpu.
//!
//! One long-lived [`GpuContext`] (instance, adapter, device, queue, validated pipeline) is
//! built once and reused by every run. A run uploads the batch's plants, gains and initial
//! states, then steps the horizon in chunks of [`GpuOptions::chunk_steps`] steps per
//! dispatch (the state stays in a storage buffer between dispatches, the reference slice a
//! chunk needs is uploaded before it), and reads the states back once. Batches larger than
//! the adapter's buffer or dispatch limits are split into sub-batches; results never depend
//! on the chunking or the split (every plant is independent and the blocked sums flush by
//! global step index). After every dispatch the host reads back each plant's step count and
//! a live plant short of the chunk's end is a [`GpuError::Incomplete`]; on drivers known to
//! end long dispatches early the chunk is capped ([`guard`]). This file holds the context
//! (adapter choice, device, pipeline, waits and mappings) and the backend; the run itself
//! (plan, sub-batch buffers, dispatches, read-back) is in `dispatch.rs`.
//!
//! Every failure (no adapter, a shader that does not validate, a lost device, a failed
//! mapping, a wait that times out) is a typed [`GpuError`], never a panic or a hang.

mod dispatch;
pub mod guard;
pub mod layout;
pub mod probe;

use super::{Backend, Batch, Metrics, SimError, State};
use crate::model::kinematics::RefSample;
use crate::model::Plant;
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// The kernel source: `afsmc.wgsl` (the model, the laws, the step) and `noise.wgsl` (the
/// noise generator) as one module, with the noise generator's table written in from
/// [`crate::sim::normal_table::NORMAL_TABLE`] (one table for both twins). Built once.
pub fn shader_source() -> &'static str {
    static SOURCE: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    SOURCE.get_or_init(|| {
        use crate::sim::noise::{wgsl_table, WGSL_TABLE_MARK};
        let noise = include_str!("../../../shaders/noise.wgsl");
        assert!(
            noise.contains(WGSL_TABLE_MARK),
            "shaders/noise.wgsl marks where its table goes"
        );
        let noise = noise.replacen(
            WGSL_TABLE_MARK,
            &format!("{WGSL_TABLE_MARK}{}", wgsl_table()),
            1,
        );
        format!("{}{noise}", include_str!("../../../shaders/afsmc.wgsl"))
    })
}
/// Default invocations per workgroup: `WORKGROUP_SIZE` in the shader (the shader
/// bounds-checks). [`GpuContext::with_workgroup_size`] builds the pipeline with another
/// (`afsmc bench --backends gpu@128,…` measures them).
pub const WORKGROUP_SIZE: u32 = 64;

/// The kernel's source with `n` invocations per workgroup. A textual constant, not a WGSL
/// `override`: with the size as a pipeline-overridable constant, naga's override pass made the
/// kernel 3.5× slower on llvmpipe (3.0·10⁶ against 1.08·10⁷ plant-steps/s, N = 10⁴, 500
/// steps, same size 64), so the size is substituted before parsing instead.
pub fn shader_with_workgroup_size(n: u32) -> String {
    let line = |n: u32| format!("const WORKGROUP_SIZE: u32 = {n}u;");
    let default = line(WORKGROUP_SIZE);
    assert!(
        shader_source().contains(&default),
        "shaders/afsmc.wgsl must declare `{default}`"
    );
    shader_source().replace(&default, &line(n))
}
/// Default steps per dispatch: keeps a dispatch well under a second on a real GPU.
pub const DEFAULT_CHUNK_STEPS: u32 = 2048;
/// Default bound on one wait for the GPU.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(600);

/// Why the GPU path failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found{0}")]
    NoAdapter(String),
    #[error("adapter '{adapter}' refused a device: {msg}")]
    RequestDevice { adapter: String, msg: String },
    #[error("shaders/afsmc.wgsl does not parse:\n{0}")]
    ShaderParse(String),
    #[error("shaders/afsmc.wgsl fails validation:\n{0}")]
    ShaderValidation(String),
    #[error("creating the compute pipeline failed: {0}")]
    Pipeline(String),
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    #[error("GPU out of memory: {0}")]
    OutOfMemory(String),
    #[error("GPU validation error: {0}")]
    Validation(String),
    #[error("mapping the read-back buffer failed: {0}")]
    Map(String),
    #[error("waiting for the GPU failed: {0}")]
    Wait(String),
    #[error("invalid batch for the GPU: {0}")]
    Invalid(String),
    /// A dispatch came back with live plants short of the chunk's end
    /// ([`guard::check_progress`]).
    #[error("GPU dispatch incomplete: {0}")]
    Incomplete(String),
    /// [`crate::sim::stop::request`] between two dispatches.
    #[error("interrupted")]
    Interrupted,
}

impl From<GpuError> for SimError {
    fn from(e: GpuError) -> Self {
        match e {
            GpuError::Interrupted => SimError::Interrupted,
            e => SimError::Gpu(e.to_string()),
        }
    }
}

/// One adapter as `afsmc devices` lists it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct AdapterRecord {
    /// Position in the enumeration (stable within one process).
    pub index: usize,
    pub name: String,
    /// `Vulkan`, `Gl`, `Metal`, `Dx12`, ...
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu`, `Other`.
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    /// Can run compute shaders (adapters that cannot are never picked).
    pub compute: bool,
    /// The one [`GpuContext::new`] would pick with the filter given to [`list_adapters_with`].
    pub selected: bool,
}

fn record(index: usize, a: &wgpu::Adapter) -> AdapterRecord {
    let info = a.get_info();
    AdapterRecord {
        index,
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver,
        driver_info: info.driver_info,
        compute: a
            .get_downlevel_capabilities()
            .flags
            .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS),
        selected: false,
    }
}

/// Preference: a real GPU before a software one, then Vulkan, Metal, DX12, GL (GL first
/// among software adapters).
fn score(r: &AdapterRecord) -> (u32, u32) {
    let ty = match r.device_type.as_str() {
        "DiscreteGpu" => 0,
        "IntegratedGpu" => 1,
        "VirtualGpu" => 2,
        "Cpu" => 3,
        _ => 4,
    };
    // On a software adapter Mesa's GL path (llvmpipe) steps this kernel about 10× faster
    // than its Vulkan path (lavapipe) on the same CPU (measured with `afsmc bench`; see
    // BENCHMARKS.md), so GL comes first there.
    let be = match (ty, r.backend.as_str()) {
        (3, "Gl") => 0,
        (_, "Vulkan") => 1,
        (_, "Metal") => 2,
        (_, "Dx12") => 3,
        (_, "Gl") => 4,
        _ => 5,
    };
    (ty, be)
}

/// Does the filter name this adapter? A case-insensitive substring of its name, or its
/// backend's name exactly (`vulkan`, `gl`, ...).
fn matches(r: &AdapterRecord, filter: Option<&str>) -> bool {
    match filter {
        None => true,
        Some(f) => {
            let f = f.to_lowercase();
            r.name.to_lowercase().contains(&f) || r.backend.to_lowercase() == f
        }
    }
}

fn pick(records: &[AdapterRecord], filter: Option<&str>) -> Option<usize> {
    records
        .iter()
        .filter(|r| r.compute && matches(r, filter))
        .min_by_key(|r| (score(r), r.index))
        .map(|r| r.index)
}

fn new_instance() -> wgpu::Instance {
    // WGPU_BACKEND etc. from the environment are honoured.
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn enumerate(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

/// Every adapter wgpu sees, the one [`GpuContext::new(None)`](GpuContext::new) would pick
/// marked `selected`.
pub fn list_adapters() -> Vec<AdapterRecord> {
    list_adapters_with(None)
}

/// Every adapter wgpu sees, the one `GpuContext::new(filter)` would pick marked `selected`.
pub fn list_adapters_with(filter: Option<&str>) -> Vec<AdapterRecord> {
    let instance = new_instance();
    let mut records: Vec<AdapterRecord> = enumerate(&instance)
        .iter()
        .enumerate()
        .map(|(i, a)| record(i, a))
        .collect();
    if let Some(i) = pick(&records, filter) {
        records[i].selected = true;
    }
    records
}

/// Parse and validate WGSL on the CPU with naga (no adapter needed); the error carries the
/// annotated source location.
pub fn validate_shader(source: &str) -> Result<wgpu::naga::Module, GpuError> {
    use wgpu::naga;
    let module = naga::front::wgsl::parse_str(source)
        .map_err(|e| GpuError::ShaderParse(e.emit_to_string(source)))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| GpuError::ShaderValidation(e.emit_to_string(source)))?;
    Ok(module)
}

/// Settings of a GPU run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuOptions {
    /// Steps per dispatch (≥ 1). The state stays on the device between dispatches. Capped by
    /// [`GpuContext::max_steps_per_dispatch`].
    pub chunk_steps: u32,
    /// Cap on plants per dispatch (sub-batch), below the adapter's own limits; `None` uses
    /// the adapter's limits only.
    pub max_plants_per_dispatch: Option<usize>,
    /// Bound on one wait for the device (a dispatch or the read-back).
    pub timeout: Duration,
    /// Cap `chunk_steps` where the driver is known to end long dispatches early
    /// ([`guard::loop_limited_chunk`]: Mesa's llvmpipe and lavapipe). `false` issues the
    /// chunks as asked, so the step-count guard ([`guard::check_progress`]) turns such a
    /// dispatch into a [`GpuError::Incomplete`] (the test of the guard does this).
    pub cap_for_loop_limit: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            chunk_steps: DEFAULT_CHUNK_STEPS,
            max_plants_per_dispatch: None,
            timeout: DEFAULT_TIMEOUT,
            cap_for_loop_limit: true,
        }
    }
}

/// Where the time of a run went (wall clock on the host, device work included since every
/// phase ends with a wait).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GpuTimings {
    /// Shader validation and pipeline creation (once per [`GpuContext`], not per run).
    pub pipeline: Duration,
    /// Host-side conversion, buffer creation and uploads of plants, gains and states.
    pub upload: Duration,
    /// All dispatches, with their reference and uniform uploads and waits.
    pub stepping: Duration,
    /// Copy to the staging buffer, mapping, and conversion to [`Metrics`].
    pub readback: Duration,
}

impl GpuTimings {
    /// Upload + stepping + read-back (the pipeline is paid once per context).
    pub fn run_total(&self) -> Duration {
        self.upload + self.stepping + self.readback
    }
}

/// What a run returns.
#[derive(Debug, Clone)]
pub struct GpuRun {
    /// One record per plant, in order.
    pub metrics: Vec<Metrics>,
    pub timings: GpuTimings,
    /// Sub-batches the batch was split into.
    pub sub_batches: usize,
    /// Dispatches issued in all.
    pub dispatches: usize,
}

/// Instance, adapter, device, queue and the compiled kernel: build once, reuse.
pub struct GpuContext {
    _instance: wgpu::Instance,
    _adapter: wgpu::Adapter,
    info: AdapterRecord,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
    limits: wgpu::Limits,
    /// Set by the device-lost callback.
    lost: Arc<Mutex<Option<String>>>,
    /// Errors no error scope caught.
    uncaptured: Arc<Mutex<Vec<String>>>,
    /// One run at a time on the device.
    run_lock: Mutex<()>,
    pipeline_time: Duration,
    /// Invocations per workgroup the pipeline was built with.
    workgroup_size: u32,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.info)
            .finish_non_exhaustive()
    }
}

fn scope_error(e: wgpu::Error) -> GpuError {
    match e {
        wgpu::Error::OutOfMemory { .. } => GpuError::OutOfMemory(e.to_string()),
        wgpu::Error::Validation { description, .. } => GpuError::Validation(description),
        wgpu::Error::Internal { description, .. } => GpuError::Validation(description),
    }
}

impl GpuContext {
    /// Pick an adapter (a case-insensitive substring of its name, or a backend name such as
    /// `vulkan` or `gl`; `None`: the best one, see [`list_adapters`]), open a device with
    /// the adapter's own limits, validate the shader with naga and build the pipeline.
    pub fn new(adapter_name_filter: Option<&str>) -> Result<GpuContext, GpuError> {
        Self::with_workgroup_size(adapter_name_filter, WORKGROUP_SIZE)
    }

    /// [`GpuContext::new`] with `workgroup_size` invocations per workgroup (written into the
    /// shader's `WORKGROUP_SIZE` by [`shader_with_workgroup_size`]): a power of two within the
    /// device's limits.
    pub fn with_workgroup_size(
        adapter_name_filter: Option<&str>,
        workgroup_size: u32,
    ) -> Result<GpuContext, GpuError> {
        let instance = new_instance();
        let adapters = enumerate(&instance);
        let records: Vec<AdapterRecord> = adapters
            .iter()
            .enumerate()
            .map(|(i, a)| record(i, a))
            .collect();
        let idx = pick(&records, adapter_name_filter).ok_or_else(|| {
            let seen: Vec<String> = records
                .iter()
                .map(|r| format!("{} ({}, compute: {})", r.name, r.backend, r.compute))
                .collect();
            GpuError::NoAdapter(match adapter_name_filter {
                Some(f) => format!(" matching '{f}' (adapters: [{}])", seen.join(", ")),
                None if seen.is_empty() => String::new(),
                None => format!(" with compute shaders (adapters: [{}])", seen.join(", ")),
            })
        })?;
        let adapter = adapters.into_iter().nth(idx).expect("picked index exists");
        let mut info = records[idx].clone();
        info.selected = true;
        let limits = adapter.limits();
        let wg_max = limits
            .max_compute_workgroup_size_x
            .min(limits.max_compute_invocations_per_workgroup);
        if !workgroup_size.is_power_of_two() || workgroup_size > wg_max {
            return Err(GpuError::Pipeline(format!(
                "workgroup size {workgroup_size}: must be a power of two ≤ {wg_max} on {}",
                info.name
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("afsmc"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::RequestDevice {
            adapter: info.name.clone(),
            msg: e.to_string(),
        })?;
        let lost = Arc::new(Mutex::new(None));
        {
            let lost = lost.clone();
            device.set_device_lost_callback(move |reason, msg| {
                if reason != wgpu::DeviceLostReason::Destroyed {
                    if let Ok(mut l) = lost.lock() {
                        *l = Some(format!("{reason:?}: {msg}"));
                    }
                }
            });
        }
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        {
            let un = uncaptured.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut v) = un.lock() {
                    v.push(e.to_string());
                }
            }));
        }

        let t = Instant::now();
        let source = shader_with_workgroup_size(workgroup_size);
        validate_shader(&source)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("afsmc.wgsl"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("afsmc bindings"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage(1, true),
                storage(2, true),
                storage(3, true),
                storage(4, false),
                // The per-plant step counts (`layout::Progress`).
                storage(5, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("afsmc layout"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("afsmc step"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Pipeline(e.to_string()));
        }
        let pipeline_time = t.elapsed();
        Ok(GpuContext {
            _instance: instance,
            _adapter: adapter,
            info,
            device,
            queue,
            pipeline,
            bind_layout,
            limits,
            lost,
            uncaptured,
            run_lock: Mutex::new(()),
            pipeline_time,
            workgroup_size,
        })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterRecord {
        &self.info
    }

    /// The device's limits (the adapter's own).
    pub fn limits(&self) -> &wgpu::Limits {
        &self.limits
    }

    /// Invocations per workgroup of the pipeline.
    pub fn workgroup_size(&self) -> u32 {
        self.workgroup_size
    }

    /// Time spent validating the shader and building the pipeline.
    pub fn pipeline_time(&self) -> Duration {
        self.pipeline_time
    }

    /// Most plants one dispatch can hold under the device's limits (storage binding size,
    /// buffer size, workgroups per dimension).
    pub fn max_plants_per_dispatch(&self) -> usize {
        // The largest per-plant record (the plant grew past the state with the loads).
        let st = std::mem::size_of::<State<f32>>().max(std::mem::size_of::<Plant<f32>>()) as u64;
        let by_binding = self.limits.max_storage_buffer_binding_size / st;
        let by_buffer = self.limits.max_buffer_size / st;
        let by_dispatch =
            self.limits.max_compute_workgroups_per_dimension as u64 * self.workgroup_size as u64;
        by_binding.min(by_buffer).min(by_dispatch).max(1) as usize
    }

    /// Most steps one dispatch may run under `opts`: the reference buffer's binding limit,
    /// and the driver's loop limit where one is known and `opts.cap_for_loop_limit`.
    pub fn max_steps_per_dispatch(&self, opts: &GpuOptions) -> u32 {
        let cap = guard::loop_limited_chunk(&self.info).filter(|_| opts.cap_for_loop_limit);
        self.max_chunk_steps().min(cap.unwrap_or(u32::MAX))
    }

    /// Most steps one dispatch can hold given the reference buffer's binding limit.
    fn max_chunk_steps(&self) -> u32 {
        let rs = std::mem::size_of::<RefSample<f32>>() as u64;
        let lim = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        ((lim / rs).saturating_sub(1) / 2).clamp(1, u32::MAX as u64) as u32
    }

    fn check_lost(&self) -> Result<(), GpuError> {
        if let Some(m) = self.lost.lock().ok().and_then(|l| l.clone()) {
            return Err(GpuError::DeviceLost(m));
        }
        let mut un = match self.uncaptured.lock() {
            Ok(u) => u,
            Err(p) => p.into_inner(),
        };
        if !un.is_empty() {
            let m = un.join("; ");
            un.clear();
            return Err(GpuError::Validation(m));
        }
        Ok(())
    }

    /// Map `readback` (whose copy was submitted as `idx`), wait for it (bounded by
    /// `timeout`), hand its bytes to `read` and unmap it again. Used by every read-back of
    /// the context (the run's states, the noise probe).
    fn read_mapped<R>(
        &self,
        readback: &wgpu::Buffer,
        idx: wgpu::SubmissionIndex,
        timeout: Duration,
        read: impl FnOnce(&[u8]) -> R,
    ) -> Result<R, GpuError> {
        let (tx, rx) = mpsc::channel();
        readback.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.wait(idx, timeout)?;
        // The callback has run once the wait returns; a short grace for backends that
        // deliver it on the next poll.
        let mapped = match rx.recv_timeout(Duration::from_millis(1)) {
            Ok(r) => r,
            Err(_) => {
                let _ = self.device.poll(wgpu::PollType::Wait {
                    submission_index: None,
                    timeout: Some(timeout),
                });
                rx.recv_timeout(timeout)
                    .map_err(|_| GpuError::Map("the mapping callback never ran".into()))?
            }
        };
        mapped.map_err(|e| GpuError::Map(e.to_string()))?;
        let r = {
            let view = readback
                .get_mapped_range(..)
                .map_err(|e| GpuError::Map(e.to_string()))?;
            read(&view)
        };
        readback.unmap();
        Ok(r)
    }

    fn wait(&self, idx: wgpu::SubmissionIndex, timeout: Duration) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(idx),
                timeout: Some(timeout),
            })
            .map_err(|e| GpuError::Wait(e.to_string()))?;
        self.check_lost()
    }
}

/// [`Backend`] on a shared [`GpuContext`].
#[derive(Debug)]
pub struct GpuBackend {
    ctx: Arc<GpuContext>,
    pub options: GpuOptions,
    last: Mutex<Option<GpuRunInfo>>,
}

/// What the last run of a [`GpuBackend`] cost.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GpuRunInfo {
    pub timings: GpuTimings,
    pub sub_batches: usize,
    pub dispatches: usize,
}

impl GpuBackend {
    pub fn new(ctx: Arc<GpuContext>) -> Self {
        Self::with_options(ctx, GpuOptions::default())
    }

    pub fn with_options(ctx: Arc<GpuContext>, options: GpuOptions) -> Self {
        GpuBackend {
            ctx,
            options,
            last: Mutex::new(None),
        }
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Timings of the last successful [`Backend::run`].
    pub fn last_run(&self) -> Option<GpuRunInfo> {
        self.last.lock().ok().and_then(|l| *l)
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({}, {})", self.ctx.info.name, self.ctx.info.backend)
    }

    fn run(
        &self,
        batch: &Batch,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Metrics>, SimError> {
        let r = self.ctx.run(batch, &self.options, progress)?;
        if let Ok(mut l) = self.last.lock() {
            *l = Some(GpuRunInfo {
                timings: r.timings,
                sub_batches: r.sub_batches,
                dispatches: r.dispatches,
            });
        }
        Ok(r.metrics)
    }
}

/// What [`bench`] measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GpuBench {
    pub plants: usize,
    pub steps: u64,
    /// Timed runs (after one untimed warm-up run).
    pub repeats: usize,
    /// The fastest timed run, phase by phase (`pipeline` is the context's, paid once).
    pub best: GpuTimings,
    /// Plant-steps per second of the fastest run's stepping phase.
    pub plant_steps_per_s: f64,
    pub dispatches: usize,
    pub sub_batches: usize,
}

/// Run `batch` once to warm up (driver JIT, allocations), then `repeats` times, and report
/// the fastest run's timings. For `afsmc bench`.
pub fn bench(
    ctx: &GpuContext,
    batch: &Batch,
    opts: &GpuOptions,
    repeats: usize,
) -> Result<GpuBench, GpuError> {
    let warm = ctx.run(batch, opts, &|_| {})?;
    let mut best: Option<GpuRun> = None;
    for _ in 0..repeats.max(1) {
        let r = ctx.run(batch, opts, &|_| {})?;
        if best
            .as_ref()
            .is_none_or(|b| r.timings.run_total() < b.timings.run_total())
        {
            best = Some(r);
        }
    }
    let best = best.unwrap_or(warm);
    let secs = best.timings.stepping.as_secs_f64();
    Ok(GpuBench {
        plants: batch.plants.len(),
        steps: batch.steps,
        repeats: repeats.max(1),
        best: best.timings,
        plant_steps_per_s: if secs > 0.0 {
            batch.plant_steps() as f64 / secs
        } else {
            0.0
        },
        dispatches: best.dispatches,
        sub_batches: best.sub_batches,
    })
}
