//! The pass table: every WGSL compute pass by name, its source file, entry points and bindings. Pipelines and
//! bind-group layouts are built from this data; the schedule (see [`super::schedule`]) names passes from it.

use super::plan::totals_slot;

pub use super::config::SCAN_BLOCK;
pub use crate::physics::hooks::PassDef;

/// Threads per workgroup of every 1D pass (WGSL `WG`).
pub const WORKGROUP_SIZE: u32 = 256;

/// Shared WGSL prepended to every pass (a one-file `#import`), as written: its shared structs come from
/// [`common_wgsl`].
pub const COMMON_WGSL: &str = include_str!("../../shaders/common/common.wgsl");

/// [`COMMON_WGSL`] with the structs shared with the host (`src/gpu/layout.rs`) in place of its
/// `// #import shared_structs` line.
pub fn common_wgsl() -> String {
    COMMON_WGSL.replace(
        "// #import shared_structs\n",
        &crate::gpu::layout::shared_structs_wgsl(),
    )
}

/// Shared neighbour iteration, prepended (after the common code) to the passes that sum over neighbours.
pub const NEIGHBOURS_WGSL: &str = include_str!("../../shaders/common/neighbours.wgsl");

/// The conduction pair term, imported by the passes whose WGSL has the line `// #import conduction`.
pub const CONDUCTION_WGSL: &str = include_str!("../../shaders/common/conduction.wgsl");

/// The contact table's lookup, imported by the passes whose WGSL has the line `// #import contact`.
pub const CONTACT_WGSL: &str = include_str!("../../shaders/common/contact.wgsl");

/// The mechanics table's lookup (separating contacts), imported by the passes whose WGSL has the line
/// `// #import separation`.
pub const SEPARATION_WGSL: &str = include_str!("../../shaders/common/separation.wgsl");

/// How a pass binds a buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Uniform,
    Read,
    ReadWrite,
}

/// One binding of a pass, as its WGSL declares it: `@group(0) @binding(index) var<access> name: ...;`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binding {
    pub index: u32,
    pub name: String,
    pub access: Access,
}

/// The bindings of group 0 that a pass's WGSL declares, in binding order. Panics on a declaration it cannot read
/// (a shader error, caught by the tests that compile every pass).
pub fn bindings(def: &PassDef) -> Vec<Binding> {
    let mut out = Vec::new();
    for line in def.source.lines() {
        let line = line.trim();
        let Some(rest) = line.strip_prefix("@group(0) @binding(") else {
            continue;
        };
        let (index, rest) = rest
            .split_once(')')
            .unwrap_or_else(|| panic!("pass `{}`: unreadable binding `{line}`", def.name));
        let index: u32 = index
            .parse()
            .unwrap_or_else(|_| panic!("pass `{}`: binding index in `{line}`", def.name));
        let rest = rest.trim_start();
        let rest = rest
            .strip_prefix("var<")
            .unwrap_or_else(|| panic!("pass `{}`: expected `var<` in `{line}`", def.name));
        let (space, rest) = rest
            .split_once('>')
            .unwrap_or_else(|| panic!("pass `{}`: unreadable address space in `{line}`", def.name));
        let name = rest
            .split(':')
            .next()
            .map(str::trim)
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| panic!("pass `{}`: no variable name in `{line}`", def.name));
        let access = match space.replace(' ', "").as_str() {
            "uniform" => Access::Uniform,
            "storage" | "storage,read" => Access::Read,
            "storage,read_write" => Access::ReadWrite,
            other => panic!("pass `{}`: address space `{other}` in `{line}`", def.name),
        };
        out.push(Binding {
            index,
            name: name.to_string(),
            access,
        });
    }
    out.sort_by_key(|b| b.index);
    for (k, b) in out.iter().enumerate() {
        assert_eq!(
            b.index as usize, k,
            "pass `{}`: bindings must be numbered 0.. without gaps",
            def.name
        );
    }
    out
}

/// Every compute pass of splat.
pub const PASSES: &[PassDef] = &[
    PassDef {
        name: "grid_plan",
        source: include_str!("../../shaders/grid_plan.wgsl"),
        entries: &["grid_plan", "grid_plan_force"],
        neighbours: false,
    },
    PassDef {
        name: "grid_key",
        source: include_str!("../../shaders/grid_key.wgsl"),
        entries: &["grid_bounds", "grid_setup", "grid_key"],
        neighbours: false,
    },
    PassDef {
        name: "grid_scan",
        source: include_str!("../../shaders/grid_scan.wgsl"),
        entries: &["scan_reduce", "scan_blocks", "scan_apply"],
        neighbours: false,
    },
    PassDef {
        name: "grid_scatter",
        source: include_str!("../../shaders/grid_scatter.wgsl"),
        entries: &["grid_scatter"],
        neighbours: false,
    },
    PassDef {
        name: "grid_sort_cells",
        source: include_str!("../../shaders/grid_sort_cells.wgsl"),
        entries: &["grid_sort_cells"],
        neighbours: false,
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
            "copy_x1",
            "copy_x4",
            "copy_x8",
            "copy_x12",
        ],
        neighbours: false,
    },
    PassDef {
        name: "neighbours",
        source: include_str!("../../shaders/neighbours.wgsl"),
        entries: &["neighbours"],
        neighbours: true,
    },
    PassDef {
        name: "correction",
        source: include_str!("../../shaders/correction.wgsl"),
        entries: &[
            "correction",
            "correction_diag",
            "correction_grad",
            "correction_thermal",
        ],
        neighbours: true,
    },
    PassDef {
        name: "gradient",
        source: include_str!("../../shaders/gradient.wgsl"),
        entries: &["grad_scalar", "grad_vector", "grad_temperature"],
        neighbours: true,
    },
    PassDef {
        name: "adjoint",
        source: include_str!("../../shaders/adjoint.wgsl"),
        entries: &["adjoint_vector", "adjoint_tensor"],
        neighbours: true,
    },
    PassDef {
        name: "material",
        source: include_str!("../../shaders/material.wgsl"),
        entries: &["material_half1", "material_half2", "material_book"],
        neighbours: false,
    },
    PassDef {
        name: "force",
        source: include_str!("../../shaders/force.wgsl"),
        entries: &["force"],
        neighbours: true,
    },
    PassDef {
        name: "hourglass",
        source: include_str!("../../shaders/hourglass.wgsl"),
        entries: &[
            "hourglass",
            "reference_frozen",
            "reference_mark",
            "reference_reset",
        ],
        neighbours: true,
    },
    PassDef {
        name: "integrate",
        source: include_str!("../../shaders/integrate.wgsl"),
        entries: &["kick1", "drift", "kick2", "step_advance"],
        neighbours: false,
    },
    PassDef {
        name: "density_diffusion",
        source: include_str!("../../shaders/density_diffusion.wgsl"),
        entries: &["density_rate", "density_apply"],
        neighbours: true,
    },
    PassDef {
        name: "shifting",
        source: include_str!("../../shaders/shifting.wgsl"),
        entries: &["shift_rate"],
        neighbours: true,
    },
    PassDef {
        name: "contact_force",
        source: include_str!("../../shaders/contact_force.wgsl"),
        entries: &["contact_field", "contact_force", "contact_heat"],
        neighbours: true,
    },
    PassDef {
        name: "totals",
        source: include_str!("../../shaders/totals.wgsl"),
        entries: &["totals_partial", "totals_final"],
        neighbours: false,
    },
    PassDef {
        name: "thermal",
        source: include_str!("../../shaders/thermal.wgsl"),
        entries: &["temperature", "heat_rate", "heat_apply"],
        neighbours: true,
    },
];

/// Every pass: the engine's ([`PASSES`]), then the models' ([`crate::physics::Model::passes`]).
pub fn all_passes() -> impl Iterator<Item = &'static PassDef> {
    PASSES.iter().chain(crate::physics::passes())
}

/// Looks a pass up by name.
pub fn pass(name: &str) -> &'static PassDef {
    all_passes()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no pass named `{name}` in the pass table"))
}

/// The full WGSL of a pass: common code, then the pass file with its imports in place.
pub fn full_source(def: &PassDef) -> String {
    let nbr = if def.neighbours { NEIGHBOURS_WGSL } else { "" };
    let source = def
        .source
        .replace("// #import conduction\n", CONDUCTION_WGSL)
        .replace("// #import contact\n", CONTACT_WGSL)
        .replace("// #import separation\n", SEPARATION_WGSL)
        .replace("// #import totals_slots\n", &totals_slot::wgsl());
    format!(
        "{}\n{nbr}\n// ---- {}.wgsl ----\n{source}",
        common_wgsl(),
        def.name
    )
}

/// The bindings each entry point of a pass uses (statically, whatever its override switches), by binding index,
/// read from naga's validation of the full source: one entry point's layout holds only those, so a pass file may
/// declare more than an adapter allows per stage (16 storage buffers on GL) as long as no entry uses more.
pub fn entry_bindings(def: &PassDef) -> Vec<(&'static str, Vec<u32>)> {
    use wgpu::naga;
    let src = full_source(def);
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("pass `{}`: {}", def.name, e.emit_to_string(&src)));
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("pass `{}`: {e:?}", def.name));
    def.entries
        .iter()
        .map(|name| {
            let k = module
                .entry_points
                .iter()
                .position(|ep| ep.name == *name)
                .unwrap_or_else(|| panic!("pass `{}` has no entry point `{name}`", def.name));
            let fi = info.get_entry_point(k);
            let mut used: Vec<u32> = module
                .global_variables
                .iter()
                .filter(|(h, _)| !fi[*h].is_empty())
                .filter_map(|(_, v)| v.binding.as_ref())
                .filter(|b| b.group == 0)
                .map(|b| b.binding)
                .collect();
            used.sort_unstable();
            (*name, used)
        })
        .collect()
}

/// One entry point of a compiled pass: its pipeline, the layout of the bindings it uses, and those bindings.
pub struct CompiledEntry {
    pub name: &'static str,
    pub pipeline: wgpu::ComputePipeline,
    pub layout: wgpu::BindGroupLayout,
    pub bindings: Vec<Binding>,
}

/// A compiled pass: one pipeline and layout per entry point.
pub struct CompiledPass {
    pub def: &'static PassDef,
    /// The bindings read from the WGSL (all entries).
    pub bindings: Vec<Binding>,
    pub entries: Vec<CompiledEntry>,
}

impl CompiledPass {
    /// Compiles a pass; `constants` set WGSL `override` declarations (feature switches of the schedule).
    pub fn new(device: &wgpu::Device, def: &'static PassDef, constants: &[(&str, f64)]) -> Self {
        let label = format!("sph.{}", def.name);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&label),
            source: wgpu::ShaderSource::Wgsl(full_source(def).into()),
        });
        let bindings = bindings(def);
        let entries = entry_bindings(def)
            .into_iter()
            .map(|(name, used)| {
                let mine: Vec<Binding> = bindings
                    .iter()
                    .filter(|b| used.contains(&b.index))
                    .cloned()
                    .collect();
                let layout_entries: Vec<wgpu::BindGroupLayoutEntry> = mine
                    .iter()
                    .map(|b| wgpu::BindGroupLayoutEntry {
                        binding: b.index,
                        visibility: wgpu::ShaderStages::COMPUTE,
                        ty: match b.access {
                            Access::Uniform => wgpu::BindingType::Buffer {
                                ty: wgpu::BufferBindingType::Uniform,
                                has_dynamic_offset: false,
                                min_binding_size: None,
                            },
                            Access::Read | Access::ReadWrite => wgpu::BindingType::Buffer {
                                ty: wgpu::BufferBindingType::Storage {
                                    read_only: b.access == Access::Read,
                                },
                                has_dynamic_offset: false,
                                min_binding_size: None,
                            },
                        },
                        count: None,
                    })
                    .collect();
                let entry_label = format!("sph.{}.{name}", def.name);
                let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some(&entry_label),
                    entries: &layout_entries,
                });
                let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some(&entry_label),
                    bind_group_layouts: &[Some(&layout)],
                    immediate_size: 0,
                });
                let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(&entry_label),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(name),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        zero_initialize_workgroup_memory: true,
                    },
                    cache: None,
                });
                CompiledEntry {
                    name,
                    pipeline,
                    layout,
                    bindings: mine,
                }
            })
            .collect();
        Self {
            def,
            bindings,
            entries,
        }
    }

    pub fn entry(&self, entry: &str) -> &CompiledEntry {
        self.entries
            .iter()
            .find(|e| e.name == entry)
            .unwrap_or_else(|| panic!("pass `{}` has no entry `{entry}`", self.def.name))
    }

    pub fn pipeline(&self, entry: &str) -> &wgpu::ComputePipeline {
        &self.entry(entry).pipeline
    }

    /// A bind group for entry point `entry` that binds each binding it uses to the buffer `resolve` gives for its
    /// name.
    pub fn bind<'a>(
        &self,
        device: &wgpu::Device,
        entry: &str,
        label: &str,
        resolve: impl Fn(&str) -> &'a wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let e = self.entry(entry);
        let entries: Vec<wgpu::BindGroupEntry> = e
            .bindings
            .iter()
            .map(|b| wgpu::BindGroupEntry {
                binding: b.index,
                resource: resolve(&b.name).as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&format!("sph.{}.{entry}.{label}", self.def.name)),
            layout: &e.layout,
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
