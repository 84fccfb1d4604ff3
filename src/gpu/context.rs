//! Headless GPU context: adapter choice, the limits and optional features a large case needs, and a clear error
//! when there is no adapter.

use std::fmt;

/// Why no usable GPU context could be made.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found{filter}. On Debian/Ubuntu install the software Vulkan driver with \
         `apt-get install -y mesa-vulkan-drivers libvulkan1` (lavapipe), or run on a machine with a GPU driver. \
         Adapters seen: [{seen}]"
    )]
    NoAdapter { filter: String, seen: String },
    #[error("the GPU adapter `{adapter}` refused the device request: {source}")]
    RequestDevice {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    #[error(
        "the scene needs {needed_mib:.1} MiB in one storage buffer (`{buffer}`), more than the adapter's limit of \
         {limit_mib:.1} MiB; use fewer particles (larger discretisation.dx) or a GPU with more memory"
    )]
    BufferTooLarge {
        buffer: String,
        needed_mib: f64,
        limit_mib: f64,
    },
    #[error(
        "neighbours.mode = \"list\": the candidate lists need {needed_mib:.1} MiB, more than one storage binding \
         holds on this adapter ({limit_mib:.1} MiB); use neighbours.mode = \"auto\" or \"mask\""
    )]
    ListTooLarge { needed_mib: f64, limit_mib: f64 },
    #[error(
        "the GPU ran out of memory allocating {needed_mib:.1} MiB of particle buffers ({message}); use fewer \
         particles (larger discretisation.dx), a smaller neighbours.max_neighbours, or a GPU with more memory"
    )]
    OutOfMemory { needed_mib: f64, message: String },
    #[error("GPU readback failed: {0}")]
    Readback(String),
    #[error("GPU validation error in {context}: {message}")]
    Validation { context: String, message: String },
}

/// What the simulation learned about its adapter; goes into logs and `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    /// SHADER_F64 granted (WGSL f64 available to passes).
    pub f64: bool,
    /// SUBGROUP granted.
    pub subgroups: bool,
    /// TIMESTAMP_QUERY granted: `splat bench` times stages with GPU timestamps (else wall time).
    pub timestamps: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {}, driver {} {}; f64 {}, subgroups {}, timestamps {}, max storage binding {} MiB)",
            self.name,
            self.backend,
            self.device_type,
            self.driver,
            self.driver_info,
            if self.f64 { "yes" } else { "no" },
            if self.subgroups { "yes" } else { "no" },
            if self.timestamps { "yes" } else { "no" },
            self.max_storage_buffer_binding_size >> 20
        )
    }
}

/// Adapter selection. `name_filter`: case-insensitive substring of the adapter name (CLI `--adapter`, or the
/// `SPLAT_ADAPTER` environment variable). Backends: `backends` when set, else `WGPU_BACKEND` when set (e.g.
/// `vulkan`, `gl`), else the native ones, and GL only when there is none.
#[derive(Debug, Clone, Default)]
pub struct AdapterRequest {
    pub name_filter: Option<String>,
    pub backends: Option<wgpu::Backends>,
}

pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::Adapter,
    pub summary: AdapterSummary,
    pub limits: wgpu::Limits,
}

fn device_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        wgpu::Backend::Gl => 2,
        _ => 1,
    }
}

impl GpuContext {
    /// A headless context: the best hardware adapter, else the software fallback (lavapipe). Requests the adapter's
    /// full limits and the optional features SHADER_F64 and SUBGROUP when offered.
    pub fn new(req: &AdapterRequest) -> Result<Self, GpuError> {
        pollster::block_on(Self::new_async(req))
    }

    async fn new_async(req: &AdapterRequest) -> Result<Self, GpuError> {
        async fn enumerate(backends: wgpu::Backends) -> Vec<wgpu::Adapter> {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            desc.backends = backends;
            if !(cfg!(windows) && backends.contains(wgpu::Backends::DX12)) {
                // Indirect-call validation adds a compute dispatch in front of every indirect dispatch (about 2 ms
                // a step on lavapipe, where the re-sort's ~30 indirect dispatches run every step, mostly empty).
                // The search's indirect sizes are written by the host within `max_groups_per_dim` and only ever
                // copied or zeroed on the GPU (`grid_plan`), so they are valid without it. D3D12 keeps it: there
                // `num_workgroups`, which the passes read, is only right with it. `WGPU_VALIDATION_INDIRECT_CALL=1`
                // turns it back on.
                desc.flags
                    .remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
                desc.flags = desc.flags.with_env();
            }
            wgpu::Instance::new(desc).enumerate_adapters(backends).await
        }
        let filter = req
            .name_filter
            .clone()
            .or_else(|| std::env::var("SPLAT_ADAPTER").ok())
            .filter(|s| !s.is_empty());
        // Native backends first; GL only when nothing else is there (or when WGPU_BACKEND asks for it). One
        // instance per backend set, so a machine with a native driver is not probed for GL.
        let adapters = match req.backends.or_else(wgpu::Backends::from_env) {
            Some(b) => enumerate(b).await,
            None => {
                let native = enumerate(wgpu::Backends::PRIMARY).await;
                if native.is_empty() {
                    enumerate(wgpu::Backends::all()).await
                } else {
                    native
                }
            }
        };
        let seen: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?})", i.name, i.backend)
            })
            .collect();
        let mut candidates: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| match &filter {
                Some(f) => a.get_info().name.to_lowercase().contains(&f.to_lowercase()),
                None => true,
            })
            .collect();
        candidates.sort_by_key(|a| {
            let i = a.get_info();
            (backend_rank(i.backend), device_rank(i.device_type))
        });
        let Some(adapter) = candidates.into_iter().next() else {
            return Err(GpuError::NoAdapter {
                filter: filter
                    .map(|f| format!(" matching `{f}`"))
                    .unwrap_or_default(),
                seen: seen.join(", "),
            });
        };
        let info = adapter.get_info();
        let offered = adapter.features();
        let wanted =
            wgpu::Features::SHADER_F64 | wgpu::Features::SUBGROUP | wgpu::Features::TIMESTAMP_QUERY;
        let features = offered & wanted;
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("splat.device"),
                required_features: features,
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|source| GpuError::RequestDevice {
                adapter: info.name.clone(),
                source,
            })?;
        let summary = AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            f64: features.contains(wgpu::Features::SHADER_F64),
            subgroups: features.contains(wgpu::Features::SUBGROUP),
            timestamps: features.contains(wgpu::Features::TIMESTAMP_QUERY),
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
        };
        log::info!("adapter: {summary}");
        if info.backend == wgpu::Backend::Gl {
            log::warn!(
                "!!! adapter `{}` is on the GL backend: no f64, no subgroups, weaker limits. Install the Vulkan \
                 software driver (mesa-vulkan-drivers) or set WGPU_BACKEND=vulkan !!!",
                info.name
            );
            eprintln!(
                "WARNING: GPU adapter `{}` uses the GL backend (no f64, no subgroups); prefer Vulkan.",
                info.name
            );
        }
        Ok(Self {
            device,
            queue,
            adapter,
            summary,
            limits,
        })
    }

    /// Largest dispatch width per dimension.
    pub fn max_groups_per_dim(&self) -> u32 {
        self.limits.max_compute_workgroups_per_dimension
    }

    /// The largest buffer one storage binding can hold here, bytes.
    pub fn binding_limit(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Checks that a storage buffer of `bytes` fits this adapter; the error names the buffer.
    pub fn check_buffer(&self, name: &str, bytes: u64) -> Result<(), GpuError> {
        check_binding(name, bytes, self.binding_limit())
    }
}

/// The largest storage binding any adapter offers, bytes: Vulkan's `maxStorageBufferRange` is a 32-bit count
/// of bytes (and WGSL indexes arrays with u32). `splat check --no-gpu` refuses against it.
pub const ANY_ADAPTER_BINDING_LIMIT: u64 = u32::MAX as u64;

/// Checks that a storage buffer `name` of `bytes` fits one binding of `limit` bytes; the error names the buffer.
pub fn check_binding(name: &str, bytes: u64, limit: u64) -> Result<(), GpuError> {
    if bytes > limit {
        return Err(GpuError::BufferTooLarge {
            buffer: name.to_string(),
            needed_mib: bytes as f64 / 1048576.0,
            limit_mib: limit as f64 / 1048576.0,
        });
    }
    Ok(())
}
