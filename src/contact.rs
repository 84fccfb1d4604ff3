//! Contacts between bodies (`[[contacts]]`): how two bodies interact across their interface.
//!
//! Without an entry a pair of bodies is one continuum: their particles are each other's neighbours in every
//! operator (bonded, no slip, tension carried across, ideal thermal contact). An entry changes that for one pair:
//!
//! - `conductance` (W/(m^2 K)): a thermal contact resistance 1 / h_c. The two bodies are separate media for the
//!   heat operators: the temperature gradient, its correction matrix and the conduction sums see only the
//!   particles of bodies in ideal contact (`correction.wgsl` `correction_thermal`), and heat crosses the
//!   interface only through the pair flux below (`thermal.wgsl` `heat_rate`). The mechanics stay bonded.
//! - `mechanics`: `"bonded"` (today's behaviour). `"frictionless"` and `"friction"` are part of the schema but not
//!   built yet; a scene that asks for them gets an error that says so.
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
//! colour gradient gives it about the whole area (0.972), so the pair shares over-count it by 1.47 (README).
//! Hence:
//! - where the contact resistance dominates, the flux is h_c (T_i - T_j) per unit area;
//! - for h_c -> infinity and a linear field, T_i - T_j = |grad T| dz_ij and the flux is lambda |grad T| per unit
//!   area: ideal contact, through the pairs across;
//! - Q_ij is antisymmetric: heat is moved, never made.
//!
//! A pair nearly parallel to the interface has dz ~ 0; its path is taken as at least [`CONTACT_MIN_PATH`] h.

use crate::scene::{Body, SceneError};
use serde::{Deserialize, Serialize};

/// Contact entries (`[[contacts]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// The two bodies, by name (distinct; a pair appears in at most one entry).
    pub bodies: [String; 2],
    /// How momentum crosses the interface; default `"bonded"` (one continuum).
    #[serde(default)]
    pub mechanics: ContactMechanics,
    /// Coulomb friction coefficient, dimensionless, >= 0 (`mechanics = "friction"` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_coefficient: Option<f64>,
    /// The bodies may separate, carrying no tension across the interface (default on for `"frictionless"` and
    /// `"friction"`; a bonded pair cannot separate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub separation: Option<bool>,
    /// Thermal contact conductance h_c, W/(m^2 K), >= 0; absent: ideal thermal contact. Thermal spray splats
    /// see about 1e6 to 1e8 (h_c = 0: no heat crosses).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conductance: Option<f64>,
}

/// How momentum crosses a contact interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactMechanics {
    /// One continuum across the interface (the default for every pair).
    #[default]
    Bonded,
    /// No tangential traction; the bodies may separate.
    Frictionless,
    /// Coulomb friction; the bodies may separate.
    Friction,
}

/// The value of the GPU table (`contact` buffer) for a pair in ideal contact (WGSL `CONTACT_CONTINUUM`).
pub const CONTINUUM: f32 = -1.0;

/// Checks the `[[contacts]]` entries against the bodies; `heat` says whether the scene conducts heat.
pub fn validate(contacts: &[Contact], bodies: &[Body], heat: bool) -> Result<(), SceneError> {
    let mut seen: Vec<(usize, usize, usize)> = Vec::new();
    for (k, c) in contacts.iter().enumerate() {
        let key = |field: &str| format!("contacts[{k}].{field}");
        let index = |name: &String| -> Result<usize, SceneError> {
            bodies.iter().position(|b| &b.name == name).ok_or_else(|| {
                let known: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
                SceneError::invalid(
                    key("bodies"),
                    format!("no body named {name:?} (bodies: {known:?})"),
                )
            })
        };
        let (a, b) = (index(&c.bodies[0])?, index(&c.bodies[1])?);
        if a == b {
            return Err(SceneError::invalid(
                key("bodies"),
                format!(
                    "a contact joins two different bodies (got {:?} twice)",
                    c.bodies[0]
                ),
            ));
        }
        let pair = (a.min(b), a.max(b));
        if let Some((_, _, other)) = seen.iter().find(|s| (s.0, s.1) == pair) {
            return Err(SceneError::invalid(
                key("bodies"),
                format!(
                    "the pair {:?}, {:?} already has an entry (contacts[{other}])",
                    c.bodies[0], c.bodies[1]
                ),
            ));
        }
        seen.push((pair.0, pair.1, k));
        match c.mechanics {
            ContactMechanics::Bonded => {
                if c.friction_coefficient.is_some() {
                    return Err(SceneError::invalid(
                        key("friction_coefficient"),
                        "only a `mechanics = \"friction\"` contact has a friction coefficient",
                    ));
                }
                if c.separation == Some(true) {
                    return Err(SceneError::invalid(
                        key("separation"),
                        "a bonded contact cannot separate (use `mechanics = \"frictionless\"` or \"friction\")",
                    ));
                }
            }
            m @ (ContactMechanics::Frictionless | ContactMechanics::Friction) => {
                let name = if m == ContactMechanics::Frictionless {
                    "frictionless"
                } else {
                    "friction"
                };
                return Err(SceneError::invalid(
                    key("mechanics"),
                    format!(
                        "`mechanics = \"{name}\"` is not implemented yet: contact interfaces are bonded for now \
                         (the pair is one continuum for momentum); only `conductance` changes the interface"
                    ),
                ));
            }
        }
        if let Some(h) = c.conductance {
            if !(h.is_finite() && h >= 0.0) {
                return Err(SceneError::invalid(
                    key("conductance"),
                    format!("must be a finite number >= 0, W/(m^2 K) (got {h})"),
                ));
            }
            if !heat {
                return Err(SceneError::invalid(
                    key("conductance"),
                    "a thermal contact conductance needs heat conduction (`heat.enabled = true`)",
                ));
            }
        }
    }
    Ok(())
}

/// The GPU's contact table for `n_bodies` bodies (row-major, entry a * n_bodies + b): the conductance h_c of each
/// pair with a `conductance`, [`CONTINUUM`] elsewhere (the diagonal included). `None` when no pair has one (the
/// scene's heat operators are the plain ones).
pub fn conductance_table(contacts: &[Contact], bodies: &[Body]) -> Option<Vec<f32>> {
    let nb = bodies.len();
    let mut table = vec![CONTINUUM; nb * nb];
    let mut any = false;
    for c in contacts {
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

/// The shortest bulk path of a pair across a contact, in units of h (WGSL `CONTACT_MIN_PATH`): a pair nearly
/// parallel to the interface conducts as one this far across, so that no pair's conductance outgrows the thermal
/// step limit's (a lattice interface's nearest pairs cross at dz = dx = h / 1.2).
pub const CONTACT_MIN_PATH: f64 = 0.25;

/// The contact's pair conductance C_ij (W/K) from the pair's interface area `a` (m^2), its bulk path `dz` (m),
/// its conductivity `lambda_ij` (W/(m K), the harmonic mean) and the contact conductance `h_c` (W/(m^2 K)):
/// a / (1 / h_c + dz / lambda_ij) (module docs). The f64 form of the WGSL `contact_canon`.
pub fn interface_conductance(a: f64, dz: f64, lambda_ij: f64, h_c: f64) -> f64 {
    if h_c <= 0.0 || lambda_ij <= 0.0 {
        return 0.0;
    }
    a / (1.0 / h_c + dz / lambda_ij)
}

/// Exact heat crossed per unit area, J/m^2, between two semi-infinite bodies at `t1` and `t2` (deg C or K) joined
/// at t = 0 through a contact conductance `h` (W/(m^2 K)), with effusivities e = sqrt(lambda rho c_p)
/// (W s^0.5/(m^2 K)): Q(t) = (h dT / a^2) (exp(a^2 t) erfc(a sqrt t) - 1 + 2 a sqrt(t / pi)),
/// a = h (1 / e1 + 1 / e2) (the solution of issue 10; Carslaw & Jaeger, Conduction of Heat in Solids, 2nd ed.,
/// section 2.9, for the surface-resistance case). exp(x^2) erfc(x) is evaluated without overflow.
pub fn heat_crossed_exact(t1: f64, t2: f64, h: f64, e1: f64, e2: f64, t: f64) -> f64 {
    let a = h * (1.0 / e1 + 1.0 / e2);
    let x = a * t.sqrt();
    let dt = t1 - t2;
    (h * dt / (a * a)) * (erfcx(x) - 1.0 + 2.0 * x / std::f64::consts::PI.sqrt())
}

/// Terms of the continued fraction of erfc (backward evaluation; 100 give 1e-12 at x = 1).
const ERFC_CF_TERMS: usize = 100;

/// exp(x^2) erfc(x) for x >= 0: from erf below 1, above by the continued fraction
/// erfc(x) = exp(-x^2) / sqrt(pi) / (x + (1/2) / (x + 1 / (x + (3/2) / (x + ...)))) (Abramowitz & Stegun 7.1.14),
/// which stays accurate where exp(x^2) overflows erfc's own range.
fn erfcx(x: f64) -> f64 {
    if x < 1.0 {
        (x * x).exp() * (1.0 - crate::analytic::erf(x))
    } else {
        let mut f = x;
        for k in (1..=ERFC_CF_TERMS).rev() {
            f = x + 0.5 * k as f64 / f;
        }
        1.0 / (std::f64::consts::PI.sqrt() * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_heat_crossed_has_its_limits() {
        // Small a^2 t: the contact resistance dominates, Q ~ h dT t.
        let (e1, e2) = (1.1e4, 5.0e3);
        let q = heat_crossed_exact(100.0, 0.0, 10.0, e1, e2, 1e-6);
        assert!((q / (10.0 * 100.0 * 1e-6) - 1.0).abs() < 1e-3, "{q}");
        // Large a^2 t: ideal contact, Q -> 2 dT e1 e2 / (e1 + e2) sqrt(t / pi) (minus the resistance's lag).
        let t = 1e-3;
        let ideal = 2.0 * 100.0 * e1 * e2 / (e1 + e2) * (t / std::f64::consts::PI).sqrt();
        let q = heat_crossed_exact(100.0, 0.0, 1e12, e1, e2, t);
        assert!((q / ideal - 1.0).abs() < 1e-4, "{q} vs {ideal}");
        // The two branches of erfcx meet.
        assert!((erfcx(0.999_999_999) / erfcx(1.0) - 1.0).abs() < 1e-8);
        // erfc(2) = 4.677734981047266e-3 (Abramowitz & Stegun table 7.1).
        assert!((erfcx(2.0) * (-4.0f64).exp() / 4.677_734_981_047_266e-3 - 1.0).abs() < 1e-10);
    }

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
