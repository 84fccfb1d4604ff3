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
use crate::scene::{
    ConductionForm, Heat, KernelKind, Mechanics, NeighbourMode, Scene, TimeStepping,
};

/// A full step that would leave less than this fraction of a step before the stop is stretched to land on the
/// stop instead (at most 1 + STOP_SNAP of the stable step), so no sliver of a step is left to take: the same rule
/// as WGSL `STOP_SNAP` in integrate.wgsl. Stops closer than it to the start are refused up front
/// (`run.t_end`, `run.output_interval`).
pub const STOP_SNAP: f64 = 1e-3;

/// A remainder to the stop below this fraction of the stop time counts as reached: the GPU keeps the stop in f32
/// (rounded by up to 6e-8 of it), so a remainder this small is rounding, not a step the f32 time could take. It is
/// below the host's [`crate::run::TIME_MATCH_REL`] (1e-6) by more than that rounding, so a stop the GPU counts as
/// reached the host does too. The same as WGSL `STOP_REACHED_REL` in integrate.wgsl.
pub const STOP_REACHED_REL: f64 = 5e-7;

/// The next step toward a stop `remaining` (s) away, of a stop time `t_stop` (s), with the stable step `dt` (s):
/// 0 when the stop is reached (within [`STOP_REACHED_REL`] of it), the remainder when it is less than
/// 1 + [`STOP_SNAP`] steps away (the last step lands on the stop), else `dt`. WGSL `step_advance` applies the same
/// rule in f32.
pub fn stop_step(remaining: f64, dt: f64, t_stop: f64) -> f64 {
    if remaining <= STOP_REACHED_REL * t_stop {
        0.0
    } else if remaining < (1.0 + STOP_SNAP) * dt {
        remaining
    } else {
        dt
    }
}

/// A neighbour-list entry as (slot, image mask) ([`crate::symmetry`]; the mask is 0 without symmetry planes).
pub fn split_entry(e: u32) -> (u32, u32) {
    (
        e & crate::symmetry::SLOT_MASK,
        e >> crate::symmetry::SLOT_BITS,
    )
}

/// Parameters of the operators, resolved from a scene (`[discretisation]`, `[correction]`, `[neighbours]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorConfig {
    pub kernel: KernelKind,
    /// Smoothing length h, m (support radius 2h).
    pub h: f64,
    /// Condition threshold of the h-scaled correction matrix (`correction.condition_threshold`).
    pub condition_threshold: f64,
    /// Largest neighbour count accepted (`neighbours.max_neighbours`); more stops the run.
    pub max_neighbours: u32,
    /// Grid cells per particle, the capacity of the cell grid (`neighbours.hash_load`).
    pub hash_load: f64,
    /// Skin of the search, m (`neighbours.skin` times h): candidate masks reach 2h + skin, so the particles may
    /// move skin/2 before they are sorted again.
    pub skin: f64,
    /// Storage of the candidates between sorts (`neighbours.mode`); `Auto` is resolved with `binding_limit`.
    pub mode: NeighbourMode,
    /// Largest storage binding of the adapter, bytes: `Auto` picks the list only when it fits one. Defaults to
    /// wgpu's portable limit; the engine sets the adapter's own.
    pub binding_limit: u64,
    /// Mirror planes (`[[symmetry]]`, [`crate::symmetry`]): their images are entries of the neighbour lists, so a
    /// scene with planes takes lists.
    pub symmetry: crate::symmetry::Planes,
}

/// How the candidates of every particle are stored between sorts, resolved for one particle set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NbrLayout {
    /// Explicit slot indices, `cap` per particle (column k of particle i at word (k + 1) n + i, its count at i).
    List { cap: u32 },
    /// `words` 32-bit words of candidate bits per particle.
    Mask { words: u32 },
}

impl NbrLayout {
    /// 32-bit words per particle of the `nbr` buffer.
    pub fn words(&self) -> u32 {
        match *self {
            NbrLayout::List { cap } => cap + 1,
            NbrLayout::Mask { words } => words,
        }
    }

    pub fn is_list(&self) -> bool {
        matches!(self, NbrLayout::List { .. })
    }
}

impl OperatorConfig {
    pub fn from_scene(scene: &Scene) -> Self {
        Self {
            kernel: scene.discretisation.kernel,
            h: scene.smoothing_length(),
            condition_threshold: scene.correction.condition_threshold,
            max_neighbours: scene.neighbours.max_neighbours,
            hash_load: scene.neighbours.hash_load,
            skin: scene.neighbours.skin * scene.smoothing_length(),
            // A separating contact filters the candidates when they are stored, which a mask's unstored tail
            // would miss: those scenes take lists (validation refuses an explicit mask).
            mode: if crate::contact::mechanics_table(scene).is_some() || !scene.symmetry.is_empty()
            {
                NeighbourMode::List
            } else {
                scene.neighbours.mode
            },
            binding_limit: wgpu::Limits::default().max_storage_buffer_binding_size,
            symmetry: crate::symmetry::Planes::new(&scene.symmetry),
        }
    }

    /// Candidates a particle's list holds for particles of mean volume `v` (m^3): the lattice estimate of the
    /// particles within the search radius 2h + skin times [`LIST_MARGIN`], and at least `max_neighbours`, so that
    /// a particle's neighbours within 2h always fit (a particle with more stops the run).
    pub fn list_cap(&self, v: f64) -> u32 {
        let r = 2.0 * self.h + self.skin;
        let candidates = if v > 0.0 && v.is_finite() {
            4.0 / 3.0 * std::f64::consts::PI * r * r * r / v * LIST_MARGIN
        } else {
            0.0
        };
        (candidates.ceil().min(u32::MAX as f64) as u32).max(self.max_neighbours)
    }

    /// The storage of the candidates for n particles of mean volume `v` (m^3): `neighbours.mode`, with `Auto`
    /// taking the list when n (cap + 1) words fit one binding of `binding_limit` bytes.
    pub fn nbr_layout(&self, n: usize, v: f64) -> NbrLayout {
        let list = NbrLayout::List {
            cap: self.list_cap(v),
        };
        let mask = NbrLayout::Mask {
            words: self.mask_words(v),
        };
        if !self.symmetry.is_empty() {
            // Images are list entries (a mask has no room for them).
            return list;
        }
        match self.mode {
            NeighbourMode::List => list,
            NeighbourMode::Mask => mask,
            NeighbourMode::Auto => {
                if 4 * list.words() as u64 * n as u64 <= self.binding_limit {
                    list
                } else {
                    mask
                }
            }
        }
    }

    /// Base cell of the grid, m: (2h + skin) / 2, so the search reaches two cells on each side.
    pub fn base_cell(&self) -> f64 {
        0.5 * (2.0 * self.h + self.skin)
    }

    /// Cell capacity of the grid for n particles: hash_load * n, at least [`MIN_CELLS`].
    pub fn cell_capacity(&self, n: usize) -> u32 {
        ((n as f64) * self.hash_load)
            .ceil()
            .clamp(MIN_CELLS as f64, (u32::MAX / 2) as f64) as u32
    }

    /// Words of each particle's candidate mask for particles of mean volume `v` (m^3): the lattice estimate of the
    /// candidates in 5 x 5 x 5 base cells times [`MASK_MARGIN`], in 32-bit words (at least one).
    pub fn mask_words(&self, v: f64) -> u32 {
        let c = self.base_cell();
        let candidates = if v > 0.0 && v.is_finite() {
            125.0 * c * c * c / v * MASK_MARGIN
        } else {
            32.0
        };
        ((candidates / 32.0).ceil() as u32).clamp(1, MAX_MASK_WORDS)
    }

    /// Hash-table size of the old search, now the cell capacity of the grid (kept for the tests' multi-block scan).
    pub fn n_buckets(&self, n: usize) -> u32 {
        self.cell_capacity(n)
    }

    pub fn gpu_params(&self, n: usize) -> GpuParams {
        self.gpu_params_with(n, &PhysicsConfig::default(), 1)
    }

    pub fn gpu_params_with(&self, n: usize, ph: &PhysicsConfig, n_materials: u32) -> GpuParams {
        let scan = self.cell_capacity(n) + 1;
        let support = 2.0 * self.h;
        let search = support + self.skin;
        GpuParams {
            n: n as u32,
            n_buckets: scan,
            max_nbr: self.max_neighbours,
            kernel: crate::reference::kernel::gpu_id(self.kernel),
            h: self.h as f32,
            inv_cell: (1.0 / self.base_cell()) as f32,
            support2: (support * support) as f32,
            cond_max: self.condition_threshold as f32,
            n_blocks: scan.div_ceil(SCAN_BLOCK),
            n_materials,
            flags: if ph.av_compression_only {
                PARAM_AV_COMPRESSION_ONLY
            } else {
                0
            },
            nbr_words: 1,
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
            search2: (search * search) as f32,
            skin_half: (0.5 * self.skin) as f32,
            roi_lo_x: -(CELL_CLAMP_I),
            roi_lo_y: -(CELL_CLAMP_I),
            roi_lo_z: -(CELL_CLAMP_I),
            roi_hi_x: CELL_CLAMP_I,
            roi_hi_y: CELL_CLAMP_I,
            roi_hi_z: CELL_CLAMP_I,
            switch_band: ph.switch_band as f32,
            n_bodies: ph.n_bodies(),
            sym_mask: self.symmetry.mask,
            sym_at_x: self.symmetry.at[0] as f32,
            sym_at_y: self.symmetry.at[1] as f32,
            sym_at_z: self.symmetry.at[2] as f32,
        }
    }
}

/// Staging buffers kept for reuse by the readbacks (the largest ones; a readback of the full state uses about as many
/// sizes as fields).
const STAGING_POOL: usize = 8;

/// Size of the dummy that stands in for absent optional buffers: at least the largest array element a pass
/// declares (a mat4x4<f32>, 64 bytes).
const DUMMY_BYTES: u64 = 256;

/// Smallest cell capacity of the grid.
pub const MIN_CELLS: u32 = 64;
/// Largest candidate mask, words (4096 candidates); beyond, candidates are tested by distance.
pub const MAX_MASK_WORDS: u32 = 128;
/// WGSL `CELL_CLAMP` as an integer cell coordinate.
const CELL_CLAMP_I: i32 = 1_000_000_000;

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
    /// Hysteresis band of the phase switch, in liquid fraction (`heat.switch_band`).
    pub switch_band: f64,
    /// The contact table of the thermal contacts ([`crate::contact::conductance_table`]: n_bodies^2 entries,
    /// h_c in W/(m^2 K) or [`crate::contact::CONTINUUM`]); empty when no pair has a conductance. Non-empty
    /// exactly when [`Features::thermal_contacts`] is set.
    pub contact_table: Vec<f32>,
    /// The mechanics table of the separating contacts ([`crate::contact::mechanics_table`]:
    /// [`crate::contact::MECH_ENTRY`] n_bodies^2 entries); empty when every pair is bonded. Non-empty exactly when
    /// [`Features::separation`] is set.
    pub contact_mech: Vec<[f32; 4]>,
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
            switch_band: Heat::default().switch_band,
            contact_table: Vec::new(),
            contact_mech: Vec::new(),
        }
    }

    /// The side of the contact tables (0 without thermal or separating contacts).
    pub fn n_bodies(&self) -> u32 {
        let cells = if self.contact_table.is_empty() {
            self.contact_mech.len() / crate::contact::MECH_ENTRY
        } else {
            self.contact_table.len()
        };
        (cells as f64).sqrt().round() as u32
    }

    /// With the `[heat]` section's settings.
    pub fn with_heat(mut self, h: &Heat) -> Self {
        self.liquid_switch = h.liquid_fraction_switch;
        self.switch_band = h.switch_band;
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
    /// The time step's mechanics passes (false: operators alone, or a heat-only scene).
    pub mechanics: bool,
    /// Some particles are clamped (`fixed_below`): the absorbed-impulse records exist.
    pub clamped: bool,
    /// Some pair of bodies has a thermal contact conductance (`[[contacts]]` `conductance`): the heat operators
    /// use their own correction (`correction_thermal`, buffer `bmat_t`) and the interface flux.
    pub thermal_contacts: bool,
    /// Some pair of bodies is a separating (frictionless or friction) contact: the neighbour lists leave its
    /// pairs out and the contact pass (`contact_force.wgsl`) couples them.
    pub separation: bool,
}

impl Features {
    /// The per-particle energy categories `energy2` exist: (hourglass work, density-diffusion heat, contact
    /// work, friction heat).
    pub fn energy2(&self) -> bool {
        self.mechanics && (self.hourglass > 0.0 || self.density_diffusion > 0.0 || self.separation)
    }

    /// A mechanics step with heat fuses its loops: the temperature is evaluated before the correction, whose
    /// neighbour loop also forms L and (G T) (`correction_grad`), and the conduction rate is summed in the force's
    /// loop with the force's pair weights (`force` with `HAS_HEAT`), the heat applied after it. Density diffusion
    /// changes the heat between the correction and the temperature, so a scene with it keeps the separate passes.
    /// Thermal contacts need their own correction of the temperature gradient, and separating contacts their own
    /// conduction pass, so they keep the separate passes too.
    pub fn fused_heat(&self) -> bool {
        self.mechanics
            && self.heat
            && self.density_diffusion <= 0.0
            && !self.thermal_contacts
            && !self.separation
    }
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
            mechanics: true,
            clamped: true,
            thermal_contacts: false,
            separation: false,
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

/// Words of the grid header at the start of the `cells` buffer (WGSL `G_START`: 256 bytes).
pub const GRID_HEADER_WORDS: u64 = 64;
/// WGSL `G_ARGS`: where the host leaves the search's dispatch sizes in the grid header.
const G_ARGS: usize = 20;
/// WGSL `G_SORTS`: sorts so far.
const G_SORTS: usize = 14;
/// Indirect dispatch arguments of the search: (x, y, z) per particle, per cell, per scan block, single.
pub const GRID_ARGS_WORDS: u64 = 12;
/// Byte offsets of those triples in `grid_args` (WGSL `ARG_*`).
const ARG_PARTICLES: u64 = 0;
const ARG_CELLS: u64 = 12;
const ARG_BLOCKS: u64 = 24;
const ARG_ONE: u64 = 36;

/// Candidates a particle's mask holds, over the lattice estimate 125 c^3 / V of the 5 x 5 x 5 cells (c the base
/// cell, V the mean particle volume): room for compression and for cells that the lattice fills unevenly. Candidates
/// beyond it are tested by distance (correct, slower), so the margin trades memory for speed only.
pub const MASK_MARGIN: f64 = 1.25;

/// Candidates a particle's list holds, over the lattice estimate 4/3 pi (2h + skin)^3 / V: room for compression.
/// A particle with more keeps only its neighbours within 2h, and the next step sorts again (correct, slower).
pub const LIST_MARGIN: f64 = 1.25;

/// One GPU buffer of the engine: its name (the WGSL binding name that binds it), bytes, and what it serves.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PlannedBuffer {
    pub name: &'static str,
    pub bytes: u64,
    /// The group it belongs to in the memory table (`splat check`, docs/architecture.md).
    pub group: &'static str,
}

/// Particle fields that survive a re-sort and are carried through the reorder: (field, words per particle).
/// Everything else is recomputed after the sort.
const REORDERED: &[(&str, u32)] = &[
    ("pos", 4),
    ("vol", 1),
    ("ids", 1),
    ("vel", 4),
    ("mass", 1),
    ("rho", 1),
    ("rho_lo", 1),
    ("pword", 1),
    ("dev", 8),
    ("energy", 4),
    ("impulse", 4),
    ("ang_impulse", 4),
    ("refpos", 4),
    ("defgrad", 12),
    ("energy2", 4),
    ("heat", 4),
    // The contact force of the last evaluation: contact_force.wgsl books kick1's half of its work after the sort.
    ("f_c", 4),
];

/// Buffers that only some scenes have; a pass whose WGSL names one that the scene lacks gets a dummy in its place
/// and, by its override switches, never touches it.
const OPTIONAL: &[&str] = &[
    "acc",
    "rho_lo",
    "velgrad",
    "pressure",
    "dev",
    "energy",
    "impulse",
    "ang_impulse",
    "f_av",
    "refpos",
    "defgrad",
    "f_hg",
    "energy2",
    "rho_grad",
    "rho_rate",
    "shift",
    "heat",
    "temp",
    "tgrad",
    "heat_rate",
    "conductivity",
    "bmat_t",
    "contact",
    "contact_geom",
    "contact_mech",
    "contact_phi",
    "f_c",
    "contact_kappa",
    "contact_flag",
    "cond",
    "tmat",
    "in_s",
    "out_s",
    "in_v",
    "out_v",
    "in_at",
    "out_at",
    "in_av",
    "out_av",
    "scratch",
];

/// Slots of the conservation totals that `shaders/totals.wgsl` reduces on the GPU (f64 each), in its order.
pub mod totals_slot {
    pub const MASS: usize = 0;
    pub const MOMENTUM: usize = 1;
    pub const CLAMP_IMPULSE: usize = 4;
    pub const ANGULAR_MOMENTUM: usize = 7;
    pub const CLAMP_ANGULAR: usize = 10;
    pub const MOMENTUM_SCALE: usize = 13;
    pub const ANGULAR_SCALE: usize = 14;
    pub const KINETIC: usize = 15;
    pub const INTERNAL: usize = 16;
    pub const VISCOUS: usize = 17;
    pub const PLASTIC: usize = 18;
    pub const ARTIFICIAL_VISCOSITY: usize = 19;
    pub const HOURGLASS: usize = 20;
    pub const DENSITY_DIFFUSION: usize = 21;
    pub const BODY_FORCE_POTENTIAL: usize = 22;
    pub const FORCE2_OVER_MASS: usize = 23;
    pub const HEAT: usize = 24;
    pub const HEAT_ABSORBED: usize = 25;
    pub const HEAT_SCALE: usize = 26;
    pub const DROPLET_MASS: usize = 27;
    pub const DROPLET_LIQUID: usize = 28;
    pub const STORED_CLOSED_FORM: usize = 29;
    pub const OUTSIDE: usize = 30;
    pub const MAX_SUBSTRATE_T: usize = 31;
    /// The splat probes: lowest droplet z (a minimum), highest substrate z (a maximum), earliest first
    /// solidification of a droplet particle (a minimum), solidified droplet particles (a count).
    pub const DROPLET_Z_MIN: usize = 32;
    pub const SUBSTRATE_Z_MAX: usize = 33;
    pub const FIRST_SOLIDIFICATION: usize = 34;
    pub const SOLIDIFIED_PARTICLES: usize = 35;
    /// The droplet's solidified volume sum V (1 - f), m^3.
    pub const DROPLET_SOLID_VOLUME: usize = 36;
    /// Contact work sum m energy2.z and contact potential sum U_i of the separating contacts, J.
    pub const CONTACT_WORK: usize = 37;
    pub const CONTACT_POTENTIAL: usize = 38;
    /// Friction heat of the Coulomb contacts sum m energy2.w, J (a part of the contact work).
    pub const FRICTION_HEAT: usize = 39;
    pub const COUNT: usize = 40;
    /// The maximum's value when no particle contributed (WGSL `NO_VALUE`).
    pub const NO_VALUE: f64 = -1.0e300;
    /// The minimum's value when no particle contributed (WGSL `NO_MIN`).
    pub const NO_MIN: f64 = 1.0e300;
}

/// Threads per workgroup of the totals reduction (WGSL `TWG`).
pub const TOTALS_WG: u32 = 64;
/// Most workgroups of the first reduction stage: each sums a fixed stride of particles, so the order (and the
/// result) depends on n alone.
pub const TOTALS_MAX_GROUPS: u32 = 256;
/// Bodies the GPU totals distinguish (droplet or not); scenes with more reduce on the host.
pub const TOTALS_MAX_BODIES: usize = 64;

/// Workgroups of the first totals stage for n particles.
pub fn totals_groups(n: usize) -> u32 {
    (n.min(u32::MAX as usize) as u32)
        .div_ceil(TOTALS_WG)
        .clamp(1, TOTALS_MAX_GROUPS)
}

/// Whether `name` is a buffer of the operator scratch.
fn is_scratch(name: &str) -> bool {
    OPERATOR_SCRATCH.iter().any(|(s, _)| *s == name)
}

/// Operator scratch of the tests, the bench and `splat check` (allocated on first use, not part of a run).
const OPERATOR_SCRATCH: &[(&str, u64)] = &[
    ("in_s", 4),
    ("out_s", 16),
    ("in_v", 16),
    ("out_v", 48),
    ("in_at", 48),
    ("out_at", 16),
    ("in_av", 16),
    ("out_av", 4),
    ("cond", 4),
    ("tmat", MAT4_BYTES),
];

/// The GPU buffers a scene's physics needs for n particles of mean volume `mean_volume` (m^3): exactly what
/// [`Engine::with_state`] allocates (a test holds them equal). `splat check` prints it without a GPU.
pub fn buffer_plan(
    cfg: &OperatorConfig,
    f: &Features,
    n: usize,
    mean_volume: f64,
    n_materials: usize,
    n_bodies: usize,
) -> Vec<PlannedBuffer> {
    let n64 = n as u64;
    let cap = cfg.cell_capacity(n) as u64;
    let words = cfg.nbr_layout(n, mean_volume).words() as u64;
    let blocks = (cap + 1).div_ceil(SCAN_BLOCK as u64);
    let mut out = Vec::new();
    let mut add = |name: &'static str, per_particle: u64, group: &'static str| {
        out.push(PlannedBuffer {
            name,
            bytes: per_particle * n64,
            group,
        })
    };
    add("pos", 16, "state");
    add("vol", 4, "state");
    add("ids", 4, "state");
    add("vel", 16, "state");
    add("mass", 4, "state");
    add("rho", 4, "state");
    add("pword", 4, "state");
    add("bmat", MAT4_BYTES, "correction");
    add("cell_key", 4, "neighbour search");
    add("cell_rank", 4, "neighbour search");
    add("sorted", 4, "neighbour search");
    add("nbr", 4 * words, "neighbour search");
    if f.mechanics || f.heat {
        add("dev", 32, "state");
        add("energy", 16, "state");
    }
    if f.mechanics {
        add("acc", 16, "mechanics");
        // Also the scratch of the reorder: L is dead between the first material half step and the search.
        add("velgrad", 48, "mechanics");
        add("pressure", 4, "mechanics");
        add("rho_lo", 4, "mechanics");
        if f.clamped {
            add("impulse", 16, "clamped particles");
            add("ang_impulse", 16, "clamped particles");
        }
        if f.artificial_viscosity {
            add("f_av", 16, "artificial viscosity");
        }
        if f.hourglass > 0.0 {
            add("refpos", 16, "hourglass restraint");
            add("defgrad", 48, "hourglass restraint");
            add("f_hg", 16, "hourglass restraint");
        }
        if f.energy2() {
            add("energy2", 16, "stabilisation energy");
        }
        if f.separation {
            add("f_c", 16, "separating contacts");
        }
        if f.density_diffusion > 0.0 {
            add("rho_grad", 16, "density diffusion");
            add("rho_rate", 4, "density diffusion");
        }
        if f.shifting > 0.0 {
            add("shift", 16, "particle shifting");
        }
    } else {
        // The widest reordered field without mechanics: the deviator (8 words) when heat is on, else a vec4.
        let widest = if f.heat { 8 } else { 4 };
        add("scratch", 4 * widest, "neighbour search");
    }
    if f.heat {
        add("heat", 16, "heat");
        add("temp", 4, "heat");
        add("tgrad", 16, "heat");
        add("heat_rate", 4, "heat");
        add("conductivity", 4, "heat");
        if f.thermal_contacts {
            add("bmat_t", MAT4_BYTES, "thermal contacts");
            add("contact_geom", 16, "thermal contacts");
        }
        if f.separation {
            add("contact_kappa", 4, "separating contacts");
        }
    }
    if f.separation && (f.mechanics || f.heat) {
        add("contact_phi", 16, "separating contacts");
        add("contact_flag", 4, "separating contacts");
    }
    for (name, bytes, group) in [
        ("cell_count", 4 * (cap + 1), "neighbour search"),
        (
            "cells",
            4 * (GRID_HEADER_WORDS + cap + 1),
            "neighbour search",
        ),
        ("block_sums", 4 * blocks, "neighbour search"),
        ("grid_args", 4 * GRID_ARGS_WORDS, "neighbour search"),
        ("status", 4 * status_slot::SLOTS as u64, "state"),
        (
            "totals_cfg",
            16 * (2 + TOTALS_MAX_BODIES as u64),
            "reductions",
        ),
        (
            "totals_part",
            8 * totals_slot::COUNT as u64 * totals_groups(n) as u64,
            "reductions",
        ),
        ("totals", 8 * totals_slot::COUNT as u64, "reductions"),
        ("step", std::mem::size_of::<GpuStep>() as u64, "state"),
        (
            "materials",
            (std::mem::size_of::<GpuMaterial>() * n_materials) as u64,
            "state",
        ),
    ] {
        out.push(PlannedBuffer { name, bytes, group });
    }
    if f.separation {
        out.push(PlannedBuffer {
            name: "contact_mech",
            bytes: 16 * (crate::contact::MECH_ENTRY * n_bodies * n_bodies) as u64,
            group: "separating contacts",
        });
    }
    if f.heat && f.thermal_contacts {
        out.push(PlannedBuffer {
            name: "contact",
            bytes: 4 * (n_bodies * n_bodies) as u64,
            group: "thermal contacts",
        });
    }
    out
}

/// The memory table `splat check` prints: the total, then bytes per particle by group.
pub fn format_plan(plan: &[PlannedBuffer], n: usize) -> String {
    let total = plan_bytes(plan);
    let per = |b: u64| b as f64 / n.max(1) as f64;
    let mut s = format!(
        "  GPU memory estimate {:.1} MiB ({:.0} B/particle):\n",
        total as f64 / 1048576.0,
        per(total)
    );
    let mut groups: Vec<&str> = Vec::new();
    for b in plan {
        if !groups.contains(&b.group) {
            groups.push(b.group);
        }
    }
    for g in groups {
        let bytes: u64 = plan.iter().filter(|b| b.group == g).map(|b| b.bytes).sum();
        let names: Vec<&str> = plan
            .iter()
            .filter(|b| b.group == g)
            .map(|b| b.name)
            .collect();
        s.push_str(&format!(
            "    {:<22} {:>6.0} B/particle  ({})\n",
            g,
            per(bytes),
            names.join(", ")
        ));
    }
    s
}

/// Bytes a buffer of `bytes` is allocated with (wgpu needs a multiple of 4; bindings need at least 16).
pub fn padded(bytes: u64) -> u64 {
    bytes.max(16).next_multiple_of(4)
}

/// Total bytes of a plan, as allocated.
pub fn plan_bytes(plan: &[PlannedBuffer]) -> u64 {
    plan.iter().map(|b| padded(b.bytes)).sum()
}

fn q_init(ctx: &GpuContext, buf: &wgpu::Buffer, bytes: &[u8]) {
    if !bytes.is_empty() {
        ctx.queue.write_buffer(buf, 0, bytes);
    }
}

fn storage_buffer(device: &wgpu::Device, name: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(&format!("sph.{name}")),
        size: padded(bytes),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Per-pass encoding: which passes run, for the benchmark's per-pass timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sort into cell order and rebuild the candidate masks, always.
    Search,
    /// The same, when a particle may have moved half the skin since the last sort (decided on the GPU).
    Neighbours,
    Correction,
    /// The correction and, in its neighbour loop, L = G v_h into `velgrad` and, with [`Features::fused_heat`],
    /// (T, G T) into `tgrad` (the temperature pass first).
    CorrectionGradients,
    /// The correction, also writing the condition numbers and T (operator scratch).
    CorrectionDiagnostics,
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
    /// m a = A sigma + m b, and L = G v_h with the force's own weights into `velgrad` (with
    /// [`Features::fused_heat`] also the conduction rate).
    Force,
    /// The second kick's stress power, dt/2 V sigma:L, with the force's L.
    MaterialBook,
    /// v = v_h + dt/2 a, dt candidate.
    Kick2,
    StepAdvance,
    /// (G rho) into `rho_grad`, then the density-diffusion rate and its application with dt.
    DensityDiffusion,
    /// Particle-shifting displacement of the melt, applied by the next drift.
    Shift,
    /// Conduction and phase change: T from H, (G T), the conduction rate, H += dt rate / m and the phase switch
    /// (with [`Features::fused_heat`] the step runs none of it: the correction and the force do the first three,
    /// [`Stage::HeatApply`] the rest).
    Heat,
    /// H += dt rate / m and the phase switch with the rate the previous step's force summed
    /// ([`Features::fused_heat`]; nothing otherwise).
    HeatApply,
    /// The separating contacts' field (phi, grad phi and, with heat, the area shares) at the step's positions, for
    /// both the contact heat and the contact force ([`Features::separation`]; nothing otherwise).
    ContactField,
}

/// One time step (docs/method.md section 5).
pub const STEP: &[Stage] = &[
    Stage::Kick1,
    Stage::VelocityGradient,
    Stage::MaterialHalf1,
    Stage::Shift,
    Stage::Drift,
    Stage::Neighbours,
    Stage::CorrectionGradients,
    Stage::DensityDiffusion,
    Stage::ContactField,
    Stage::Heat,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// One time step with the heat's loops fused ([`Features::fused_heat`]): the temperature before the correction,
/// (G T) in the correction's loop, the conduction rate in the force's loop. Three neighbour loops per step (L at
/// the old positions, the correction, the force) instead of six.
///
/// The rate the force sums at the end of a step is the rate of the state it ends in, so the next step applies it
/// (H += dt rate / m and the phase switch, [`Stage::HeatApply`]) where the separate passes applied theirs: after the
/// first kick's booking and half step (which pair with the force that made a^n, from the old phase's stress) and
/// before the sort (the rates are in the slot order of the force that summed them) and the second half step.
pub const FUSED_HEAT_STEP: &[Stage] = &[
    Stage::Kick1,
    Stage::VelocityGradient,
    Stage::MaterialHalf1,
    Stage::HeatApply,
    Stage::Shift,
    Stage::Drift,
    Stage::Neighbours,
    Stage::CorrectionGradients,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// The initial evaluation with fused heat: [`INITIAL`] with the temperature, (G T) and the first conduction rate
/// (which the first step applies).
pub const FUSED_HEAT_INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::CorrectionGradients,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// The time step of a mechanics scene with physics `f`: [`FUSED_HEAT_STEP`] when its heat fuses, else [`STEP`].
pub fn mechanics_step(f: &Features) -> &'static [Stage] {
    if f.fused_heat() {
        FUSED_HEAT_STEP
    } else {
        STEP
    }
}

/// The initial evaluation of a mechanics scene with physics `f` (the second half of a step with dt = 0).
pub fn mechanics_initial(f: &Features) -> &'static [Stage] {
    if f.fused_heat() {
        FUSED_HEAT_INITIAL
    } else {
        INITIAL
    }
}

/// The initial force evaluation: the second half of a step with dt = 0.
pub const INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::VelocityGradient,
    Stage::MaterialHalf2,
    Stage::ContactField,
    Stage::Force,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// One time step of a heat-only scene (`[mechanics] enabled = false`): static particles, conduction alone.
pub const HEAT_STEP: &[Stage] = &[Stage::ContactField, Stage::Heat, Stage::StepAdvance];

/// The initial evaluation of a heat-only scene: neighbours, correction, the first thermal dt.
pub const HEAT_INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::ContactField,
    Stage::Heat,
    Stage::StepAdvance,
];

pub struct Engine {
    /// Bodies of the totals configuration ([`Engine::set_totals_config`]; none set: the GPU totals are off).
    totals_bodies: usize,
    ctx: Arc<GpuContext>,
    pub cfg: OperatorConfig,
    pub params: GpuParams,
    n: usize,
    bufs: HashMap<&'static str, wgpu::Buffer>,
    /// Bytes of every buffer in `bufs` that belongs to the run (operator scratch excluded).
    run_bytes: u64,
    uniform: wgpu::Buffer,
    /// Stand-ins for the buffers of physics the scene does not have, one per name (never touched: override
    /// switches; one per name so that no dispatch binds one buffer both read-only and read-write).
    dummies: HashMap<&'static str, wgpu::Buffer>,
    pub features: Features,
    passes: HashMap<&'static str, CompiledPass>,
    groups: HashMap<String, wgpu::BindGroup>,
    /// Bytes of the buffers each bind group binds (the bench's traffic count).
    group_bytes: HashMap<String, u64>,
    /// ids[k] = caller's index of the particle in slot k (valid after `read_order`).
    order: Vec<u32>,
    /// The reordered fields this engine has, with their words per particle.
    reordered: Vec<(&'static str, u32)>,
    /// How the candidates are stored between sorts (resolved from `neighbours.mode` and the adapter).
    nbr_layout: NbrLayout,
    /// Mappable staging buffers of the readbacks, reused (host-visible memory, not in the plan).
    staging: std::sync::Mutex<Vec<wgpu::Buffer>>,
}

/// A bind group of the engine: its key, the pass, and the bindings that take a buffer of another name.
type GroupSpec = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// The bind groups of the run. A binding binds the buffer of its own WGSL name unless renamed here.
const GROUPS: &[GroupSpec] = &[
    ("grid_plan", "grid_plan", &[]),
    ("grid_key", "grid_key", &[]),
    ("grid_scan", "grid_scan", &[]),
    ("grid_scatter", "grid_scatter", &[]),
    ("grid_sort_cells", "grid_sort_cells", &[]),
    ("neighbours", "neighbours", &[]),
    ("correction", "correction", &[]),
    (
        "grad_vel",
        "gradient",
        &[("in_v", "vel"), ("out_v", "velgrad")],
    ),
    (
        "grad_rho",
        "gradient",
        &[("in_s", "rho"), ("out_s", "rho_grad")],
    ),
    (
        "grad_temp",
        "gradient",
        &[("in_s", "temp"), ("out_s", "tgrad")],
    ),
    ("material", "material", &[]),
    ("force", "force", &[]),
    ("viscosity_av", "viscosity_av", &[]),
    ("hourglass", "hourglass", &[]),
    ("integrate", "integrate", &[]),
    ("density_diffusion", "density_diffusion", &[]),
    ("shifting", "shifting", &[]),
    ("thermal", "thermal", &[("rate_w", "heat_rate")]),
    // The conduction rate of a scene with thermal contacts: with the heat operators' own correction.
    (
        "thermal_contacts",
        "thermal",
        &[("rate_w", "heat_rate"), ("bmat", "bmat_t")],
    ),
    ("correction_thermal", "correction", &[]),
    ("contact_force", "contact_force", &[]),
];

/// The bind groups of the operator scratch (tests, bench, diagnostics), built when the scratch is allocated.
const SCRATCH_GROUPS: &[GroupSpec] = &[
    ("gradient", "gradient", &[]),
    ("adjoint", "adjoint", &[]),
    ("correction_diag", "correction", &[]),
];

/// The override constants of a pass for `features`.
fn pass_constants(name: &str, features: &Features) -> Vec<(&'static str, f64)> {
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    match name {
        "material" => vec![
            ("HAS_ELASTICITY", b(features.elasticity)),
            ("HAS_PLASTICITY", b(features.plasticity)),
            ("HAS_VISCOSITY", b(features.viscosity)),
            ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
        ],
        "viscosity_av" => vec![("AV_SWITCH", b(features.av_switch))],
        "hourglass" => vec![("HOURGLASS_COEFF", features.hourglass as f64)],
        "integrate" => vec![
            ("HAS_AV", b(features.artificial_viscosity)),
            ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
            ("HAS_CLAMP", b(features.clamped)),
            ("HAS_SHIFT", b(features.shifting > 0.0)),
        ],
        "neighbours" => vec![("HAS_SEPARATION", b(features.separation))],
        "contact_force" => vec![("HAS_CONTACT_HEAT", b(features.separation && features.heat))],
        "density_diffusion" => vec![("DIFFUSION_DELTA", features.density_diffusion as f64)],
        "shifting" => vec![("SHIFT_COEFF", features.shifting as f64)],
        "correction" => vec![("GRAD_TEMP", b(features.fused_heat()))],
        "totals" => vec![
            ("HAS_MECHANICS", b(features.mechanics)),
            ("HAS_CLAMP", b(features.mechanics && features.clamped)),
            ("HAS_ENERGY2", b(features.energy2())),
            ("HAS_CONTACT", b(features.mechanics && features.separation)),
            ("HAS_HEAT", b(features.heat)),
            ("DISSIPATION_HEATING", b(features.dissipation_heating)),
        ],
        "force" => {
            let mut c = conduction_constants(features);
            c.push(("HAS_HEAT", b(features.fused_heat())));
            c
        }
        "thermal" => {
            let mut c = conduction_constants(features);
            c.extend([
                ("DISSIPATION_HEATING", b(features.dissipation_heating)),
                ("HAS_CONTACTS", b(features.thermal_contacts)),
                ("HAS_ENERGY2", b(features.energy2())),
            ]);
            c
        }
        _ => vec![],
    }
}

/// The conduction operator's override constants (`shaders/common/conduction.wgsl`).
fn conduction_constants(features: &Features) -> Vec<(&'static str, f64)> {
    vec![
        ("CONDUCTION", features.conduction.gpu_id() as f64),
        ("RESIDUAL_COEFF", features.residual as f64),
        ("PAIRWISE_ETA2", features.pairwise_eta2 as f64),
    ]
}

/// How many workgroups a dispatch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    /// One thread per particle.
    Particles,
    /// A single workgroup.
    One,
    /// Indirect, from `grid_args` at this byte offset (written by `grid_plan`: zeros when the step does not sort).
    Indirect(u64),
    /// The reorder: a gather and a copy-back per reordered field, indirect over the particles.
    Reorder,
}

/// One dispatch of the schedule: a pass's entry point with a bind group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dispatch {
    pub pass: &'static str,
    pub entry: &'static str,
    pub group: &'static str,
    pub size: Size,
}

const fn dispatch(
    pass: &'static str,
    entry: &'static str,
    group: &'static str,
    size: Size,
) -> Dispatch {
    Dispatch {
        pass,
        entry,
        group,
        size,
    }
}

/// The dispatches of a stage for a scene's physics `f`, in order: the one description of what runs. The engine
/// encodes exactly these, and `splat check` prints them ([`super::schedule::Schedule`]). Optional physics that the
/// scene does not use has none.
pub fn stage_dispatches(stage: Stage, f: &Features) -> Vec<Dispatch> {
    use Size::*;
    let pp = |pass, entry, group| dispatch(pass, entry, group, Particles);
    match stage {
        Stage::Search | Stage::Neighbours => vec![
            dispatch(
                "grid_plan",
                if stage == Stage::Search {
                    "grid_plan_force"
                } else {
                    "grid_plan"
                },
                "grid_plan",
                One,
            ),
            dispatch(
                "grid_key",
                "grid_bounds",
                "grid_key",
                Indirect(ARG_PARTICLES),
            ),
            dispatch("grid_key", "grid_setup", "grid_key", Indirect(ARG_ONE)),
            dispatch("grid_key", "grid_key", "grid_key", Indirect(ARG_PARTICLES)),
            dispatch(
                "grid_scan",
                "scan_reduce",
                "grid_scan",
                Indirect(ARG_BLOCKS),
            ),
            dispatch("grid_scan", "scan_blocks", "grid_scan", Indirect(ARG_ONE)),
            dispatch("grid_scan", "scan_apply", "grid_scan", Indirect(ARG_BLOCKS)),
            dispatch(
                "grid_scatter",
                "grid_scatter",
                "grid_scatter",
                Indirect(ARG_PARTICLES),
            ),
            dispatch(
                "grid_sort_cells",
                "grid_sort_cells",
                "grid_sort_cells",
                Indirect(ARG_CELLS),
            ),
            dispatch("reorder", "reorder_xN", "reorder", Reorder),
            dispatch(
                "neighbours",
                "neighbours",
                "neighbours",
                Indirect(ARG_PARTICLES),
            ),
        ],
        Stage::Correction => vec![pp("correction", "correction", "correction")],
        Stage::CorrectionGradients if f.fused_heat() => vec![
            pp("thermal", "temperature", "thermal"),
            pp("correction", "correction_grad", "correction"),
        ],
        Stage::CorrectionGradients => vec![pp("correction", "correction_grad", "correction")],
        Stage::CorrectionDiagnostics => {
            vec![pp("correction", "correction_diag", "correction_diag")]
        }
        Stage::GradScalar => vec![pp("gradient", "grad_scalar", "gradient")],
        Stage::GradVector => vec![pp("gradient", "grad_vector", "gradient")],
        Stage::AdjointVector => vec![pp("adjoint", "adjoint_vector", "adjoint")],
        Stage::AdjointTensor => vec![pp("adjoint", "adjoint_tensor", "adjoint")],
        Stage::VelocityGradient => vec![pp("gradient", "grad_vector", "grad_vel")],
        Stage::MaterialHalf1 => vec![pp("material", "material_half1", "material")],
        Stage::MaterialHalf2 => vec![pp("material", "material_half2", "material")],
        Stage::MaterialBook => vec![pp("material", "material_book", "material")],
        Stage::Shift if f.shifting > 0.0 => vec![pp("shifting", "shift_rate", "shifting")],
        Stage::Shift => vec![],
        Stage::DensityDiffusion if f.density_diffusion > 0.0 => vec![
            pp("gradient", "grad_scalar", "grad_rho"),
            pp("density_diffusion", "density_rate", "density_diffusion"),
            pp("density_diffusion", "density_apply", "density_diffusion"),
        ],
        Stage::DensityDiffusion => vec![],
        Stage::HeatApply if f.fused_heat() => {
            let mut d = vec![pp("thermal", "heat_apply", "thermal")];
            d.extend(frozen_reference(f));
            d
        }
        Stage::HeatApply => vec![],
        Stage::Heat if f.heat => {
            let (gradient, rate) = if f.thermal_contacts {
                (
                    pp("correction", "correction_thermal", "correction_thermal"),
                    pp("thermal", "heat_rate", "thermal_contacts"),
                )
            } else {
                (
                    pp("gradient", "grad_temperature", "grad_temp"),
                    pp("thermal", "heat_rate", "thermal"),
                )
            };
            let mut d = vec![pp("thermal", "temperature", "thermal"), gradient, rate];
            if f.separation {
                d.push(pp("contact_force", "contact_heat", "contact_force"));
            }
            d.push(pp("thermal", "heat_apply", "thermal"));
            d.extend(frozen_reference(f));
            d
        }
        Stage::Heat => vec![],
        Stage::Force => {
            let mut d = vec![pp("force", "force", "force")];
            if f.artificial_viscosity {
                d.push(pp("viscosity_av", "viscosity_av", "viscosity_av"));
            }
            if f.hourglass > 0.0 {
                d.push(pp("hourglass", "hourglass", "hourglass"));
            }
            if f.separation {
                d.push(pp("contact_force", "contact_force", "contact_force"));
            }
            d
        }
        Stage::ContactField if f.separation => {
            vec![pp("contact_force", "contact_field", "contact_force")]
        }
        Stage::ContactField => vec![],
        Stage::Kick1 => vec![pp("integrate", "kick1", "integrate")],
        Stage::Drift => vec![pp("integrate", "drift", "integrate")],
        Stage::Kick2 => vec![pp("integrate", "kick2", "integrate")],
        Stage::StepAdvance => vec![dispatch("integrate", "step_advance", "integrate", One)],
    }
}

/// Key of the bind group of entry point `entry` in group `group`.
/// After the phase switch, with the hourglass restraint: material that froze takes its reference in the same step
/// (WGSL `reference_frozen`, then `reference_mark`).
fn frozen_reference(f: &Features) -> Vec<Dispatch> {
    if f.hourglass > 0.0 && f.mechanics {
        vec![
            dispatch(
                "hourglass",
                "reference_frozen",
                "hourglass",
                Size::Particles,
            ),
            dispatch("hourglass", "reference_mark", "hourglass", Size::Particles),
        ]
    } else {
        Vec::new()
    }
}

fn group_key(group: &str, entry: &str) -> String {
    format!("{group}/{entry}")
}

/// The reorder pass's gather and copy-back entry points for a field of `words` 32-bit words per particle.
fn reorder_entries(words: u32) -> (&'static str, &'static str) {
    match words {
        1 => ("reorder_x1", "copy_x1"),
        4 => ("reorder_x4", "copy_x4"),
        8 => ("reorder_x8", "copy_x8"),
        12 => ("reorder_x12", "copy_x12"),
        _ => unreachable!("no reorder entry for {words} words"),
    }
}

/// Region of interest of a particle set in base cells: its bounding box grown by [`ROI_GROWTH`] times its size
/// on each side (at least one base cell), clamped to +-[`CELL_CLAMP_I`].
fn roi_cells(pos: &[[f32; 3]], cell: f64) -> ([i32; 3], [i32; 3]) {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in pos {
        for k in 0..3 {
            let x = p[k] as f64;
            if x.is_finite() {
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let mut a = [0i32; 3];
    let mut b = [0i32; 3];
    for k in 0..3 {
        if lo[k] > hi[k] {
            lo[k] = 0.0;
            hi[k] = 0.0;
        }
        let size = (hi[k] - lo[k]).max(cell);
        let to_cell = |x: f64| {
            (x / cell)
                .floor()
                .clamp(-CELL_CLAMP_I as f64, CELL_CLAMP_I as f64) as i32
        };
        a[k] = to_cell(lo[k] - ROI_GROWTH * size);
        b[k] = to_cell(hi[k] + ROI_GROWTH * size);
    }
    (a, b)
}

/// Growth of the search's region of interest around the initial particles, times their extent on each side (the
/// simulation's own region of interest uses the same factor, [`crate::sim::REGION_GROWTH`]).
pub const ROI_GROWTH: f64 = 2.0;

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
            Features {
                mechanics: false,
                clamped: false,
                ..Features::default()
            },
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
        let vol: Vec<f32> = state
            .mass
            .iter()
            .zip(&state.rho)
            .map(|(m, r)| m / r)
            .collect();
        let mean_volume = vol.iter().map(|v| *v as f64).sum::<f64>() / n.max(1) as f64;
        let mut cfg = *cfg;
        cfg.binding_limit = ctx.binding_limit();
        let cfg = &cfg;
        let mut params = cfg.gpu_params_with(n, physics, materials.len() as u32);
        let layout = cfg.nbr_layout(n, mean_volume);
        params.nbr_words = layout.words();
        let (lo, hi) = roi_cells(&state.pos, cfg.base_cell());
        (params.roi_lo_x, params.roi_lo_y, params.roi_lo_z) = (lo[0], lo[1], lo[2]);
        (params.roi_hi_x, params.roi_hi_y, params.roi_hi_z) = (hi[0], hi[1], hi[2]);
        let device = &ctx.device;
        assert_eq!(
            features.thermal_contacts,
            !physics.contact_table.is_empty(),
            "thermal contacts need both `Features::thermal_contacts` and the physics' contact table"
        );
        assert_eq!(
            features.separation,
            !physics.contact_mech.is_empty(),
            "separating contacts need both `Features::separation` and the physics' mechanics table"
        );
        let n_bodies = physics.n_bodies() as usize;
        let plan = buffer_plan(cfg, &features, n, mean_volume, materials.len(), n_bodies);
        for b in &plan {
            ctx.check_buffer(b.name, b.bytes).map_err(|e| match e {
                GpuError::BufferTooLarge {
                    needed_mib,
                    limit_mib,
                    ..
                } if b.name == "nbr" && layout.is_list() => GpuError::ListTooLarge {
                    needed_mib,
                    limit_mib,
                },
                other => other,
            })?;
        }
        let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let mut bufs = HashMap::new();
        for b in &plan {
            let buf = if b.name == "grid_args" {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("sph.grid_args"),
                    size: b.bytes,
                    usage: usage | wgpu::BufferUsages::INDIRECT,
                    mapped_at_creation: false,
                })
            } else {
                storage_buffer(device, b.name, b.bytes)
            };
            bufs.insert(b.name, buf);
        }
        let run_bytes = plan_bytes(&plan);
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sph.params"),
            contents: &params.to_bytes(),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        // The plan's status, step and materials buffers start with their contents.
        q_init(&ctx, &bufs["step"], bytemuck::bytes_of(&GpuStep::default()));
        q_init(&ctx, &bufs["materials"], bytemuck::cast_slice(materials));
        if let Some(b) = bufs.get("contact") {
            q_init(&ctx, b, bytemuck::cast_slice(&physics.contact_table));
        }
        if let Some(b) = bufs.get("contact_mech") {
            q_init(&ctx, b, bytemuck::cast_slice(&physics.contact_mech));
        }
        let dummies = OPTIONAL
            .iter()
            .map(|name| (*name, storage_buffer(device, "dummy", DUMMY_BYTES)))
            .collect();
        // The totals reduction is f64 WGSL: compiled only where the adapter has SHADER_F64.
        let passes: HashMap<&'static str, CompiledPass> = PASSES
            .iter()
            .filter(|d| d.name != "totals" || ctx.summary.f64)
            .map(|d| {
                let mut constants = pass_constants(d.name, &features);
                if d.neighbours {
                    constants.push(("NBR_LIST", if layout.is_list() { 1.0 } else { 0.0 }));
                    constants.push(("SYMMETRY", if cfg.symmetry.is_empty() { 0.0 } else { 1.0 }));
                }
                (d.name, CompiledPass::new(device, d, &constants))
            })
            .collect();
        let reordered = REORDERED
            .iter()
            .filter(|(name, _)| bufs.contains_key(name))
            .copied()
            .collect();
        let mut eng = Self {
            ctx: ctx.clone(),
            cfg: *cfg,
            params,
            n,
            bufs,
            run_bytes,
            uniform,
            dummies,
            features,
            passes,
            groups: HashMap::new(),
            group_bytes: HashMap::new(),
            order: (0..n as u32).collect(),
            reordered,
            nbr_layout: layout,
            staging: std::sync::Mutex::new(Vec::new()),
            totals_bodies: usize::MAX,
        };
        eng.build_groups(GROUPS);
        if eng.passes.contains_key("totals") {
            eng.build_groups(&[("totals", "totals", &[])]);
        }
        let pos4: Vec<[f32; 4]> = state.pos.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let vel4: Vec<[f32; 4]> = state.vel.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let q = &eng.ctx.queue;
        q.write_buffer(&eng.bufs["pos"], 0, bytemuck::cast_slice(&pos4));
        q.write_buffer(&eng.bufs["vel"], 0, bytemuck::cast_slice(&vel4));
        q.write_buffer(&eng.bufs["vol"], 0, bytemuck::cast_slice(&vol));
        q.write_buffer(&eng.bufs["mass"], 0, bytemuck::cast_slice(&state.mass));
        q.write_buffer(&eng.bufs["rho"], 0, bytemuck::cast_slice(&state.rho));
        q.write_buffer(&eng.bufs["pword"], 0, bytemuck::cast_slice(&state.pword));
        if let Some(b) = eng.bufs.get("heat") {
            // Heat record (H_c, Kahan remainder, absorbed, first solidification time = -1: never).
            let heat: Vec<[f32; 4]> = (0..n)
                .map(|i| [state.heat.get(i).copied().unwrap_or(0.0), 0.0, 0.0, -1.0])
                .collect();
            q.write_buffer(b, 0, bytemuck::cast_slice(&heat));
        }
        if let Some(b) = eng.bufs.get("refpos") {
            // Reference configuration of the hourglass restraint: the initial positions, F = I.
            q.write_buffer(b, 0, bytemuck::cast_slice(&pos4));
            let ident: Vec<[f32; 12]> =
                vec![[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]; n];
            q.write_buffer(&eng.bufs["defgrad"], 0, bytemuck::cast_slice(&ident));
        }
        let ids: Vec<u32> = (0..n as u32).collect();
        q.write_buffer(&eng.bufs["ids"], 0, bytemuck::cast_slice(&ids));
        // Grid header: empty bounds (min = all ones, max = 0), no sorts yet.
        let mut header = vec![0u32; GRID_HEADER_WORDS as usize];
        header[..3].fill(u32::MAX);
        let maxd = eng.ctx.max_groups_per_dim();
        let pp = groups_for(n as u32, maxd);
        let cg = groups_for(eng.params.n_buckets - 1, maxd);
        let bl = split_groups(eng.params.n_blocks, maxd);
        header[G_ARGS..G_ARGS + 12]
            .copy_from_slice(&[pp.0, pp.1, 1, cg.0, cg.1, 1, bl.0, bl.1, 1, 1, 1, 1]);
        q.write_buffer(&eng.bufs["cells"], 0, bytemuck::cast_slice(&header));
        eng.reset_status();
        // Scopes pop in reverse order of pushing.
        let validation = pollster::block_on(scope.pop());
        if let Some(err) = pollster::block_on(oom.pop()) {
            return Err(GpuError::OutOfMemory {
                needed_mib: run_bytes as f64 / 1048576.0,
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

    /// Total bytes of the run's GPU buffers, summed over the buffers as wgpu allocated them (operator scratch of
    /// the tests and diagnostics excluded, the dummies of absent physics too: 256 bytes each).
    pub fn memory_bytes(&self) -> u64 {
        self.bufs
            .iter()
            .filter(|(name, _)| !is_scratch(name))
            .map(|(_, b)| b.size())
            .sum()
    }

    /// The bytes the plan of this engine's scene gave before allocation ([`buffer_plan`]).
    pub fn planned_bytes(&self) -> u64 {
        self.run_bytes
    }

    /// Whether the engine has a buffer of this name (optional physics, operator scratch).
    pub fn has_buffer(&self, name: &str) -> bool {
        self.bufs.contains_key(name)
    }

    /// The buffer bound for a WGSL binding name: the uniform block, a buffer of the engine, or the dummy for
    /// optional physics the scene does not have.
    fn resolve(&self, name: &str) -> &wgpu::Buffer {
        if name == "P" {
            return &self.uniform;
        }
        match self.bufs.get(name) {
            Some(b) => b,
            None if OPTIONAL.contains(&name) => &self.dummies[name],
            None => panic!("no buffer named `{name}`"),
        }
    }

    /// Builds the bind groups of `specs`, one per entry point of each group's pass (keyed `group/entry`, see
    /// [`group_key`]), each binding only what that entry uses.
    fn build_groups(&mut self, specs: &[GroupSpec]) {
        let mut built = Vec::new();
        for (key, pass, renames) in specs {
            let rename = |binding: &str| -> String {
                renames
                    .iter()
                    .find(|(b, _)| *b == binding)
                    .map_or(binding, |(_, to)| *to)
                    .to_string()
            };
            for e in &self.passes[pass].entries {
                let g = self.passes[pass].bind(&self.ctx.device, e.name, key, |binding| {
                    self.resolve(&rename(binding))
                });
                let bytes = e
                    .bindings
                    .iter()
                    .map(|b| {
                        let name = rename(&b.name);
                        if self.bufs.contains_key(name.as_str()) || name == "P" {
                            self.resolve(&name).size()
                        } else {
                            0
                        }
                    })
                    .sum();
                built.push((group_key(key, e.name), g, bytes));
            }
        }
        for (k, g, bytes) in built {
            self.groups.insert(k.clone(), g);
            self.group_bytes.insert(k, bytes);
        }
        for (field, words) in &self.reordered {
            let scratch = if self.bufs.contains_key("velgrad") {
                "velgrad"
            } else {
                "scratch"
            };
            let (gather_entry, back_entry) = reorder_entries(*words);
            let gather =
                self.passes["reorder"].bind(&self.ctx.device, gather_entry, field, |b| match b {
                    "src" => self.resolve(field),
                    "dst" => self.resolve(scratch),
                    other => self.resolve(other),
                });
            let back =
                self.passes["reorder"].bind(&self.ctx.device, back_entry, field, |b| match b {
                    "src" => self.resolve(scratch),
                    "dst" => self.resolve(field),
                    other => self.resolve(other),
                });
            self.groups
                .insert(group_key(&format!("reorder_{field}"), gather_entry), gather);
            self.groups
                .insert(group_key(&format!("copy_{field}"), back_entry), back);
        }
    }

    /// Allocates the operator scratch of the tests, the bench and the diagnostics (once).
    fn ensure_scratch(&mut self) {
        if self.bufs.contains_key("in_s") {
            return;
        }
        for (name, per) in OPERATOR_SCRATCH {
            let b = storage_buffer(&self.ctx.device, name, per * self.n as u64);
            self.bufs.insert(name, b);
        }
        self.build_groups(SCRATCH_GROUPS);
    }

    /// The buffers that hold the run's state (all but the operator scratch), in no order.
    fn state_buffer_names(&self) -> impl Iterator<Item = &&'static str> {
        self.bufs.keys().filter(|n| !is_scratch(n))
    }

    /// Frees the operator scratch (and its bind groups) once a run's diagnostics are done with it: it is not run
    /// state, and would hold GPU memory for the whole run. It is allocated again on next use.
    pub fn release_scratch(&mut self) {
        for (name, _) in OPERATOR_SCRATCH {
            self.bufs.remove(name);
        }
        let scratch_group = |k: &String| {
            SCRATCH_GROUPS
                .iter()
                .any(|(g, _, _)| k.starts_with(&format!("{g}/")))
        };
        self.groups.retain(|k, _| !scratch_group(k));
        self.group_bytes.retain(|k, _| !scratch_group(k));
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
        cpass.set_bind_group(0, &self.groups[&group_key(group, entry)], &[]);
        cpass.dispatch_workgroups(groups.0, groups.1, 1);
        cpass.pop_debug_group();
    }

    fn per_particle(&self) -> (u32, u32) {
        groups_for(self.n as u32, self.ctx.max_groups_per_dim())
    }

    /// Encodes one stage into `enc`.
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, stage: Stage) {
        self.encode_timed(enc, stage, None);
    }

    /// [`Self::encode`], the stage's compute pass writing GPU timestamps at its beginning and end when asked.
    fn encode_timed(
        &self,
        enc: &mut wgpu::CommandEncoder,
        stage: Stage,
        timestamps: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) {
        // A timed stage always opens its pass (possibly empty), so that both of its timestamps are written.
        let list = if self.n == 0 {
            Vec::new()
        } else {
            self.dispatches(stage)
        };
        if list.is_empty() && timestamps.is_none() {
            return;
        }
        let pp = self.per_particle();
        let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(&format!("sph.{stage:?}")),
            timestamp_writes: timestamps,
        });
        let ind = |c: &mut wgpu::ComputePass<'_>, pass: &str, entry: &str, group: &str, at: u64| {
            c.set_pipeline(self.passes[pass].pipeline(entry));
            c.set_bind_group(0, &self.groups[&group_key(group, entry)], &[]);
            c.dispatch_workgroups_indirect(&self.bufs["grid_args"], at);
        };
        for d in list {
            match d.size {
                Size::Particles => self.dispatch(&mut c, d.pass, d.entry, d.group, pp),
                Size::One => self.dispatch(&mut c, d.pass, d.entry, d.group, (1, 1)),
                Size::Indirect(at) => ind(&mut c, d.pass, d.entry, d.group, at),
                Size::Reorder => {
                    for (field, words) in &self.reordered {
                        let (gather, back) = reorder_entries(*words);
                        let g = format!("reorder_{field}");
                        ind(&mut c, d.pass, gather, &g, ARG_PARTICLES);
                        let g = format!("copy_{field}");
                        ind(&mut c, d.pass, back, &g, ARG_PARTICLES);
                    }
                }
            }
        }
    }

    /// The dispatches of a stage for this engine's physics ([`stage_dispatches`]).
    pub fn dispatches(&self, stage: Stage) -> Vec<Dispatch> {
        stage_dispatches(stage, &self.features)
    }

    /// Encodes and submits stages, waiting for completion.
    pub fn run(&mut self, stages: &[Stage]) -> Result<(), GpuError> {
        self.run_repeated(stages, 1)
    }

    /// Neighbour search (rebuilds the cell list, reorders the particles) and correction.
    pub fn search_and_correct(&mut self) -> Result<(), GpuError> {
        self.run(&[Stage::Search, Stage::Correction])
    }

    /// Clears the report slots of the status word (all but [`status_slot::TIGHT`], which the GPU keeps).
    pub fn reset_status(&self) {
        let mut zeros = [0u32; status_slot::TIGHT];
        zeros[status_slot::BAD_ID] = u32::MAX;
        zeros[status_slot::DT_CAND] = f32::MAX.to_bits();
        self.ctx
            .queue
            .write_buffer(&self.bufs["status"], 0, bytemuck::cast_slice(&zeros));
    }

    /// Reads the status word (and leaves it as it is).
    pub fn read_status(&self) -> Result<Status, GpuError> {
        let w: Vec<u32> = self.read_raw(&self.bufs["status"], status_slot::SLOTS * 4)?;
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
        // A staging buffer of the pool that is large enough, else a new one of the next power of two.
        let staging = {
            let mut pool = self.staging.lock().unwrap_or_else(|p| p.into_inner());
            match pool.iter().position(|b| b.size() >= bytes as u64) {
                Some(k) => pool.swap_remove(k),
                None => dev.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("sph.readback"),
                    size: (bytes as u64).next_power_of_two().max(256),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
            }
        };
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
        let out = bytemuck::cast_slice::<u8, T>(&view[..bytes]).to_vec();
        drop(view);
        staging.unmap();
        let mut pool = self.staging.lock().unwrap_or_else(|p| p.into_inner());
        pool.push(staging);
        if pool.len() > STAGING_POOL {
            // Keep the largest: they serve every smaller readback.
            pool.sort_by_key(|b| std::cmp::Reverse(b.size()));
            pool.truncate(STAGING_POOL);
        }
        Ok(out)
    }

    /// Reads the time-step record.
    pub fn read_step(&self) -> Result<GpuStep, GpuError> {
        let v: Vec<GpuStep> = self.read_raw(&self.bufs["step"], std::mem::size_of::<GpuStep>())?;
        Ok(v[0])
    }

    /// Re-references the hourglass restraint (WGSL `reference_reset`): X := x and F := I for every particle at
    /// once (a coherent reset, so the pair residuals measure the non-affine motion since now), and every solid gets
    /// its reference ([`pword::REFERENCED`]): material that froze since the last reset joins the restraint.
    pub fn reset_reference(&self) {
        if !self.bufs.contains_key("refpos") || self.n == 0 {
            return;
        }
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.reset_reference"),
            });
        {
            let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sph.reset_reference"),
                timestamp_writes: None,
            });
            let pp = self.per_particle();
            self.dispatch(&mut c, "hourglass", "reference_reset", "hourglass", pp);
            self.dispatch(&mut c, "hourglass", "reference_mark", "hourglass", pp);
        }
        self.ctx.queue.submit([enc.finish()]);
    }

    /// Zeroes the named buffers that exist.
    pub fn clear_buffers(&self, names: &[&str]) {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.clear"),
            });
        for name in names {
            if let Some(b) = self.bufs.get(*name) {
                enc.clear_buffer(b, 0, None);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
    }

    /// Overwrites the time-step record (tests and restarts).
    pub fn write_step(&self, st: &GpuStep) {
        self.ctx
            .queue
            .write_buffer(&self.bufs["step"], 0, bytemuck::bytes_of(st));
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
        let remaining = st.t_stop as f64 - st.time();
        st.dt = stop_step(remaining, st.dt_cfl as f64, st.t_stop as f64) as f32;
        self.ctx
            .queue
            .write_buffer(&self.bufs["step"], 0, bytemuck::bytes_of(&st));
        Ok(())
    }

    /// Encodes `count` copies of `stages` into one submission (no host round trip), then waits.
    pub fn run_repeated(&mut self, stages: &[Stage], count: usize) -> Result<(), GpuError> {
        if stages.iter().any(|s| {
            matches!(
                s,
                Stage::GradScalar
                    | Stage::GradVector
                    | Stage::AdjointVector
                    | Stage::AdjointTensor
                    | Stage::CorrectionDiagnostics
            )
        }) {
            self.ensure_scratch();
        }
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
        if stages.contains(&Stage::Search) || stages.contains(&Stage::Neighbours) {
            self.order = self.read_u32("ids", self.n)?;
        }
        Ok(())
    }

    /// Sets what the GPU totals need besides the particle state: the region of interest (particles outside it are
    /// counted), m, and which bodies are droplets (by body id). Scenes with more than [`TOTALS_MAX_BODIES`] bodies
    /// keep their totals on the host ([`Self::gpu_totals`] returns `None`).
    pub fn set_totals_config(&mut self, lo: [f64; 3], hi: [f64; 3], droplet: &[bool]) {
        self.totals_bodies = droplet.len();
        let mut cfg = vec![[0.0f32; 4]; 2 + TOTALS_MAX_BODIES];
        for k in 0..3 {
            cfg[0][k] = lo[k] as f32;
            cfg[1][k] = hi[k] as f32;
        }
        for (b, d) in droplet.iter().take(TOTALS_MAX_BODIES).enumerate() {
            cfg[2 + b][0] = if *d { 1.0 } else { 0.0 };
        }
        self.ctx
            .queue
            .write_buffer(&self.bufs["totals_cfg"], 0, bytemuck::cast_slice(&cfg));
    }

    /// The conservation totals reduced on the GPU (`shaders/totals.wgsl`, slots [`totals_slot`]), deterministic
    /// for a given particle count; `None` where the adapter has no f64, the scene has neither mechanics nor heat,
    /// or more bodies than [`TOTALS_MAX_BODIES`] (the host then reduces a full readback).
    pub fn gpu_totals(&self) -> Result<Option<[f64; totals_slot::COUNT]>, GpuError> {
        let usable = self.passes.contains_key("totals")
            && (self.features.mechanics || self.features.heat)
            && self.totals_bodies <= TOTALS_MAX_BODIES
            && self.n > 0;
        if !usable {
            return Ok(None);
        }
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.totals"),
            });
        {
            let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sph.totals"),
                timestamp_writes: None,
            });
            let groups = totals_groups(self.n);
            self.dispatch(&mut c, "totals", "totals_partial", "totals", (groups, 1));
            self.dispatch(&mut c, "totals", "totals_final", "totals", (1, 1));
        }
        self.ctx.queue.submit([enc.finish()]);
        let v: Vec<f64> = self.read_raw(&self.bufs["totals"], 8 * totals_slot::COUNT)?;
        let mut out = [0.0; totals_slot::COUNT];
        out.copy_from_slice(&v);
        Ok(Some(out))
    }

    /// GPU time of each stage, s, the mean of `repeats` runs of the whole list (each stage one compute pass between
    /// two timestamps), or `None` when the adapter has no timestamp queries (`AdapterSummary::timestamps`). A stage
    /// with no dispatches for this scene takes 0.
    pub fn time_stages(
        &mut self,
        stages: &[Stage],
        repeats: usize,
    ) -> Result<Option<Vec<f64>>, GpuError> {
        if !self.ctx.summary.timestamps || stages.is_empty() {
            return Ok(None);
        }
        let dev = &self.ctx.device;
        let count = 2 * stages.len() as u32;
        let set = dev.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("sph.stage_times"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let bytes = 8 * count as u64;
        let resolved = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph.stage_times.resolve"),
            size: bytes.next_multiple_of(wgpu::QUERY_RESOLVE_BUFFER_ALIGNMENT),
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let period_ns = self.ctx.queue.get_timestamp_period() as f64;
        let mut total = vec![0.0f64; stages.len()];
        for _ in 0..repeats.max(1) {
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.stage_times"),
            });
            for (k, s) in stages.iter().enumerate() {
                self.encode_timed(
                    &mut enc,
                    *s,
                    Some(wgpu::ComputePassTimestampWrites {
                        query_set: &set,
                        beginning_of_pass_write_index: Some(2 * k as u32),
                        end_of_pass_write_index: Some(2 * k as u32 + 1),
                    }),
                );
            }
            enc.resolve_query_set(&set, 0..count, &resolved, 0);
            self.ctx.queue.submit([enc.finish()]);
            let ticks: Vec<u64> = self.read_raw(&resolved, bytes as usize)?;
            for (k, t) in total.iter_mut().enumerate() {
                *t += ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * period_ns * 1e-9;
            }
        }
        if stages.contains(&Stage::Search) || stages.contains(&Stage::Neighbours) {
            self.order = self.read_u32("ids", self.n)?;
        }
        Ok(Some(
            total
                .into_iter()
                .map(|t| t / repeats.max(1) as f64)
                .collect(),
        ))
    }

    /// A per-particle field of `W` f32 words, in caller order.
    /// A buffer this scene does not have reads as zeros.
    pub fn field<const W: usize>(&self, name: &str) -> Result<Vec<[f32; W]>, GpuError> {
        if !self.bufs.contains_key(name) && OPTIONAL.contains(&name) {
            return Ok(vec![[0.0; W]; self.n]);
        }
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

    /// Every storage buffer of the engine, raw, sorted by name: with the uniforms (fixed by the scene) this is the
    /// whole GPU state, so that [`Self::restore_buffers`] continues a run bit for bit (checkpoints).
    pub fn dump_buffers(&self) -> Result<Vec<(String, Vec<u8>)>, GpuError> {
        let mut names: Vec<&&'static str> = self.state_buffer_names().collect();
        names.sort();
        names
            .into_iter()
            .map(|name| {
                let buf = &self.bufs[*name];
                Ok((
                    name.to_string(),
                    self.read_raw::<u8>(buf, buf.size() as usize)?,
                ))
            })
            .collect()
    }

    /// Writes back buffers that [`Self::dump_buffers`] read from an engine of the same scene; every buffer must be
    /// there, each with its size (else the error names the first mismatch and nothing is written).
    pub fn restore_buffers(&mut self, data: &[(String, Vec<u8>)]) -> Result<(), String> {
        let held = self.state_buffer_names().count();
        if data.len() != held {
            return Err(format!(
                "{} GPU buffers saved, this scene has {held}",
                data.len()
            ));
        }
        for (name, bytes) in data {
            match self.bufs.get(name.as_str()).filter(|_| !is_scratch(name)) {
                None => return Err(format!("buffer `{name}` is not in this scene")),
                Some(b) if b.size() != bytes.len() as u64 => {
                    return Err(format!(
                        "buffer `{name}` holds {} B, this scene's {} B",
                        bytes.len(),
                        b.size()
                    ))
                }
                Some(_) => {}
            }
        }
        for (name, bytes) in data {
            self.ctx
                .queue
                .write_buffer(&self.bufs[name.as_str()], 0, bytes);
        }
        self.ctx.queue.submit([]);
        self.order = self
            .read_u32("ids", self.n)
            .map_err(|e| format!("reading the particle order back: {e}"))?;
        Ok(())
    }

    /// Bytes bound by the dispatches of `stages` (each binding once per dispatch); a conditional re-sort counts
    /// its decision only (the bench reports the sorts per step beside it).
    pub fn bound_bytes(&self, stages: &[Stage]) -> u64 {
        let mut total = 0;
        for s in stages {
            for d in self.dispatches(*s) {
                // The conditional search binds only grid_plan unless it sorts; the reorder binds per field.
                let conditional = *s == Stage::Neighbours && d.size != Size::One;
                if conditional || d.size == Size::Reorder {
                    continue;
                }
                total += self
                    .group_bytes
                    .get(&group_key(d.group, d.entry))
                    .copied()
                    .unwrap_or(0);
            }
        }
        total
    }

    /// Sorts into cell order so far (forced and decided), read from the grid header.
    pub fn sorts(&self) -> Result<u32, GpuError> {
        Ok(self.read_u32("cells", G_SORTS + 1)?[G_SORTS])
    }

    /// How the candidates are stored between sorts.
    pub fn nbr_layout(&self) -> NbrLayout {
        self.nbr_layout
    }

    /// Hash-table size.
    pub fn n_buckets(&self) -> usize {
        self.params.n_buckets as usize
    }

    /// Neighbour lists in the caller's indexing: lists[i] = caller indices of i's neighbours, in the order the
    /// passes visit them. Decoded on the host from the grid and the candidate masks, exactly as
    /// `shaders/common/neighbours.wgsl` iterates them (valid after a search).
    pub fn neighbour_lists(&self) -> Result<Vec<Vec<u32>>, GpuError> {
        let slots = self.slot_neighbours()?;
        let mut out = vec![Vec::new(); self.n];
        for (s, list) in slots.iter().enumerate() {
            out[self.order[s] as usize] = list
                .iter()
                .map(|&e| {
                    let (j, m) = split_entry(e);
                    self.order[j as usize] | m << crate::symmetry::SLOT_BITS
                })
                .collect();
        }
        Ok(out)
    }

    /// Neighbour lists in slot order (slot indices), decoded from the grid and the masks.
    pub fn slot_neighbours(&self) -> Result<Vec<Vec<u32>>, GpuError> {
        let n = self.n;
        let cap = self.params.n_buckets as usize;
        let cells = self.read_u32("cells", GRID_HEADER_WORDS as usize + cap)?;
        let key = self.read_u32("cell_key", n)?;
        let words = self.params.nbr_words as usize;
        let nbr = self.read_u32("nbr", n * words)?;
        let is_list = self.nbr_layout.is_list();
        let pos = self.read_f32("pos", n * 4)?;
        let g = GRID_HEADER_WORDS as usize;
        let dims = [cells[6] as i64, cells[7] as i64, cells[8] as i64];
        let start = |c: usize| cells[g + c] as usize;
        let support2 = self.params.support2;
        let mut out = vec![Vec::new(); n];
        // The same f32 arithmetic as WGSL `nbr_take` and `nbr_within`.
        let within = |i: usize, j: usize| {
            let d = [
                pos[4 * j] - pos[4 * i],
                pos[4 * j + 1] - pos[4 * i + 1],
                pos[4 * j + 2] - pos[4 * i + 2],
            ];
            j != i && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < support2
        };
        let planes = self.cfg.symmetry;
        // An image entry (WGSL `nbr_take` with SYMMETRY): j's position reflected in f32 as `mirror_pos` does.
        let image_within = |i: usize, j: usize, m: u32| {
            let at = planes.at.map(|a| a as f32);
            let mut d2 = 0.0f32;
            for a in 0..3 {
                let x = pos[4 * j + a];
                let xj = if m & (1 << a) != 0 {
                    2.0 * at[a] - x
                } else {
                    x
                };
                let d = xj - pos[4 * i + a];
                d2 += d * d;
            }
            d2 < support2
        };
        for (i, list) in out.iter_mut().enumerate() {
            if is_list {
                for k in 0..nbr[i] as usize {
                    let e = nbr[(k + 1) * n + i];
                    let (j, m) = if planes.is_empty() {
                        (e, 0)
                    } else {
                        split_entry(e)
                    };
                    let keep = if m == 0 {
                        within(i, j as usize)
                    } else {
                        image_within(i, j as usize, m)
                    };
                    if keep {
                        list.push(e);
                    }
                }
                continue;
            }
            // Masks: the marked candidates of the rows, and all of them past the mask's end.
            let masked = 32 * words;
            let c = key[i] as i64;
            let cell = [
                c % dims[0],
                (c / dims[0]) % dims[1],
                c / (dims[0] * dims[1]),
            ];
            // The candidate sequence: rows of 5 cells along x, y inner, z outer.
            let mut k = 0usize;
            for dz in -2..=2i64 {
                for dy in -2..=2i64 {
                    let (y, z) = (cell[1] + dy, cell[2] + dz);
                    if y < 0 || z < 0 || y >= dims[1] || z >= dims[2] {
                        continue;
                    }
                    let x0 = (cell[0] - 2).max(0);
                    let x1 = (cell[0] + 2).min(dims[0] - 1);
                    let base = ((z * dims[1] + y) * dims[0]) as usize;
                    for j in start(base + x0 as usize)..start(base + x1 as usize + 1) {
                        let in_mask = k < masked;
                        let marked = in_mask && (nbr[i * words + k / 32] >> (k % 32)) & 1 == 1;
                        k += 1;
                        if in_mask && !marked {
                            continue;
                        }
                        if within(i, j) {
                            list.push(j as u32);
                        }
                    }
                }
            }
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

    /// Moment matrices T (column-major 4x4), caller order (runs the diagnostic correction).
    pub fn tmat(&mut self) -> Result<Vec<[f32; 16]>, GpuError> {
        self.run(&[Stage::CorrectionDiagnostics])?;
        let raw = self.read_f32("tmat", self.n * 16)?;
        Ok(self.by_caller::<16>(&raw))
    }

    /// Scaled condition numbers (3.4e38 where singular), caller order.
    pub fn condition(&mut self) -> Result<Vec<f32>, GpuError> {
        self.run(&[Stage::CorrectionDiagnostics])?;
        let raw = self.read_f32("cond", self.n)?;
        Ok(self
            .by_caller::<1>(&raw)
            .into_iter()
            .map(|c| c[0])
            .collect())
    }

    /// (f~_i, (G f)_i) for a scalar field given in caller order.
    pub fn grad_scalar(&mut self, f: &[f32]) -> Result<Vec<[f32; 4]>, GpuError> {
        self.ensure_scratch();
        let f1: Vec<[f32; 1]> = f.iter().map(|v| [*v]).collect();
        self.upload_by_caller::<1>("in_s", &f1);
        self.run(&[Stage::GradScalar])?;
        let raw = self.read_f32("out_s", self.n * 4)?;
        Ok(self.by_caller::<4>(&raw))
    }

    /// L_i = (G v)_i, row-major 3x3, for a vector field in caller order.
    pub fn grad_vector(&mut self, v: &[[f32; 3]]) -> Result<Vec<[f32; 9]>, GpuError> {
        self.ensure_scratch();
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
        self.ensure_scratch();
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
        self.ensure_scratch();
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

#[cfg(test)]
mod stop_tests {
    use super::*;

    #[test]
    fn the_stop_rule_is_the_shaders_and_inside_the_hosts_tolerance() {
        let wgsl = include_str!("../../shaders/integrate.wgsl");
        let value = |name: &str| -> f64 {
            let line = wgsl
                .lines()
                .find(|l| l.starts_with(&format!("const {name}: f32 = ")))
                .unwrap_or_else(|| panic!("integrate.wgsl defines {name}"));
            line.split('=')
                .nth(1)
                .unwrap()
                .trim()
                .trim_end_matches(';')
                .parse()
                .unwrap()
        };
        assert_eq!(value("STOP_SNAP"), STOP_SNAP);
        assert_eq!(value("STOP_REACHED_REL"), STOP_REACHED_REL);
        // A stop the GPU counts as reached (its f32 stop time rounded by up to half an f32 epsilon) is reached
        // for the host too.
        assert!(STOP_REACHED_REL + f32::EPSILON as f64 / 2.0 < crate::run::TIME_MATCH_REL);
        // The last step lands on the stop: stretched by a sliver, clipped, or none left.
        let dt = 4e-11;
        assert_eq!(stop_step(dt * 1.0005, dt, 3e-9), dt * 1.0005);
        assert_eq!(stop_step(dt * 0.5, dt, 3e-9), dt * 0.5);
        assert_eq!(stop_step(dt * 2.0, dt, 3e-9), dt);
        assert_eq!(stop_step(1e-16, dt, 3e-9), 0.0);
        assert_eq!(stop_step(-1e-16, dt, 3e-9), 0.0);
        // A remainder below a thousandth of a step but above the f32 rounding is a step of its own.
        assert_eq!(stop_step(1e-14, dt, 3e-9), 1e-14);
    }
}
