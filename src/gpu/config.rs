//! The engine's configuration: the operators' parameters (`OperatorConfig`), the physics of the uniform block
//! (`PhysicsConfig`), the optional physics the shaders are compiled with (`Features`) and the initial particle
//! state.

use super::layout::GpuParams;
use crate::scene::{
    ConductionForm, Heat, KernelKind, Mechanics, NeighbourMode, Scene, TimeStepping,
};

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
        let mut params = GpuParams {
            n: n as u32,
            n_buckets: scan,
            max_nbr: self.max_neighbours,
            kernel: crate::kernel::gpu_id(self.kernel),
            h: self.h as f32,
            inv_cell: (1.0 / self.base_cell()) as f32,
            support2: (support * support) as f32,
            cond_max: self.condition_threshold as f32,
            n_blocks: scan.div_ceil(SCAN_BLOCK),
            n_materials,
            flags: 0,
            nbr_words: 1,
            gravity_x: ph.gravity[0] as f32,
            gravity_y: ph.gravity[1] as f32,
            gravity_z: ph.gravity[2] as f32,
            // The artificial viscosity's fields (and its flag): written by its model below.
            av_alpha: 0.0,
            av_beta: 0.0,
            av_eta2: 0.0,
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
        };
        for u in crate::physics::uniforms(|s| ph.mechanics.models_of(s)) {
            params.set(u);
        }
        params
    }
}

/// Candidates a particle's mask holds, over the lattice estimate 125 c^3 / V of the 5 x 5 x 5 cells (c the base
/// cell, V the mean particle volume): room for compression and for cells that the lattice fills unevenly. Candidates
/// beyond it are tested by distance (correct, slower), so the margin trades memory for speed only.
pub const MASK_MARGIN: f64 = 1.25;

/// Candidates a particle's list holds, over the lattice estimate 4/3 pi (2h + skin)^3 / V: room for compression.
/// A particle with more keeps only its neighbours within 2h, and the next step sorts again (correct, slower).
pub const LIST_MARGIN: f64 = 1.25;

/// Buckets per block of the prefix sum (WGSL `SCAN_BLOCK`).
pub const SCAN_BLOCK: u32 = 1024;
/// Smallest cell capacity of the grid.
pub const MIN_CELLS: u32 = 64;
/// Largest candidate mask, words (4096 candidates); beyond, candidates are tested by distance.
pub const MAX_MASK_WORDS: u32 = 128;
/// WGSL `CELL_CLAMP` as an integer cell coordinate.
pub(super) const CELL_CLAMP_I: i32 = 1_000_000_000;

/// Physics parameters of the uniform block (from `[mechanics]` and `[time]`).
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsConfig {
    pub gravity: [f64; 3],
    /// The `[mechanics]` section, from which the models ([`crate::physics::Model::uniforms`]) write their fields.
    pub mechanics: Mechanics,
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
            mechanics: m.clone(),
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
    /// The switches of the models of [`crate::physics::REGISTRY`].
    pub models: crate::physics::Switches,
    /// Coefficient of the elastic hourglass restraint of solids (0: off).
    pub hourglass: f32,
    /// Coefficient delta of the melt's density diffusion (0: off).
    pub density_diffusion: f32,
    /// Coefficient A of the melt's particle shifting (0: off).
    pub shifting: f32,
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

/// The optional physics a scene needs (the schedule's feature switches), from its bodies: a body whose initial
/// temperature is at or above its material's melting point is liquid. With heat on, any body may change phase,
/// so both rheologies of its material are compiled.
pub fn features(scene: &Scene) -> Features {
    let mut f = Features {
        elasticity: false,
        plasticity: false,
        viscosity: false,
        models: crate::physics::Switches::default(),
        hourglass: 0.0,
        density_diffusion: 0.0,
        shifting: 0.0,
        heat: scene.heat_enabled(),
        conduction: scene.heat.conduction,
        residual: scene.heat.residual_coefficient as f32,
        pairwise_eta2: scene.heat.pairwise_eta2 as f32,
        dissipation_heating: scene.heat.dissipation_heating,
        mechanics: scene.mechanics.enabled,
        clamped: scene.bodies.iter().any(|b| b.fixed_below.is_some()),
        thermal_contacts: scene.heat_enabled()
            && crate::contact::conductance_table(&scene.contacts, &scene.bodies).is_some(),
        separation: crate::contact::mechanics_table(scene).is_some(),
    };
    for b in &scene.bodies {
        let m = &scene.materials[&b.material];
        let liquid = b.temperature >= m.melting_temperature;
        if liquid || f.heat {
            f.viscosity |= m.viscosity > 0.0;
        }
        if !liquid || f.heat {
            f.elasticity |= m.shear_modulus > 0.0;
            f.plasticity |= m.shear_modulus > 0.0 && m.yield_stress.is_some();
        }
    }
    if f.elasticity {
        f.hourglass = scene.mechanics.hourglass as f32;
    }
    if scene.molten_bodies().next().is_some() {
        f.density_diffusion = scene.density_diffusion() as f32;
        f.shifting = scene.mechanics.shifting as f32;
    }
    f.models = crate::physics::Switches::of(|s| scene.models(s));
    f
}

impl Default for Features {
    fn default() -> Self {
        Self {
            elasticity: true,
            plasticity: true,
            viscosity: true,
            models: crate::physics::Switches::default(),
            hourglass: 0.0,
            density_diffusion: 0.0,
            shifting: 0.0,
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
