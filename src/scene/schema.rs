//! The typed form of a scene file.
//!
//! All lengths are in metres, times in seconds, temperatures in degrees
//! Celsius and everything else in SI units. Every table rejects unknown keys.

use crate::scene::de::join_key;
use crate::scene::SceneError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A complete, resolved simulation scene (defaults applied).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scene {
    /// Scene name; also the name of the output folder. Non-empty.
    pub name: String,
    /// Free-text description of the scene (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Particle spacing, smoothing length and kernel (`[discretisation]`).
    pub discretisation: Discretisation,
    /// Kernel-gradient correction settings (`[correction]`, optional).
    pub correction: Correction,
    /// Neighbour search settings (`[neighbours]`, optional).
    pub neighbours: Neighbours,
    /// Materials by name (`[materials.NAME]`); bodies refer to these names.
    pub materials: BTreeMap<String, Material>,
    /// The bodies to fill with particles (`[[bodies]]`), at least one.
    pub bodies: Vec<Body>,
    /// How pairs of bodies meet (`[[contacts]]`, optional; see [`crate::contact`]). A pair without an entry is
    /// one continuum.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<crate::scene::contact::Contact>,
    /// Mirror planes (`[[symmetry]]`, optional; see [`crate::symmetry`]): the scene is computed on the side of each
    /// plane its normal points to, and stands for the mirrored whole.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub symmetry: Vec<super::symmetry::SymmetryPlane>,
    /// Run length and output cadence (`[run]`, optional).
    pub run: Run,
    /// Forces and stabilisation (`[mechanics]`, optional).
    pub mechanics: Mechanics,
    /// Time-step control (`[time]`, optional).
    pub time: TimeStepping,
    /// Heat conduction and phase change (`[heat]`, optional).
    pub heat: Heat,
    /// Conservation tolerances (`[conservation]`, optional).
    pub conservation: Conservation,
    /// Snapshots and frames (`[output]`, optional).
    pub output: Output,
}

/// Smoothing kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Wendland C2 kernel, support radius 2h (TOML `"wendland_c2"`).
    #[default]
    WendlandC2,
    /// M4 cubic B-spline kernel, support radius 2h (TOML `"cubic_spline"`).
    CubicSpline,
}

/// Spatial discretisation (`[discretisation]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Discretisation {
    /// Lattice spacing of the initial particle lattice, m. Required, > 0.
    pub dx: f64,
    /// Smoothing length in units of dx: h = h_over_dx * dx, dimensionless, in
    /// [0.5, 4]. If neither this nor `target_neighbours` is given, 1.2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h_over_dx: Option<f64>,
    /// Alternative to `h_over_dx`: expected number of lattice neighbours
    /// inside the support radius 2h, dimensionless, in [4, 1000]; then
    /// h/dx = 0.5 (3 N / (4 pi))^(1/3). Giving both is an error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_neighbours: Option<f64>,
    /// Smoothing kernel; default `"wendland_c2"`.
    #[serde(default)]
    pub kernel: KernelKind,
    /// Random displacement of each lattice coordinate, as a fraction of dx:
    /// each coordinate moves by uniform(-jitter, jitter) * dx. In [0, 0.5);
    /// default 0 (perfect lattice).
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the jitter random number generator; default 1. At most 2^63 - 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

/// Default smoothing length in units of dx.
pub const DEFAULT_H_OVER_DX: f64 = 1.2;

impl Discretisation {
    /// The resolved h/dx ratio (dimensionless).
    pub fn resolved_h_over_dx(&self) -> f64 {
        match (self.h_over_dx, self.target_neighbours) {
            (Some(ratio), _) => ratio,
            (None, Some(n)) => 0.5 * (3.0 * n / (4.0 * std::f64::consts::PI)).cbrt(),
            (None, None) => DEFAULT_H_OVER_DX,
        }
    }
}

/// Kernel-gradient correction (`[correction]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Correction {
    /// Scaled 2-norm condition number of the correction matrix above which a
    /// particle falls back to the plain kernel gradient, dimensionless, > 1;
    /// default 20.
    pub condition_threshold: f64,
}

impl Default for Correction {
    fn default() -> Self {
        Correction {
            condition_threshold: 20.0,
        }
    }
}

/// Neighbour search (`[neighbours]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Neighbours {
    /// Largest neighbour count a particle may have (excluding itself), count, in [1, 4096]; default 128. A
    /// particle with more neighbours stops the run with a clear error, because a scene that packs particles this
    /// densely has gone wrong. Candidate lists (`mode`) hold at least this many, so the neighbours always fit.
    pub max_neighbours: u32,
    /// Cells of the neighbour grid per particle (its capacity), dimensionless, in [0.5, 64]; default 2. The grid
    /// spans the occupied box; when the box needs more cells, they are coarsened (slower, still exact).
    pub hash_load: f64,
    /// Skin of the neighbour search, in units of h, in [0, 2]; default 0.25 (measured in docs/architecture.md: re-sorts
    /// every ~10 steps in the paper's case). Candidate masks reach 2h + skin h, and the particles are sorted again
    /// only when one of them has moved skin h / 2 since the last sort. 0 sorts every step.
    pub skin: f64,
    /// How each particle's candidates are stored between sorts: `"list"` (explicit indices, fastest,
    /// 4 (max(1.25 x 4/3 pi (2 + skin)^3 (h/dx)^3, max_neighbours) + 1) bytes per particle: 516 at the defaults),
    /// `"mask"` (one bit per candidate cell slot, about 48 bytes per particle at the default skin; measured on the
    /// fallback adapter, 1.7x slower neighbour passes and a 1.3x slower full step), or
    /// `"auto"` (default): the list when it fits one storage binding of the adapter, else the mask. Both give the
    /// same neighbours; this trades memory for speed only (docs/architecture.md, "The engine for large cases").
    pub mode: NeighbourMode,
}

/// Storage of the candidates between sorts (`neighbours.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NeighbourMode {
    /// The list when it fits one storage binding, else the mask.
    #[default]
    Auto,
    /// Explicit candidate indices.
    List,
    /// Candidate bit masks over the rows of cells.
    Mask,
}

impl Default for Neighbours {
    fn default() -> Self {
        Neighbours {
            max_neighbours: 128,
            hash_load: 2.0,
            skin: 0.25,
            mode: NeighbourMode::Auto,
        }
    }
}

/// A material (`[materials.NAME]`).
///
/// Elasticity: give `bulk_modulus` (K), or `youngs_modulus` (E) together with
/// `shear_modulus` (G) > 0, from which K = E G / (3 (3G - E)); not both K and E.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Reference density rho0, kg/m^3, > 0.
    pub density: f64,
    /// Bulk modulus K, Pa, > 0. Give this or `youngs_modulus`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bulk_modulus: Option<f64>,
    /// Young's modulus E, Pa, > 0 and < 3 G. Give this or `bulk_modulus`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    /// Shear modulus G, Pa, >= 0 (0: fluid). Needed where a body of this material is or may become solid;
    /// elsewhere (a declared liquid) 0.
    #[serde(default = "unset")]
    pub shear_modulus: f64,
    /// Von Mises yield stress Y, Pa, >= 0. None: purely elastic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yield_stress: Option<f64>,
    /// Dynamic viscosity mu of the melt, Pa s, >= 0. Needed where a body of this material is or may become
    /// liquid; elsewhere 0.
    #[serde(default = "unset")]
    pub viscosity: f64,
    /// Thermal conductivity lambda, W/(m K), >= 0. Needed when the scene conducts heat; elsewhere 0.
    #[serde(default = "unset")]
    pub conductivity: f64,
    /// Specific heat capacity c_p, J/(kg K), > 0. Needed when the scene conducts heat; elsewhere 1 (unused).
    #[serde(default = "unset")]
    pub heat_capacity: f64,
    /// Melting temperature T_m, deg C, > -273.15: a body at or above it starts liquid, and with heat it melts
    /// and freezes there. Absent: the material never changes phase (a solid, or with `phase = "liquid"` a
    /// liquid), written out as [`NEVER_MELTS_C`] or [`ALWAYS_LIQUID_C`].
    #[serde(default = "unset")]
    pub melting_temperature: f64,
    /// Latent heat of fusion L, J/kg, >= 0. Needed with a melting temperature when the scene conducts heat;
    /// elsewhere 0.
    #[serde(default = "unset")]
    pub latent_heat: f64,
    /// The material's phase for good: `"liquid"` (no melting temperature: never freezes; an isothermal melt
    /// or a water droplet needs no latent heat, yield or shear modulus) or `"solid"` (never melts). Absent: by
    /// the melting temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<MaterialPhase>,
    /// Equation of state p(rho); default `"linear"`: p = K (rho/rho0 - 1). `"tait"`: p = (K/gamma)
    /// ((rho/rho0)^gamma - 1) with gamma = `tait_exponent`.
    #[serde(default)]
    pub eos: EosKind,
    /// Exponent gamma of the Tait equation of state, dimensionless, in [1, 15]; default 7.
    #[serde(default = "default_tait_exponent")]
    pub tait_exponent: f64,
    /// Tension cutoff, Pa, > 0: the pressure never falls below -tension_cutoff (a liquid cannot hold large
    /// tension; this lets a droplet fragment). Default none (no cutoff).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension_cutoff: Option<f64>,
    /// Linear isotropic hardening modulus H, Pa, >= 0: yield stress Y + H eps_p. Default 0 (perfect plasticity,
    /// as in the paper).
    #[serde(default)]
    pub hardening_modulus: f64,
    /// Sound-speed scale c/c0, dimensionless, in (0, 1]; default 1. The elastic moduli the solver uses (K, and G
    /// with it) are the given ones times its square, so every elastic wave of the material travels at this
    /// fraction of its true speed and the acoustic step grows by its inverse where this material sets the step.
    /// The yield stress, viscosity and heat are unchanged. A weakly compressible model stays valid while the
    /// Mach number |v| / c stays below [`MACH_LIMIT`]; a solid's elastic strains grow by 1/scale^2. A knob that
    /// trades accuracy for steps (docs/trade.md), not a material property.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub sound_speed_scale: f64,
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

/// The largest Mach number |v| / c of a body whose material runs at a reduced sound speed
/// (`sound_speed_scale` < 1) before `splat check` and `splat run` warn: density errors of a weakly compressible
/// melt grow as Mach^2, so 0.1 keeps them near 1 % (Monaghan 1994, J. Comput. Phys. 110, 399).
pub const MACH_LIMIT: f64 = 0.1;

/// Equation of state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EosKind {
    /// p = K (rho / rho0 - 1).
    #[default]
    Linear,
    /// p = (K / gamma) ((rho / rho0)^gamma - 1).
    Tait,
}

fn default_tait_exponent() -> f64 {
    7.0
}

/// A material key the file left out; [`Scene::resolve_materials`](crate::scene::Scene) fills it from what the
/// scene needs, or names it in an error.
fn unset() -> f64 {
    f64::NAN
}

/// The melting temperature written for a material that never melts, deg C: far above any temperature a scene
/// reaches, and c_p T_m stays finite in f32 for any c_p below 3e8 J/(kg K).
pub const NEVER_MELTS_C: f64 = 1e30;
/// The melting temperature written for a declared liquid (`phase = "liquid"`), deg C: below every temperature,
/// so the material is liquid at any enthalpy.
pub const ALWAYS_LIQUID_C: f64 = -1e30;

/// A material's declared phase (`materials.NAME.phase`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialPhase {
    Liquid,
    Solid,
}

/// Mechanics (`[mechanics]`, optional): which forces act, and the stabilisation.
///
/// The keys of the physics models ([`crate::physics::REGISTRY`], e.g. `av_alpha`) are theirs: they come after
/// `gravity`, in registry order, and live in [`Mechanics::models`]. Unknown keys are refused.
#[derive(Debug, Clone, PartialEq)]
pub struct Mechanics {
    /// Evolve the particles in time (stress, forces, motion); default true. false: heat-only or static scenes.
    pub enabled: bool,
    /// Body force per unit mass b, m/s^2; default [0, 0, 0] (gravity off: negligible at these scales).
    pub gravity: [f64; 3],
    /// The models' keys of the section ([`crate::physics::Model::keys`]), which each model reads through its own
    /// accessors.
    pub models: crate::physics::Values,
    /// Coefficient c_hg of the elastic residual (hourglass) restraint of solids, dimensionless, >= 0 (0: off).
    /// Acts between solid particles of the same body on the pair separation error against the reference
    /// configuration mapped by the deformation gradient; zero for linear displacement fields. Default 0.2, chosen by
    /// measurement (docs/validation.md): it stops two elastic cubes interpenetrating (closest approach 0.99 dx, rebound KE
    /// 0.66 of KE0; 1.0 gives 0.75) while its net work in the paper's coarse impact, whose substrate flows
    /// plastically, is 1.6 % of KE0 (1.0 takes 24 %). Not energy-consistent under large plastic flow: at
    /// dx = 4 um the same case measured -15.6 % (the restraint released energy).
    pub hourglass: f64,
    /// Steps between re-referencings of the hourglass restraint (X := x, F := I for all particles at once);
    /// 0 (the default): never. Each re-referencing drops the restraint's stored energy, so it dissipates:
    /// every 100 steps took 17.9 % of KE0 in the coarse paper case.
    pub hourglass_reset_steps: u64,
    /// Coefficient delta of the melt's density diffusion (delta-SPH with the corrected-gradient form of
    /// Antuono's correction), dimensionless, in [0, 1], or `"auto"`; 0: off. It acts only in scenes with a body
    /// that starts at or above its melting point. Default `"auto"` ([`Scene::density_diffusion`]): 0.1, the usual
    /// value, for a melt whose grid-scale acoustic modes its own viscosity does not damp, else 0. Chosen from the
    /// stability matrix (docs/stability.md).
    pub density_diffusion: Auto,
    /// Coefficient A of the melt's particle shifting (Lind et al. 2012), dr = -A h |v| dt grad C, with the
    /// free-surface treatment (tangential only where the kernel sum < 0.9), dimensionless, >= 0; default 0 (off);
    /// Lind et al. use 1-6.
    pub shifting: f64,
}

impl Mechanics {
    /// The values of the models' keys of section `section` (all of them live in `[mechanics]`).
    pub fn models_of(&self, section: &str) -> &crate::physics::Values {
        match section {
            MECHANICS => &self.models,
            other => panic!("no model keys in section [{other}]"),
        }
    }
}

impl Default for Mechanics {
    fn default() -> Self {
        Mechanics {
            enabled: true,
            gravity: [0.0; 3],
            models: crate::physics::Values::defaults(MECHANICS),
            hourglass: 0.2,
            hourglass_reset_steps: 0,
            density_diffusion: Auto::Auto,
            shifting: 0.0,
        }
    }
}

/// Form of the conduction operator (`heat.conduction`); docs/method.md section 3, measured in docs/heat.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ConductionForm {
    /// The paper's: m dH/dt = -(A q), q = -lambda (G T). Accurate, but blind to checkerboard modes.
    Adjoint,
    /// Cleary & Monaghan (1999) pairwise form with the harmonic-mean conductivity.
    Pairwise,
    /// The adjoint form plus a pairwise term on the residual of the linear temperature fit (default).
    #[default]
    AdjointResidual,
}

impl ConductionForm {
    /// The WGSL `CONDUCTION_*` id.
    pub fn gpu_id(self) -> u32 {
        match self {
            ConductionForm::Adjoint => 0,
            ConductionForm::Pairwise => 1,
            ConductionForm::AdjointResidual => 2,
        }
    }
}

/// Heat conduction and phase change (`[heat]`, optional): the enthalpy method of docs/method.md section 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Heat {
    /// Conduct heat and change phase. Default: on when the bodies' initial temperatures differ (heat flows),
    /// off when they are all equal (nothing to conduct; a scene models only what it needs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub enabled: Option<bool>,
    /// Conduction operator: "adjoint_residual" (default), "adjoint" or "pairwise".
    pub conduction: ConductionForm,
    /// Coefficient of the residual term of "adjoint_residual", dimensionless, in [0, 2]; default 0.3
    /// (docs/method.md section 3: second order, kills the checkerboard, 7 % of the stable step).
    pub residual_coefficient: f64,
    /// Singularity guard eta^2 of the pairwise weights r^2 / (r^2 + eta^2 h^2), dimensionless, > 0; default 0.01
    /// (Cleary & Monaghan 1999).
    pub pairwise_eta2: f64,
    /// Liquid-fraction threshold of the rheology: a particle is liquid (viscous) above it and an
    /// elastic-plastic solid at or below it, in [0, 1); default 0.5.
    pub liquid_fraction_switch: f64,
    /// Width of the phase switch's hysteresis band, in liquid fraction (dimensionless), >= 0: a liquid
    /// particle freezes when its liquid fraction falls to `liquid_fraction_switch - switch_band / 2`, a solid one
    /// melts above `liquid_fraction_switch + switch_band / 2`. Without a band, heat that the switch itself moves
    /// (a melting solid's stored elastic energy, the plastic work of a freshly frozen particle) and the
    /// conduction noise at the front flip a particle at the switch back and forth, zeroing its deviatoric stress
    /// and plastic strain each time. Default 0.1: one tenth of the latent heat (8.4 kJ/kg, 15 K of sensible heat,
    /// for the paper's steel), far above those per-step increments and small beside the mushy range, so the
    /// front's position moves by at most a twentieth of the mushy range.
    pub switch_band: f64,
    /// Heat the material with the energy that viscosity, plasticity and the stabilisation dissipate
    /// (docs/method.md section 4); default true.
    pub dissipation_heating: bool,
}

impl Default for Heat {
    fn default() -> Self {
        Heat {
            enabled: None,
            conduction: ConductionForm::default(),
            residual_coefficient: 0.3,
            pairwise_eta2: 0.01,
            liquid_fraction_switch: 0.5,
            switch_band: 0.1,
            dissipation_heating: true,
        }
    }
}

/// Time stepping (`[time]`, optional). dt = min of the acoustic limit C_a h / (c + |v|), the force limit
/// C_f sqrt(h / |a|) and the viscous limit C_v rho h^2 / mu (docs/method.md section 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeStepping {
    /// Acoustic CFL constant C_a, dimensionless, > 0; default 0.3.
    pub cfl_acoustic: f64,
    /// Force constant C_f, dimensionless, > 0; default 0.25.
    pub cfl_force: f64,
    /// Viscous constant C_v, dimensionless, > 0; default 0.125.
    pub cfl_viscous: f64,
    /// Largest factor by which dt may grow from one step to the next, > 1; default 1.1.
    pub dt_growth: f64,
    /// Fixed time step, s, > 0: overrides the limits (for convergence tests). Default none (adaptive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_fixed: Option<f64>,
    /// Runaway guard: the run stops when dt falls below this fraction of the first step's dt, in (0, 1);
    /// default 1e-3.
    pub dt_collapse_ratio: f64,
    /// Upper bound on the number of steps of a run, >= 1; default 10 000 000.
    pub max_steps: u64,
    /// Thermal constant C_t of the conduction limit dt <= C_t rho c_p h^2 / lambda, dimensionless, > 0;
    /// default 0.15 (the adjoint form measured stable to about 0.6, the pairwise form to about 0.3).
    pub cfl_thermal: f64,
}

impl Default for TimeStepping {
    fn default() -> Self {
        TimeStepping {
            cfl_acoustic: 0.3,
            cfl_force: 0.25,
            cfl_viscous: 0.125,
            dt_growth: 1.1,
            dt_fixed: None,
            dt_collapse_ratio: 1e-3,
            max_steps: 10_000_000,
            cfl_thermal: 0.15,
        }
    }
}

/// Snapshots and rendered frames (`[output]`, optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Write `particles/particles_NNNNNN.vtp` at every output time; default true.
    pub snapshots: bool,
    /// Render `frames/frame_NNNNNN.png` at every output time; default true.
    pub frames: bool,
    /// Field that colours the frames: "speed" (|v|, default), "pressure", "von_mises", "plastic_strain",
    /// "density", "material", "body", "temperature", "liquid_fraction", "phase" (the paper's colours:
    /// solidified droplet material dark grey, solid that never melted red, melt lime), "solidification_time"
    /// (droplet material by the time it froze; melt lime, never melted grey) and "thickness" (droplet material by
    /// the height of its dx x dx column; for the top camera).
    pub frame_field: String,
    /// Camera preset: "oblique" (default), "side", "top", "cross_section" (slab through the impact axis).
    pub camera: String,
    /// Frame size, pixels; default 960 x 720.
    pub width: u32,
    pub height: u32,
    /// Further frame fields, each rendered at every output into `frames_<field>/frame_NNNNNN.png`; default none.
    pub extra_frame_fields: Vec<String>,
    /// Further output times measured from the droplet's first contact with the substrate, s (e.g. the paper's
    /// 70 ns and 140 ns): a snapshot and frames at each, named by their output index like the others;
    /// default none.
    pub after_contact: Vec<f64>,
    /// Most outputs a run may write, count, >= 1; default 10 000. A run whose `run.t_end` and
    /// `run.output_interval` ask for more is refused before it starts (a typo such as t_end = 1e300 would fill the
    /// disk); raise it if you mean it.
    pub max_outputs: u64,
    /// How frames draw the bodies: "particles" (default; shaded spheres of radius dx/2) or "surface" (each
    /// body's surface reconstructed with splashsurf at every output, see `[output.surface]`, shaded and coloured
    /// by the frame field interpolated to its vertices). With the cross-section camera the surface is that of
    /// the particles behind the impact axis' plane (y >= the frame centre's), so its cut face shows the field on
    /// the plane.
    pub frame_style: String,
    /// Surface reconstruction (`[output.surface]`): the meshes' files and the reconstruction's parameters.
    pub surface: SurfaceOutput,
}

/// Surface reconstruction of the bodies with splashsurf (`[output.surface]`, optional): meshes written at
/// every output when `meshes`, and the surfaces of `frame_style = "surface"` frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurfaceOutput {
    /// Write each output's surfaces to `surface/surface_NNNNNN.vtp` (all bodies in one file, point field
    /// `body`) listed in `surface.pvd`; default false. The reconstruction costs CPU time at each output, reported
    /// in run.json as `surface_seconds`.
    pub meshes: bool,
    /// Compact support radius of the reconstruction's SPH kernel, in units of dx, > 0; default 2.0 (splashsurf's
    /// recommended smoothing length of 2 particle radii, the support being twice that, with a particle radius of
    /// dx/2). Larger smooths the surface and rounds its edges.
    pub support_dx: f64,
    /// Edge of the marching-cubes cells, in units of dx, > 0; default 0.5. Halving it gives about four times the
    /// triangles and a smoother surface, at several times the time.
    pub cube_dx: f64,
    /// The surface is where the SPH density of the body's particles falls to this fraction of the rest density,
    /// in (0, 1); default 0.6 (splashsurf's default).
    pub iso_threshold: f64,
}

impl Default for SurfaceOutput {
    fn default() -> Self {
        SurfaceOutput {
            meshes: false,
            support_dx: 2.0,
            cube_dx: 0.5,
            iso_threshold: 0.6,
        }
    }
}

/// Frame styles accepted by `output.frame_style`.
pub const FRAME_STYLES: &[&str] = &["particles", "surface"];

impl Default for Output {
    fn default() -> Self {
        Output {
            snapshots: true,
            frames: true,
            frame_field: "speed".into(),
            camera: "oblique".into(),
            width: 960,
            height: 720,
            extra_frame_fields: Vec::new(),
            after_contact: Vec::new(),
            max_outputs: 10_000,
            frame_style: "particles".into(),
            surface: SurfaceOutput::default(),
        }
    }
}

/// Frame fields accepted by `output.frame_field`.
pub const FRAME_FIELDS: &[&str] = &[
    "speed",
    "pressure",
    "von_mises",
    "plastic_strain",
    "density",
    "material",
    "body",
    "temperature",
    "phase",
    "liquid_fraction",
    "solidification_time",
    "thickness",
];

/// Cameras accepted by `output.camera`.
pub const CAMERAS: &[&str] = &["oblique", "side", "top", "cross_section"];

/// Conservation checks on readback (`[conservation]`, optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Conservation {
    /// Linear momentum drift |P - P0| / max(|P0|, sum m |v0|) that triggers a warning; default 1e-5.
    pub momentum_tolerance: f64,
    /// Total energy error |E - E0| / KE0 that triggers a warning; default 1e-2.
    pub energy_tolerance: f64,
    /// Stop the run (status "stopped: ...") instead of warning when a tolerance is exceeded; default false.
    pub stop_on_violation: bool,
    /// Runaway guard: the run always stops when |E - E0| / KE0 exceeds this (a numerical instability, whatever
    /// `stop_on_violation` says); default 0.5.
    pub energy_runaway: f64,
}

impl Default for Conservation {
    fn default() -> Self {
        Conservation {
            momentum_tolerance: 1e-5,
            energy_tolerance: 1e-2,
            stop_on_violation: false,
            energy_runaway: 0.5,
        }
    }
}

impl Material {
    /// Bulk modulus K in Pa: `bulk_modulus` if given, else E G / (3 (3G - E)).
    /// NaN when neither modulus is given (rejected by validation).
    /// Times `sound_speed_scale`^2: the modulus the solver uses.
    pub fn bulk_modulus(&self) -> f64 {
        let k = match (self.bulk_modulus, self.youngs_modulus) {
            (Some(k), _) => k,
            (None, Some(e)) => {
                let g = self.shear_modulus;
                e * g / (3.0 * (3.0 * g - e))
            }
            (None, None) => f64::NAN,
        };
        k * self.sound_speed_scale.powi(2)
    }

    /// Shear modulus G the solver uses, Pa: `shear_modulus` times `sound_speed_scale`^2.
    pub fn shear(&self) -> f64 {
        self.shear_modulus * self.sound_speed_scale.powi(2)
    }

    /// Longitudinal elastic sound speed sqrt((K + 4G/3) / rho0) of the moduli the solver uses, m/s.
    pub fn sound_speed(&self) -> f64 {
        ((self.bulk_modulus() + 4.0 * self.shear() / 3.0) / self.density).sqrt()
    }
}

/// Geometry of a body. In TOML, selected by `shape = "sphere"`, `"box"` or `"cylinder"` next to the shape's own
/// keys.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Shape {
    /// A ball.
    Sphere {
        /// Centre, m.
        center: [f64; 3],
        /// Radius, m, >= dx.
        radius: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Minimum corner, m.
        min: [f64; 3],
        /// Maximum corner, m; max - min >= 2 dx on every axis.
        max: [f64; 3],
    },
    /// A solid circular cylinder (bars, pillars): `center`, `axis` (any non-zero direction; normalised), `radius`
    /// and `length` along the axis.
    Cylinder {
        /// Centre, m.
        center: [f64; 3],
        /// Direction of the axis (normalised when the scene is read).
        axis: [f64; 3],
        /// Radius, m, >= dx.
        radius: f64,
        /// Length along the axis, m, >= 2 dx.
        length: f64,
    },
}

impl Shape {
    /// Axis-aligned bounds (lowest and highest corner), m.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match self {
            Shape::Sphere { center, radius } => (
                center.map(|c| c - radius),
                [center[0] + radius, center[1] + radius, center[2] + radius],
            ),
            Shape::Box { min, max } => (*min, *max),
            Shape::Cylinder {
                center,
                radius,
                length,
                ..
            } => {
                let r = radius.hypot(0.5 * length);
                (center.map(|c| c - r), center.map(|c| c + r))
            }
        }
    }

    /// Centre of the shape, m.
    pub fn centre(&self) -> [f64; 3] {
        match self {
            Shape::Sphere { center, .. } | Shape::Cylinder { center, .. } => *center,
            Shape::Box { min, max } => [
                0.5 * (min[0] + max[0]),
                0.5 * (min[1] + max[1]),
                0.5 * (min[2] + max[2]),
            ],
        }
    }
}

/// A body filled with particles (`[[bodies]]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Body {
    /// Body name, non-empty and unique within the scene.
    pub name: String,
    /// Geometry (`shape` plus `center`/`radius` or `min`/`max`).
    #[serde(flatten)]
    pub shape: Shape,
    /// Name of the material, a key of `[materials]`.
    pub material: String,
    /// Initial velocity, m/s; default [0, 0, 0].
    pub velocity: [f64; 3],
    /// Initial angular velocity about the body's centre, rad/s; default [0, 0, 0].
    pub angular_velocity: [f64; 3],
    /// Initial temperature, deg C, > -273.15; default 20.
    pub temperature: f64,
    /// Particles of this body whose lattice position has z < fixed_below (m)
    /// are clamped in place (e.g. the base of a substrate); default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fixed_below: Option<f64>,
    /// Hold this body's temperature at its initial value (an isothermal wall, e.g. the cold wall of a Stefan
    /// problem); the heat it takes is booked as absorbed. Default false.
    pub hold_temperature: bool,
    /// Role in the splat analytics: "droplet", "substrate" or "auto" (default: a body that starts moving or
    /// at or above its melting point is a droplet, any other a substrate).
    pub role: BodyRole,
}

/// Role of a body in the splat analytics (`bodies[].role`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BodyRole {
    #[default]
    Auto,
    Droplet,
    Substrate,
}

/// Run control (`[run]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Run {
    /// Simulated end time, s, >= 0; default 0.
    pub t_end: f64,
    /// Simulated time between snapshots, s, >= 0; 0 (the default) means t_end / 10.
    pub output_interval: f64,
    /// Time steps between conservation read-backs from the GPU, count, >= 1;
    /// default 50.
    pub readback_interval: u32,
    /// Stop the run this long after the droplet's first solidification, s, >= 0 (the resolution study's way
    /// to run each spacing just past its onset); default none (run to t_end).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_after_solidification: Option<f64>,
    /// Stop the run once the droplet's solid mass fraction sum m (1 - f) / sum m (f the liquid fraction;
    /// `splat_solidified_fraction` in diagnostics.csv) reaches this, checked at every readback; in (0, 1]. Needs
    /// heat and a droplet on a substrate. Default none (run to t_end); `t_end` still bounds the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_when_solidified: Option<f64>,
    /// Simulated time between the splat analyses that need the particle positions (spread, height, thickness,
    /// fragments), s, >= 0; each reads back positions, volumes and velocities (36 B/particle) and links the droplet's
    /// particles on the host. 0 (the default): at every readback batch. Contact, freezing and the stop conditions
    /// are reduced on the GPU at every batch whatever this is, and every output analyses its full state.
    pub analysis_interval: f64,
    /// Simulated time between checkpoints (`checkpoint.bin`: the whole GPU state and the run's bookkeeping, from
    /// which `splat resume` continues bit for bit), s, >= 0. Default none: a checkpoint at every output. A
    /// checkpoint is also written at the end and when the run is interrupted (SIGINT, SIGTERM). 0: only those.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_interval: Option<f64>,
}

impl Default for Run {
    fn default() -> Self {
        Run {
            t_end: 0.0,
            output_interval: 0.0,
            readback_interval: 50,
            stop_after_solidification: None,
            stop_when_solidified: None,
            analysis_interval: 0.0,
            checkpoint_interval: None,
        }
    }
}

/// The shape selector of a raw body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ShapeKind {
    Sphere,
    Box,
    Cylinder,
}

fn default_temperature() -> f64 {
    20.0
}

/// A body as written in the file: the shape keys are all optional here, so
/// that unknown keys can still be rejected (serde's `flatten` and
/// `deny_unknown_fields` do not combine); [`RawBody::resolve`] checks that
/// exactly the keys of the selected shape are present.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBody {
    name: String,
    shape: ShapeKind,
    #[serde(default)]
    center: Option<[f64; 3]>,
    #[serde(default)]
    radius: Option<f64>,
    #[serde(default)]
    min: Option<[f64; 3]>,
    #[serde(default)]
    max: Option<[f64; 3]>,
    #[serde(default)]
    axis: Option<[f64; 3]>,
    #[serde(default)]
    length: Option<f64>,
    material: String,
    #[serde(default)]
    velocity: [f64; 3],
    #[serde(default)]
    angular_velocity: [f64; 3],
    #[serde(default = "default_temperature")]
    temperature: f64,
    #[serde(default)]
    fixed_below: Option<f64>,
    #[serde(default)]
    hold_temperature: bool,
    #[serde(default)]
    role: BodyRole,
}

impl RawBody {
    /// Builds the body; `path` is its key path, e.g. `bodies[0]`.
    pub(crate) fn resolve(self, path: &str) -> Result<Body, SceneError> {
        let has = |k: &str| match k {
            "center" => self.center.is_some(),
            "radius" => self.radius.is_some(),
            "min" => self.min.is_some(),
            "max" => self.max.is_some(),
            "axis" => self.axis.is_some(),
            _ => self.length.is_some(),
        };
        let (shape_name, keys): (&str, &[&str]) = match self.shape {
            ShapeKind::Sphere => ("sphere", &["center", "radius"]),
            ShapeKind::Box => ("box", &["min", "max"]),
            ShapeKind::Cylinder => ("cylinder", &["center", "axis", "radius", "length"]),
        };
        let all = ["center", "radius", "min", "max", "axis", "length"];
        let wanted: Vec<(&str, bool)> = keys.iter().map(|k| (*k, has(k))).collect();
        let unwanted: Vec<(&str, bool)> = all
            .iter()
            .filter(|k| !keys.contains(k))
            .map(|k| (*k, has(k)))
            .collect();
        for (key, present) in wanted {
            if !present {
                return Err(SceneError::invalid(
                    join_key(path, key),
                    format!("missing field `{key}` (required for shape = \"{shape_name}\")"),
                ));
            }
        }
        for (key, present) in unwanted {
            if present {
                return Err(SceneError::invalid(
                    join_key(path, key),
                    format!("not allowed for shape = \"{shape_name}\""),
                ));
            }
        }
        let shape = match self.shape {
            ShapeKind::Sphere => Shape::Sphere {
                center: self.center.unwrap_or_default(),
                radius: self.radius.unwrap_or_default(),
            },
            ShapeKind::Box => Shape::Box {
                min: self.min.unwrap_or_default(),
                max: self.max.unwrap_or_default(),
            },
            ShapeKind::Cylinder => {
                let a = self.axis.unwrap_or_default();
                let len = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !(len.is_finite() && len > 0.0) {
                    return Err(SceneError::invalid(
                        join_key(path, "axis"),
                        format!("must be a finite, non-zero direction (got {a:?})"),
                    ));
                }
                Shape::Cylinder {
                    center: self.center.unwrap_or_default(),
                    axis: a.map(|x| x / len),
                    radius: self.radius.unwrap_or_default(),
                    length: self.length.unwrap_or_default(),
                }
            }
        };
        Ok(Body {
            name: self.name,
            shape,
            material: self.material,
            velocity: self.velocity,
            angular_velocity: self.angular_velocity,
            temperature: self.temperature,
            fixed_below: self.fixed_below,
            hold_temperature: self.hold_temperature,
            role: self.role,
        })
    }
}

/// A scene as written in the file, before defaults are resolved.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScene {
    name: String,
    #[serde(default)]
    description: Option<String>,
    discretisation: Discretisation,
    #[serde(default)]
    correction: Correction,
    #[serde(default)]
    neighbours: Neighbours,
    #[serde(default)]
    materials: BTreeMap<String, Material>,
    #[serde(default)]
    bodies: Vec<RawBody>,
    #[serde(default)]
    contacts: Vec<crate::scene::contact::Contact>,
    #[serde(default)]
    symmetry: Vec<super::symmetry::SymmetryPlane>,
    #[serde(default)]
    run: Run,
    #[serde(default)]
    mechanics: Mechanics,
    #[serde(default)]
    time: TimeStepping,
    #[serde(default)]
    heat: Heat,
    #[serde(default)]
    conservation: Conservation,
    #[serde(default)]
    output: Output,
}

impl RawScene {
    /// Resolves the shapes of the bodies and the default output interval.
    pub(crate) fn resolve(self) -> Result<Scene, SceneError> {
        let bodies = self
            .bodies
            .into_iter()
            .enumerate()
            .map(|(i, body)| body.resolve(&format!("bodies[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let mut run = self.run;
        if run.output_interval == 0.0 {
            run.output_interval = run.t_end / 10.0;
        }
        let mut scene = Scene {
            name: self.name,
            description: self.description,
            discretisation: self.discretisation,
            correction: self.correction,
            neighbours: self.neighbours,
            materials: self.materials,
            bodies,
            contacts: self.contacts,
            symmetry: self.symmetry,
            run,
            mechanics: self.mechanics,
            time: self.time,
            heat: self.heat,
            conservation: self.conservation,
            output: self.output,
        };
        scene.resolve_materials()?;
        Ok(scene)
    }
}

mod auto;
mod mechanics;

pub use auto::Auto;
use mechanics::MECHANICS;

#[cfg(test)]
mod tests;
