//! The `[[contacts]]` entries of a scene and their checks: how two bodies interact across their interface. The
//! physics of each kind, and the GPU tables built from the entries, are in [`crate::contact`]; the codes and the
//! layout of the mechanics table, and the pair conductance law, are here, below both the tables and their CPU
//! twins (`crate::reference`).

use crate::scene::SceneError;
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
    /// Contact modulus of a separating contact in units of the harmonic mean of the two bodies' P-wave moduli
    /// rho0 c^2, dimensionless, > 0; default [`DEFAULT_STIFFNESS`]. Larger: less interpenetration under load, a
    /// stiffer (shorter-period) interface and, past the default, a shorter time step (the contact's own limit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// Regularisation speed of Coulomb friction, m/s, > 0; default [`DEFAULT_SLIP_SPEED`]: below it the friction
    /// force falls linearly with the sliding speed (a stuck contact creeps at about this speed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_speed: Option<f64>,
}

/// Default `stiffness`: the contact modulus 1/20 of the bodies' (harmonic mean) P-wave modulus. A particle's
/// contact stiffness is about 12.6 C dx (both sides' potentials, phi's slope 2.5 phi_0 / dx at rest contact,
/// h = 1.2 dx), so at 1/20 its period is about the bulk's shortest and the contact's step limit (cfl_acoustic /
/// omega) stays above the acoustic one between like materials; the interpenetration is then 8 % of dx under
/// the 9.3 GPa elastic shock of a copper bar at 227 m/s, and under 1 % of dx under plastic flow. At 1 (the full
/// modulus) the contact's step limit cut the Taylor bar's step 4.2 times.
pub const DEFAULT_STIFFNESS: f64 = 0.05;
/// Default `slip_speed`, m/s: small against the sliding speeds of impact (m/s and up).
pub const DEFAULT_SLIP_SPEED: f64 = 1e-3;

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

/// Checks the `[[contacts]]` entries against the bodies' names, in the scene's order; `heat` says whether the
/// scene conducts heat.
pub fn validate(contacts: &[Contact], bodies: &[&str], heat: bool) -> Result<(), SceneError> {
    let mut seen: Vec<(usize, usize, usize)> = Vec::new();
    for (k, c) in contacts.iter().enumerate() {
        let key = |field: &str| format!("contacts[{k}].{field}");
        let index = |name: &String| -> Result<usize, SceneError> {
            bodies
                .iter()
                .position(|b| *b == name.as_str())
                .ok_or_else(|| {
                    SceneError::invalid(
                        key("bodies"),
                        format!("no body named {name:?} (bodies: {bodies:?})"),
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
            ContactMechanics::Frictionless | ContactMechanics::Friction => {
                let friction = c.mechanics == ContactMechanics::Friction;
                match (friction, c.friction_coefficient) {
                    (true, None) => {
                        return Err(SceneError::invalid(
                            key("friction_coefficient"),
                            "a `mechanics = \"friction\"` contact needs its Coulomb coefficient (>= 0)",
                        ))
                    }
                    (true, Some(mu)) if !(mu.is_finite() && mu >= 0.0) => {
                        return Err(SceneError::invalid(
                            key("friction_coefficient"),
                            format!("must be a finite number >= 0 (got {mu})"),
                        ))
                    }
                    (false, Some(_)) => {
                        return Err(SceneError::invalid(
                            key("friction_coefficient"),
                            "a frictionless contact has no friction coefficient (use `mechanics = \"friction\"`)",
                        ))
                    }
                    _ => {}
                }
                if c.separation == Some(false) {
                    return Err(SceneError::invalid(
                        key("separation"),
                        "a sliding contact that cannot separate is not implemented yet: frictionless and friction \
                         contacts separate (leave `separation` out or set it true)",
                    ));
                }
            }
        }
        if c.mechanics == ContactMechanics::Bonded
            && (c.stiffness.is_some() || c.slip_speed.is_some())
        {
            return Err(SceneError::invalid(
                key(if c.stiffness.is_some() {
                    "stiffness"
                } else {
                    "slip_speed"
                }),
                "only a separating (frictionless or friction) contact has a contact stiffness or slip speed",
            ));
        }
        for (field, v) in [("stiffness", c.stiffness), ("slip_speed", c.slip_speed)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(SceneError::invalid(
                        key(field),
                        format!("must be a finite number > 0 (got {v})"),
                    ));
                }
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

impl Contact {
    /// Whether the pair is separate continua that may part (`"frictionless"` or `"friction"`), not bonded.
    pub fn separates(&self) -> bool {
        self.mechanics != ContactMechanics::Bonded
    }
}

/// WGSL `CONTACT_BONDED` and its siblings: the mechanics code of a pair in the mechanics table.
pub const MECH_BONDED: f32 = 0.0;
pub const MECH_FRICTIONLESS: f32 = 1.0;
pub const MECH_FRICTION: f32 = 2.0;
/// Entries (vec4) per pair of the mechanics table.
pub const MECH_ENTRY: usize = 2;

/// The pair's h_c in the mechanics table for a contact without `conductance`: the bulk path alone (ideal).
pub const MECH_IDEAL_CONDUCTANCE: f32 = -1.0;

/// The shortest bulk path of a pair across a contact, in units of h (WGSL `CONTACT_MIN_PATH`): a pair nearly
/// parallel to the interface conducts as one this far across, so that no pair's conductance outgrows the thermal
/// step limit's (a lattice interface's nearest pairs cross at dz = dx = h / 1.2).
pub const CONTACT_MIN_PATH: f64 = 0.25;

/// The contact's pair conductance C_ij (W/K) from the pair's interface area `a` (m^2), its bulk path `dz` (m),
/// its conductivity `lambda_ij` (W/(m K), the harmonic mean) and the contact conductance `h_c` (W/(m^2 K)):
/// a / (1 / h_c + dz / lambda_ij) ([`crate::contact`] module docs). The f64 form of the WGSL `contact_canon`.
pub fn interface_conductance(a: f64, dz: f64, lambda_ij: f64, h_c: f64) -> f64 {
    if h_c <= 0.0 || lambda_ij <= 0.0 {
        return 0.0;
    }
    a / (1.0 / h_c + dz / lambda_ij)
}
