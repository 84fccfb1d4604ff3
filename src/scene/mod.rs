//! Scene files: TOML schema, validation and particle generation.
//!
//! A scene file describes the discretisation, the materials, the bodies (spheres
//! and boxes filled with a cubic particle lattice) and the run length. Units are
//! SI throughout (m, s, kg, Pa), temperatures in deg C. Unknown keys are errors,
//! and every error names the offending key as a dotted path such as
//! `materials.steel.density` or `bodies[1].radius`.
//!
//! ```toml
//! name = "drop"
//! [discretisation]
//! dx = 2e-6            # m
//! [materials.steel]
//! density = 7870       # kg/m^3
//! # ...
//! [[bodies]]
//! name = "droplet"
//! shape = "sphere"
//! center = [0, 0, 40e-6]
//! radius = 38e-6
//! material = "steel"
//! ```

pub mod contact;
mod de;
mod fill;
mod schema;
pub mod stop;
pub mod symmetry;
pub(crate) mod validate;

pub use contact::{Contact, ContactMechanics};
pub use fill::{
    generate_particles, kept_count, material_index, particle_count, ParticleSet, MAX_PARTICLES,
};
pub use schema::{
    Auto, Body, BodyRole, ConductionForm, Conservation, Correction, Discretisation, EosKind, Heat,
    KernelKind, Material, MaterialPhase, Mechanics, NeighbourMode, Neighbours, Output, Run, Scene,
    Shape, SurfaceOutput, TimeStepping, ALWAYS_LIQUID_C, CAMERAS, DEFAULT_H_OVER_DX, FRAME_FIELDS,
    FRAME_STYLES, MACH_LIMIT, NEVER_MELTS_C,
};
pub use validate::{folder_name_error, g};

use schema::RawScene;
use std::path::{Path, PathBuf};
use toml::Value;

/// Errors from reading, parsing, overriding or validating a scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The text is not valid TOML, or does not match the schema (missing key,
    /// unknown key, wrong type).
    #[error("{}", parse_display(.key.as_deref(), .message, *.location))]
    Parse {
        /// Dotted path of the offending key, where known.
        key: Option<String>,
        /// What is wrong.
        message: String,
        /// 1-based (line, column) in the scene text, where known.
        location: Option<(usize, usize)>,
    },
    /// A value breaks a rule of the schema.
    #[error("scene key `{key}`: {message}")]
    Invalid {
        /// Dotted path of the offending key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A command-line override is malformed or cannot be applied.
    #[error("--set `{text}`: {message}")]
    Override {
        /// The override as given.
        text: String,
        /// What is wrong.
        message: String,
    },
    /// The scene file cannot be read.
    #[error("cannot read scene file `{}`: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The scene file was read but is not a valid scene.
    #[error("scene file `{}`: {source}", .path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with its contents.
        source: Box<SceneError>,
    },
}

fn parse_display(key: Option<&str>, message: &str, location: Option<(usize, usize)>) -> String {
    let mut s = match key {
        Some(key) => format!("scene key `{key}`: {message}"),
        None => format!("scene: {message}"),
    };
    if let Some((line, column)) = location {
        s.push_str(&format!(" (line {line}, column {column})"));
    }
    s
}

impl SceneError {
    pub(crate) fn invalid(key: impl Into<String>, message: impl Into<String>) -> Self {
        SceneError::Invalid {
            key: key.into(),
            message: message.into(),
        }
    }

    /// Dotted path of the offending key, where the error has one.
    pub fn key(&self) -> Option<&str> {
        match self {
            SceneError::Parse { key, .. } => key.as_deref(),
            SceneError::Invalid { key, .. } => Some(key),
            SceneError::File { source, .. } => source.key(),
            SceneError::Override { .. } | SceneError::Io { .. } => None,
        }
    }
}

/// 1-based (line, column) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Parses an override value as a TOML value, or takes it as a plain string.
fn parse_override_value(text: &str) -> Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .filter(|t| t.len() == 1)
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_owned()))
}

/// Applies one `dotted.key=value` override to the document `root`.
/// An error about a key that an override set is the override's ([`SceneError::Override`]); others pass.
fn blame_override(e: SceneError, overrides: &[String]) -> SceneError {
    let key = match &e {
        SceneError::Invalid { key, .. } => Some(key.as_str()),
        SceneError::Parse { key, .. } => key.as_deref(),
        _ => None,
    };
    let Some(key) = key else { return e };
    // An override owns its key and everything inside it (a structured value such as `contacts=[{...}]` owns
    // `contacts[0].conductance`): both compared as plain dotted paths.
    let dotted = |k: &str| k.replace('[', ".").replace([']', '"'], "");
    let key = dotted(key);
    let owns = |k: &str| {
        let k = dotted(k.trim());
        key == k || key.starts_with(&format!("{k}."))
    };
    match overrides
        .iter()
        .rev()
        .find(|spec| spec.split_once('=').is_some_and(|(k, _)| owns(k)))
    {
        Some(spec) => SceneError::Override {
            text: spec.clone(),
            message: e.to_string(),
        },
        None => e,
    }
}

/// Refuses every NaN or infinite number of the scene document (the file with its overrides), naming its key and
/// value. Inside the scene NaN marks a material key the file left out, so a NaN written in the file must not get
/// that far (it would read as "missing", or as "never melts" for `melting_temperature`); no key takes an
/// infinity.
fn refuse_non_finite(v: &Value, key: &str) -> Result<(), SceneError> {
    match v {
        Value::Float(x) if !x.is_finite() => Err(SceneError::invalid(
            key,
            format!("must be a finite number (got {})", validate::g(*x)),
        )),
        Value::Table(t) => t
            .iter()
            .try_for_each(|(k, v)| refuse_non_finite(v, &de::join_key(key, k))),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| refuse_non_finite(v, &format!("{key}[{i}]"))),
        _ => Ok(()),
    }
}

fn apply_override(root: &mut Value, spec: &str) -> Result<(), SceneError> {
    let fail = |message: String| SceneError::Override {
        text: spec.to_owned(),
        message,
    };
    let (key, value) = spec
        .split_once('=')
        .ok_or_else(|| fail("expected `dotted.key=value`".to_owned()))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(fail("empty key".to_owned()));
    }
    let segments: Vec<&str> = key.split('.').map(str::trim).collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(fail(format!("empty path segment in `{key}`")));
    }
    let value = parse_override_value(value.trim());
    let (last, parents) = segments.split_last().expect("at least one segment");
    let index = |seg: &str, here: &str, len: usize, allow_end: bool| -> Result<usize, SceneError> {
        let i: usize = seg.parse().map_err(|_| {
            fail(format!(
                "`{here}` is an array: expected an index, got `{seg}`"
            ))
        })?;
        if i < len || (allow_end && i == len) {
            Ok(i)
        } else {
            Err(fail(format!(
                "index {i} out of range: `{here}` has {len} elements"
            )))
        }
    };
    let mut current = root;
    for (depth, seg) in parents.iter().enumerate() {
        let here = if depth == 0 {
            "the scene".to_owned()
        } else {
            segments[..depth].join(".")
        };
        current = match current {
            Value::Table(table) => table
                .entry(seg.to_string())
                .or_insert_with(|| Value::Table(toml::Table::new())),
            Value::Array(items) => {
                let i = index(seg, &here, items.len(), false)?;
                &mut items[i]
            }
            other => {
                return Err(fail(format!(
                    "`{here}` is a {}, not a table",
                    other.type_str()
                )));
            }
        };
    }
    let here = segments[..parents.len()].join(".");
    match current {
        Value::Table(table) => {
            table.insert(last.to_string(), value);
        }
        Value::Array(items) => {
            let i = index(last, &here, items.len(), true)?;
            if i == items.len() {
                items.push(value);
            } else {
                items[i] = value;
            }
        }
        other => {
            return Err(fail(format!(
                "`{here}` is a {}, not a table",
                other.type_str()
            )));
        }
    }
    Ok(())
}

/// The density-diffusion coefficient of `mechanics.density_diffusion = "auto"` for a melt that needs it: delta =
/// 0.1, the usual value (Antuono et al. 2010). In the stability matrix (docs/stability.md: a 50 um drop on a wall at
/// 10-1000 m/s, R = 8 dx) it was the one melt option that kept water and the paper's molten steel within 1e-3 of
/// KE0 at every speed (at most 4.0e-4 and 1.9e-4), where the bare melt reached 4.1e-2 (water, 50 m/s) and 0.18
/// (steel, 200 m/s), shifting 0.16 and artificial viscosity 0.14 (both steel, 50 m/s). It takes 0.46-0.61 of KE0
/// as heat over such a spreading, and with heat on it keeps the temperature, (G T) and conduction passes apart
/// from the correction and the force.
pub const DENSITY_DIFFUSION_AUTO: f64 = 0.1;

/// The melt cell Reynolds number ([`Scene::melt_cell_reynolds`]) up to which `"auto"` leaves density diffusion
/// off: the melt's own viscosity damps its particle-scale noise. The stability matrix brackets it: the bare
/// glycerol-like melt (1 Pa s) stayed within 3.2e-4 of KE0 at every speed, at 0.47 to 9.0 (1000 m/s, c0); the
/// bare water and steel melts, at 375 (water at 10 m/s, c = 100 m/s) and above, missed 1e-3 at 7 of their 8
/// speeds (water at 1000 m/s stayed at 7.6e-4). 60 is near the bracket's geometric middle; where in (9, 375) the
/// edge lies is not measured.
pub const MELT_CELL_REYNOLDS_STABLE: f64 = 60.0;

impl Scene {
    /// The values of the models' keys of section `section` ([`crate::physics::Model::section`]).
    pub fn models(&self, section: &str) -> &crate::physics::Values {
        self.mechanics.models_of(section)
    }

    /// Parses and validates a scene from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        Self::from_toml_str_with_overrides(text, &[])
    }

    /// Reads, parses and validates a scene file; errors name the file.
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        Self::from_file_with_overrides(path, &[])
    }

    /// [`Scene::from_file`] with overrides as in [`Scene::from_toml_str_with_overrides`].
    pub fn from_file_with_overrides(
        path: &Path,
        overrides: &[String],
    ) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str_with_overrides(&text, overrides).map_err(|e| match e {
            // An override's error is the command line's, not the file's.
            e @ SceneError::Override { .. } => e,
            e => SceneError::File {
                path: path.to_path_buf(),
                source: Box::new(e),
            },
        })
    }

    /// Parses TOML text, applies `overrides` in order, then validates.
    ///
    /// Each override is `dotted.key=value`; the value is parsed as a TOML value
    /// (number, boolean, array, quoted string, inline table) and otherwise taken
    /// as a plain string. Array elements are addressed by index segments, e.g.
    /// `bodies.0.velocity=[0,0,-100]`. Missing intermediate tables are created.
    pub fn from_toml_str_with_overrides(
        text: &str,
        overrides: &[String],
    ) -> Result<Scene, SceneError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| SceneError::Parse {
            key: None,
            message: one_line(e.message()),
            location: e.span().map(|s| line_column(text, s.start)),
        })?;
        let mut document = Value::Table(table);
        for spec in overrides {
            apply_override(&mut document, spec)?;
        }
        refuse_non_finite(&document, "").map_err(|e| blame_override(e, overrides))?;
        let raw: RawScene = de::from_value(&document).map_err(|e| {
            // Without overrides the text is the document, so toml's own pass
            // can locate the error; use its position when it reports the same problem.
            let location = if overrides.is_empty() {
                match toml::from_str::<RawScene>(text) {
                    Err(te) if one_line(te.message()) == one_line(&e.message) => {
                        te.span().map(|s| line_column(text, s.start))
                    }
                    _ => None,
                }
            } else {
                None
            };
            blame_override(
                SceneError::Parse {
                    key: e.key,
                    message: one_line(&e.message),
                    location,
                },
                overrides,
            )
        })?;
        let scene = raw
            .resolve()
            .and_then(|scene| scene.validate().map(|()| scene))
            .map_err(|e| blame_override(e, overrides))?;
        Ok(scene)
    }

    /// Checks every rule of the schema; the error names the offending key.
    pub fn validate(&self) -> Result<(), SceneError> {
        validate::validate(self)
    }

    /// Fills the material keys the file left out from what the scene needs ([`Material`]'s docs), or names
    /// the missing key: heat needs `conductivity` and `heat_capacity` (and `latent_heat` with a melting point),
    /// a body that is or may become liquid needs `viscosity`, one that is or may become solid `shear_modulus`.
    pub(crate) fn resolve_materials(&mut self) -> Result<(), SceneError> {
        use schema::{MaterialPhase, ALWAYS_LIQUID_C, NEVER_MELTS_C};
        let heat = self.heat_enabled();
        let names: Vec<String> = self.materials.keys().cloned().collect();
        for name in names {
            let users: Vec<&Body> = self.bodies.iter().filter(|b| b.material == name).collect();
            let m = &self.materials[&name];
            let key = |field: &str| de::join_key(&de::join_key("materials", &name), field);
            let need = |v: f64, field: &str, why: String| -> Result<(), SceneError> {
                if v.is_nan() {
                    Err(SceneError::invalid(key(field), format!("missing: {why}")))
                } else {
                    Ok(())
                }
            };
            // The body a missing key is needed for: the first that starts in the phase that needs it (else, with
            // heat, the first user, which may reach it).
            let body_where = |wanted: fn(f64, f64) -> bool| -> String {
                let tm = m.melting_temperature;
                users
                    .iter()
                    .find(|b| tm.is_nan() || wanted(b.temperature, tm))
                    .or(users.first())
                    .map_or(String::new(), |b| format!("body {:?}", b.name))
            };
            let user = body_where(|_, _| true);
            let used = !users.is_empty();
            let (may_be_liquid, may_be_solid, melting) = match m.phase {
                Some(phase) => {
                    let liquid = phase == MaterialPhase::Liquid;
                    let sentinel = if liquid {
                        ALWAYS_LIQUID_C
                    } else {
                        NEVER_MELTS_C
                    };
                    // A resolved scene written out carries the sentinel; anything else is a real melting point.
                    if !m.melting_temperature.is_nan() && m.melting_temperature != sentinel {
                        return Err(SceneError::invalid(
                            key("melting_temperature"),
                            format!(
                                "a material declared `phase = \"{}\"` never changes phase: drop the melting \
                                 temperature or the phase",
                                if phase == MaterialPhase::Liquid { "liquid" } else { "solid" }
                            ),
                        ));
                    }
                    (liquid, !liquid, sentinel)
                }
                None if m.melting_temperature.is_nan() => (false, true, NEVER_MELTS_C),
                None => {
                    let tm = m.melting_temperature;
                    let liquid = users.iter().any(|b| b.temperature >= tm);
                    let solid = users.iter().any(|b| b.temperature < tm);
                    (liquid || heat, solid || heat, tm)
                }
            };
            let changes_phase = heat && m.phase.is_none() && !m.melting_temperature.is_nan();
            if used {
                if heat {
                    need(
                        m.conductivity,
                        "conductivity",
                        format!("{user} conducts heat"),
                    )?;
                    need(
                        m.heat_capacity,
                        "heat_capacity",
                        format!("{user} conducts heat"),
                    )?;
                }
                if changes_phase {
                    need(
                        m.latent_heat,
                        "latent_heat",
                        format!("{user} may melt or freeze at the melting temperature"),
                    )?;
                }
                if may_be_liquid {
                    need(
                        m.viscosity,
                        "viscosity",
                        format!("{} is or may become liquid", body_where(|t, tm| t >= tm)),
                    )?;
                }
                if may_be_solid {
                    need(
                        m.shear_modulus,
                        "shear_modulus",
                        format!("{} is or may become solid", body_where(|t, tm| t < tm)),
                    )?;
                }
            }
            let m = self.materials.get_mut(&name).expect("a listed material");
            let fill = |v: &mut f64, default: f64| {
                if v.is_nan() {
                    *v = default;
                }
            };
            m.melting_temperature = melting;
            fill(&mut m.shear_modulus, 0.0);
            fill(&mut m.viscosity, 0.0);
            fill(&mut m.conductivity, 0.0);
            fill(&mut m.heat_capacity, 1.0);
            fill(&mut m.latent_heat, 0.0);
        }
        Ok(())
    }

    /// Whether heat conduction and phase change run: `heat.enabled`, or by default whether the bodies' initial
    /// temperatures differ.
    pub fn heat_enabled(&self) -> bool {
        self.heat.enabled.unwrap_or_else(|| {
            let t0 = self.bodies.first().map(|b| b.temperature);
            self.bodies.iter().any(|b| Some(b.temperature) != t0)
        })
    }

    /// Whether body `b` is a droplet in the splat analytics (`role`, or by default: it starts moving or at or
    /// above its melting point).
    pub fn is_droplet(&self, b: usize) -> bool {
        let body = &self.bodies[b];
        match body.role {
            BodyRole::Droplet => true,
            BodyRole::Substrate => false,
            BodyRole::Auto => {
                let moving = body
                    .velocity
                    .iter()
                    .chain(&body.angular_velocity)
                    .any(|v| *v != 0.0);
                moving || self.is_molten(body)
            }
        }
    }

    /// Smoothing length h, m.
    pub fn smoothing_length(&self) -> f64 {
        self.discretisation.resolved_h_over_dx() * self.discretisation.dx
    }

    /// Kernel support radius 2h, m.
    pub fn support_radius(&self) -> f64 {
        2.0 * self.smoothing_length()
    }

    /// The body starts at or above its material's melting point.
    pub fn is_molten(&self, body: &Body) -> bool {
        self.materials
            .get(&body.material)
            .is_some_and(|m| body.temperature >= m.melting_temperature)
    }

    /// The bodies that start at or above their material's melting point: the melt that density diffusion and
    /// shifting act on.
    pub fn molten_bodies(&self) -> impl Iterator<Item = &Body> {
        self.bodies.iter().filter(|b| self.is_molten(b))
    }

    /// The largest cell Reynolds number rho c h / mu of the melt (c the liquid's sound speed sqrt(K / rho) at the
    /// moduli the solver uses, h the smoothing length): how weakly its own viscosity damps an acoustic mode of
    /// the particle scale (the damping rate mu / (rho h^2) against its frequency c / h). Infinite for an inviscid
    /// melt; 0 without one.
    pub fn melt_cell_reynolds(&self) -> f64 {
        let h = self.smoothing_length();
        self.molten_bodies()
            .map(|b| {
                let m = &self.materials[&b.material];
                let c = (m.bulk_modulus() / m.density).sqrt();
                if m.viscosity > 0.0 {
                    m.density * c * h / m.viscosity
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max)
    }

    /// The density-diffusion coefficient the scene runs with (`mechanics.density_diffusion`): the number given,
    /// or for `"auto"` [`DENSITY_DIFFUSION_AUTO`] where [`Scene::melt_cell_reynolds`] exceeds
    /// [`MELT_CELL_REYNOLDS_STABLE`], else 0.
    pub fn density_diffusion(&self) -> f64 {
        match self.mechanics.density_diffusion {
            Auto::Value(v) => v,
            Auto::Auto if self.melt_cell_reynolds() > MELT_CELL_REYNOLDS_STABLE => {
                DENSITY_DIFFUSION_AUTO
            }
            Auto::Auto => 0.0,
        }
    }

    /// The resolved scene as TOML; parses back to an equal scene.
    ///
    /// # Panics
    /// If `discretisation.seed` exceeds `i64::MAX` (rejected by validation).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scene serialises to TOML")
    }
}

#[cfg(test)]
mod tests;
