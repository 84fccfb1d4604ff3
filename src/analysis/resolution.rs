//! Whether a scene resolves its splat: the particles through the film's thickness, and, before a run, the final
//! splat's thickness from a published spread model with the spacing and cost of the case that would resolve it
//! (`splat check`).
//!
//! # The spread model
//!
//! Pasandideh-Fard, Bhola, Chandra & Mostaghimi (1998), "Deposition of tin droplets on a steel plate: simulations
//! and experiments", Int. J. Heat Mass Transfer 41, 2929-2945, extend the energy balance of Pasandideh-Fard,
//! Qiao, Chandra & Mostaghimi (1996), "Capillary effects during droplet impact on a solid surface", Phys. Fluids
//! 8, 650-659, with the kinetic energy that the droplet's solidified layer takes out of the spreading:
//!
//! ```text
//! xi_max = sqrt((We + 12) / (3 (1 - cos theta_a) + 4 We / sqrt(Re) + We s*))
//! We = rho V^2 D / sigma,  Re = rho V D / mu,
//! s* = sqrt(Ste / (2 Pe)),  Ste = c_p (T_m - T_w) / L,  Pe = V D / alpha,  alpha = lambda / (rho c_p)
//! ```
//!
//! The first line without the `We s*` term is the 1996 model (no solidification). `s*` is the solidified layer's
//! thickness over D from the 1998 paper's one-dimensional Stefan estimate; this form, its coefficient 1/2 in
//! particular, is unconfirmed against the paper's text, so [`SpreadEstimate`] also carries the 1996 figure (no
//! solidification: the thinnest splat, a bound). The model's substrate stays at its initial temperature `T_w`
//! (ideal contact, no thermal resistance), so of the substrate only that temperature enters.
//!
//! The final splat is a disc of the droplet's volume: `pi D^3 / 6 = pi (xi D)^2 t / 4`, so its thickness is
//! `t = 2 D / (3 xi^2)`.
//!
//! # Resolution
//!
//! A film is resolved when [`MIN_PARTICLES_ACROSS_FILM`] particles span its thickness: `dx <= t / 3`. A scene at
//! `dx` resolves its final splat at `dx3 = t / 3`, with `(dx / dx3)^3` times the particles and, the acoustic time
//! step being proportional to h, `dx / dx3` times the steps.

use crate::scene::{g, Scene, Shape};

/// Particles through a layer that a corrected SPH operator needs for a gradient with an interior: one particle on
/// each face plus one between them. With fewer, every particle of the film is a surface particle whose kernel
/// support is cut on both sides, and the film's figures (spread, thickness, freezing) depend on dx.
pub const MIN_PARTICLES_ACROSS_FILM: f64 = 3.0;

/// Surface tension of the droplet melt, N/m, assumed for every scene (no scene key holds it): liquid steel near
/// its melting point. Keene (1988), "Review of data for the surface tension of iron and its binary alloys",
/// Int. Mater. Rev. 33, 1-37, collects about 1.8-1.9 N/m for iron at its melting point, lowered by dissolved
/// oxygen and sulphur; the paper's case is validated with 1.8 N/m. At the thermal-spray Weber numbers (1e4) the
/// figure hardly matters: the capillary terms are under 1 % of the viscous one.
pub const MELT_SURFACE_TENSION_N_M: f64 = 1.8;

/// Advancing contact angle of the melt on the substrate, degrees, assumed: 90 degrees, the neutral value that
/// droplet-impact models of molten metal take without a measurement. Its term 3 (1 - cos theta_a) is at most 6,
/// against 4 We / sqrt(Re) ~ 360 in the paper's case, so any angle from 0 to 180 degrees moves xi_max by under 1 %.
pub const ADVANCING_CONTACT_ANGLE_DEG: f64 = 90.0;

/// The inputs of the spread model, SI units, temperatures in deg C.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpreadInputs {
    /// Melt density rho, kg/m^3.
    pub density: f64,
    /// Melt dynamic viscosity mu, Pa s.
    pub viscosity: f64,
    /// Melt surface tension sigma, N/m.
    pub surface_tension: f64,
    /// Droplet diameter D (volume-equivalent), m.
    pub diameter: f64,
    /// Impact speed V, m/s.
    pub speed: f64,
    /// Advancing contact angle theta_a, degrees.
    pub contact_angle_deg: f64,
    /// Thermal conductivity lambda of the droplet material, W/(m K).
    pub conductivity: f64,
    /// Specific heat capacity c_p of the droplet material, J/(kg K).
    pub heat_capacity: f64,
    /// Melting temperature T_m of the droplet material, deg C.
    pub melting_c: f64,
    /// Latent heat of fusion L of the droplet material, J/kg.
    pub latent_heat: f64,
    /// Substrate temperature T_w, deg C. None: no solidification (a scene without heat).
    pub substrate_c: Option<f64>,
}

/// The spread model's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpreadEstimate {
    pub weber: f64,
    pub reynolds: f64,
    /// Stefan number c_p (T_m - T_w) / L (0 where the droplet does not freeze).
    pub stefan: f64,
    /// Peclet number V D / alpha (infinite without conduction).
    pub peclet: f64,
    /// Dimensionless solidified layer thickness s* = sqrt(Ste / (2 Pe)).
    pub solid_layer: f64,
    /// Maximum spread factor with solidification.
    pub spread_factor: f64,
    /// Maximum spread factor without solidification (the 1996 model).
    pub spread_factor_no_solidification: f64,
    /// Final splat thickness 2 D / (3 xi_max^2), m.
    pub thickness_m: f64,
    /// The same without solidification, m.
    pub thickness_no_solidification_m: f64,
}

/// The final splat's thickness of a droplet of diameter `d` (m) spread to `xi` times it: a disc of the droplet's
/// volume, 2 d / (3 xi^2), m.
pub fn disc_thickness(d: f64, xi: f64) -> f64 {
    2.0 * d / (3.0 * xi * xi)
}

/// The spread model (module documentation) at `inp`. Errors name the input that leaves it undefined.
pub fn pasandideh_fard(inp: &SpreadInputs) -> Result<SpreadEstimate, String> {
    let positive = |v: f64, what: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!(
                "the {what} is {}: the spread model needs it positive",
                g(v)
            ))
        }
    };
    let rho = positive(inp.density, "melt density")?;
    let sigma = positive(inp.surface_tension, "surface tension")?;
    let d = positive(inp.diameter, "droplet diameter")?;
    let v = positive(inp.speed, "impact speed")?;
    if !(inp.viscosity.is_finite() && inp.viscosity >= 0.0) {
        return Err(format!(
            "the melt viscosity is {}: the spread model needs it zero or positive",
            g(inp.viscosity)
        ));
    }
    if !(inp.contact_angle_deg.is_finite() && (0.0..=180.0).contains(&inp.contact_angle_deg)) {
        return Err(format!(
            "the advancing contact angle is {} degrees: it must lie in 0..180",
            g(inp.contact_angle_deg)
        ));
    }
    let we = rho * v * v * d / sigma;
    let re = rho * v * d / inp.viscosity;
    // 4 We / sqrt(Re) = 4 sqrt(rho) V^1.5 D^0.5 mu^0.5 / sigma: finite (0) for an inviscid melt.
    let viscous = 4.0 * we / re.sqrt();
    let capillary = 3.0 * (1.0 - inp.contact_angle_deg.to_radians().cos());
    let (stefan, peclet) = match inp.substrate_c {
        Some(tw) if inp.melting_c > tw => {
            let cp = positive(inp.heat_capacity, "droplet's heat capacity")?;
            if !(inp.latent_heat.is_finite() && inp.latent_heat > 0.0) {
                return Err(format!(
                    "the droplet's latent heat is {} J/kg: the Stefan number c_p (T_m - T_w) / L of the model's \
                     solid layer needs it positive",
                    g(inp.latent_heat)
                ));
            }
            if !(inp.conductivity.is_finite() && inp.conductivity >= 0.0) {
                return Err(format!(
                    "the droplet's conductivity is {} W/(m K): the model's solid layer needs it zero or positive",
                    g(inp.conductivity)
                ));
            }
            let alpha = inp.conductivity / (rho * cp);
            (cp * (inp.melting_c - tw) / inp.latent_heat, v * d / alpha)
        }
        // No heat, or a substrate at or above the melting point: nothing freezes.
        _ => (0.0, f64::INFINITY),
    };
    let solid_layer = if stefan > 0.0 {
        (stefan / (2.0 * peclet)).sqrt()
    } else {
        0.0
    };
    let xi = |s: f64| ((we + 12.0) / (capillary + viscous + we * s)).sqrt();
    let spread_factor = xi(solid_layer);
    let spread_factor_no_solidification = xi(0.0);
    Ok(SpreadEstimate {
        weber: we,
        reynolds: re,
        stefan,
        peclet,
        solid_layer,
        spread_factor,
        spread_factor_no_solidification,
        thickness_m: disc_thickness(d, spread_factor),
        thickness_no_solidification_m: disc_thickness(d, spread_factor_no_solidification),
    })
}

/// Volume of a body's shape, m^3.
pub fn shape_volume(shape: &Shape) -> f64 {
    use std::f64::consts::PI;
    match shape {
        Shape::Sphere { radius, .. } => 4.0 / 3.0 * PI * radius.powi(3),
        Shape::Box { min, max } => (0..3).map(|k| (max[k] - min[k]).max(0.0)).product(),
        Shape::Cylinder { radius, length, .. } => PI * radius * radius * length,
    }
}

/// The final splat of a scene: which bodies, and the model's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SceneSplat {
    pub droplet: String,
    pub substrate: String,
    /// Substrate temperature, deg C.
    pub substrate_c: f64,
    pub inputs: SpreadInputs,
    pub estimate: SpreadEstimate,
    /// The scene's spacing, m.
    pub dx_m: f64,
    /// estimate.thickness_m / dx.
    pub thickness_particles: f64,
    /// The spacing that puts [`MIN_PARTICLES_ACROSS_FILM`] particles through the final splat, m.
    pub resolving_dx_m: f64,
    /// dx <= resolving_dx_m.
    pub resolved: bool,
}

/// The final splat of `scene`'s first droplet body on its first substrate body (`bodies[].role`, or by
/// [`Scene::is_droplet`]'s rule). None when the scene has no droplet or no substrate (a column, a box); an error
/// names why a droplet's splat cannot be estimated (a solid droplet, a droplet at rest, a material property the
/// model needs).
pub fn scene_splat(scene: &Scene) -> Option<Result<SceneSplat, String>> {
    let droplet = (0..scene.bodies.len()).find(|&b| scene.is_droplet(b))?;
    let substrate = (0..scene.bodies.len()).find(|&b| !scene.is_droplet(b))?;
    Some(scene_splat_of(scene, droplet, substrate))
}

fn scene_splat_of(scene: &Scene, droplet: usize, substrate: usize) -> Result<SceneSplat, String> {
    let body = &scene.bodies[droplet];
    let sub = &scene.bodies[substrate];
    let m = scene
        .materials
        .get(&body.material)
        .ok_or_else(|| format!("droplet `{}`: no material `{}`", body.name, body.material))?;
    if m.melting_temperature >= crate::scene::NEVER_MELTS_C {
        return Err(format!(
            "droplet `{}` is of material `{}`, which never melts: the spread model is for a melt",
            body.name, body.material
        ));
    }
    if body.temperature < m.melting_temperature {
        return Err(format!(
            "droplet `{}` starts solid ({} C, below its melting point {} C): the spread model is for a melt",
            body.name,
            g(body.temperature),
            g(m.melting_temperature)
        ));
    }
    let speed = body.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
    if speed <= 0.0 {
        return Err(format!(
            "droplet `{}` does not move (bodies.{droplet}.velocity = [0, 0, 0]): no impact to spread",
            body.name
        ));
    }
    let diameter = (6.0 * shape_volume(&body.shape) / std::f64::consts::PI).cbrt();
    let inputs = SpreadInputs {
        density: m.density,
        viscosity: m.viscosity,
        surface_tension: MELT_SURFACE_TENSION_N_M,
        diameter,
        speed,
        contact_angle_deg: ADVANCING_CONTACT_ANGLE_DEG,
        conductivity: m.conductivity,
        heat_capacity: m.heat_capacity,
        melting_c: m.melting_temperature,
        latent_heat: m.latent_heat,
        substrate_c: scene.heat_enabled().then_some(sub.temperature),
    };
    let estimate = pasandideh_fard(&inputs).map_err(|e| format!("droplet `{}`: {e}", body.name))?;
    let dx = scene.discretisation.dx;
    let resolving_dx_m = estimate.thickness_m / MIN_PARTICLES_ACROSS_FILM;
    Ok(SceneSplat {
        droplet: body.name.clone(),
        substrate: sub.name.clone(),
        substrate_c: sub.temperature,
        thickness_particles: estimate.thickness_m / dx,
        resolving_dx_m,
        resolved: dx <= resolving_dx_m,
        inputs,
        estimate,
        dx_m: dx,
    })
}

/// The cost of the scene at the resolving spacing, scaled from the scene's own.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ResolvedCost {
    pub dx_m: f64,
    pub particles: f64,
    /// None without the scene's step estimate (no GPU).
    pub steps: Option<f64>,
    pub gpu_bytes: f64,
    /// The rate measured on this adapter with the scene as given; None: not measured.
    pub rate: Option<crate::analysis::cost::Rate>,
    /// particles x steps / rate, s.
    pub wall_s: Option<f64>,
}

/// The exponent of the time step in h: the acoustic step dt ~ h / c of a scene with mechanics, the diffusive
/// step dt ~ h^2 / alpha of a heat-only scene.
fn step_exponent(scene: &Scene) -> i32 {
    if scene.mechanics.enabled {
        1
    } else {
        2
    }
}

/// GPU memory of `scene` at the spacing `dx` (m) with `n` particles: the engine's buffer plan (the one
/// `splat check --set discretisation.dx=...` prints, with its neighbour layout for that count), B.
pub fn plan_bytes_at(scene: &Scene, n: usize, dx: f64) -> u64 {
    let mut s = scene.clone();
    s.discretisation.dx = dx;
    let plan = crate::gpu::engine::buffer_plan(
        &crate::gpu::OperatorConfig::from_scene(&s),
        &crate::gpu::config::features(&s),
        n,
        dx * dx * dx,
        s.materials.len(),
        s.bodies.len(),
    );
    crate::gpu::engine::plan_bytes(&plan)
}

/// The scene's cost (`particles`, `steps` at the initial dt, a measured rate) scaled to the spacing `dx_to` (m):
/// the particles by (dx / dx_to)^3, the steps by the time step's power of h, the GPU memory from the buffer plan
/// at `dx_to` ([`plan_bytes_at`]) and the wall time at the measured rate.
pub fn scaled_cost(
    scene: &Scene,
    dx_to: f64,
    particles: usize,
    steps: Option<f64>,
    rate: Option<&crate::analysis::cost::Rate>,
) -> ResolvedCost {
    let ratio = scene.discretisation.dx / dx_to;
    let n = particles as f64 * ratio.powi(3);
    let steps = steps.map(|s| s * ratio.powi(step_exponent(scene)));
    let rate = rate
        .filter(|r| r.particle_steps_per_s.is_finite() && r.particle_steps_per_s > 0.0)
        .copied();
    ResolvedCost {
        dx_m: dx_to,
        particles: n,
        steps,
        gpu_bytes: plan_bytes_at(scene, n.round() as usize, dx_to) as f64,
        rate,
        wall_s: match (steps, rate) {
            (Some(s), Some(r)) => Some(n * s / r.particle_steps_per_s),
            _ => None,
        },
    }
}

/// Three significant digits (fixed from 1e-3 to 1e6, else exponent form).
pub fn g3(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..6).contains(&e) {
        let digits = (2 - e).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// A duration in s, h or days, three significant digits.
pub fn duration(s: f64) -> String {
    if s < 2.0 * 3600.0 {
        format!("{} s", g3(s))
    } else if s < 2.0 * 86400.0 {
        format!("{} h", g3(s / 3600.0))
    } else {
        format!("{} days", g3(s / 86400.0))
    }
}

/// The final splat as `splat check` prints it, with the cost of the resolving case where the scene does not
/// resolve it (`cost`) and the scene's own wall time at the measured rate (`own_wall_s`).
pub fn format(sp: &SceneSplat, cost: Option<&ResolvedCost>, own_wall_s: Option<f64>) -> String {
    let e = &sp.estimate;
    let um = |m: f64| g3(m * 1e6);
    let mut s = String::from(
        "final splat (spread model of Pasandideh-Fard et al. 1998 with solidification; thickness 2 D / (3 xi^2)):\n",
    );
    s.push_str(&format!(
        "  droplet `{}`: D {} um at {} m/s on `{}` at {} C: We {}, Re {}, Ste {}, Pe {}, s* {}\n",
        sp.droplet,
        um(sp.inputs.diameter),
        g3(sp.inputs.speed),
        sp.substrate,
        g3(sp.substrate_c),
        g3(e.weber),
        g3(e.reynolds),
        g3(e.stefan),
        g3(e.peclet),
        g3(e.solid_layer)
    ));
    s.push_str(&format!(
        "  assumed: surface tension {} N/m (liquid steel), advancing contact angle {} degrees{}\n",
        g3(sp.inputs.surface_tension),
        g3(sp.inputs.contact_angle_deg),
        if sp.inputs.substrate_c.is_none() {
            "; no heat: no solidification"
        } else {
            ""
        }
    ));
    s.push_str(&format!(
        "  max spread factor {} ({} without solidification): final thickness {} um ({} um without)\n",
        g3(e.spread_factor),
        g3(e.spread_factor_no_solidification),
        um(e.thickness_m),
        um(e.thickness_no_solidification_m)
    ));
    let across = format!(
        "{} particles across need dx <= {} um",
        g(MIN_PARTICLES_ACROSS_FILM),
        um(sp.resolving_dx_m)
    );
    if sp.resolved {
        s.push_str(&format!(
            "  resolved: at dx = {} um the final splat is {} particles thick ({across})\n",
            um(sp.dx_m),
            g3(sp.thickness_particles)
        ));
    } else {
        s.push_str(&format!(
            "  NOT resolved: at dx = {} um the final splat is {} particles thick ({across}); past that point \
             the splat's figures depend on dx\n",
            um(sp.dx_m),
            g3(sp.thickness_particles)
        ));
    }
    if let Some(w) = own_wall_s {
        s.push_str(&format!(
            "  this scene: stepping about {} at the measured rate\n",
            duration(w)
        ));
    }
    if let Some(c) = cost {
        let steps = c.steps.map_or(
            "steps unknown (run check without --no-gpu)".to_string(),
            |n| format!("{} steps", g3(n)),
        );
        let wall = match (c.wall_s, c.rate) {
            (Some(w), Some(r)) => format!(
                "stepping about {} at {} particle-steps/s (measured: {} steps of this scene in {} s)",
                duration(w),
                g3(r.particle_steps_per_s),
                r.steps,
                g3(r.seconds)
            ),
            _ => "wall time: rate unknown (run check without --no-gpu)".to_string(),
        };
        s.push_str(&format!(
            "  the resolving case, dx = {} um: about {} particles, {steps}, GPU memory {} GiB, {wall}\n",
            um(c.dx_m),
            g3(c.particles),
            g3(c.gpu_bytes / (1024.0 * 1024.0 * 1024.0))
        ));
    }
    s
}

/// `splat check`'s warning for a scene whose spacing does not resolve its final splat; None where it does.
pub fn unresolved_warning(sp: &SceneSplat) -> Option<String> {
    (!sp.resolved).then(|| {
        format!(
            "the final splat (about {} um) is {} particles thick at dx = {} um, fewer than {}: its late figures \
             will depend on dx",
            g3(sp.estimate.thickness_m * 1e6),
            g3(sp.thickness_particles),
            g3(sp.dx_m * 1e6),
            g(MIN_PARTICLES_ACROSS_FILM)
        )
    })
}

/// The warning a run raises, once, when the splat in contact is thinner than [`MIN_PARTICLES_ACROSS_FILM`]
/// particles (time in s, thickness in m and in particles, dx in m).
pub fn thin_film_warning(time: f64, thickness_m: f64, particles: f64, dx: f64) -> String {
    format!(
        "the splat is {} um thick at t = {} s, {} particles at dx = {} um, fewer than {}: from here on the \
         splat's figures depend on dx (lower discretisation.dx to resolve it)",
        g3(thickness_m * 1e6),
        g3(time),
        g3(particles),
        g3(dx * 1e6),
        g(MIN_PARTICLES_ACROSS_FILM)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Liquid steel of the paper's case (configs/paper_steel_coarse.toml) at 200 m/s, D = 76 um, on steel at 0 C.
    fn steel() -> SpreadInputs {
        SpreadInputs {
            density: 7870.0,
            viscosity: 5.4e-3,
            surface_tension: 1.8,
            diameter: 76e-6,
            speed: 200.0,
            contact_angle_deg: 90.0,
            conductivity: 28.0,
            heat_capacity: 560.0,
            melting_c: 1280.0,
            latent_heat: 84e3,
            substrate_c: Some(0.0),
        }
    }

    /// The energy balance of Pasandideh-Fard et al. (1996, 1998) in dimensional form, solved for D_max:
    /// KE + pi D^2 sigma = pi/4 D_max^2 sigma (1 - cos theta) + W + W_s, with the viscous work
    /// W = pi/3 rho V^2 D D_max^2 / sqrt(Re) and the solid layer's loss W_s = pi/12 rho V^2 D D_max^2 s* (the
    /// 1998 term We s* xi^2 times pi D^2 sigma / 12), s* = sqrt(lambda (T_m - T_w) / (2 rho L V D)): Ste / (2 Pe)
    /// with c_p cancelled.
    fn dimensional_d_max(i: &SpreadInputs) -> f64 {
        use std::f64::consts::PI;
        let (rho, v, d, sigma) = (i.density, i.speed, i.diameter, i.surface_tension);
        let ke = 0.5 * rho * v * v * PI * d.powi(3) / 6.0;
        let se1 = PI * d * d * sigma;
        let re = rho * v * d / i.viscosity;
        let s_star = match i.substrate_c {
            Some(tw) => {
                (i.conductivity * (i.melting_c - tw) / (2.0 * rho * i.latent_heat * v * d)).sqrt()
            }
            None => 0.0,
        };
        // Every loss term is D_max^2 times:
        let per_area = PI / 4.0 * sigma * (1.0 - i.contact_angle_deg.to_radians().cos())
            + PI / 3.0 * rho * v * v * d / re.sqrt()
            + PI / 12.0 * rho * v * v * d * s_star;
        ((ke + se1) / per_area).sqrt()
    }

    #[test]
    fn the_model_is_the_energy_balance_in_dimensionless_form() {
        let mut cases = vec![steel()];
        let mut hot = steel();
        hot.substrate_c = None;
        cases.push(hot);
        // A millimetre tin droplet at 1 m/s on a plate at 25 C (liquid tin: 7000 kg/m^3, 1.9 mPa s, 0.53 N/m,
        // T_m 232 C, c_p 244 J/(kg K), L 59 kJ/kg), a poorly wetting angle of 140 degrees: We ~ 28, so the
        // capillary terms count.
        cases.push(SpreadInputs {
            density: 7000.0,
            viscosity: 1.9e-3,
            surface_tension: 0.53,
            diameter: 2.1e-3,
            speed: 1.0,
            contact_angle_deg: 140.0,
            conductivity: 33.0,
            heat_capacity: 244.0,
            melting_c: 232.0,
            latent_heat: 59e3,
            substrate_c: Some(25.0),
        });
        for c in &cases {
            let e = pasandideh_fard(c).unwrap();
            let xi = dimensional_d_max(c) / c.diameter;
            assert!(
                (e.spread_factor - xi).abs() < 1e-9 * xi,
                "{c:?}: {} vs the energy balance's {xi}",
                e.spread_factor
            );
            // The final disc holds the droplet's volume.
            let disc = std::f64::consts::PI * (xi * c.diameter).powi(2) / 4.0 * e.thickness_m;
            let sphere = std::f64::consts::PI * c.diameter.powi(3) / 6.0;
            assert!((disc - sphere).abs() < 1e-9 * sphere);
        }
    }

    /// Without solidification and at We -> infinity, xi_max^2 -> sqrt(Re) / 4 (the viscous limit of the 1996
    /// model), whatever the contact angle.
    #[test]
    fn the_viscous_limit_is_the_fourth_root_of_re_over_two() {
        for angle in [0.0, 90.0, 180.0] {
            let mut i = steel();
            i.substrate_c = None;
            i.contact_angle_deg = angle;
            i.surface_tension = 1e-9; // We ~ 1e13
            let e = pasandideh_fard(&i).unwrap();
            let limit = e.reynolds.powf(0.25) / 2.0;
            assert!(
                (e.spread_factor / limit - 1.0).abs() < 1e-6,
                "angle {angle}: {} vs {limit}",
                e.spread_factor
            );
        }
    }

    /// The paper's case as the validation references state it: Re ~ 22 000, We ~ 13 000, a spread factor of 6-7
    /// without freezing and about 3 with it, a splat 1.4-5.6 um thick; the contact angle moves xi by under 1 %.
    #[test]
    fn the_paper_case_spreads_as_the_design_notes_expect() {
        let e = pasandideh_fard(&steel()).unwrap();
        assert!(
            (e.reynolds / 22_000.0 - 1.0).abs() < 0.02,
            "Re {}",
            e.reynolds
        );
        assert!((e.weber / 13_000.0 - 1.0).abs() < 0.03, "We {}", e.weber);
        assert!(
            (6.0..7.0).contains(&e.spread_factor_no_solidification),
            "{}",
            e.spread_factor_no_solidification
        );
        assert!((3.0..4.0).contains(&e.spread_factor), "{}", e.spread_factor);
        assert!(
            (1.3e-6..5.7e-6).contains(&e.thickness_m),
            "{}",
            e.thickness_m
        );
        for angle in [0.0, 180.0] {
            let mut i = steel();
            i.contact_angle_deg = angle;
            let x = pasandideh_fard(&i).unwrap().spread_factor;
            assert!((x / e.spread_factor - 1.0).abs() < 0.01, "{angle}: {x}");
        }
    }

    #[test]
    fn no_freezing_without_undercooling_and_clear_errors_for_bad_inputs() {
        let mut i = steel();
        i.substrate_c = Some(1300.0);
        let e = pasandideh_fard(&i).unwrap();
        assert_eq!(e.solid_layer, 0.0);
        assert_eq!(e.spread_factor, e.spread_factor_no_solidification);
        let mut i = steel();
        i.latent_heat = 0.0;
        let err = pasandideh_fard(&i).unwrap_err();
        assert!(err.contains("latent heat"), "{err}");
        let mut i = steel();
        i.speed = 0.0;
        let err = pasandideh_fard(&i).unwrap_err();
        assert!(err.contains("impact speed"), "{err}");
        let mut i = steel();
        i.viscosity = f64::NAN;
        assert!(pasandideh_fard(&i).unwrap_err().contains("viscosity"));
        // An inviscid melt: no viscous term, a finite spread.
        let mut i = steel();
        i.viscosity = 0.0;
        assert!(pasandideh_fard(&i).unwrap().spread_factor.is_finite());
    }

    #[test]
    fn the_cost_scales_with_the_cube_of_the_spacing_and_the_steps_with_it() {
        let scene = Scene::from_toml_str_with_overrides(
            include_str!("../../configs/paper_steel_coarse.toml"),
            &[],
        )
        .unwrap();
        let rate = crate::analysis::cost::Rate {
            steps: 10,
            seconds: 0.1,
            particle_steps_per_s: 1e5,
        };
        let c = scaled_cost(&scene, 2e-6, 1000, Some(500.0), Some(&rate));
        assert!((c.particles - 27_000.0).abs() < 1e-6);
        assert!((c.steps.unwrap() - 1500.0).abs() < 1e-9);
        assert!((c.wall_s.unwrap() - 27_000.0 * 1500.0 / 1e5).abs() < 1e-6);
        let c = scaled_cost(&scene, 2e-6, 1000, None, None);
        assert!(c.steps.is_none() && c.wall_s.is_none());
        // At the scene's own spacing and count, the memory is the scene's plan (what check prints above it).
        let parts = crate::scene::generate_particles(&scene).unwrap();
        let own = scaled_cost(&scene, scene.discretisation.dx, parts.len(), None, None);
        let dx = scene.discretisation.dx;
        let plan = crate::gpu::engine::buffer_plan(
            &crate::gpu::OperatorConfig::from_scene(&scene),
            &crate::gpu::config::features(&scene),
            parts.len(),
            dx * dx * dx,
            scene.materials.len(),
            scene.bodies.len(),
        );
        assert_eq!(own.gpu_bytes, crate::gpu::engine::plan_bytes(&plan) as f64);
        // 125 times the particles: candidate masks instead of lists (the lists outgrow one 128 MiB binding), so
        // fewer bytes per particle than the scene's, but the state's 100 B per particle at least.
        let fine = scaled_cost(&scene, dx / 5.0, parts.len(), None, None);
        let per = fine.gpu_bytes / fine.particles;
        assert!(
            per > 100.0 && per < own.gpu_bytes / parts.len() as f64,
            "{per} B/particle"
        );
    }

    #[test]
    fn scenes_without_a_droplet_have_no_estimate_and_solid_droplets_say_why() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/");
        let load = |f: &str| {
            Scene::from_file_with_overrides(std::path::Path::new(&format!("{dir}{f}")), &[])
        };
        let tiny = load("tiny_box.toml").unwrap();
        assert!(scene_splat(&tiny).is_none());
        let paper = load("paper_steel_coarse.toml").unwrap();
        let sp = scene_splat(&paper).unwrap().unwrap();
        assert_eq!(sp.droplet, "droplet");
        assert_eq!(sp.substrate, "substrate");
        assert!(!sp.resolved);
        // A droplet below its melting point is not a melt.
        let cold = Scene::from_toml_str_with_overrides(
            include_str!("../../configs/paper_steel_coarse.toml"),
            &["bodies.0.temperature=1000".into()],
        )
        .unwrap();
        let err = scene_splat(&cold).unwrap().unwrap_err();
        assert!(err.contains("starts solid"), "{err}");
    }

    #[test]
    fn the_thin_film_warning_names_thickness_particles_and_dx() {
        let w = thin_film_warning(1.5e-7, 2.4e-6, 0.4, 6e-6);
        for part in [
            "2.40 um",
            "0.400 particles",
            "dx = 6.00 um",
            "fewer than 3:",
            "1.50e-7 s",
        ] {
            assert!(w.contains(part), "{part}: {w}");
        }
    }
}
