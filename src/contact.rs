//! Contacts between bodies (`[[contacts]]`): how two bodies interact across their interface.
//!
//! Without an entry a pair of bodies is one continuum: their particles are each other's neighbours in every
//! operator (bonded, no slip, tension carried across, ideal thermal contact). An entry changes that for one pair:
//!
//! - `conductance` (W/(m^2 K)): a thermal contact resistance 1 / h_c. The two bodies are separate media for the
//!   heat operators: the temperature gradient, its correction matrix and the conduction sums see only the
//!   particles of bodies in ideal contact (`correction.wgsl` `correction_thermal`), and heat crosses the
//!   interface only through the pair flux below (`thermal.wgsl` `heat_rate`). With `mechanics` bonded, momentum
//!   still crosses as in one continuum.
//! - `mechanics`: `"bonded"` (today's behaviour), or `"frictionless"` / `"friction"` (Coulomb, coefficient
//!   `friction_coefficient`): the two bodies are separate continua that push on each other through a contact
//!   potential and may separate (no tension across). Their particles are not each other's neighbours in any
//!   operator (`neighbours.wgsl` leaves them out of the lists), so each body's interface is a free surface of its
//!   own, and the contact pass (`contact_force.wgsl`) adds the pair forces below. Heat crosses such an interface
//!   only through the contact's pair flux (below), with its `conductance` (absent: the bulk path alone).
//!
//! The interface flux: each pair (i, j) across the interface exchanges Q_ij = C_ij (T_i - T_j) with
//!
//!   C_ij = a_ij / (1 / h_c + dz_ij / lambda_ij),
//!
//! the contact resistance in series with the bulk path between the two particles, dz_ij = |x_ij . n_ij| (the
//! distance across the interface), lambda_ij = 2 lambda_i lambda_j / (lambda_i + lambda_j). The pair's share of
//! the interface area is a_ij = (kappa_i + kappa_j) |W'(r_ij)|, where each particle spreads its own share
//! A_i = V_i |(G c)_i| over its pairs across in proportion to |W'|: kappa_i = A_i / sum_j |W'_ij|, (G c)_i the
//! corrected gradient of the colour function c (1 on the far side), whose direction is n_i (and
//! n_ij = normalize(n_i - n_j)). The corrected gradient is first-order consistent, so sum_i A_i is half the
//! interface area on either side and sum a_ij the whole area, also at free edges where the kernel support is cut
//! (1.0003 on a 4 x 4 column). That needs each side at least two particles deep: a one-particle film's one-sided
//! colour gradient gives it about the whole area (0.972), so the pair shares over-count it by 1.47 (docs/contacts.md).
//! Hence:
//! - where the contact resistance dominates, the flux is h_c (T_i - T_j) per unit area;
//! - for h_c -> infinity and a linear field, T_i - T_j = |grad T| dz_ij and the flux is lambda |grad T| per unit
//!   area: ideal contact, through the pairs across;
//! - Q_ij is antisymmetric: heat is moved, never made.
//!
//! A pair nearly parallel to the interface has dz ~ 0; its path is taken as at least [`CONTACT_MIN_PATH`] h.
//!
//! The contact potential of a separating contact. Each particle i near the interface sees the other body's
//! smoothed presence phi_i = sum_j V0_j W(r_ij) over the other body's particles j (V0 = m / rho0, so phi is a
//! function of the positions alone). The interface stores
//!
//!   U = sum_i (1/2) C V0_i ((phi_i - phi_0)_+ / phi_0)^2,
//!
//! with phi_0 the value of phi for a lattice at rest contact ([`rest_presence`]: two simple cubic half-lattices of
//! spacing dx whose surface layers are dx apart) and C the contact modulus, `stiffness` times the harmonic mean of
//! the two bodies' P-wave moduli rho0 c^2 (Pa). So the bodies touch without force at the lattice's own spacing and
//! push back when they come closer (at [`DEFAULT_STIFFNESS`], a twentieth of the bulk's modulus: stiff
//! enough that they interpenetrate by a few % of dx under an impact's shock). The force is -dU/dx: for each pair across,
//!
//!   f_i = -(a_i V0_j + a_j V0_i) W'(r_ij) x_ij / r_ij,   a_k = C V0_k (phi_k - phi_0)_+ / phi_0^2,
//!
//! central and antisymmetric (momentum and angular momentum exact), repulsive only, zero once the bodies part.
//! A kernel sum over the other side's lattice varies little along the interface (1 % of phi_0 at h = 1.2 dx between
//! a lattice site and a hollow), so a body slides over another without the lattice's bumps.
//!
//! Coulomb friction (`"friction"`): each pair's normal load is N_ij = |f_ij . n_ij|, with the interface normal
//! n_ij = normalize(g_lo - g_hi) from the gradients g = grad phi (each points to the other body); the tangential
//! force is mu N_ij along the pair's tangential relative velocity v_t, regularised below `slip_speed` as
//! mu N_ij v_t / max(|v_t|, slip_speed) (a stuck contact creeps at that speed under its full friction). Also
//! antisymmetric: momentum is exact; its work is dissipated.
//!
//! The kicks book the contact force's work per unit mass (energy2.z, like the hourglass restraint's), so the
//! energy balance closes by construction; the totals also sum U itself, and the two differ by the friction work
//! and the time integration's error, which the tests measure.
//!
//! Heat across a separating contact: each pair across exchanges Q_ij = C_ij (T_j - T_i) with the conductance of
//! the thermal contacts above, C_ij = a_ij / (1 / h_c + dz_ij / lambda_ij), now with the area shares from the
//! contact field: A_i = V0_i |g_i| psi_full / (2 S psi_i) with S of [`rest_presence_slope`] and psi_i the presence of
//! all particles around i, psi_full the full lattice's [`full_presence`] (each side's shares add up to half the area
//! of a flat contact at rest, also where a free edge cuts the kernel support), a_ij = (kappa_i + kappa_j) |W'_ij|, kappa_i = A_i / sum_j |W'_ij| over i's partners across,
//! dz_ij = max(|x_ij . n_ij|, [`CONTACT_MIN_PATH`] h). Without a `conductance` the contact conducts through the
//! bulk path alone (1 / h_c = 0). Q_ij is antisymmetric: heat is moved, never made. As the bodies part, the
//! shares and the flux fall to zero with the field.

use crate::scene::Body;

pub use crate::scene::contact::{
    interface_conductance, validate, Contact, ContactMechanics, CONTACT_MIN_PATH,
    DEFAULT_SLIP_SPEED, DEFAULT_STIFFNESS, MECH_BONDED, MECH_ENTRY, MECH_FRICTION,
    MECH_FRICTIONLESS, MECH_IDEAL_CONDUCTANCE,
};

/// The value of the GPU table (`contact` buffer) for a pair in ideal contact (WGSL `CONTACT_CONTINUUM`).
pub const CONTINUUM: f32 = -1.0;

/// The GPU's contact table for `n_bodies` bodies (row-major, entry a * n_bodies + b): the conductance h_c of each
/// bonded pair with a `conductance`, [`CONTINUUM`] elsewhere (the diagonal included). `None` when no pair has one (the
/// scene's heat operators are the plain ones).
pub fn conductance_table(contacts: &[Contact], bodies: &[Body]) -> Option<Vec<f32>> {
    let nb = bodies.len();
    let mut table = vec![CONTINUUM; nb * nb];
    let mut any = false;
    for c in contacts {
        // A separating contact's conductance acts in its own pair flux (contact_force.wgsl `contact_heat`): its
        // pairs are in no operator's lists, so the heat operators need no contact treatment for it.
        if c.mechanics != ContactMechanics::Bonded {
            continue;
        }
        let Some(h) = c.conductance else { continue };
        let find = |name: &String| bodies.iter().position(|b| &b.name == name);
        let (Some(a), Some(b)) = (find(&c.bodies[0]), find(&c.bodies[1])) else {
            continue;
        };
        table[a * nb + b] = h as f32;
        table[b * nb + a] = h as f32;
        any = true;
    }
    any.then_some(table)
}

/// The rest presence phi_0 (1/m^3 times m^3: dimensionless) of the contact potential (module docs): the kernel sum
/// sum_j dx^3 W(r_j) that a particle sees over a simple cubic half-lattice of spacing `dx` whose nearest layer is
/// `dx` away, the lattice aligned with the particle (a site and a hollow differ by 1 % at h = 1.2 dx).
pub fn rest_presence(dx: f64, h: f64, kernel: crate::scene::KernelKind) -> f64 {
    let reach = (2.0 * h / dx).ceil() as i64 + 1;
    let mut sum = 0.0;
    for iz in 0..=reach {
        for ix in -reach..=reach {
            for iy in -reach..=reach {
                let d = [ix as f64 * dx, iy as f64 * dx, (1 + iz) as f64 * dx];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                sum += dx * dx * dx * crate::kernel::kernel_wf(r, h, kernel).0;
            }
        }
    }
    sum
}

/// The slope sum S = sum_m dx |g_m| of the contact field over the layers m of one side of a flat contact at rest
/// (two simple cubic half-lattices of spacing `dx`, surface layers dx apart, aligned), g_m the other side's
/// presence gradient at layer m: A_i = V0_i |g_i| / (2 S) gives each side's particles half the contact area.
pub fn rest_presence_slope(dx: f64, h: f64, kernel: crate::scene::KernelKind) -> f64 {
    let reach = (2.0 * h / dx).ceil() as i64 + 1;
    let mut sum = 0.0;
    for m in 0..=reach {
        let mut gz = 0.0;
        for iz in 0..=reach {
            for ix in -reach..=reach {
                for iy in -reach..=reach {
                    // From the particle at depth m on one side to a site at height iz on the other.
                    let d = [ix as f64 * dx, iy as f64 * dx, (m + 1 + iz) as f64 * dx];
                    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let (_, f) = crate::kernel::kernel_wf(r, h, kernel);
                    gz += dx * dx * dx * f * d[2];
                }
            }
        }
        sum += dx * gz.abs();
    }
    sum
}

/// psi_full = sum_j dx^3 W(r_j) over the whole simple cubic lattice of spacing `dx` (self included): the presence a
/// particle sees where no free surface cuts its kernel support.
pub fn full_presence(dx: f64, h: f64, kernel: crate::scene::KernelKind) -> f64 {
    let reach = (2.0 * h / dx).ceil() as i64 + 1;
    let mut sum = 0.0;
    for ix in -reach..=reach {
        for iy in -reach..=reach {
            for iz in -reach..=reach {
                let r = ((ix * ix + iy * iy + iz * iz) as f64).sqrt() * dx;
                sum += dx * dx * dx * crate::kernel::kernel_wf(r, h, kernel).0;
            }
        }
    }
    sum
}

/// The GPU's mechanics table (buffer `contact_mech`), [`MECH_ENTRY`] vec4 per ordered pair (a, b), entry
/// MECH_ENTRY (a n_bodies + b): (mechanics code, Coulomb coefficient, contact modulus C in Pa, slip speed in m/s),
/// then (phi_0, h_c in W/(m^2 K) or [`MECH_IDEAL_CONDUCTANCE`], 2 S of [`rest_presence_slope`], psi_full of
/// [`full_presence`]). `None` when no
/// pair separates (every pair is bonded: the plain passes).
pub fn mechanics_table(scene: &crate::scene::Scene) -> Option<Vec<[f32; 4]>> {
    let bodies = &scene.bodies;
    let nb = bodies.len();
    let (dx, h, kernel) = (
        scene.discretisation.dx,
        scene.smoothing_length(),
        scene.discretisation.kernel,
    );
    let phi0 = rest_presence(dx, h, kernel);
    let slope2 = 2.0 * rest_presence_slope(dx, h, kernel);
    let full = full_presence(dx, h, kernel);
    let mut table = vec![[0.0f32; 4]; MECH_ENTRY * nb * nb];
    let mut any = false;
    let p_wave = |b: usize| {
        let m = &scene.materials[&bodies[b].material];
        let g = if m.shear_modulus.is_finite() {
            m.shear()
        } else {
            0.0
        };
        m.bulk_modulus() + 4.0 / 3.0 * g
    };
    for c in &scene.contacts {
        let code = match c.mechanics {
            ContactMechanics::Bonded => continue,
            ContactMechanics::Frictionless => MECH_FRICTIONLESS,
            ContactMechanics::Friction => MECH_FRICTION,
        };
        let find = |name: &String| bodies.iter().position(|b| &b.name == name);
        let (Some(a), Some(b)) = (find(&c.bodies[0]), find(&c.bodies[1])) else {
            continue;
        };
        let (ma, mb) = (p_wave(a), p_wave(b));
        let modulus = c.stiffness.unwrap_or(DEFAULT_STIFFNESS) * 2.0 * ma * mb / (ma + mb);
        let entry = [
            code,
            c.friction_coefficient.unwrap_or(0.0) as f32,
            modulus as f32,
            c.slip_speed.unwrap_or(DEFAULT_SLIP_SPEED) as f32,
        ];
        for (x, y) in [(a, b), (b, a)] {
            let k = MECH_ENTRY * (x * nb + y);
            table[k] = entry;
            table[k + 1] = [
                phi0 as f32,
                c.conductance.map_or(MECH_IDEAL_CONDUCTANCE, |h| h as f32),
                slope2 as f32,
                full as f32,
            ];
        }
        any = true;
    }
    any.then_some(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interface_conductance_limits() {
        // Ideal contact: the bulk path alone, lambda a / dz.
        let c = interface_conductance(1e-12, 1e-6, 28.0, 1e15);
        assert!((c / (28.0 * 1e-12 / 1e-6) - 1.0).abs() < 1e-6);
        assert_eq!(interface_conductance(1e-12, 1e-6, 28.0, 0.0), 0.0);
        // The resistance dominates: h a.
        let c = interface_conductance(1e-12, 1e-6, 28.0, 1.0);
        assert!((c / 1e-12 - 1.0).abs() < 1e-6);
    }
}
