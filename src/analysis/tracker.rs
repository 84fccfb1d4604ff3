//! The splat tracker: the droplet's contact, spread, height, thickness, solidification and fragments over a run,
//! from the GPU's totals at every readback and the particle geometry at the analyses (`run.json` `splat`).

use crate::gpu::layout::pword;
use crate::sim::{HostState, Simulation, Totals};

/// The `splat` section of `run.json`: time series figures at the last readback plus their extremes.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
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
    pub figures: crate::analysis::splat::SplatFigures,
    pub max_spread_factor: f64,
    pub max_spread_factor_time_s: f64,
    pub max_fragments: usize,
    /// Peak temperature of the substrate over the run so far, deg C.
    pub peak_substrate_temperature_c: Option<f64>,
    /// Droplet particles that have solidified (liquid at some time, solid now).
    pub solidified_particles: usize,
    /// The fragments at every analysis of the run (`run.analysis_interval`), in time order.
    pub fragment_history: Vec<FragmentRecord>,
    /// The first analysis at which the splat, in contact, was thinner than
    /// [`crate::analysis::resolution::MIN_PARTICLES_ACROSS_FILM`] particles (`figures.thickness_particles`), s: from then on
    /// its figures depend on dx. None while it never was.
    #[serde(default)]
    pub thin_film_since_s: Option<f64>,
}

/// The warning of a splat in contact that has become thinner than
/// [`crate::analysis::resolution::MIN_PARTICLES_ACROSS_FILM`] particles, once per run: at the first analysis where it is
/// (`sm.thin_film_since_s` records when, and a later analysis, or a resumed run, finds it set). `dx` in m, `time`
/// in s; the figures are the analysis's.
pub fn thin_film_check(sm: &mut SplatSummary, time: f64, dx: f64) -> Option<String> {
    let f = &sm.figures;
    let thin = f.in_contact
        && f.splat_particles > 0
        && f.thickness_particles < crate::analysis::resolution::MIN_PARTICLES_ACROSS_FILM;
    if !thin || sm.thin_film_since_s.is_some() {
        return None;
    }
    sm.thin_film_since_s = Some(time);
    Some(crate::analysis::resolution::thin_film_warning(
        time,
        f.thickness_m,
        f.thickness_particles,
        dx,
    ))
}

/// The fragments at one analysis: count, mass fraction, size distribution and speeds.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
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
    /// Stand-ins for the thermal slices of [`crate::analysis::splat::SplatInput`]: the tracker takes only the geometry
    /// from `splat_figures`, and the thermal figures (solidified fraction and volume, substrate temperature) from
    /// the GPU's totals.
    unused_thermal: Vec<f32>,
    dx: f64,
    last_gap: Option<(f64, f64)>,
    /// z of the substrate's highest particle at t = 0, m (the height reference).
    substrate_top: f64,
    /// The droplet's solidified volume at the last totals, m^3.
    solid_volume: f64,
    /// The spread factors of the last [`SPREAD_HOLD_ANALYSES`] analyses.
    spread_window: Vec<f64>,
    /// Symmetry planes: the figures are those of the mirrored whole ([`crate::symmetry`]).
    planes: crate::symmetry::Planes,
    /// Warnings raised by the last updates, for the run to emit ([`Self::take_warnings`]).
    warnings: Vec<String>,
}

/// The mirrored whole of a state's geometry (every particle and its images), for the splat figures of a scene with
/// symmetry planes.
struct Unfolded {
    pos: Vec<[f32; 4]>,
    vol: Vec<f32>,
    vel: Vec<[f32; 4]>,
    mass: Vec<f32>,
    droplet: Vec<bool>,
    substrate: Vec<bool>,
    thermal: Vec<f32>,
}

impl Unfolded {
    fn new(t: &SplatTracker, g: &Geometry) -> Self {
        let planes = &t.planes;
        let f64s = |p: &[f32; 4]| [p[0] as f64, p[1] as f64, p[2] as f64];
        let f32s = |x: [f64; 3], w: f32| [x[0] as f32, x[1] as f32, x[2] as f32, w];
        let mut pos = Vec::new();
        let mut vel = Vec::new();
        for m in planes.images() {
            pos.extend(
                g.pos
                    .iter()
                    .map(|p| f32s(planes.reflect_point(m, f64s(p)), p[3])),
            );
            vel.extend(
                g.vel
                    .iter()
                    .map(|v| f32s(crate::symmetry::Planes::reflect_vector(m, f64s(v)), v[3])),
            );
        }
        Unfolded {
            thermal: vec![0.0; pos.len()],
            pos,
            vel,
            vol: planes.unfold_values(g.vol),
            mass: planes.unfold_values(&t.mass),
            droplet: planes.unfold_values(&t.droplet),
            substrate: planes.unfold_values(&t.substrate),
        }
    }
}

/// Analyses over which `max_spread_factor` must hold: it is the largest minimum of the spread factor over this
/// many consecutive analyses (a one-analysis spike of r_max from a stray particle is not a spread).
pub const SPREAD_HOLD_ANALYSES: usize = 3;

/// Pushes `v` into the window of the last [`SPREAD_HOLD_ANALYSES`] values and returns the window's minimum: the
/// value held over them.
fn hold(window: &mut Vec<f64>, v: f64) -> f64 {
    window.push(v);
    if window.len() > SPREAD_HOLD_ANALYSES {
        window.remove(0);
    }
    window.iter().copied().fold(f64::INFINITY, f64::min)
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
        let planes = crate::symmetry::Planes::new(&sim.scene.symmetry);
        // The whole droplet's volume: the computed part's times its copies.
        let v: f64 = planes.multiplicity() as f64
            * (0..s.len())
                .filter(|&i| droplet[i])
                .map(|i| s.vol[i] as f64)
                .sum::<f64>();
        let dx = sim.scene.discretisation.dx;
        let substrate_top = (0..s.len())
            .filter(|&i| substrate[i])
            .map(|i| s.pos[i][2] as f64)
            .fold(f64::MIN, f64::max);
        Some(Self {
            summary: SplatSummary {
                droplet_diameter_m: (6.0 * v / std::f64::consts::PI).cbrt(),
                link_distance_m: crate::analysis::splat::DEFAULT_LINK_DISTANCE_DX * dx,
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
            spread_window: Vec::new(),
            planes,
            warnings: Vec::new(),
        })
    }

    /// What changes over a run (a checkpoint keeps it).
    pub fn state(&self) -> TrackerState {
        TrackerState {
            summary: self.summary.clone(),
            last_gap: self.last_gap,
            solid_volume: self.solid_volume,
            spread_window: self.spread_window.clone(),
        }
    }

    /// Continues from a checkpoint's [`Self::state`].
    pub fn restore(&mut self, st: TrackerState) {
        self.summary = st.summary;
        self.last_gap = st.last_gap;
        self.solid_volume = st.solid_volume;
        self.spread_window = st.spread_window;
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
    /// solidification, the substrate's temperature; as [`crate::analysis::splat::splat_figures`] defines them.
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
        let copies = self.planes.multiplicity();
        self.solid_volume = copies as f64 * t.droplet_solid_volume;
        f.frozen_layer_thickness_m =
            crate::analysis::splat::frozen_thickness(self.solid_volume, f.wetted_area_m2);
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
        sm.solidified_particles = t.solidified_particles * copies;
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
    /// With symmetry planes, of the mirrored whole.
    pub fn update_geometry(&mut self, time: f64, g: Geometry) {
        let whole = (!self.planes.is_empty()).then(|| Unfolded::new(self, &g));
        let sm = &mut self.summary;
        let input = match &whole {
            None => crate::analysis::splat::SplatInput {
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
            },
            Some(u) => crate::analysis::splat::SplatInput {
                pos: &u.pos,
                mass: &u.mass,
                vol: &u.vol,
                vel: Some(&u.vel),
                droplet: &u.droplet,
                substrate: &u.substrate,
                liquid_fraction: &u.thermal,
                temperature: &u.thermal,
                dx: self.dx,
                droplet_diameter: sm.droplet_diameter_m,
                link_distance: sm.link_distance_m,
                substrate_top: Some(self.substrate_top),
            },
        };
        let g = crate::analysis::splat::splat_figures(&input);
        let f = &mut sm.figures;
        f.spread_diameter_m = g.spread_diameter_m;
        f.spread_factor = g.spread_factor;
        f.height_m = g.height_m;
        f.top_m = g.top_m;
        f.thickness_m = g.thickness_m;
        f.thickness_particles = g.thickness_particles;
        f.fragments = g.fragments;
        f.fragment_mass_fraction = g.fragment_mass_fraction;
        f.splat_particles = g.splat_particles;
        f.contact_particles = g.contact_particles;
        f.contact_columns = g.contact_columns;
        f.wetted_area_m2 = g.wetted_area_m2;
        f.wetted_area_fraction = g.wetted_area_fraction;
        f.frozen_layer_thickness_m =
            crate::analysis::splat::frozen_thickness(self.solid_volume, f.wetted_area_m2);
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
        // The maximum of the spread held over SPREAD_HOLD_ANALYSES analyses: a stray particle that lifts r_max at
        // one analysis only does not set it.
        if g.spread_factor.is_finite() {
            let held = hold(&mut self.spread_window, g.spread_factor);
            if held > sm.max_spread_factor {
                sm.max_spread_factor = held;
                sm.max_spread_factor_time_s = time;
            }
        }
        sm.max_fragments = sm.max_fragments.max(g.fragments);
        if let Some(w) = thin_film_check(sm, time, self.dx) {
            self.warnings.push(w);
        }
    }

    /// The warnings raised since the last call (each is raised once per run).
    pub fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }
}

/// The splat tracker's state that changes over a run (the rest follows from the scene).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrackerState {
    pub summary: SplatSummary,
    pub last_gap: Option<(f64, f64)>,
    pub solid_volume: f64,
    pub spread_window: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A splat summary whose last analysis read `particles` particles through the splat at dx = 6 um.
    fn analysed(sm: &mut SplatSummary, in_contact: bool, particles: f64) {
        let dx = 6e-6;
        sm.figures.in_contact = in_contact;
        sm.figures.splat_particles = 1000;
        sm.figures.thickness_particles = particles;
        sm.figures.thickness_m = particles * dx;
    }

    #[test]
    fn a_thin_splat_in_contact_warns_once() {
        let dx = 6e-6;
        let mut sm = SplatSummary::default();
        let mut raised = Vec::new();
        // (time, in contact, particles through the splat): a thick splat, a thin one in flight (a fragment's
        // view before contact), 3 particles exactly (resolved), then thin in contact twice, thick, thin again.
        for (k, (contact, particles)) in [
            (false, 8.4),
            (false, 1.0),
            (true, 5.0),
            (true, 3.0),
            (true, 2.4),
            (true, 0.6),
            (true, 4.0),
            (true, 0.5),
        ]
        .into_iter()
        .enumerate()
        {
            analysed(&mut sm, contact, particles);
            let t = k as f64 * 1e-8;
            if let Some(w) = thin_film_check(&mut sm, t, dx) {
                raised.push((t, w));
            }
        }
        assert_eq!(raised.len(), 1, "{raised:?}");
        let (t, w) = &raised[0];
        assert_eq!(*t, 4e-8);
        assert_eq!(sm.thin_film_since_s, Some(4e-8));
        assert!(w.contains("14.4 um"), "{w}");
        assert!(w.contains("2.40 particles"), "{w}");
        assert!(w.contains("dx = 6.00 um"), "{w}");
        // A resumed run restores the summary and stays quiet.
        let mut resumed = sm.clone();
        analysed(&mut resumed, true, 0.4);
        assert!(thin_film_check(&mut resumed, 1e-7, dx).is_none());
        // No splat yet (no analysis) or no particle spacing: nothing to warn of.
        let mut empty = SplatSummary::default();
        empty.figures.in_contact = true;
        assert!(thin_film_check(&mut empty, 0.0, dx).is_none());
        analysed(&mut empty, true, f64::NAN);
        assert!(thin_film_check(&mut empty, 0.0, dx).is_none());
    }

    #[test]
    fn a_one_analysis_spike_does_not_set_the_held_spread() {
        let mut w = Vec::new();
        let held: Vec<f64> = [1.0, 1.2, 5.0, 1.25, 1.3, 1.3]
            .iter()
            .map(|v| hold(&mut w, *v))
            .collect();
        let max = held.iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(max, 1.25, "{held:?}");
    }
}
