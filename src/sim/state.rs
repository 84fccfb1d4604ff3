//! What a readback gives: the conservation totals and the host copy of the particle state.

use super::phase_of;
use crate::gpu::layout::{pword, GpuStep};
use crate::scene::Material;

/// Conservation totals of one readback, f64.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Totals {
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub mass: f64,
    /// Linear momentum of the particles plus the impulse absorbed by clamped particles (conserved even with a
    /// fixed base), kg m/s.
    pub momentum: [f64; 3],
    /// Linear momentum of the particles alone, kg m/s.
    pub particle_momentum: [f64; 3],
    /// Angular momentum about the origin plus the angular impulse absorbed by clamped particles, kg m^2/s.
    pub angular_momentum: [f64; 3],
    /// sum m |v|: the scale of momentum drift when the total momentum is near zero.
    pub momentum_scale: f64,
    /// sum m |x| |v|: the same for angular momentum (about the origin).
    pub angular_momentum_scale: f64,
    pub kinetic: f64,
    /// sum m e: all stress power booked (stored + viscous + plastic).
    pub internal: f64,
    /// Dissipated by physical viscosity.
    pub viscous: f64,
    /// Dissipated by plastic work.
    pub plastic: f64,
    /// Dissipated by artificial viscosity.
    pub artificial_viscosity: f64,
    /// Work done against the hourglass restraint: energy stored in the restraint (recoverable, elastic), booked
    /// apart from the heat (it does not enter the enthalpy).
    pub hourglass: f64,
    /// Stored energy removed by density diffusion, booked as heat (a part of `internal`).
    pub density_diffusion: f64,
    /// Work done by the contact forces of separating contacts, booked each step by the contact pass as the kicks
    /// book the hourglass work (in the total): the energy stored in the contact potential plus the friction work.
    pub contact_work: f64,
    /// The contact potential U itself at this state ([`crate::contact`]), J: with frictionless contacts
    /// `contact_work - contact_potential` is the time integration's error alone.
    pub contact_potential: f64,
    /// The heat the Coulomb friction of separating contacts has dissipated, J: a part of `contact_work` (as the
    /// viscous heat is of `internal`), which heats the particles of both sides.
    pub friction_heat: f64,
    /// Heat content of conduction sum m H_c (the enthalpy less the dissipated heat, which `internal` and the
    /// stabilisation terms already count), J; measured from the solid at 0 deg C.
    pub heat: f64,
    /// Heat taken by particles whose temperature is held, J.
    pub heat_absorbed: f64,
    /// sum m |H_c|: the scale of the heat error, J.
    pub heat_scale: f64,
    /// Mass of the droplet bodies and its liquid fraction (mass-weighted).
    pub droplet_mass: f64,
    pub droplet_liquid_fraction: f64,
    /// Largest temperature of a substrate particle, deg C (NaN: no substrate or no heat).
    pub max_substrate_temperature: f64,
    /// Stored mechanical energy, integrated: internal - viscous - plastic.
    pub stored_integrated: f64,
    /// Stored mechanical energy in closed form: sum m e_eos(rho) + sum V s:s / (4G) over solids.
    pub stored_closed_form: f64,
    /// Potential energy of the body force, -sum m b . x.
    pub body_force_potential: f64,
    /// kinetic + internal + artificial viscosity heat + hourglass work + contact work + body-force potential +
    /// heat + heat absorbed.
    pub total: f64,
    /// total - dt^2/8 sum |F|^2 / m (conserved to rounding at fixed dt; docs/method.md section 5).
    pub shadow: f64,
    /// Particles on the fallback path at the last correction.
    pub fallback: u32,
    /// Particles outside the region of interest.
    pub outside: usize,
    /// Lateral extent of body 0 (the droplet): the 98th percentile of the horizontal distance of its particles
    /// from their vertical centroid axis, m (spread factor = this / its initial value).
    pub spread_radius: f64,
    /// Splat probes, reduced with the totals so that a run needs no per-particle readback to see contact and
    /// freezing: the lowest finite droplet z and the highest finite substrate z, m (+inf / -inf when there is
    /// none).
    pub droplet_z_min: f64,
    pub substrate_z_max: f64,
    /// Earliest first solidification of a droplet particle (the time its liquid fraction first fell to the rheology
    /// switch, recorded on the GPU at the step), s; None before any, and always without heat.
    pub first_solidification: Option<f64>,
    /// Droplet particles that were liquid once and are solid now.
    pub solidified_particles: usize,
    /// The droplet's solidified volume sum V (1 - f), m^3.
    pub droplet_solid_volume: f64,
}

impl Totals {
    /// The derived totals from the summed ones: the integrated stored energy, the total and the shadow energy
    /// (`dt_last` the last step's dt, s; `f2m` = sum |F|^2 / m over the free particles).
    pub(crate) fn close(&mut self, dt_last: f64, f2m: f64) {
        self.stored_integrated =
            self.internal - self.viscous - self.plastic - self.density_diffusion;
        self.total = self.kinetic
            + self.internal
            + self.artificial_viscosity
            + self.hourglass
            + self.contact_work
            + self.body_force_potential
            + self.heat
            + self.heat_absorbed;
        self.shadow = self.total - dt_last * dt_last / 8.0 * f2m;
    }
}

/// Percentile of the horizontal radii that defines the spread radius (ignores a few flying fragments).
pub const SPREAD_PERCENTILE: f64 = 0.98;

pub(crate) fn spread_radius(s: &HostState) -> f64 {
    let body0: Vec<bool> = s
        .pword
        .iter()
        .map(|w| w >> pword::BODY_SHIFT == 0)
        .collect();
    spread_radius_of(&s.pos, &body0)
}

/// The spread radius ([`Totals::spread_radius`]) of positions `pos` (caller order), over the particles with
/// `body0[i]` set.
pub fn spread_radius_of(pos: &[[f32; 4]], body0: &[bool]) -> f64 {
    let body0: Vec<usize> = (0..pos.len()).filter(|&i| body0[i]).collect();
    if body0.is_empty() {
        return 0.0;
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for &i in &body0 {
        cx += pos[i][0] as f64 / body0.len() as f64;
        cy += pos[i][1] as f64 / body0.len() as f64;
    }
    let mut r: Vec<f64> = body0
        .iter()
        .map(|&i| ((pos[i][0] as f64 - cx).powi(2) + (pos[i][1] as f64 - cy).powi(2)).sqrt())
        .filter(|r| r.is_finite())
        .collect();
    if r.is_empty() {
        return 0.0;
    }
    r.sort_by(|a, b| a.partial_cmp(b).unwrap());
    r[((r.len() - 1) as f64 * SPREAD_PERCENTILE) as usize]
}

/// Host copy of the particle state (caller order).
#[derive(Debug, Clone, Default)]
pub struct HostState {
    pub step: GpuStep,
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    pub acc: Vec<[f32; 4]>,
    pub rho: Vec<f32>,
    pub vol: Vec<f32>,
    pub mass: Vec<f32>,
    /// (e, q_visc, q_plastic, q_av), J/kg.
    pub energy: Vec<[f32; 4]>,
    /// (sxx, syy, szz, sxy, sxz, syz, eps_p, -), Pa.
    pub dev: Vec<[f32; 8]>,
    pub pword: Vec<u32>,
    /// Pressure p(rho), Pa: sigma = -p I + s.
    pub pressure: Vec<f32>,
    /// Impulse absorbed by clamped particles, N s.
    pub impulse: Vec<[f32; 4]>,
    /// Angular impulse absorbed by clamped particles about the origin, N m s.
    pub ang_impulse: Vec<[f32; 4]>,
    /// (hourglass work, density-diffusion heat, contact work, friction heat), J/kg.
    pub energy2: Vec<[f32; 4]>,
    /// The contact force of separating contacts (xyz, N) and the particle's contact potential (w, J).
    pub f_c: Vec<[f32; 4]>,
    /// (H_c, Kahan remainder, heat absorbed if held, time of first solidification or -1), J/kg, s.
    pub heat: Vec<[f32; 4]>,
}

impl HostState {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Pressure -tr(sigma)/3 = p (s is traceless), Pa.
    pub fn pressure(&self) -> Vec<f32> {
        self.pressure.clone()
    }

    /// sigma_zz = s_zz - p, Pa (the stress as the force pass assembles it, WGSL `sigma_rows`).
    pub fn sigma_zz(&self, i: usize) -> f32 {
        self.dev[i][2] - self.pressure[i]
    }

    /// Specific enthalpy H = H_c + dissipated heat, J/kg (docs/method.md section 3; WGSL `enthalpy`).
    pub fn enthalpy(&self, i: usize, dissipation_heating: bool) -> f64 {
        let h = &self.heat[i];
        let mut e = h[0] as f64 + h[1] as f64;
        if dissipation_heating {
            let a = &self.energy[i];
            let b = &self.energy2[i];
            // The restraint's work b[0] is stored energy, not heat; the contact work b[2] is not all heat either
            // (its friction share is b[3]).
            e += (a[1] + a[2] + a[3] + b[1] + b[3]) as f64;
        }
        e
    }

    /// Temperature (deg C) and liquid fraction of every particle; `materials` indexed by the material id.
    pub fn phase(&self, materials: &[Material], dissipation_heating: bool) -> (Vec<f32>, Vec<f32>) {
        (0..self.len())
            .map(|i| {
                let m = &materials[(self.pword[i] & pword::MATERIAL_MASK) as usize];
                let (t, f) = phase_of(m, self.enthalpy(i, dissipation_heating));
                (t as f32, f as f32)
            })
            .unzip()
    }

    /// Von Mises stress sqrt(3/2 s:s), Pa.
    pub fn von_mises(&self) -> Vec<f32> {
        self.dev
            .iter()
            .map(|d| {
                let ss = d[0] * d[0]
                    + d[1] * d[1]
                    + d[2] * d[2]
                    + 2.0 * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]);
                (1.5 * ss).sqrt()
            })
            .collect()
    }
}
