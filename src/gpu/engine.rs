//! The operator engine: particle buffers on the GPU, the cell-list neighbour search, the correction and the
//! corrected operators G and A, with readbacks that map results back to the caller's particle order.

use std::collections::HashMap;
use std::sync::Arc;

use wgpu::util::DeviceExt;

use super::context::{GpuContext, GpuError};
use super::layout::{
    status_slot, GpuMaterial, GpuParams, GpuStep, MAT4_BYTES, PARAM_AV_COMPRESSION_ONLY,
};
use super::passes::{groups_for, split_groups, CompiledPass, PASSES, SCAN_BLOCK};
use super::status::Status;
use crate::scene::{ConductionForm, Heat, KernelKind, Mechanics, Scene, TimeStepping};

/// Parameters of the operators, resolved from a scene (`[discretisation]`, `[correction]`, `[neighbours]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorConfig {
    pub kernel: KernelKind,
    /// Smoothing length h, m (support radius 2h).
    pub h: f64,
    /// Condition threshold of the h-scaled correction matrix (`correction.condition_threshold`).
    pub condition_threshold: f64,
    /// Neighbour-list capacity (`neighbours.max_neighbours`).
    pub max_neighbours: u32,
    /// Hash buckets per particle (`neighbours.hash_load`).
    pub hash_load: f64,
}

impl OperatorConfig {
    pub fn from_scene(scene: &Scene) -> Self {
        Self {
            kernel: scene.discretisation.kernel,
            h: scene.smoothing_length(),
            condition_threshold: scene.correction.condition_threshold,
            max_neighbours: scene.neighbours.max_neighbours,
            hash_load: scene.neighbours.hash_load,
        }
    }

    /// Hash-table size for n particles: a power of two >= hash_load * n (at least 64).
    pub fn n_buckets(&self, n: usize) -> u32 {
        let want = ((n as f64) * self.hash_load).ceil().max(64.0) as u64;
        want.next_power_of_two().min(1 << 31) as u32
    }

    pub fn gpu_params(&self, n: usize) -> GpuParams {
        self.gpu_params_with(n, &PhysicsConfig::default(), 1)
    }

    pub fn gpu_params_with(&self, n: usize, ph: &PhysicsConfig, n_materials: u32) -> GpuParams {
        let n_buckets = self.n_buckets(n);
        let support = 2.0 * self.h;
        GpuParams {
            n: n as u32,
            n_buckets,
            max_nbr: self.max_neighbours,
            kernel: crate::reference::kernel::gpu_id(self.kernel),
            h: self.h as f32,
            inv_cell: (1.0 / support) as f32,
            support2: (support * support) as f32,
            cond_max: self.condition_threshold as f32,
            n_blocks: n_buckets.div_ceil(SCAN_BLOCK),
            n_materials,
            flags: if ph.av_compression_only {
                PARAM_AV_COMPRESSION_ONLY
            } else {
                0
            },
            _pad0: 0,
            gravity_x: ph.gravity[0] as f32,
            gravity_y: ph.gravity[1] as f32,
            gravity_z: ph.gravity[2] as f32,
            av_alpha: ph.av_alpha as f32,
            av_beta: ph.av_beta as f32,
            av_eta2: ph.av_eta2 as f32,
            cfl_acoustic: ph.cfl_acoustic as f32,
            cfl_force: ph.cfl_force as f32,
            cfl_viscous: ph.cfl_viscous as f32,
            dt_growth: ph.dt_growth as f32,
            dt_fixed: ph.dt_fixed.unwrap_or(0.0) as f32,
            cfl_thermal: ph.cfl_thermal as f32,
            liquid_switch: ph.liquid_switch as f32,
            unit: GpuParams::UNIT,
            _pad2: 0.0,
            _pad3: 0.0,
        }
    }
}

/// Physics parameters of the uniform block (from `[mechanics]` and `[time]`).
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsConfig {
    pub gravity: [f64; 3],
    pub av_alpha: f64,
    pub av_beta: f64,
    pub av_eta2: f64,
    pub av_compression_only: bool,
    pub cfl_acoustic: f64,
    pub cfl_force: f64,
    pub cfl_viscous: f64,
    pub dt_growth: f64,
    pub dt_fixed: Option<f64>,
    pub cfl_thermal: f64,
    pub liquid_switch: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self::from_sections(&Mechanics::default(), &TimeStepping::default())
    }
}

impl PhysicsConfig {
    pub fn from_sections(m: &Mechanics, t: &TimeStepping) -> Self {
        Self {
            gravity: m.gravity,
            av_alpha: m.av_alpha,
            av_beta: m.av_beta,
            av_eta2: m.av_eta2,
            av_compression_only: m.av_compression_only,
            cfl_acoustic: t.cfl_acoustic,
            cfl_force: t.cfl_force,
            cfl_viscous: t.cfl_viscous,
            dt_growth: t.dt_growth,
            dt_fixed: t.dt_fixed,
            cfl_thermal: t.cfl_thermal,
            liquid_switch: Heat::default().liquid_fraction_switch,
        }
    }

    /// With the `[heat]` section's settings.
    pub fn with_heat(mut self, h: &Heat) -> Self {
        self.liquid_switch = h.liquid_fraction_switch;
        self
    }
}

/// Which optional physics the shaders are compiled with (WGSL `override` constants); the schedule prints them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Features {
    pub elasticity: bool,
    pub plasticity: bool,
    pub viscosity: bool,
    pub artificial_viscosity: bool,
    /// Coefficient of the elastic hourglass restraint of solids (0: off).
    pub hourglass: f32,
    /// Coefficient delta of the melt's density diffusion (0: off).
    pub density_diffusion: f32,
    /// Coefficient A of the melt's particle shifting (0: off).
    pub shifting: f32,
    /// Balsara switch on the artificial viscosity.
    pub av_switch: bool,
    /// Heat conduction and phase change.
    pub heat: bool,
    /// Conduction operator.
    pub conduction: ConductionForm,
    /// Coefficient of the residual term of the adjoint-residual form.
    pub residual: f32,
    /// Guard eta^2 of the pairwise weights.
    pub pairwise_eta2: f32,
    /// Dissipated energy heats the material.
    pub dissipation_heating: bool,
}

impl Default for Features {
    fn default() -> Self {
        Self {
            elasticity: true,
            plasticity: true,
            viscosity: true,
            artificial_viscosity: false,
            hourglass: 0.0,
            density_diffusion: 0.0,
            shifting: 0.0,
            av_switch: false,
            heat: false,
            conduction: ConductionForm::default(),
            residual: 0.3,
            pairwise_eta2: 0.01,
            dissipation_heating: true,
        }
    }
}

/// Initial particle state uploaded to the GPU (caller order).
#[derive(Debug, Clone, Default)]
pub struct ParticleState {
    /// Positions, m.
    pub pos: Vec<[f32; 3]>,
    /// Velocities, m/s.
    pub vel: Vec<[f32; 3]>,
    /// Masses, kg.
    pub mass: Vec<f32>,
    /// Densities, kg/m^3.
    pub rho: Vec<f32>,
    /// Packed particle words ([`super::layout::pword`]).
    pub pword: Vec<u32>,
    /// Specific enthalpy of conduction H_c, J/kg (empty: all zero).
    pub heat: Vec<f32>,
}

/// GPU memory of every buffer for n particles, (label, bytes). Used by `splat check` without a GPU.
pub fn buffer_sizes(cfg: &OperatorConfig, n: usize) -> Vec<(&'static str, u64)> {
    let n = n as u64;
    let m = cfg.n_buckets(n as usize) as u64;
    let k = cfg.max_neighbours as u64;
    let blocks = m.div_ceil(SCAN_BLOCK as u64);
    vec![
        ("pos", 16 * n),
        ("pos_tmp", 16 * n),
        ("vol", 4 * n),
        ("vol_tmp", 4 * n),
        ("ids", 4 * n),
        ("ids_tmp", 4 * n),
        ("cell_key", 4 * n),
        ("cell_rank", 4 * n),
        ("sorted", 4 * n),
        ("cell_count", 4 * m),
        ("cell_start", 4 * m),
        ("block_sums", 4 * blocks),
        ("nbr_count", 4 * n),
        ("nbr_list", 4 * n * k),
        ("bmat", MAT4_BYTES * n),
        ("cond", 4 * n),
        ("tmat", MAT4_BYTES * n),
        ("in_s", 4 * n),
        ("out_s", 16 * n),
        ("in_v", 16 * n),
        ("out_v", 48 * n),
        ("in_at", 48 * n),
        ("out_at", 16 * n),
        ("in_av", 16 * n),
        ("out_av", 4 * n),
        ("vel", 16 * n),
        ("vel_tmp", 16 * n),
        ("acc", 16 * n),
        ("f_av", 16 * n),
        ("mass", 4 * n),
        ("mass_tmp", 4 * n),
        ("rho", 4 * n),
        ("rho_tmp", 4 * n),
        ("pword", 4 * n),
        ("pword_tmp", 4 * n),
        ("velgrad", 48 * n),
        ("stress", 48 * n),
        ("dev", 32 * n),
        ("dev_tmp", 32 * n),
        ("energy", 16 * n),
        ("energy_tmp", 16 * n),
        ("impulse", 16 * n),
        ("impulse_tmp", 16 * n),
        ("ang_impulse", 16 * n),
        ("ang_impulse_tmp", 16 * n),
        ("refpos", 16 * n),
        ("refpos_tmp", 16 * n),
        ("defgrad", 48 * n),
        ("defgrad_tmp", 48 * n),
        ("f_hg", 16 * n),
        ("rho_grad", 16 * n),
        ("rho_rate", 4 * n),
        ("shift", 16 * n),
        ("energy2", 16 * n),
        ("energy2_tmp", 16 * n),
        ("heat", 16 * n),
        ("heat_tmp", 16 * n),
        ("temp", 4 * n),
        ("tgrad", 16 * n),
        ("heat_rate", 4 * n),
    ]
}

/// Particle fields carried through the reorder: (field, scratch, words per particle).
const REORDERED: &[(&str, &str, u32)] = &[
    ("pos", "pos_tmp", 4),
    ("vol", "vol_tmp", 1),
    ("ids", "ids_tmp", 1),
    ("vel", "vel_tmp", 4),
    ("mass", "mass_tmp", 1),
    ("rho", "rho_tmp", 1),
    ("pword", "pword_tmp", 1),
    ("dev", "dev_tmp", 8),
    ("energy", "energy_tmp", 4),
    ("impulse", "impulse_tmp", 4),
    ("ang_impulse", "ang_impulse_tmp", 4),
    ("refpos", "refpos_tmp", 4),
    ("defgrad", "defgrad_tmp", 12),
    ("energy2", "energy2_tmp", 4),
    ("heat", "heat_tmp", 4),
];

/// Per-pass encoding: which passes run, for the benchmark's per-pass timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Search,
    Correction,
    GradScalar,
    GradVector,
    AdjointVector,
    AdjointTensor,
    /// v_h = v + dt/2 a.
    Kick1,
    /// L = G v_h into `velgrad`.
    VelocityGradient,
    MaterialHalf1,
    /// x += dt v_h.
    Drift,
    MaterialHalf2,
    Force,
    /// v = v_h + dt/2 a, dt candidate.
    Kick2,
    StepAdvance,
    /// (G rho) into `rho_grad`, then the density-diffusion rate and its application with dt.
    DensityDiffusion,
    /// Particle-shifting displacement of the melt, applied by the next drift.
    Shift,
    /// Conduction and phase change: T from H, (G T), the conduction rate, H += dt rate / m and the phase switch.
    Heat,
}

/// One time step (numerics.md section 5).
pub const STEP: &[Stage] = &[
    Stage::Kick1,
    Stage::VelocityGradient,
    Stage::MaterialHalf1,
    Stage::Shift,
    Stage::Drift,
    Stage::Search,
    Stage::Correction,
    Stage::DensityDiffusion,
    Stage::Heat,
    Stage::VelocityGradient,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// The initial force evaluation: the second half of a step with dt = 0.
pub const INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::VelocityGradient,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// One time step of a heat-only scene (`[mechanics] enabled = false`): static particles, conduction alone.
pub const HEAT_STEP: &[Stage] = &[Stage::Heat, Stage::StepAdvance];

/// The initial evaluation of a heat-only scene: neighbours, correction, the first thermal dt.
pub const HEAT_INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::Heat,
    Stage::StepAdvance,
];

pub struct Engine {
    ctx: Arc<GpuContext>,
    pub cfg: OperatorConfig,
    pub params: GpuParams,
    n: usize,
    bufs: HashMap<&'static str, wgpu::Buffer>,
    uniform: wgpu::Buffer,
    status: wgpu::Buffer,
    materials: wgpu::Buffer,
    step: wgpu::Buffer,
    pub features: Features,
    passes: HashMap<&'static str, CompiledPass>,
    groups: HashMap<String, wgpu::BindGroup>,
    /// ids[k] = caller's index of the particle in slot k (valid after `read_order`).
    order: Vec<u32>,
}

impl Engine {
    /// Uploads particles (positions in m, volumes in m^3) for the operators alone (unit density, mass = volume,
    /// one default material) and compiles every pass.
    pub fn new(
        ctx: Arc<GpuContext>,
        cfg: &OperatorConfig,
        pos: &[[f32; 3]],
        vol: &[f32],
    ) -> Result<Self, GpuError> {
        assert_eq!(pos.len(), vol.len());
        let state = ParticleState {
            pos: pos.to_vec(),
            vel: vec![[0.0; 3]; pos.len()],
            mass: vol.to_vec(),
            rho: vec![1.0; pos.len()],
            pword: vec![0; pos.len()],
            heat: Vec::new(),
        };
        let material = GpuMaterial::unit();
        Self::with_state(
            ctx,
            cfg,
            &PhysicsConfig::default(),
            Features::default(),
            &state,
            &[material],
        )
    }

    /// Uploads a full particle state and the materials, and compiles every pass with `features`.
    pub fn with_state(
        ctx: Arc<GpuContext>,
        cfg: &OperatorConfig,
        physics: &PhysicsConfig,
        features: Features,
        state: &ParticleState,
        materials: &[GpuMaterial],
    ) -> Result<Self, GpuError> {
        let n = state.pos.len();
        assert!(
            state.vel.len() == n
                && state.mass.len() == n
                && state.rho.len() == n
                && state.pword.len() == n,
            "particle state arrays must have equal lengths"
        );
        let params = cfg.gpu_params_with(n, physics, materials.len() as u32);
        let device = &ctx.device;
        let sizes = buffer_sizes(cfg, n);
        for (name, bytes) in &sizes {
            ctx.check_buffer(name, *bytes)?;
        }
        let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let mut bufs = HashMap::new();
        for (name, bytes) in &sizes {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("sph.{name}")),
                size: (*bytes).max(16),
                usage,
                mapped_at_creation: false,
            });
            bufs.insert(*name, b);
        }
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sph.params"),
            contents: &params.to_bytes(),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let status = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph.status"),
            size: (status_slot::SLOTS * 4) as u64,
            usage,
            mapped_at_creation: false,
        });
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        let passes: HashMap<&'static str, CompiledPass> = PASSES
            .iter()
            .map(|d| {
                let constants: Vec<(&str, f64)> = match d.name {
                    "material" => vec![
                        ("HAS_ELASTICITY", b(features.elasticity)),
                        ("HAS_PLASTICITY", b(features.plasticity)),
                        ("HAS_VISCOSITY", b(features.viscosity)),
                        ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
                    ],
                    "force" => vec![
                        ("HAS_AV", b(features.artificial_viscosity)),
                        ("AV_SWITCH", b(features.av_switch)),
                        ("HAS_VISCOSITY", b(features.viscosity)),
                        ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
                        ("HOURGLASS_COEFF", features.hourglass as f64),
                    ],
                    "density_diffusion" => {
                        vec![("DIFFUSION_DELTA", features.density_diffusion as f64)]
                    }
                    "shifting" => vec![("SHIFT_COEFF", features.shifting as f64)],
                    "thermal" => vec![
                        ("CONDUCTION", features.conduction.gpu_id() as f64),
                        ("RESIDUAL_COEFF", features.residual as f64),
                        ("PAIRWISE_ETA2", features.pairwise_eta2 as f64),
                        ("DISSIPATION_HEATING", b(features.dissipation_heating)),
                    ],
                    _ => vec![],
                };
                (d.name, CompiledPass::new(device, d, &constants))
            })
            .collect();
        let materials_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sph.materials"),
            contents: bytemuck::cast_slice(materials),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        });
        let step = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sph.step"),
            contents: bytemuck::bytes_of(&GpuStep::default()),
            usage,
        });
        let mut eng = Self {
            ctx: ctx.clone(),
            cfg: *cfg,
            params,
            n,
            bufs,
            uniform,
            status,
            materials: materials_buf,
            step,
            features,
            passes,
            groups: HashMap::new(),
            order: (0..n as u32).collect(),
        };
        eng.build_bind_groups();
        let pos4: Vec<[f32; 4]> = state.pos.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let vel4: Vec<[f32; 4]> = state.vel.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let vol: Vec<f32> = state
            .mass
            .iter()
            .zip(&state.rho)
            .map(|(m, r)| m / r)
            .collect();
        let q = &eng.ctx.queue;
        q.write_buffer(&eng.bufs["pos"], 0, bytemuck::cast_slice(&pos4));
        q.write_buffer(&eng.bufs["vel"], 0, bytemuck::cast_slice(&vel4));
        q.write_buffer(&eng.bufs["vol"], 0, bytemuck::cast_slice(&vol));
        q.write_buffer(&eng.bufs["mass"], 0, bytemuck::cast_slice(&state.mass));
        q.write_buffer(&eng.bufs["rho"], 0, bytemuck::cast_slice(&state.rho));
        q.write_buffer(&eng.bufs["pword"], 0, bytemuck::cast_slice(&state.pword));
        // Heat record (H_c, Kahan remainder, absorbed, first solidification time = -1: never).
        let heat: Vec<[f32; 4]> = (0..n)
            .map(|i| [state.heat.get(i).copied().unwrap_or(0.0), 0.0, 0.0, -1.0])
            .collect();
        q.write_buffer(&eng.bufs["heat"], 0, bytemuck::cast_slice(&heat));
        // Reference configuration of the hourglass restraint: the initial positions, F = I.
        q.write_buffer(&eng.bufs["refpos"], 0, bytemuck::cast_slice(&pos4));
        let ident: Vec<[f32; 12]> =
            vec![[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]; n];
        q.write_buffer(&eng.bufs["defgrad"], 0, bytemuck::cast_slice(&ident));
        let ids: Vec<u32> = (0..n as u32).collect();
        eng.ctx
            .queue
            .write_buffer(&eng.bufs["ids"], 0, bytemuck::cast_slice(&ids));
        eng.reset_status();
        // Scopes pop in reverse order of pushing.
        let validation = pollster::block_on(scope.pop());
        if let Some(err) = pollster::block_on(oom.pop()) {
            let total: u64 = sizes.iter().map(|(_, b)| b).sum();
            return Err(GpuError::OutOfMemory {
                needed_mib: total as f64 / 1048576.0,
                message: err.to_string(),
            });
        }
        if let Some(err) = validation {
            return Err(GpuError::Validation {
                context: "engine setup".into(),
                message: err.to_string(),
            });
        }
        Ok(eng)
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Total bytes of the engine's GPU buffers.
    pub fn memory_bytes(&self) -> u64 {
        buffer_sizes(&self.cfg, self.n).iter().map(|(_, b)| b).sum()
    }

    fn bind(&self, pass: &str, names: &[&str]) -> wgpu::BindGroup {
        let mut list: Vec<&wgpu::Buffer> = vec![&self.uniform, &self.status];
        for n in names {
            list.push(
                self.bufs
                    .get(n)
                    .unwrap_or_else(|| panic!("no buffer named `{n}`")),
            );
        }
        self.passes[pass].bind(&self.ctx.device, &list)
    }

    fn build_bind_groups(&mut self) {
        let specs: &[(&'static str, &str, &[&str])] = &[
            (
                "grid_key",
                "grid_key",
                &["pos", "cell_key", "cell_rank", "cell_count"],
            ),
            (
                "grid_scan",
                "grid_scan",
                &["cell_count", "cell_start", "block_sums"],
            ),
            (
                "grid_scatter",
                "grid_scatter",
                &["cell_key", "cell_rank", "cell_start", "sorted"],
            ),
            (
                "grid_sort_cells",
                "grid_sort_cells",
                &["cell_start", "cell_count", "sorted"],
            ),
            (
                "grad_rho",
                "gradient",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "rho",
                    "rho_grad",
                    "in_v",
                    "out_v",
                ],
            ),
            (
                "grad_vel",
                "gradient",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "in_s",
                    "out_s",
                    "vel",
                    "velgrad",
                ],
            ),
            (
                "grad_temp",
                "gradient",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "temp",
                    "tgrad",
                    "in_v",
                    "out_v",
                ],
            ),
            (
                "neighbours",
                "neighbours",
                &["pos", "cell_start", "cell_count", "nbr_count", "nbr_list"],
            ),
            (
                "correction",
                "correction",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "cond",
                    "tmat",
                ],
            ),
            (
                "gradient",
                "gradient",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "in_s",
                    "out_s",
                    "in_v",
                    "out_v",
                ],
            ),
            (
                "adjoint",
                "adjoint",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "in_av",
                    "out_av",
                    "in_at",
                    "out_at",
                ],
            ),
        ];
        for (key, pass, names) in specs {
            let g = self.bind(pass, names);
            self.groups.insert(key.to_string(), g);
        }
        for (field, tmp, _) in REORDERED {
            let g = self.bind("reorder", &["sorted", field, tmp]);
            self.groups.insert(format!("reorder_{field}"), g);
        }
        // The shifting pass binds the step record at 2.
        {
            let mut list: Vec<&wgpu::Buffer> = vec![&self.uniform, &self.status, &self.step];
            for n in [
                "pos",
                "vol",
                "nbr_count",
                "nbr_list",
                "vel",
                "pword",
                "shift",
            ] {
                list.push(&self.bufs[n]);
            }
            let g = self.passes["shifting"].bind(&self.ctx.device, &list);
            self.groups.insert("shifting".to_string(), g);
        }
        // Passes that bind the materials and step buffers (bindings 2 and 3).
        let physics: &[(&'static str, &str, &[&str])] = &[
            (
                "material",
                "material",
                &[
                    "pword", "mass", "velgrad", "rho", "vol", "dev", "stress", "energy", "defgrad",
                ],
            ),
            (
                "force",
                "force",
                &[
                    "pos",
                    "vol",
                    "nbr_count",
                    "nbr_list",
                    "bmat",
                    "stress",
                    "vel",
                    "mass",
                    "rho",
                    "pword",
                    "dev",
                    "acc",
                    "f_av",
                    "energy",
                    "refpos",
                    "defgrad",
                    "f_hg",
                    "velgrad",
                ],
            ),
            (
                "integrate",
                "integrate",
                &[
                    "pos",
                    "vel",
                    "acc",
                    "f_av",
                    "mass",
                    "rho",
                    "pword",
                    "ids",
                    "energy",
                    "impulse",
                    "f_hg",
                    "energy2",
                    "shift",
                    "ang_impulse",
                ],
            ),
        ];
        let diffusion: (&'static str, &str, &[&str]) = (
            "density_diffusion",
            "density_diffusion",
            &[
                "pos",
                "vol",
                "nbr_count",
                "nbr_list",
                "rho",
                "rho_grad",
                "pword",
                "mass",
                "rho_rate",
                "energy2",
            ],
        );
        let thermal: (&'static str, &str, &[&str]) = (
            "thermal",
            "thermal",
            &[
                "pos",
                "vol",
                "nbr_count",
                "nbr_list",
                "bmat",
                "mass",
                "rho",
                "pword",
                "energy",
                "energy2",
                "heat",
                "temp",
                "tgrad",
                "heat_rate",
                "dev",
                "ids",
            ],
        );
        for (key, pass, names) in physics
            .iter()
            .chain(std::iter::once(&diffusion))
            .chain(std::iter::once(&thermal))
        {
            // Bindings 2 and 3 are the materials and the step record.
            let mut list: Vec<&wgpu::Buffer> =
                vec![&self.uniform, &self.status, &self.materials, &self.step];
            for n in names.iter() {
                list.push(&self.bufs[n]);
            }
            let g = self.passes[*pass].bind(&self.ctx.device, &list);
            self.groups.insert(key.to_string(), g);
        }
    }

    fn dispatch(
        &self,
        cpass: &mut wgpu::ComputePass<'_>,
        pass: &str,
        entry: &str,
        group: &str,
        groups: (u32, u32),
    ) {
        cpass.push_debug_group(&format!("{pass}.{entry}"));
        cpass.set_pipeline(self.passes[pass].pipeline(entry));
        cpass.set_bind_group(0, &self.groups[group], &[]);
        cpass.dispatch_workgroups(groups.0, groups.1, 1);
        cpass.pop_debug_group();
    }

    fn per_particle(&self) -> (u32, u32) {
        groups_for(self.n as u32, self.ctx.max_groups_per_dim())
    }

    /// Encodes one stage into `enc`.
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, stage: Stage) {
        if self.n == 0 {
            return;
        }
        let pp = self.per_particle();
        let maxd = self.ctx.max_groups_per_dim();
        match stage {
            Stage::Search => {
                enc.clear_buffer(&self.bufs["cell_count"], 0, None);
                {
                    let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("sph.neighbour_search"),
                        timestamp_writes: None,
                    });
                    self.dispatch(&mut c, "grid_key", "grid_key", "grid_key", pp);
                    let blocks = split_groups(self.params.n_blocks, maxd);
                    self.dispatch(&mut c, "grid_scan", "scan_reduce", "grid_scan", blocks);
                    self.dispatch(&mut c, "grid_scan", "scan_blocks", "grid_scan", (1, 1));
                    self.dispatch(&mut c, "grid_scan", "scan_apply", "grid_scan", blocks);
                    self.dispatch(&mut c, "grid_scatter", "grid_scatter", "grid_scatter", pp);
                    let bg = groups_for(self.params.n_buckets, maxd);
                    self.dispatch(
                        &mut c,
                        "grid_sort_cells",
                        "grid_sort_cells",
                        "grid_sort_cells",
                        bg,
                    );
                    for (field, _, words) in REORDERED {
                        let entry = match words {
                            1 => "reorder_x1",
                            4 => "reorder_x4",
                            8 => "reorder_x8",
                            12 => "reorder_x12",
                            _ => unreachable!("no reorder entry for {words} words"),
                        };
                        self.dispatch(&mut c, "reorder", entry, &format!("reorder_{field}"), pp);
                    }
                }
                for (field, tmp, _) in REORDERED {
                    enc.copy_buffer_to_buffer(&self.bufs[tmp], 0, &self.bufs[field], 0, None);
                }
                let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("sph.neighbours"),
                    timestamp_writes: None,
                });
                self.dispatch(&mut c, "neighbours", "neighbours", "neighbours", pp);
            }
            _ => {
                let list = self.dispatches(stage);
                if list.is_empty() {
                    return;
                }
                let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(&format!("sph.{stage:?}")),
                    timestamp_writes: None,
                });
                for (pass, entry, group, per_particle) in list {
                    let g = if per_particle { pp } else { (1, 1) };
                    self.dispatch(&mut c, pass, entry, group, g);
                }
            }
        }
    }

    /// The dispatches of a stage other than the search: (pass, entry point, bind group, one thread per
    /// particle (else a single workgroup)). Optional physics that the scene does not use has none.
    fn dispatches(&self, stage: Stage) -> Vec<(&'static str, &'static str, &'static str, bool)> {
        let f = &self.features;
        match stage {
            Stage::Search => unreachable!("the search is encoded on its own"),
            Stage::Correction => vec![("correction", "correction", "correction", true)],
            Stage::GradScalar => vec![("gradient", "grad_scalar", "gradient", true)],
            Stage::GradVector => vec![("gradient", "grad_vector", "gradient", true)],
            Stage::AdjointVector => vec![("adjoint", "adjoint_vector", "adjoint", true)],
            Stage::AdjointTensor => vec![("adjoint", "adjoint_tensor", "adjoint", true)],
            Stage::VelocityGradient => vec![("gradient", "grad_vector", "grad_vel", true)],
            Stage::MaterialHalf1 => vec![("material", "material_half1", "material", true)],
            Stage::MaterialHalf2 => vec![("material", "material_half2", "material", true)],
            Stage::Shift if f.shifting > 0.0 => vec![("shifting", "shift_rate", "shifting", true)],
            Stage::Shift => vec![],
            Stage::DensityDiffusion if f.density_diffusion > 0.0 => vec![
                ("gradient", "grad_scalar", "grad_rho", true),
                (
                    "density_diffusion",
                    "density_rate",
                    "density_diffusion",
                    true,
                ),
                (
                    "density_diffusion",
                    "density_apply",
                    "density_diffusion",
                    true,
                ),
            ],
            Stage::DensityDiffusion => vec![],
            Stage::Heat if f.heat => vec![
                ("thermal", "temperature", "thermal", true),
                ("gradient", "grad_scalar", "grad_temp", true),
                ("thermal", "heat_rate", "thermal", true),
                ("thermal", "heat_apply", "thermal", true),
            ],
            Stage::Heat => vec![],
            Stage::Force => vec![("force", "force", "force", true)],
            Stage::Kick1 => vec![("integrate", "kick1", "integrate", true)],
            Stage::Drift => vec![("integrate", "drift", "integrate", true)],
            Stage::Kick2 => vec![("integrate", "kick2", "integrate", true)],
            Stage::StepAdvance => vec![("integrate", "step_advance", "integrate", false)],
        }
    }

    /// Encodes and submits stages, waiting for completion.
    pub fn run(&mut self, stages: &[Stage]) -> Result<(), GpuError> {
        self.run_repeated(stages, 1)
    }

    /// Neighbour search (rebuilds the cell list, reorders the particles) and correction.
    pub fn search_and_correct(&mut self) -> Result<(), GpuError> {
        self.run(&[Stage::Search, Stage::Correction])
    }

    pub fn reset_status(&self) {
        let mut zeros = [0u32; status_slot::SLOTS];
        zeros[status_slot::BAD_ID] = u32::MAX;
        zeros[status_slot::DT_CAND] = f32::MAX.to_bits();
        self.ctx
            .queue
            .write_buffer(&self.status, 0, bytemuck::cast_slice(&zeros));
    }

    /// Reads the status word (and leaves it as it is).
    pub fn read_status(&self) -> Result<Status, GpuError> {
        let w: Vec<u32> = self.read_raw(&self.status, status_slot::SLOTS * 4)?;
        Ok(Status::from_words(&w))
    }

    fn read_raw<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        bytes: usize,
    ) -> Result<Vec<T>, GpuError> {
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let dev = &self.ctx.device;
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph.readback"),
            size: bytes as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("sph.readback"),
        });
        enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes as u64);
        self.ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        dev.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let out = bytemuck::cast_slice::<u8, T>(&view).to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Reads the time-step record.
    pub fn read_step(&self) -> Result<GpuStep, GpuError> {
        let v: Vec<GpuStep> = self.read_raw(&self.step, std::mem::size_of::<GpuStep>())?;
        Ok(v[0])
    }

    /// Re-references the hourglass restraint: X := x and F := I for every particle at once (a coherent reset, so
    /// the pair residuals measure the non-affine motion since now).
    pub fn reset_reference(&self) {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.reset_reference"),
            });
        enc.copy_buffer_to_buffer(&self.bufs["pos"], 0, &self.bufs["refpos"], 0, None);
        self.ctx.queue.submit([enc.finish()]);
        let ident: Vec<[f32; 12]> =
            vec![[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]; self.n];
        self.ctx
            .queue
            .write_buffer(&self.bufs["defgrad"], 0, bytemuck::cast_slice(&ident));
    }

    /// Overwrites the time-step record (tests and restarts).
    pub fn write_step(&self, st: &GpuStep) {
        self.ctx
            .queue
            .write_buffer(&self.step, 0, bytemuck::bytes_of(st));
    }

    /// Overwrites a named buffer with raw f32 words in slot order (tests that drive a single pass).
    pub fn write_f32(&self, name: &str, data: &[f32]) {
        self.ctx
            .queue
            .write_buffer(&self.bufs[name], 0, bytemuck::cast_slice(data));
    }

    /// Sets the host's next stop time (an output or the end), s.
    pub fn set_stop_time(&self, t_stop: f64) -> Result<(), GpuError> {
        let mut st = self.read_step()?;
        st.t_stop = t_stop as f32;
        let remaining = (st.t_stop as f64 - st.time()).max(0.0);
        // Same snap as WGSL `STOP_SNAP` in integrate.wgsl.
        st.dt = if remaining < 1e-3 * st.dt_cfl as f64 {
            0.0
        } else {
            (st.dt_cfl as f64).min(remaining) as f32
        };
        self.ctx
            .queue
            .write_buffer(&self.step, 0, bytemuck::bytes_of(&st));
        Ok(())
    }

    /// Encodes `count` copies of `stages` into one submission (no host round trip), then waits.
    pub fn run_repeated(&mut self, stages: &[Stage], count: usize) -> Result<(), GpuError> {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.steps"),
            });
        for _ in 0..count {
            for s in stages {
                self.encode(&mut enc, *s);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        if stages.contains(&Stage::Search) {
            self.order = self.read_u32("ids", self.n)?;
        }
        Ok(())
    }

    /// A per-particle field of `W` f32 words, in caller order.
    pub fn field<const W: usize>(&self, name: &str) -> Result<Vec<[f32; W]>, GpuError> {
        let raw = self.read_f32(name, self.n * W)?;
        Ok(self.by_caller::<W>(&raw))
    }

    /// Reads `count` u32 words of a named buffer.
    pub fn read_u32(&self, name: &str, count: usize) -> Result<Vec<u32>, GpuError> {
        self.read_raw(&self.bufs[name], count * 4)
    }

    /// Reads `count` f32 words of a named buffer.
    pub fn read_f32(&self, name: &str, count: usize) -> Result<Vec<f32>, GpuError> {
        self.read_raw(&self.bufs[name], count * 4)
    }

    /// Slot order: order()[k] is the caller's index of the particle now in slot k.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Hash-table size.
    pub fn n_buckets(&self) -> usize {
        self.params.n_buckets as usize
    }

    /// Neighbour lists in the caller's indexing: lists[i] = caller indices of i's neighbours (unsorted).
    pub fn neighbour_lists(&self) -> Result<Vec<Vec<u32>>, GpuError> {
        let cnt = self.read_u32("nbr_count", self.n)?;
        let list = self.read_u32("nbr_list", self.n * self.cfg.max_neighbours as usize)?;
        let k = self.cfg.max_neighbours as usize;
        let mut out = vec![Vec::new(); self.n];
        for s in 0..self.n {
            let i = self.order[s] as usize;
            out[i] = (0..cnt[s] as usize)
                .map(|m| self.order[list[s * k + m] as usize])
                .collect();
        }
        Ok(out)
    }

    /// Per-particle records of `words` f32 in slot order, returned in caller order.
    fn by_caller<const W: usize>(&self, slot_data: &[f32]) -> Vec<[f32; W]> {
        let mut out = vec![[0.0f32; W]; self.n];
        for s in 0..self.n {
            let i = self.order[s] as usize;
            out[i].copy_from_slice(&slot_data[s * W..(s + 1) * W]);
        }
        out
    }

    fn upload_by_caller<const W: usize>(&self, name: &str, data: &[[f32; W]]) {
        assert_eq!(
            data.len(),
            self.n,
            "field length must equal the particle count"
        );
        let mut slot = vec![0.0f32; self.n * W];
        for s in 0..self.n {
            let i = self.order[s] as usize;
            slot[s * W..(s + 1) * W].copy_from_slice(&data[i]);
        }
        self.ctx
            .queue
            .write_buffer(&self.bufs[name], 0, bytemuck::cast_slice(&slot));
    }

    /// Positions (caller order), m.
    pub fn positions(&self) -> Result<Vec<[f32; 4]>, GpuError> {
        let raw = self.read_f32("pos", self.n * 4)?;
        Ok(self.by_caller::<4>(&raw))
    }

    /// Correction matrices B (column-major 4x4), caller order.
    pub fn bmat(&self) -> Result<Vec<[f32; 16]>, GpuError> {
        let raw = self.read_f32("bmat", self.n * 16)?;
        Ok(self.by_caller::<16>(&raw))
    }

    /// Moment matrices T (column-major 4x4), caller order.
    pub fn tmat(&self) -> Result<Vec<[f32; 16]>, GpuError> {
        let raw = self.read_f32("tmat", self.n * 16)?;
        Ok(self.by_caller::<16>(&raw))
    }

    /// Scaled condition numbers (3.4e38 where singular), caller order.
    pub fn condition(&self) -> Result<Vec<f32>, GpuError> {
        let raw = self.read_f32("cond", self.n)?;
        Ok(self
            .by_caller::<1>(&raw)
            .into_iter()
            .map(|c| c[0])
            .collect())
    }

    /// (f~_i, (G f)_i) for a scalar field given in caller order.
    pub fn grad_scalar(&mut self, f: &[f32]) -> Result<Vec<[f32; 4]>, GpuError> {
        let f1: Vec<[f32; 1]> = f.iter().map(|v| [*v]).collect();
        self.upload_by_caller::<1>("in_s", &f1);
        self.run(&[Stage::GradScalar])?;
        let raw = self.read_f32("out_s", self.n * 4)?;
        Ok(self.by_caller::<4>(&raw))
    }

    /// L_i = (G v)_i, row-major 3x3, for a vector field in caller order.
    pub fn grad_vector(&mut self, v: &[[f32; 3]]) -> Result<Vec<[f32; 9]>, GpuError> {
        let v4: Vec<[f32; 4]> = v.iter().map(|a| [a[0], a[1], a[2], 0.0]).collect();
        self.upload_by_caller::<4>("in_v", &v4);
        self.run(&[Stage::GradVector])?;
        let raw = self.read_f32("out_v", self.n * 12)?;
        Ok(self
            .by_caller::<12>(&raw)
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[4], r[5], r[6], r[8], r[9], r[10]])
            .collect())
    }

    /// (A F)_i (scalar) for a vector field F in caller order.
    pub fn adjoint_vector(&mut self, f: &[[f32; 3]]) -> Result<Vec<f32>, GpuError> {
        let f4: Vec<[f32; 4]> = f.iter().map(|a| [a[0], a[1], a[2], 0.0]).collect();
        self.upload_by_caller::<4>("in_av", &f4);
        self.run(&[Stage::AdjointVector])?;
        let raw = self.read_f32("out_av", self.n)?;
        Ok(self
            .by_caller::<1>(&raw)
            .into_iter()
            .map(|c| c[0])
            .collect())
    }

    /// (A sigma)_i (vector) for a tensor field (row-major 3x3) in caller order.
    pub fn adjoint_tensor(&mut self, s: &[[f32; 9]]) -> Result<Vec<[f32; 3]>, GpuError> {
        let s12: Vec<[f32; 12]> = s
            .iter()
            .map(|a| {
                [
                    a[0], a[1], a[2], 0.0, a[3], a[4], a[5], 0.0, a[6], a[7], a[8], 0.0,
                ]
            })
            .collect();
        self.upload_by_caller::<12>("in_at", &s12);
        self.run(&[Stage::AdjointTensor])?;
        let raw = self.read_f32("out_at", self.n * 4)?;
        Ok(self
            .by_caller::<4>(&raw)
            .into_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect())
    }
}
