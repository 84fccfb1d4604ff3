//! `splat run`: the main job. Advances a scene to `run.t_end`, writing at every output time a ParaView snapshot,
//! a rendered frame, a row of `diagnostics.csv` and `run.json`; all files are written whole (temporary + rename).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::gpu::layout::pword;
use crate::gpu::GpuContext;
use crate::render::{CameraPreset, ColourMap, FrameSpec, ParticleColours, Renderer};
use crate::scene::Scene;
use crate::sim::{HostState, SimError, Simulation, Totals};
use crate::snapshot::{frame_name, snapshot_name, CsvLog, Field, FieldData, PvdWriter, Snapshot};

/// Options of a run beyond the scene.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print a progress line on stderr.
    pub progress: bool,
}

/// What a run produced; also the body of `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub adapter: AdapterInfo,
    pub particles: usize,
    pub steps: u64,
    /// Time steps the GPU ran: `steps` plus the no-op steps that batches ran past their stop times.
    pub steps_encoded: u64,
    pub t_end_s: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub conservation: Conservation,
    /// Fractions of the initial kinetic energy taken by each dissipation mechanism.
    pub dissipation: Dissipation,
    pub schedule: crate::gpu::engine::Features,
    /// Splat analytics (scenes with a droplet and a substrate; definitions in `crate::splat` and README.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub splat: Option<SplatSummary>,
    pub final_totals: Totals,
    pub outputs: usize,
    /// Operator diagnostics at t = 0 (neighbours, conditioning, fallbacks, linear reproduction).
    pub operators: Option<crate::diagnostics::OperatorDiagnostics>,
    /// Warnings raised on the way (tolerances exceeded, particles outside the region of interest).
    pub warnings: Vec<String>,
    pub status: String,
    /// Why a completed run ended: "t_end", or what stopped it first (`run.stop_when_solidified`,
    /// `run.stop_after_solidification`).
    pub stop_reason: String,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub backend: String,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Conservation {
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    /// |E - E0| / |E0|.
    pub energy_error_rel_total: f64,
    /// |E - E0| / KE0.
    pub energy_error_rel_kinetic: f64,
    /// Shadow energy error / KE0 (numerics.md section 5).
    pub shadow_error_rel_kinetic: f64,
    /// (integrated stored - closed-form stored) / KE0.
    pub stored_energy_gap_rel_kinetic: f64,
    /// Error of the conducted heat (sum m H_c + heat absorbed by held particles) relative to sum m |H_c| at
    /// t = 0: conduction moves heat and makes none.
    pub heat_error_rel: f64,
}

/// The `splat` section of `run.json`: time series figures at the last readback plus their extremes.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SplatSummary {
    /// Volume-equivalent diameter of the droplet bodies at t = 0, D0 = (6 V / pi)^(1/3), m.
    pub droplet_diameter_m: f64,
    /// Connectivity distance of the fragment count, m.
    pub link_distance_m: f64,
    /// First contact: the droplet's lowest particle within one dx of the substrate's highest (interpolated
    /// between readbacks), s.
    pub first_contact_s: Option<f64>,
    /// First solidification: the earliest time a droplet particle's liquid fraction fell to the rheology switch
    /// (recorded on the GPU at the step), s.
    pub first_solidification_s: Option<f64>,
    /// first_solidification_s - first_contact_s, s.
    pub solidification_onset_after_contact_s: Option<f64>,
    pub figures: crate::splat::SplatFigures,
    pub max_spread_factor: f64,
    pub max_spread_factor_time_s: f64,
    pub max_fragments: usize,
    /// Peak temperature of the substrate over the run so far, deg C.
    pub peak_substrate_temperature_c: Option<f64>,
    /// Droplet particles that have solidified (liquid at some time, solid now).
    pub solidified_particles: usize,
    /// The fragments at every analysis of the run (`run.analysis_interval`), in time order.
    pub fragment_history: Vec<FragmentRecord>,
}

/// The fragments at one analysis: count, mass fraction, size distribution and speeds.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FragmentRecord {
    pub time_s: f64,
    pub count: usize,
    /// The fragments' mass over the droplet's.
    pub mass_fraction: f64,
    /// Volume-equivalent diameters of the fragments, heaviest first (at most `splat::FRAGMENT_LIST_MAX`), m.
    pub diameters_m: Vec<f64>,
    /// Their centre-of-mass speeds, same order, m/s.
    pub speeds_m_s: Vec<f64>,
}

/// What the splat geometry reads of a state: positions, volumes and velocities, caller order.
#[derive(Clone, Copy)]
pub struct Geometry<'a> {
    pub pos: &'a [[f32; 4]],
    pub vol: &'a [f32],
    pub vel: &'a [[f32; 4]],
}

impl<'a> Geometry<'a> {
    pub fn of(s: &'a HostState) -> Self {
        Self {
            pos: &s.pos,
            vol: &s.vol,
            vel: &s.vel,
        }
    }
}

/// Tracks the splat figures over the readbacks of a run. Contact, freezing and the substrate's peak temperature
/// come from the GPU-reduced totals of every batch ([`Totals`]'s splat probes); the connectivity figures (spread,
/// height, thickness, fragments) need the positions, read at the analysis readbacks (`run.analysis_interval`).
pub struct SplatTracker {
    pub summary: SplatSummary,
    droplet: Vec<bool>,
    substrate: Vec<bool>,
    /// Particle masses, kg (constant over a run).
    mass: Vec<f32>,
    /// Stand-ins for the thermal slices of [`crate::splat::SplatInput`]: the tracker takes only the geometry
    /// from `splat_figures`, and the thermal figures (solidified fraction and volume, substrate temperature) from
    /// the GPU's totals.
    unused_thermal: Vec<f32>,
    dx: f64,
    last_gap: Option<(f64, f64)>,
    /// z of the substrate's highest particle at t = 0, m (the height reference).
    substrate_top: f64,
    /// The droplet's solidified volume at the last totals, m^3.
    solid_volume: f64,
}

impl SplatTracker {
    /// None unless the scene has both a droplet and a substrate body.
    pub fn new(sim: &Simulation, s: &HostState) -> Option<Self> {
        let body_of = |i: usize| (s.pword[i] >> pword::BODY_SHIFT) as usize;
        let droplet: Vec<bool> = (0..s.len())
            .map(|i| sim.droplet_body.get(body_of(i)).copied().unwrap_or(false))
            .collect();
        let substrate: Vec<bool> = droplet.iter().map(|d| !d).collect();
        if !droplet.iter().any(|d| *d) || !substrate.iter().any(|d| *d) {
            return None;
        }
        let v: f64 = (0..s.len())
            .filter(|&i| droplet[i])
            .map(|i| s.vol[i] as f64)
            .sum();
        let dx = sim.scene.discretisation.dx;
        let substrate_top = (0..s.len())
            .filter(|&i| substrate[i])
            .map(|i| s.pos[i][2] as f64)
            .fold(f64::MIN, f64::max);
        Some(Self {
            summary: SplatSummary {
                droplet_diameter_m: (6.0 * v / std::f64::consts::PI).cbrt(),
                link_distance_m: crate::splat::DEFAULT_LINK_DISTANCE_DX * dx,
                ..Default::default()
            },
            droplet,
            substrate,
            mass: s.mass.clone(),
            unused_thermal: vec![0.0; s.len()],
            dx,
            last_gap: None,
            substrate_top,
            solid_volume: 0.0,
        })
    }

    /// Updates the figures from the totals `t` of a batch and, at an analysis readback, from the positions and
    /// volumes of the same state (caller order); without them the connectivity figures keep their last values.
    pub fn update(&mut self, t: &Totals, geometry: Option<Geometry>) {
        self.update_probes(t);
        if let Some(g) = geometry {
            self.update_geometry(t.time, g);
        }
    }

    /// The figures that the GPU reduces with the totals: contact (gap), solidified fraction and particles, first
    /// solidification, the substrate's temperature; as [`crate::splat::splat_figures`] defines them.
    pub fn update_probes(&mut self, t: &Totals) {
        let time = t.time;
        let sm = &mut self.summary;
        let f = &mut sm.figures;
        f.gap_m = if t.droplet_z_min.is_finite() && t.substrate_z_max.is_finite() {
            t.droplet_z_min - t.substrate_z_max - self.dx
        } else {
            f64::INFINITY
        };
        f.in_contact = f.gap_m <= 0.0;
        f.solidified_fraction = if t.droplet_mass > 0.0 {
            1.0 - t.droplet_liquid_fraction
        } else {
            f64::NAN
        };
        f.max_substrate_temperature_c = t.max_substrate_temperature;
        self.solid_volume = t.droplet_solid_volume;
        f.frozen_layer_thickness_m =
            crate::splat::frozen_thickness(self.solid_volume, f.wetted_area_m2);
        if sm.first_contact_s.is_none() && f.in_contact {
            // Interpolate the gap linearly between the readbacks that bracket the contact.
            sm.first_contact_s = Some(match self.last_gap {
                Some((t0, g0)) if g0 > 0.0 && g0 - f.gap_m > 0.0 => {
                    t0 + (time - t0) * g0 / (g0 - f.gap_m)
                }
                _ => time,
            });
        }
        self.last_gap = Some((time, f.gap_m));
        sm.solidified_particles = t.solidified_particles;
        sm.first_solidification_s = t.first_solidification;
        sm.solidification_onset_after_contact_s = match (t.first_solidification, sm.first_contact_s)
        {
            (Some(a), Some(b)) => Some(a - b),
            _ => None,
        };
        if f.max_substrate_temperature_c.is_finite() {
            let p = sm.peak_substrate_temperature_c.unwrap_or(f64::MIN);
            sm.peak_substrate_temperature_c = Some(p.max(f.max_substrate_temperature_c));
        }
    }

    /// The connectivity figures (spread, height, thickness, fragments) of the state at `time` (s).
    pub fn update_geometry(&mut self, time: f64, g: Geometry) {
        let sm = &mut self.summary;
        let input = crate::splat::SplatInput {
            pos: g.pos,
            mass: &self.mass,
            vol: g.vol,
            vel: Some(g.vel),
            droplet: &self.droplet,
            substrate: &self.substrate,
            liquid_fraction: &self.unused_thermal,
            temperature: &self.unused_thermal,
            dx: self.dx,
            droplet_diameter: sm.droplet_diameter_m,
            link_distance: sm.link_distance_m,
            substrate_top: Some(self.substrate_top),
        };
        let g = crate::splat::splat_figures(&input);
        let f = &mut sm.figures;
        f.spread_diameter_m = g.spread_diameter_m;
        f.spread_factor = g.spread_factor;
        f.height_m = g.height_m;
        f.thickness_m = g.thickness_m;
        f.fragments = g.fragments;
        f.fragment_mass_fraction = g.fragment_mass_fraction;
        f.splat_particles = g.splat_particles;
        f.contact_particles = g.contact_particles;
        f.contact_columns = g.contact_columns;
        f.wetted_area_m2 = g.wetted_area_m2;
        f.wetted_area_fraction = g.wetted_area_fraction;
        f.frozen_layer_thickness_m =
            crate::splat::frozen_thickness(self.solid_volume, f.wetted_area_m2);
        f.fragment_largest_diameter_m = g.fragment_largest_diameter_m;
        f.fragment_max_speed_m_s = g.fragment_max_speed_m_s;
        sm.fragment_history.push(FragmentRecord {
            time_s: time,
            count: g.fragments,
            mass_fraction: g.fragment_mass_fraction,
            diameters_m: g.fragment_list.iter().map(|f| f.diameter_m).collect(),
            speeds_m_s: g.fragment_list.iter().map(|f| f.speed_m_s).collect(),
        });
        f.fragment_list = g.fragment_list;
        if g.spread_factor > sm.max_spread_factor {
            sm.max_spread_factor = g.spread_factor;
            sm.max_spread_factor_time_s = time;
        }
        sm.max_fragments = sm.max_fragments.max(g.fragments);
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Dissipation {
    pub viscosity: f64,
    pub plasticity: f64,
    pub artificial_viscosity: f64,
    pub hourglass: f64,
    pub density_diffusion: f64,
    /// Work of the separating contacts' forces (stored in the contact potential plus friction work).
    pub contact_work: f64,
    /// The contact potential at this state: contact_work - contact_potential is the friction work plus the
    /// integrator's error.
    pub contact_potential: f64,
    /// The friction's dissipated heat (a part of contact_work, which heats both sides of the contact).
    pub friction_heat: f64,
    pub kinetic_energy_fraction_remaining: f64,
    /// Spread factor of body 0 (the droplet): lateral extent over its initial value (see `sim::Totals`).
    pub spread_factor: f64,
}

/// Relative tolerance within which the GPU's f32 time counts as having reached a stop time (f32 resolves ~6e-8).
pub const TIME_MATCH_REL: f64 = 1e-6;

/// Header of `diagnostics.csv`.
pub const CSV_HEADER: &[&str] = &[
    "step",
    "time_s",
    "dt_s",
    "kinetic_J",
    "internal_J",
    "stored_integrated_J",
    "stored_closed_form_J",
    "viscous_J",
    "plastic_J",
    "artificial_viscosity_J",
    "body_force_potential_J",
    "total_J",
    "shadow_J",
    "momentum_x",
    "momentum_y",
    "momentum_z",
    "angular_momentum_x",
    "angular_momentum_y",
    "angular_momentum_z",
    "momentum_drift_rel",
    "angular_momentum_drift_rel",
    "energy_error_rel_kinetic",
    "energy_error_rel_total",
    "dissipation_viscous_frac",
    "dissipation_plastic_frac",
    "dissipation_av_frac",
    "dissipation_hourglass_frac",
    "dissipation_density_diffusion_frac",
    "spread_factor",
    "fallback",
    "outside",
    "heat_J",
    "heat_absorbed_J",
    "heat_error_rel",
    "splat_gap_m",
    "splat_in_contact",
    "splat_spread_factor",
    "splat_height_m",
    "splat_thickness_m",
    "splat_solidified_fraction",
    "splat_solidified_particles",
    "splat_fragments",
    "splat_fragment_mass_fraction",
    "substrate_max_temperature_C",
    "splat_fragment_largest_diameter_m",
    "splat_fragment_max_speed_m_s",
    "splat_wetted_area_fraction",
    "splat_frozen_layer_thickness_m",
    "contact_work_frac",
    "contact_potential_frac",
    "splat_contact_radius_m",
];

fn conservation(sim: &Simulation, t: &Totals) -> Conservation {
    let d = sim.drifts(t);
    Conservation {
        momentum_drift_rel: d.momentum_drift_rel,
        angular_momentum_drift_rel: d.angular_momentum_drift_rel,
        energy_error_rel_total: (t.total - sim.initial.total).abs()
            / sim.initial.total.abs().max(f64::MIN_POSITIVE),
        energy_error_rel_kinetic: d.energy_error_rel_kinetic.abs(),
        shadow_error_rel_kinetic: d.shadow_error_rel_kinetic.abs(),
        stored_energy_gap_rel_kinetic: d.stored_gap_rel_kinetic,
        heat_error_rel: d.heat_error_rel.abs(),
    }
}

fn dissipation(sim: &Simulation, t: &Totals) -> Dissipation {
    let ke0 = sim.initial.kinetic.max(f64::MIN_POSITIVE);
    Dissipation {
        viscosity: t.viscous / ke0,
        plasticity: t.plastic / ke0,
        artificial_viscosity: t.artificial_viscosity / ke0,
        hourglass: t.hourglass / ke0,
        density_diffusion: t.density_diffusion / ke0,
        contact_work: t.contact_work / ke0,
        contact_potential: t.contact_potential / ke0,
        friction_heat: t.friction_heat / ke0,
        kinetic_energy_fraction_remaining: t.kinetic / ke0,
        spread_factor: t.spread_radius / sim.initial.spread_radius.max(f64::MIN_POSITIVE),
    }
}

fn csv_row(sim: &Simulation, t: &Totals, splat: Option<&SplatSummary>) -> Vec<f64> {
    let c = conservation(sim, t);
    let d = dissipation(sim, t);
    vec![
        t.step as f64,
        t.time,
        t.dt,
        t.kinetic,
        t.internal,
        t.stored_integrated,
        t.stored_closed_form,
        t.viscous,
        t.plastic,
        t.artificial_viscosity,
        t.body_force_potential,
        t.total,
        t.shadow,
        t.momentum[0],
        t.momentum[1],
        t.momentum[2],
        t.angular_momentum[0],
        t.angular_momentum[1],
        t.angular_momentum[2],
        c.momentum_drift_rel,
        c.angular_momentum_drift_rel,
        c.energy_error_rel_kinetic,
        c.energy_error_rel_total,
        d.viscosity,
        d.plasticity,
        d.artificial_viscosity,
        d.hourglass,
        d.density_diffusion,
        d.spread_factor,
        t.fallback as f64,
        t.outside as f64,
        t.heat,
        t.heat_absorbed,
        c.heat_error_rel,
    ]
    .into_iter()
    .chain(match splat {
        Some(sp) => {
            let f = &sp.figures;
            vec![
                f.gap_m,
                f.in_contact as u8 as f64,
                f.spread_factor,
                f.height_m,
                f.thickness_m,
                f.solidified_fraction,
                sp.solidified_particles as f64,
                f.fragments as f64,
                f.fragment_mass_fraction,
                f.max_substrate_temperature_c,
                f.fragment_largest_diameter_m,
                f.fragment_max_speed_m_s,
                f.wetted_area_fraction,
                f.frozen_layer_thickness_m,
            ]
        }
        None => vec![f64::NAN; 14],
    })
    .chain([
        d.contact_work,
        d.contact_potential,
        splat.map_or(f64::NAN, |sp| sp.figures.contact_radius_m),
    ])
    .collect()
}

/// Thermal fields of a state, derived on the host from the enthalpy (see [`HostState::phase`]).
#[derive(Debug, Clone, Default)]
pub struct ThermalFields {
    /// deg C.
    pub temperature: Vec<f32>,
    pub liquid_fraction: Vec<f32>,
}

impl ThermalFields {
    pub fn of(sim: &Simulation, s: &HostState) -> Self {
        let (temperature, liquid_fraction) =
            s.phase(&sim.materials, sim.features.dissipation_heating);
        Self {
            temperature,
            liquid_fraction,
        }
    }
}

/// Writes one ParaView snapshot of a state.
pub fn write_snapshot(
    path: &Path,
    s: &HostState,
    th: &ThermalFields,
) -> Result<(), crate::snapshot::SnapshotError> {
    let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let vel: Vec<[f32; 3]> = s.vel.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let pressure = s.pressure();
    let vm = s.von_mises();
    let eps: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
    let material: Vec<u32> = s.pword.iter().map(|w| w & pword::MATERIAL_MASK).collect();
    let body: Vec<u32> = s.pword.iter().map(|w| w >> pword::BODY_SHIFT).collect();
    let liquid: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::LIQUID != 0) as u32)
        .collect();
    let fixed: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::FIXED != 0) as u32)
        .collect();
    let e: Vec<f32> = s.energy.iter().map(|e| e[0]).collect();
    let qv: Vec<f32> = s.energy.iter().map(|e| e[1]).collect();
    let qp: Vec<f32> = s.energy.iter().map(|e| e[2]).collect();
    let qa: Vec<f32> = s.energy.iter().map(|e| e[3]).collect();
    let phase: Vec<u32> = s.pword.iter().map(|w| crate::sim::phase_code(*w)).collect();
    let t_solid: Vec<f32> = s.heat.iter().map(|h| h[3]).collect();
    let absorbed: Vec<f32> = s.heat.iter().map(|h| h[2]).collect();
    let snap = Snapshot::new(s.step.time(), s.step.steps as u64, &pos)
        .with_field("velocity", FieldData::Vec3(&vel))
        .with_field("density", FieldData::F32(&s.rho))
        .with_field("pressure", FieldData::F32(&pressure))
        .with_field("von_mises", FieldData::F32(&vm))
        .with_field("plastic_strain", FieldData::F32(&eps))
        .with_field("material", FieldData::U32(&material))
        .with_field("body", FieldData::U32(&body))
        .with_field("liquid", FieldData::U32(&liquid))
        .with_field("fixed", FieldData::U32(&fixed))
        .with_field("internal_energy", FieldData::F32(&e))
        .with_field("viscous_heat", FieldData::F32(&qv))
        .with_field("plastic_heat", FieldData::F32(&qp))
        .with_field("av_heat", FieldData::F32(&qa))
        .with_field("temperature", FieldData::F32(&th.temperature))
        .with_field("liquid_fraction", FieldData::F32(&th.liquid_fraction))
        .with_field("phase", FieldData::U32(&phase))
        .with_field("solidification_time", FieldData::F32(&t_solid))
        .with_field("heat_absorbed", FieldData::F32(&absorbed));
    let _: &[Field] = &snap.fields;
    crate::snapshot::write_vtp(path, &snap)
}

/// The camera of a scene's `output.camera`.
pub fn camera(name: &str) -> CameraPreset {
    match name {
        "side" => CameraPreset::Side,
        "top" => CameraPreset::Top,
        "cross_section" => CameraPreset::CrossSection,
        _ => CameraPreset::Oblique,
    }
}

/// Colours of the paper's phase pictures: solidified droplet material dark grey, solid that never melted red,
/// melt lime (indexed by [`crate::sim::phase_code`]).
pub const PHASE_COLOURS: [[u8; 3]; 3] = [[0, 255, 0], [64, 64, 64], [220, 20, 20]];

/// The colouring of a frame: per-particle values (mapped through the colour map) or explicit colours with a
/// legend.
pub struct FrameColouring {
    pub values: Vec<f32>,
    pub range: (f32, f32),
    pub title: String,
    pub explicit: Option<Vec<[u8; 3]>>,
    pub legend: Vec<(String, [u8; 3])>,
}

/// Upper end of the thickness frames' colour range, as a percentile of the droplet particles' column thickness.
const THICKNESS_COLOUR_PERCENTILE: f64 = 0.98;

/// Colour of particles that a per-particle frame field does not cover (solid that never melted).
const UNCOVERED_COLOUR: [u8; 3] = [200, 200, 200];

/// Explicit colours of the droplet material (phase history melt or solidified) by `value` (None: the melt
/// colour) over their range on the Viridis-like map (capped at `upper_percentile` of the values when given), the
/// rest grey; with a legend of the range's ends.
fn colour_droplet_material(
    s: &HostState,
    value: impl Fn(usize) -> Option<f32>,
    title: &str,
    unit: (&str, f32),
    upper_percentile: Option<f64>,
) -> FrameColouring {
    let v: Vec<Option<f32>> = (0..s.len())
        .map(|i| {
            if crate::sim::phase_code(s.pword[i]) == crate::sim::PHASE_NEVER_MELTED {
                None
            } else {
                value(i).filter(|x| x.is_finite())
            }
        })
        .collect();
    let mut present: Vec<f32> = v.iter().flatten().copied().collect();
    let mut range = value_range(&present);
    if let Some(q) = upper_percentile {
        // A few stray columns (a fragment above the splat) would otherwise take the whole colour range.
        present.sort_by(f32::total_cmp);
        if let Some(hi) = present.get(((present.len().max(1) - 1) as f64 * q) as usize) {
            if *hi > range.0 {
                range.1 = *hi;
            }
        }
    }
    let colours = (0..s.len())
        .map(|i| match (v[i], crate::sim::phase_code(s.pword[i])) {
            (Some(x), _) => ColourMap::Viridis.colour_of(x, range),
            (None, crate::sim::PHASE_NEVER_MELTED) => UNCOVERED_COLOUR,
            (None, _) => PHASE_COLOURS[0],
        })
        .collect();
    let (name, scale) = unit;
    FrameColouring {
        values: Vec::new(),
        range,
        title: title.into(),
        explicit: Some(colours),
        legend: vec![
            (
                format!("{:.1} {name}", range.0 * scale),
                ColourMap::Viridis.sample(0.0),
            ),
            (
                format!("{:.1} {name}", range.1 * scale),
                ColourMap::Viridis.sample(1.0),
            ),
            ("melt".into(), PHASE_COLOURS[0]),
            ("never melted".into(), UNCOVERED_COLOUR),
        ],
    }
}

/// Per particle of the droplet material, the thickness of its column: the height span of the droplet material in
/// its horizontal dx x dx column, plus dx, m.
fn column_thickness(s: &HostState, dx: f64) -> Vec<f32> {
    use std::collections::HashMap;
    let key = |p: &[f32; 4]| {
        (
            (f64::from(p[0]) / dx).floor() as i64,
            (f64::from(p[1]) / dx).floor() as i64,
        )
    };
    let droplet = |i: usize| crate::sim::phase_code(s.pword[i]) != crate::sim::PHASE_NEVER_MELTED;
    let mut span: HashMap<(i64, i64), (f32, f32)> = HashMap::new();
    for i in (0..s.len()).filter(|&i| droplet(i) && s.pos[i][2].is_finite()) {
        let z = s.pos[i][2];
        let e = span.entry(key(&s.pos[i])).or_insert((z, z));
        e.0 = e.0.min(z);
        e.1 = e.1.max(z);
    }
    (0..s.len())
        .map(|i| {
            span.get(&key(&s.pos[i]))
                .map_or(f32::NAN, |(lo, hi)| hi - lo + dx as f32)
        })
        .collect()
}

/// The colouring of a frame field (scene `output.frame_field`); `speed_max` fixes the speed range and `dx`
/// (m) sizes the columns of the thickness field.
pub fn frame_colouring(
    field: &str,
    s: &HostState,
    th: &ThermalFields,
    speed_max: f32,
    dx: f64,
) -> FrameColouring {
    let plain = |(values, range, title): (Vec<f32>, (f32, f32), String)| FrameColouring {
        values,
        range,
        title,
        explicit: None,
        legend: Vec::new(),
    };
    match field {
        "phase" => FrameColouring {
            values: Vec::new(),
            range: (0.0, 1.0),
            title: "phase".into(),
            explicit: Some(
                s.pword
                    .iter()
                    .map(|w| PHASE_COLOURS[crate::sim::phase_code(*w) as usize])
                    .collect(),
            ),
            legend: vec![
                ("solidified".into(), PHASE_COLOURS[1]),
                ("never melted".into(), PHASE_COLOURS[2]),
                ("melt".into(), PHASE_COLOURS[0]),
            ],
        },
        "solidification_time" => colour_droplet_material(
            s,
            |i| Some(s.heat[i][3]).filter(|t| *t >= 0.0),
            "frozen at",
            ("ns", 1e9),
            None,
        ),
        "thickness" => {
            let t = column_thickness(s, dx);
            colour_droplet_material(
                s,
                |i| Some(t[i]),
                "thickness",
                ("um", 1e6),
                Some(THICKNESS_COLOUR_PERCENTILE),
            )
        }
        "temperature" | "liquid_fraction" if th.temperature.len() == s.len() => {
            let (v, title) = if field == "temperature" {
                (th.temperature.clone(), "temperature C")
            } else {
                (th.liquid_fraction.clone(), "liquid fraction")
            };
            let range = if field == "liquid_fraction" {
                (0.0, 1.0)
            } else {
                value_range(&v)
            };
            plain((v, range, title.into()))
        }
        _ => plain(frame_values(field, s, speed_max)),
    }
}

/// Colour range of a field: its finite minimum and maximum ((0, 1) with none, one unit wide when flat).
fn value_range(v: &[f32]) -> (f32, f32) {
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for x in v.iter().filter(|x| x.is_finite()) {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        (lo, lo + 1.0)
    } else {
        (lo, hi)
    }
}

/// Values and range of a mechanical frame field; `speed_max` fixes the speed range.
pub fn frame_values(field: &str, s: &HostState, speed_max: f32) -> (Vec<f32>, (f32, f32), String) {
    let range_of = value_range;
    match field {
        "pressure" => {
            let v = s.pressure();
            let r = range_of(&v);
            (v, r, "pressure Pa".into())
        }
        "von_mises" => {
            let v = s.von_mises();
            let r = range_of(&v);
            (v, r, "von Mises Pa".into())
        }
        "plastic_strain" => {
            let v: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
            let r = range_of(&v);
            (v, r, "plastic strain".into())
        }
        "density" => {
            let r = range_of(&s.rho);
            (s.rho.clone(), r, "density kg/m3".into())
        }
        "material" | "body" => {
            let shift = if field == "body" {
                pword::BODY_SHIFT
            } else {
                0
            };
            let v: Vec<f32> = s
                .pword
                .iter()
                .map(|w| ((w >> shift) & pword::MATERIAL_MASK) as f32)
                .collect();
            let r = range_of(&v);
            (v, r, field.to_string())
        }
        _ => {
            let v: Vec<f32> = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .collect();
            (
                v,
                (0.0, speed_max.max(f32::MIN_POSITIVE)),
                "speed |v| m/s".into(),
            )
        }
    }
}

/// Frame geometry from the initial particles: centre and half-extent of their bounding box.
pub fn frame_spec(
    scene: &Scene,
    bbox: ([f64; 3], [f64; 3]),
    field_title: String,
    range: (f32, f32),
    time: f64,
) -> FrameSpec {
    let (lo, hi) = bbox;
    let center = [
        (0.5 * (lo[0] + hi[0])) as f32,
        (0.5 * (lo[1] + hi[1])) as f32,
        (0.5 * (lo[2] + hi[2])) as f32,
    ];
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max) as f32 * 0.6;
    let dx = scene.discretisation.dx as f32;
    FrameSpec {
        width: scene.output.width,
        height: scene.output.height,
        camera: camera(&scene.output.camera),
        center,
        extent: extent.max(dx),
        slab_half_width: dx,
        radius: 0.5 * dx,
        colour_map: if field_title.starts_with("pressure") || field_title.starts_with("temperature")
        {
            ColourMap::CoolWarm
        } else {
            ColourMap::Viridis
        },
        range,
        title: field_title,
        time_label: format!("t = {:.1} ns", time * 1e9),
        background: [255, 255, 255],
        legend: Vec::new(),
    }
}

/// The bounding box of a set of positions.
pub fn bbox(pos: impl Iterator<Item = [f64; 3]>) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in pos {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Everything one frame is drawn from.
pub struct FrameInput<'a> {
    pub scene: &'a Scene,
    /// Bounding box of the initial particles (the frame geometry).
    pub box0: ([f64; 3], [f64; 3]),
    pub state: &'a HostState,
    pub thermal: &'a ThermalFields,
    pub field: &'a str,
    pub speed_max: f32,
    pub time: f64,
    /// Time of the droplet's first contact, s: the time stamp then also gives the time since it.
    pub contact: Option<f64>,
}

/// Renders one frame coloured by `frame.field` and writes it to `path` (whole or absent).
pub fn render_frame(
    r: &Renderer,
    ctx: &GpuContext,
    frame: &FrameInput,
    path: &Path,
) -> Result<(), String> {
    let s = frame.state;
    let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let fc = frame_colouring(
        frame.field,
        s,
        frame.thermal,
        frame.speed_max,
        frame.scene.discretisation.dx,
    );
    let mut spec = frame_spec(frame.scene, frame.box0, fc.title, fc.range, frame.time);
    spec.legend = fc.legend;
    if let Some(tc) = frame.contact.filter(|tc| frame.time >= *tc) {
        spec.time_label = format!(
            "t = {:.1} ns, {:.1} ns after contact",
            frame.time * 1e9,
            (frame.time - tc) * 1e9
        );
    }
    let colours = ParticleColours {
        values: &fc.values,
        explicit: fc.explicit.as_deref(),
    };
    let img = r
        .render(&ctx.device, &ctx.queue, &pos, &colours, &spec)
        .map_err(|e| e.to_string())?;
    crate::render::save_png(&img, path).map_err(|e| e.to_string())
}

struct Outputs {
    dir: PathBuf,
    pvd: PvdWriter,
    csv: CsvLog,
    renderer: Option<Renderer>,
    index: usize,
}

/// Runs a scene to its end time, writing everything under `out`.
pub fn run_scene(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, SimError> {
    let t0 = Instant::now();
    let io = |e: std::io::Error| SimError::Output(e.to_string());
    std::fs::create_dir_all(out).map_err(io)?;
    crate::output::write_atomic(&out.join("scene.toml"), scene.to_toml_string().as_bytes())
        .map_err(io)?;
    let mut sim = Simulation::new(ctx.clone(), scene)?;
    let scene = sim.scene.clone();
    let adapter = AdapterInfo {
        name: ctx.summary.name.clone(),
        backend: ctx.summary.backend.clone(),
    };
    let box0 = bbox(sim.particles.pos.iter().copied());
    let speed_max = sim
        .particles
        .vel
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max) as f32;
    let mut outs = Outputs {
        dir: out.to_path_buf(),
        pvd: PvdWriter::new(out.join("particles.pvd")),
        csv: CsvLog::new(
            out.join("diagnostics.csv"),
            CSV_HEADER.iter().map(|s| s.to_string()).collect(),
        ),
        renderer: if scene.output.frames {
            Some(Renderer::new(&ctx.device).map_err(|e| SimError::Output(e.to_string()))?)
        } else {
            None
        },
        index: 0,
    };
    let n = sim.particles.len();
    let mut warnings: Vec<String> = Vec::new();
    let mut summary = RunSummary {
        scene: scene.name.clone(),
        adapter,
        particles: n,
        steps: 0,
        steps_encoded: 0,
        t_end_s: 0.0,
        wall_s: 0.0,
        particle_steps_per_s: 0.0,
        conservation: Conservation::default(),
        dissipation: Dissipation::default(),
        schedule: sim.features,
        splat: None,
        final_totals: sim.initial.clone(),
        outputs: 0,
        operators: Some(crate::diagnostics::evaluate(&mut sim.engine)?),
        warnings: Vec::new(),
        status: "running".into(),
        stop_reason: "t_end".into(),
    };
    let state0 = sim.read_state()?;
    let emit = |sim: &Simulation,
                outs: &mut Outputs,
                s: &HostState,
                th: &ThermalFields,
                t: &Totals,
                summary: &mut RunSummary|
     -> Result<(), SimError> {
        let io = |e: std::io::Error| SimError::Output(e.to_string());
        let snap_err = |e: crate::snapshot::SnapshotError| SimError::Output(e.to_string());
        if scene.output.snapshots {
            let name = snapshot_name(outs.index);
            write_snapshot(&outs.dir.join("particles").join(&name), s, th).map_err(snap_err)?;
            outs.pvd
                .add(t.time, &format!("particles/{name}"))
                .map_err(io)?;
        }
        if let Some(r) = &outs.renderer {
            let fields = std::iter::once(&scene.output.frame_field)
                .chain(&scene.output.extra_frame_fields)
                .enumerate();
            for (k, field) in fields {
                let dir = if k == 0 {
                    outs.dir.join("frames")
                } else {
                    outs.dir.join(format!("frames_{field}"))
                };
                let frame = FrameInput {
                    scene: &scene,
                    box0,
                    state: s,
                    thermal: th,
                    field,
                    speed_max,
                    time: t.time,
                    contact: summary.splat.as_ref().and_then(|sp| sp.first_contact_s),
                };
                render_frame(r, &ctx, &frame, &dir.join(frame_name(outs.index)))
                    .map_err(SimError::Output)?;
            }
        }
        outs.index += 1;
        summary.outputs = outs.index;
        summary.steps = t.step;
        summary.steps_encoded = sim.encoded_steps;
        summary.t_end_s = t.time;
        summary.conservation = conservation(sim, t);
        summary.dissipation = dissipation(sim, t);
        summary.final_totals = t.clone();
        crate::output::write_json(&outs.dir.join("run.json"), &summary).map_err(io)?;
        Ok(())
    };
    let t_init = sim.initial.clone();
    let th0 = ThermalFields::of(&sim, &state0);
    let mut tracker = SplatTracker::new(&sim, &state0);
    if let Some(tr) = tracker.as_mut() {
        tr.update(&t_init, Some(Geometry::of(&state0)));
        summary.splat = Some(tr.summary.clone());
    }
    outs.csv
        .push(&csv_row(&sim, &t_init, summary.splat.as_ref()))
        .map_err(|e| SimError::Output(e.to_string()))?;
    emit(&sim, &mut outs, &state0, &th0, &t_init, &mut summary)?;
    // Body 0's particles: the spread radius of the totals.
    let body0: Vec<bool> = state0
        .pword
        .iter()
        .map(|w| w >> pword::BODY_SHIFT == 0)
        .collect();
    // The spread radius of the last analysis (the totals of batches between analyses repeat it).
    let mut spread_radius = t_init.spread_radius;
    let mut next_analysis = scene.run.analysis_interval;
    // Output times after the first contact, scheduled once it is known.
    let mut after_contact: Vec<f64> = Vec::new();
    let mut contact_scheduled = false;
    let mut t_end = scene.run.t_end;
    let interval = if scene.run.output_interval > 0.0 {
        scene.run.output_interval
    } else {
        t_end.max(f64::MIN_POSITIVE)
    };
    let mut k = 1u64;
    // The state of the last output: the full state is read only at outputs (the last good one written on a
    // failure).
    let mut last_good = state0;
    let wall0 = Instant::now();
    let result: Result<(), SimError> = loop {
        // The GPU keeps time in f32 (Kahan pair): "reached" means within TIME_MATCH_REL of the stop.
        if summary.t_end_s >= t_end * (1.0 - TIME_MATCH_REL) || t_end <= 0.0 {
            break Ok(());
        }
        let steps_before = summary.steps;
        let regular = (k as f64 * interval).min(t_end);
        let extra = after_contact.first().copied().filter(|t| *t < regular);
        let t_stop = match extra {
            Some(t) => {
                after_contact.remove(0);
                t
            }
            None => {
                k += 1;
                regular
            }
        };
        // Batches of readback_interval steps up to the next output: the totals (reduced on the GPU where it can)
        // for a diagnostics row and the conservation checks after every batch, the splat geometry at the analysis
        // readbacks, and the full state for the snapshot and frame at the output time.
        let batch_result: Result<(), SimError> = loop {
            let (step, reached) = match sim.step_batch(t_stop.min(t_end)) {
                Ok(x) => x,
                Err(e) => break Err(e),
            };
            // Without GPU totals (no f64) the host reduces a full readback of every batch.
            let (mut t, mut full) = match sim.gpu_totals_at(&step, spread_radius) {
                Ok(Some(t)) => (t, None),
                Ok(None) => match sim.read_state() {
                    Ok(s) => (sim.totals(&s), Some(s)),
                    Err(e) => break Err(e.into()),
                },
                Err(e) => break Err(e),
            };
            if let Some(tr) = tracker.as_mut() {
                tr.update_probes(&t);
                if !contact_scheduled {
                    if let Some(tc) = tr.summary.first_contact_s {
                        contact_scheduled = true;
                        after_contact = scene
                            .output
                            .after_contact
                            .iter()
                            .map(|d| tc + d)
                            .filter(|t| *t > step.time() && *t < t_end)
                            .collect();
                        after_contact.sort_by(|a, b| a.total_cmp(b));
                    }
                }
                if let (Some(d), Some(ts)) = (
                    scene.run.stop_after_solidification,
                    tr.summary.first_solidification_s,
                ) {
                    // Stop a set time after the first solidification (not before the current time).
                    let stop = (ts + d).max(step.time());
                    if stop < t_end {
                        t_end = stop;
                        summary.stop_reason = format!(
                            "{d:e} s after the first solidification (run.stop_after_solidification)"
                        );
                    }
                }
                if let Some(f) = scene.run.stop_when_solidified {
                    let solid = tr.summary.figures.solidified_fraction;
                    if solid >= f && step.time() < t_end {
                        t_end = step.time();
                        summary.stop_reason = format!(
                            "solidified: {solid:.4} of the droplet's mass at t = {:.6e} s \
                             (run.stop_when_solidified = {f})",
                            step.time()
                        );
                    }
                }
            }
            let reached = reached || step.time() >= t_end * (1.0 - TIME_MATCH_REL);
            if reached && full.is_none() {
                match sim.read_state() {
                    Ok(s) => full = Some(s),
                    Err(e) => break Err(e.into()),
                }
            }
            // The geometry: from the full state where it was read, else at the analysis times.
            let analyse = full.is_some() || step.time() >= next_analysis * (1.0 - TIME_MATCH_REL);
            if analyse {
                let lean;
                let g = match &full {
                    Some(s) => Geometry::of(s),
                    None => {
                        lean = match sim.read_geometry() {
                            Ok(g) => g,
                            Err(e) => break Err(e.into()),
                        };
                        Geometry {
                            pos: &lean.0,
                            vol: &lean.1,
                            vel: &lean.2,
                        }
                    }
                };
                spread_radius = crate::sim::spread_radius_of(g.pos, &body0);
                t.spread_radius = spread_radius;
                if let Some(tr) = tracker.as_mut() {
                    tr.update_geometry(step.time(), g);
                }
                while next_analysis <= step.time() * (1.0 + TIME_MATCH_REL) {
                    if scene.run.analysis_interval <= 0.0 {
                        next_analysis = step.time();
                        break;
                    }
                    next_analysis += scene.run.analysis_interval;
                }
            }
            if let Some(tr) = tracker.as_ref() {
                summary.splat = Some(tr.summary.clone());
            }
            let c = conservation(&sim, &t);
            let tol = &scene.conservation;
            if opts.progress {
                let el = wall0.elapsed().as_secs_f64();
                let frac = (step.time() / t_end).clamp(1e-12, 1.0);
                eprint!(
                    "\r  t = {:8.3} ns / {:.1} ns  step {:7}  {:6.1} steps/s  ETA {:6.0} s  energy error {:.2e} KE0   ",
                    step.time() * 1e9,
                    t_end * 1e9,
                    step.steps,
                    step.steps as f64 / el.max(1e-9),
                    el * (1.0 - frac) / frac,
                    c.energy_error_rel_kinetic
                );
                let _ = std::io::stderr().flush();
            }
            if c.energy_error_rel_kinetic > tol.energy_runaway {
                // The fastest particle names the runaway: its velocities are read only now.
                let vel = match &full {
                    Some(s) => s.vel.clone(),
                    None => sim.engine.field::<4>("vel").unwrap_or_default(),
                };
                let (particle, speed) = vel
                    .iter()
                    .map(|v| ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) as f64).sqrt())
                    .enumerate()
                    .fold(
                        (0, 0.0),
                        |best, (i, v)| if v > best.1 { (i, v) } else { best },
                    );
                break Err(SimError::Runaway {
                    step: t.step,
                    time: t.time,
                    error: c.energy_error_rel_kinetic,
                    limit: tol.energy_runaway,
                    particle,
                    speed,
                });
            }
            let mut violation = None;
            if c.momentum_drift_rel > tol.momentum_tolerance {
                violation = Some((
                    "momentum drift",
                    c.momentum_drift_rel,
                    tol.momentum_tolerance,
                ));
            }
            if c.energy_error_rel_kinetic > tol.energy_tolerance {
                violation = Some((
                    "energy error / KE0",
                    c.energy_error_rel_kinetic,
                    tol.energy_tolerance,
                ));
            }
            if let Some((what, value, tol_v)) = violation {
                if scene.conservation.stop_on_violation {
                    break Err(SimError::Conservation {
                        step: t.step,
                        time: t.time,
                        what,
                        value,
                        tol: tol_v,
                    });
                }
                let msg = format!("{what} {value:.3e} exceeds {tol_v:.3e}");
                if !warnings
                    .iter()
                    .any(|w| w.starts_with(&msg[..msg.find(' ').unwrap_or(0)]))
                {
                    eprintln!("\nwarning: {msg} at t = {:.3e} s", t.time);
                    warnings.push(format!("{msg} at t = {:.3e} s", t.time));
                }
            }
            if t.outside > 0 && !warnings.iter().any(|w| w.contains("outside the region")) {
                warnings.push(format!(
                    "{} particles outside the region of interest at t = {:.3e} s",
                    t.outside, t.time
                ));
            }
            if let Err(e) = outs.csv.push(&csv_row(&sim, &t, summary.splat.as_ref())) {
                break Err(SimError::Output(e.to_string()));
            }
            // `full` holds the state whenever `reached` (read above).
            if let (true, Some(s)) = (reached, full) {
                let th = ThermalFields::of(&sim, &s);
                if let Err(e) = emit(&sim, &mut outs, &s, &th, &t, &mut summary) {
                    break Err(e);
                }
                last_good = s;
                break Ok(());
            }
        };
        if let Err(e) = batch_result {
            break Err(e);
        }
        if summary.steps == steps_before && summary.t_end_s < t_stop * (1.0 - TIME_MATCH_REL) {
            break Err(SimError::Output(format!(
                "no progress at t = {:.6e} s (stop {t_stop:.6e} s)",
                summary.t_end_s
            )));
        }
    };
    if opts.progress {
        eprintln!();
    }
    summary.wall_s = t0.elapsed().as_secs_f64();
    summary.steps_encoded = sim.encoded_steps;
    let sim_wall = wall0.elapsed().as_secs_f64().max(1e-9);
    summary.particle_steps_per_s = summary.steps as f64 * n as f64 / sim_wall;
    summary.warnings = warnings;
    match result {
        Ok(()) => {
            summary.status = "completed".into();
            crate::output::write_json(&out.join("run.json"), &summary).map_err(io)?;
            Ok(summary)
        }
        Err(e) => {
            // The last good state is written as its own snapshot, then the run stops with the reason.
            let name = format!("last_good_{}", snapshot_name(outs.index));
            let th = ThermalFields::of(&sim, &last_good);
            write_snapshot(&out.join("particles").join(&name), &last_good, &th)
                .map_err(|e| SimError::Output(e.to_string()))?;
            summary.status = format!("stopped: {e}");
            summary.stop_reason = "error (see status)".into();
            crate::output::write_json(&out.join("run.json"), &summary).map_err(io)?;
            Err(e)
        }
    }
}

/// `splat render DIR`: re-renders `frames/` from the snapshots listed in `DIR/particles.pvd`, using the scene
/// copy `DIR/scene.toml` for the frame geometry; `field` and `camera` override the scene's `[output]`.
pub fn render_dir(
    ctx: &GpuContext,
    dir: &Path,
    field: Option<&str>,
    camera_name: Option<&str>,
) -> Result<usize, String> {
    let mut scene = Scene::from_file(&dir.join("scene.toml")).map_err(|e| e.to_string())?;
    if let Some(f) = field {
        if !crate::scene::FRAME_FIELDS.contains(&f) {
            return Err(format!(
                "unknown field `{f}`; one of {}",
                crate::scene::FRAME_FIELDS.join(", ")
            ));
        }
        scene.output.frame_field = f.to_string();
    }
    if let Some(c) = camera_name {
        if !crate::scene::CAMERAS.contains(&c) {
            return Err(format!(
                "unknown camera `{c}`; one of {}",
                crate::scene::CAMERAS.join(", ")
            ));
        }
        scene.output.camera = c.to_string();
    }
    let entries =
        crate::snapshot::read_pvd(&dir.join("particles.pvd")).map_err(|e| e.to_string())?;
    if entries.is_empty() {
        return Err(format!(
            "{} lists no snapshots",
            dir.join("particles.pvd").display()
        ));
    }
    let renderer = Renderer::new(&ctx.device).map_err(|e| e.to_string())?;
    let mut box0 = None;
    let mut speed_max = 0.0f32;
    for (k, (time, file)) in entries.iter().enumerate() {
        let data =
            crate::snapshot::read_vtp(&dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
        let (s, th) = host_state_from_vtp(&data).map_err(|e| format!("{file}: {e}"))?;
        if box0.is_none() {
            box0 = Some(bbox(
                s.pos
                    .iter()
                    .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]),
            ));
            speed_max = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .fold(0.0, f32::max);
        }
        let frame = FrameInput {
            scene: &scene,
            box0: box0.unwrap_or_default(),
            state: &s,
            thermal: &th,
            field: &scene.output.frame_field,
            speed_max,
            time: *time,
            contact: None,
        };
        render_frame(
            &renderer,
            ctx,
            &frame,
            &dir.join("frames").join(frame_name(k)),
        )?;
    }
    Ok(entries.len())
}

fn host_state_from_vtp(d: &crate::snapshot::VtpData) -> Result<(HostState, ThermalFields), String> {
    use crate::snapshot::ArrayData;
    let n = d.points.len();
    let f32s = |name: &str, comps: usize| -> Result<Vec<f32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::F32 { components, values }) if *components == comps => {
                Ok(values.clone())
            }
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let u32s = |name: &str| -> Result<Vec<u32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::U32(v)) => Ok(v.clone()),
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let vel = f32s("velocity", 3)?;
    let rho = f32s("density", 1)?;
    let pressure = f32s("pressure", 1)?;
    let vm = f32s("von_mises", 1)?;
    let eps = f32s("plastic_strain", 1)?;
    let material = u32s("material")?;
    let body = u32s("body")?;
    // Thermal fields and the phase history (absent in snapshots of runs without them).
    let phase = u32s("phase").unwrap_or_else(|_| vec![crate::sim::PHASE_NEVER_MELTED; n]);
    let th = ThermalFields {
        temperature: f32s("temperature", 1).unwrap_or_default(),
        liquid_fraction: f32s("liquid_fraction", 1).unwrap_or_default(),
    };
    let phase_bits = |p: u32| match p {
        crate::sim::PHASE_MELT => pword::LIQUID | pword::MELTED,
        crate::sim::PHASE_SOLIDIFIED => pword::MELTED,
        _ => 0,
    };
    let state = HostState {
        step: Default::default(),
        pos: d.points.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect(),
        vel: vel.chunks(3).map(|v| [v[0], v[1], v[2], 0.0]).collect(),
        acc: vec![[0.0; 4]; n],
        rho,
        vol: vec![0.0; n],
        mass: vec![0.0; n],
        energy: vec![[0.0; 4]; n],
        // A deviator with the snapshot's von Mises stress (uniaxial form) and plastic strain.
        dev: vm
            .iter()
            .zip(&eps)
            .map(|(v, e)| [2.0 * v / 3.0, -v / 3.0, -v / 3.0, 0.0, 0.0, 0.0, *e, 0.0])
            .collect(),
        pword: material
            .iter()
            .zip(&body)
            .zip(&phase)
            .map(|((m, b), p)| {
                (m & pword::MATERIAL_MASK) | (b << pword::BODY_SHIFT) | phase_bits(*p)
            })
            .collect(),
        heat: f32s("solidification_time", 1)
            .map(|t| t.iter().map(|t| [0.0, 0.0, 0.0, *t]).collect())
            .unwrap_or_else(|_| vec![[0.0, 0.0, 0.0, -1.0]; n]),
        impulse: vec![[0.0; 4]; n],
        ang_impulse: vec![[0.0; 4]; n],
        energy2: vec![[0.0; 4]; n],
        f_c: vec![[0.0; 4]; n],
        pressure,
    };
    Ok((state, th))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(points: &[([f32; 3], u32, f32)]) -> HostState {
        let n = points.len();
        HostState {
            pos: points
                .iter()
                .map(|(p, _, _)| [p[0], p[1], p[2], 0.0])
                .collect(),
            pword: points
                .iter()
                .map(|(_, phase, _)| match *phase {
                    crate::sim::PHASE_MELT => pword::LIQUID | pword::MELTED,
                    crate::sim::PHASE_SOLIDIFIED => pword::MELTED,
                    _ => 0,
                })
                .collect(),
            heat: points.iter().map(|(_, _, t)| [0.0, 0.0, 0.0, *t]).collect(),
            vel: vec![[0.0; 4]; n],
            ..Default::default()
        }
    }

    #[test]
    fn column_thickness_is_the_droplet_span_plus_dx() {
        let dx = 1.0;
        let s = state(&[
            // Column (0, 0): droplet material at z = 0, 1, 2 over a substrate particle at z = -1.
            ([0.5, 0.5, 0.0], crate::sim::PHASE_SOLIDIFIED, 1e-9),
            ([0.5, 0.5, 1.0], crate::sim::PHASE_SOLIDIFIED, 2e-9),
            ([0.5, 0.5, 2.0], crate::sim::PHASE_MELT, -1.0),
            ([0.5, 0.5, -1.0], crate::sim::PHASE_NEVER_MELTED, -1.0),
            // Column (3, 0): one particle.
            ([3.2, 0.1, 0.0], crate::sim::PHASE_SOLIDIFIED, 4e-9),
        ]);
        let t = column_thickness(&s, dx);
        assert_eq!(&t[..3], &[3.0, 3.0, 3.0]);
        assert_eq!(t[4], 1.0);
        let fc = frame_colouring(
            "solidification_time",
            &s,
            &ThermalFields::default(),
            1.0,
            dx,
        );
        let c = fc.explicit.unwrap();
        assert_eq!(c[0], ColourMap::Viridis.sample(0.0), "earliest frozen");
        assert_eq!(c[4], ColourMap::Viridis.sample(1.0), "latest frozen");
        assert_eq!(c[2], PHASE_COLOURS[0], "melt");
        assert_eq!(c[3], UNCOVERED_COLOUR, "never melted");
        assert_eq!(fc.legend[0].0, "1.0 ns");
        assert_eq!(fc.legend[1].0, "4.0 ns");
    }
}
