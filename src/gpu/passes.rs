//! The pass table: every WGSL compute pass by name, its source file, entry points and bindings. Pipelines and
//! bind-group layouts are built from this data; the schedule (see [`super::schedule`]) names passes from it.

/// Threads per workgroup of every 1D pass (WGSL `WG`).
pub const WORKGROUP_SIZE: u32 = 256;
/// Buckets per block of the prefix sum (WGSL `SCAN_BLOCK`).
pub const SCAN_BLOCK: u32 = 1024;

/// Shared WGSL prepended to every pass (a one-file `#import`).
pub const COMMON_WGSL: &str = include_str!("../../shaders/common/common.wgsl");

/// How a pass binds a buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Uniform,
    Read,
    ReadWrite,
}

/// One WGSL file: a pass with one or more entry points sharing one bind-group layout.
#[derive(Debug, Clone, Copy)]
pub struct PassDef {
    /// Pass name; equals the file stem under `shaders/` and the twin's module function names.
    pub name: &'static str,
    pub source: &'static str,
    pub entries: &'static [&'static str],
    /// Bindings 0.. of group 0, in order.
    pub bindings: &'static [Access],
}

use Access::{Read, ReadWrite, Uniform};

/// Every compute pass of splat.
pub const PASSES: &[PassDef] = &[
    PassDef {
        name: "grid_key",
        source: include_str!("../../shaders/grid_key.wgsl"),
        entries: &["grid_key"],
        bindings: &[Uniform, ReadWrite, Read, ReadWrite, ReadWrite, ReadWrite],
    },
    PassDef {
        name: "grid_scan",
        source: include_str!("../../shaders/grid_scan.wgsl"),
        entries: &["scan_reduce", "scan_blocks", "scan_apply"],
        bindings: &[Uniform, ReadWrite, Read, ReadWrite, ReadWrite],
    },
    PassDef {
        name: "grid_scatter",
        source: include_str!("../../shaders/grid_scatter.wgsl"),
        entries: &["grid_scatter"],
        bindings: &[Uniform, ReadWrite, Read, Read, Read, ReadWrite],
    },
    PassDef {
        name: "grid_sort_cells",
        source: include_str!("../../shaders/grid_sort_cells.wgsl"),
        entries: &["grid_sort_cells"],
        bindings: &[Uniform, ReadWrite, Read, Read, ReadWrite],
    },
    PassDef {
        name: "reorder",
        source: include_str!("../../shaders/reorder.wgsl"),
        entries: &[
            "reorder_x1",
            "reorder_x4",
            "reorder_x8",
            "reorder_x12",
            "reorder_x16",
        ],
        bindings: &[Uniform, ReadWrite, Read, Read, ReadWrite],
    },
    PassDef {
        name: "neighbours",
        source: include_str!("../../shaders/neighbours.wgsl"),
        entries: &["neighbours"],
        bindings: &[Uniform, ReadWrite, Read, Read, Read, ReadWrite, ReadWrite],
    },
    PassDef {
        name: "correction",
        source: include_str!("../../shaders/correction.wgsl"),
        entries: &["correction"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite,
        ],
    },
    PassDef {
        name: "gradient",
        source: include_str!("../../shaders/gradient.wgsl"),
        entries: &["grad_scalar", "grad_vector"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, Read, ReadWrite, Read, ReadWrite,
        ],
    },
    PassDef {
        name: "adjoint",
        source: include_str!("../../shaders/adjoint.wgsl"),
        entries: &["adjoint_vector", "adjoint_tensor"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, Read, ReadWrite, Read, ReadWrite,
        ],
    },
    PassDef {
        name: "material",
        source: include_str!("../../shaders/material.wgsl"),
        entries: &["material_half1", "material_half2"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite,
            ReadWrite, ReadWrite, ReadWrite,
        ],
    },
    PassDef {
        name: "force",
        source: include_str!("../../shaders/force.wgsl"),
        entries: &["force"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, Read, Read, Read, Read, Read, Read,
            Read, Read, ReadWrite, ReadWrite, ReadWrite, Read, Read, ReadWrite, Read,
        ],
    },
    PassDef {
        name: "integrate",
        source: include_str!("../../shaders/integrate.wgsl"),
        entries: &["kick1", "drift", "kick2", "step_advance"],
        bindings: &[
            Uniform, ReadWrite, Read, ReadWrite, ReadWrite, ReadWrite, Read, Read, Read, Read,
            Read, Read, ReadWrite, ReadWrite, Read, ReadWrite, Read, ReadWrite,
        ],
    },
    PassDef {
        name: "density_diffusion",
        source: include_str!("../../shaders/density_diffusion.wgsl"),
        entries: &["density_rate", "density_apply"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, ReadWrite, Read, Read, ReadWrite, Read, Read,
            Read, ReadWrite, ReadWrite,
        ],
    },
    PassDef {
        name: "shifting",
        source: include_str!("../../shaders/shifting.wgsl"),
        entries: &["shift_rate"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, Read, Read, ReadWrite,
        ],
    },
    PassDef {
        name: "thermal",
        source: include_str!("../../shaders/thermal.wgsl"),
        entries: &["temperature", "heat_rate", "heat_apply"],
        bindings: &[
            Uniform, ReadWrite, Read, Read, Read, Read, Read, Read, Read, Read, Read, ReadWrite,
            ReadWrite, Read, ReadWrite, ReadWrite, Read, ReadWrite, ReadWrite, Read,
        ],
    },
];

/// Looks a pass up by name.
pub fn pass(name: &str) -> &'static PassDef {
    PASSES
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no pass named `{name}` in the pass table"))
}

/// The full WGSL of a pass: common code, then the pass file.
pub fn full_source(def: &PassDef) -> String {
    format!(
        "{COMMON_WGSL}\n// ---- {}.wgsl ----\n{}",
        def.name, def.source
    )
}

/// A compiled pass: its layout and one pipeline per entry point.
pub struct CompiledPass {
    pub def: &'static PassDef,
    pub layout: wgpu::BindGroupLayout,
    pub pipelines: Vec<(&'static str, wgpu::ComputePipeline)>,
}

impl CompiledPass {
    /// Compiles a pass; `constants` set WGSL `override` declarations (feature switches of the schedule).
    pub fn new(device: &wgpu::Device, def: &'static PassDef, constants: &[(&str, f64)]) -> Self {
        let label = format!("sph.{}", def.name);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&label),
            source: wgpu::ShaderSource::Wgsl(full_source(def).into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = def
            .bindings
            .iter()
            .enumerate()
            .map(|(i, a)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: match a {
                    Access::Uniform => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    Access::Read | Access::ReadWrite => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage {
                            read_only: *a == Access::Read,
                        },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                },
                count: None,
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(&label),
            entries: &entries,
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&label),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipelines = def
            .entries
            .iter()
            .map(|e| {
                let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(&format!("sph.{}.{}", def.name, e)),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(e),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        zero_initialize_workgroup_memory: true,
                    },
                    cache: None,
                });
                (*e, p)
            })
            .collect();
        Self {
            def,
            layout,
            pipelines,
        }
    }

    pub fn pipeline(&self, entry: &str) -> &wgpu::ComputePipeline {
        &self
            .pipelines
            .iter()
            .find(|(e, _)| *e == entry)
            .unwrap_or_else(|| panic!("pass `{}` has no entry `{entry}`", self.def.name))
            .1
    }

    /// A bind group over `buffers`, in binding order; their count must match the pass's bindings.
    pub fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        assert_eq!(
            buffers.len(),
            self.def.bindings.len(),
            "pass `{}` binds {} buffers",
            self.def.name,
            self.def.bindings.len()
        );
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&format!("sph.{}", self.def.name)),
            layout: &self.layout,
            entries: &entries,
        })
    }
}

/// Workgroup counts (x, y) covering `threads` threads, split so neither dimension exceeds `max_per_dim`.
pub fn groups_for(threads: u32, max_per_dim: u32) -> (u32, u32) {
    let groups = threads.div_ceil(WORKGROUP_SIZE).max(1);
    split_groups(groups, max_per_dim)
}

/// (x, y) with x * y >= groups and x <= max_per_dim.
pub fn split_groups(groups: u32, max_per_dim: u32) -> (u32, u32) {
    let groups = groups.max(1);
    if groups <= max_per_dim {
        (groups, 1)
    } else {
        let y = groups.div_ceil(max_per_dim);
        (groups.div_ceil(y), y)
    }
}
