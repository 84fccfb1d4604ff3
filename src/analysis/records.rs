//! The records of a run: what `run.json` holds (the summary, its conservation and its energy budget), the rows of
//! `diagnostics.csv`, and the figures both take from the totals. The run loop writes them, checkpoints keep them,
//! studies and sweeps read them.

use crate::analysis::surface::Surfaces;
use crate::analysis::tracker::SplatSummary;
use crate::sim::{Simulation, Totals};

/// What a run produced; also the body of `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub adapter: AdapterInfo,
    /// The headline error: |E - E0| / KE0 at the last readback (as `conservation.energy_error_rel_kinetic`; the
    /// energy goal is 1e-3 of it).
    pub energy_error_rel_kinetic: f64,
    /// Particle spacing dx and smoothing length h, m.
    pub dx_m: f64,
    pub h_m: f64,
    pub particles: usize,
    /// Particles per body, in the scene's order.
    pub bodies: Vec<BodyCount>,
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
    /// Splat analytics (scenes with a droplet and a substrate; definitions in `crate::analysis::splat` and docs/outputs.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub splat: Option<SplatSummary>,
    pub final_totals: Totals,
    pub outputs: usize,
    /// Operator diagnostics at t = 0 (neighbours, conditioning, fallbacks, linear reproduction).
    pub operators: Option<crate::analysis::diagnostics::OperatorDiagnostics>,
    /// Warnings raised on the way (tolerances exceeded, particles outside the region of interest).
    pub warnings: Vec<String>,
    pub status: String,
    /// Why a completed run ended: "t_end", or what stopped it first (`run.stop_when_solidified`,
    /// `run.stop_after_solidification`).
    pub stop_reason: String,
    /// The surface reconstructions (`output.surface.meshes` or `output.frame_style = "surface"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<SurfaceStats>,
    /// Symmetry planes (`[[symmetry]]`): what the figures speak of.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub symmetry: Option<SymmetrySummary>,
    /// Bytes of the GPU buffers the run's engine holds (`Engine::memory_bytes`).
    pub gpu_bytes: u64,
    /// Extremes over every readback so far, where the end-of-run figures could hide a transient.
    pub history: History,
}

/// run.json `history`: extremes over every row of `diagnostics.csv` (one per readback, kept across resumes).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct History {
    /// Largest |E - E0| / KE0 at any readback (NaN when a readback had a non-finite energy).
    pub energy_error_max_rel_kinetic: f64,
    /// Most particles on the plain-kernel fallback path per correction (averaged over a batch) at any readback.
    pub fallback_max: f64,
    /// The rows of `diagnostics.csv` these figures cover.
    pub rows: usize,
}

/// The [`History`] of the diagnostics rows `rows` (formatted as [`csv_row`] writes them, in [`CSV_HEADER`]'s
/// columns).
pub fn history(rows: &[String]) -> History {
    let column = |name: &str| {
        CSV_HEADER
            .iter()
            .position(|h| *h == name)
            .expect("a diagnostics column")
    };
    let (energy, fallback) = (column("energy_error_rel_kinetic"), column("fallback"));
    let cell = |cells: &[&str], k: usize| cells.get(k).and_then(|c| c.parse::<f64>().ok());
    let mut h = History::default();
    let mut non_finite = false;
    for row in rows {
        let cells: Vec<&str> = row.split(',').collect();
        match cell(&cells, energy) {
            Some(e) if e.is_finite() => {
                h.energy_error_max_rel_kinetic = h.energy_error_max_rel_kinetic.max(e.abs())
            }
            _ => non_finite = true,
        }
        if let Some(f) = cell(&cells, fallback) {
            h.fallback_max = h.fallback_max.max(f);
        }
        h.rows += 1;
    }
    if non_finite {
        h.energy_error_max_rel_kinetic = f64::NAN;
    }
    h
}

/// run.json `symmetry`: the planes, and which figures are of the mirrored whole.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SymmetrySummary {
    pub planes: Vec<crate::symmetry::SymmetryPlane>,
    /// Copies of the computed part in the whole (2^planes).
    pub multiplicity: usize,
    /// What is of the whole and what of the computed part.
    pub note: &'static str,
}

/// run.json `symmetry.note`.
pub const SYMMETRY_NOTE: &str = "splat figures, momentum and angular momentum are of the mirrored whole; \
    particles, energies, dissipation and snapshots are of the computed part (the whole holds `multiplicity` \
    times its energies; relative energy errors are the same)";

/// What the surface reconstructions cost and gave (run.json `surface`).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SurfaceStats {
    /// Outputs whose surfaces were reconstructed.
    pub reconstructions: usize,
    /// Wall-clock time of all of them, s (splashsurf on the CPU, all cores), and per reconstruction.
    pub seconds: f64,
    pub seconds_per_reconstruction: f64,
    /// Vertices and triangles of the last one, all bodies.
    pub vertices: usize,
    pub triangles: usize,
}

impl SurfaceStats {
    /// Adds one reconstruction.
    pub fn add(&mut self, sf: &Surfaces) {
        self.reconstructions += 1;
        self.seconds += sf.seconds;
        self.seconds_per_reconstruction = self.seconds / self.reconstructions as f64;
        (self.vertices, self.triangles) = sf.counts();
    }
}

/// One body's particles in `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BodyCount {
    pub name: String,
    pub particles: usize,
    /// Of them, clamped (fixed) particles.
    pub fixed: usize,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub backend: String,
}

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Conservation {
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    /// |E - E0| / |E0|.
    pub energy_error_rel_total: f64,
    /// |E - E0| / KE0.
    pub energy_error_rel_kinetic: f64,
    /// Shadow energy error / KE0 (docs/method.md section 5).
    pub shadow_error_rel_kinetic: f64,
    /// (integrated stored - closed-form stored) / KE0.
    pub stored_energy_gap_rel_kinetic: f64,
    /// Error of the conducted heat (sum m H_c + heat absorbed by held particles) relative to sum m |H_c| at
    /// t = 0: conduction moves heat and makes none.
    pub heat_error_rel: f64,
}

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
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
    "splat_thickness_particles",
];

/// The conservation figures of the totals `t`.
pub fn conservation(sim: &Simulation, t: &Totals) -> Conservation {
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

/// The dissipation figures of the totals `t` (fractions of KE0).
pub fn dissipation(sim: &Simulation, t: &Totals) -> Dissipation {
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

/// One row of `diagnostics.csv` ([`CSV_HEADER`]).
pub fn csv_row(sim: &Simulation, t: &Totals, splat: Option<&SplatSummary>) -> Vec<f64> {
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
        splat.map_or(f64::NAN, |sp| sp.figures.thickness_particles),
    ])
    .collect()
}

/// The summary's figures of the totals `t`: steps, time, conservation, dissipation.
pub fn record_totals(summary: &mut RunSummary, sim: &Simulation, t: &Totals) {
    summary.steps = t.step;
    summary.steps_encoded = sim.encoded_steps;
    summary.t_end_s = t.time;
    summary.conservation = conservation(sim, t);
    summary.energy_error_rel_kinetic = summary.conservation.energy_error_rel_kinetic;
    summary.dissipation = dissipation(sim, t);
    summary.final_totals = t.clone();
}
