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
    Body, BodyRole, ConductionForm, Conservation, Correction, Discretisation, EosKind, Heat,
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

impl Scene {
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
                let molten = self
                    .materials
                    .get(&body.material)
                    .is_some_and(|m| body.temperature >= m.melting_temperature);
                moving || molten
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

    /// The resolved scene as TOML; parses back to an equal scene.
    ///
    /// # Panics
    /// If `discretisation.seed` exceeds `i64::MAX` (rejected by validation).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scene serialises to TOML")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "minimal"

[discretisation]
dx = 1e-6

[materials.steel]
density = 7870
youngs_modulus = 200e9
shear_modulus = 70e9
yield_stress = 1.2e6
viscosity = 5.4e-3
conductivity = 28
heat_capacity = 560
melting_temperature = 1280
latent_heat = 84e3

[[bodies]]
name = "cube"
shape = "box"
min = [0, 0, 0]
max = [4e-6, 4e-6, 4e-6]
material = "steel"
"#;

    fn parse_err(text: &str) -> String {
        Scene::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn materials_state_only_what_the_scene_uses() {
        let water = "name = \"drop\"\n[discretisation]\ndx = 1e-6\n[materials.water]\ndensity = 1000\n\
                     bulk_modulus = 2.2e9\nviscosity = 1e-3\nphase = \"liquid\"\n[[bodies]]\nname = \"drop\"\n\
                     shape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 4e-6\nmaterial = \"water\"\n";
        // An isothermal liquid: no shear modulus, yield, latent heat, melting point or thermal keys.
        let s = Scene::from_toml_str(water).unwrap();
        let m = &s.materials["water"];
        assert_eq!(m.melting_temperature, ALWAYS_LIQUID_C);
        assert_eq!(
            (m.shear_modulus, m.latent_heat, m.conductivity),
            (0.0, 0.0, 0.0)
        );
        assert!(
            crate::gpu::config::features(&s).viscosity
                && !crate::gpu::config::features(&s).elasticity
        );
        // The file written out reads back the same.
        let again = Scene::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(again, s);
        // A liquid needs its viscosity; a declared phase has no melting point.
        let e = parse_err(&water.replace("viscosity = 1e-3\n", ""));
        assert!(
            e.contains("materials.water.viscosity") && e.contains("liquid"),
            "{e}"
        );
        let e = parse_err(&water.replace(
            "phase = \"liquid\"\n",
            "phase = \"liquid\"\nmelting_temperature = 0\n",
        ));
        assert!(e.contains("materials.water.melting_temperature"), "{e}");
        // A cold solid without heat needs no viscosity or thermal keys.
        let solid = MINIMAL
            .replace("viscosity = 5.4e-3\n", "")
            .replace("conductivity = 28\nheat_capacity = 560\nmelting_temperature = 1280\nlatent_heat = 84e3\n", "");
        let s = Scene::from_toml_str(&solid).unwrap();
        assert_eq!(s.materials["steel"].melting_temperature, NEVER_MELTS_C);
        assert_eq!(s.materials["steel"].viscosity, 0.0);
        assert_eq!(Scene::from_toml_str(&s.to_toml_string()).unwrap(), s);
        // Heat (two temperatures) needs the thermal keys, and a melting point its latent heat.
        let hot = format!(
            "{MINIMAL}\n[[bodies]]\nname = \"hot\"\nshape = \"box\"\nmin = [0, 0, 5e-6]\nmax = [4e-6, 4e-6, 9e-6]\n\
             material = \"steel\"\ntemperature = 500\n"
        );
        assert!(Scene::from_toml_str(&hot).is_ok());
        let e = parse_err(&hot.replace("conductivity = 28\n", ""));
        assert!(
            e.contains("materials.steel.conductivity") && e.contains("conducts heat"),
            "{e}"
        );
        let e = parse_err(&hot.replace("latent_heat = 84e3\n", ""));
        assert!(e.contains("materials.steel.latent_heat"), "{e}");
        let e = parse_err(&hot.replace("viscosity = 5.4e-3\n", ""));
        assert!(
            e.contains("materials.steel.viscosity") && e.contains("may become liquid"),
            "{e}"
        );
    }

    fn overrides(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn minimal_scene_parses_with_defaults() {
        let s = Scene::from_toml_str(MINIMAL).unwrap();
        assert_eq!(s.name, "minimal");
        assert_eq!(s.description, None);
        let d = &s.discretisation;
        assert_eq!((d.dx, d.h_over_dx, d.target_neighbours), (1e-6, None, None));
        assert_eq!(d.kernel, KernelKind::WendlandC2);
        assert_eq!((d.jitter, d.seed), (0.0, 1));
        assert!((s.smoothing_length() - 1.2e-6).abs() < 1e-18);
        assert!((s.support_radius() - 2.4e-6).abs() < 1e-18);
        assert_eq!(s.correction, Correction::default());
        assert_eq!(s.correction.condition_threshold, 20.0);
        assert_eq!(s.neighbours.max_neighbours, 128);
        assert_eq!(s.neighbours.hash_load, 2.0);
        assert_eq!(s.run, Run::default());
        assert_eq!(s.run.readback_interval, 50);
        let b = &s.bodies[0];
        assert_eq!(b.velocity, [0.0; 3]);
        assert_eq!(b.temperature, 20.0);
        assert_eq!(b.fixed_below, None);
        assert_eq!(
            b.shape,
            Shape::Box {
                min: [0.0; 3],
                max: [4e-6; 3]
            }
        );
        let m = &s.materials["steel"];
        assert_eq!(m.yield_stress, Some(1.2e6));
        assert!(m.sound_speed() > 8000.0 && m.sound_speed() < 9000.0);
    }

    #[test]
    fn kernel_and_run_defaults() {
        let text = MINIMAL.replace(
            "dx = 1e-6",
            "dx = 1e-6\nkernel = \"cubic_spline\"\ntarget_neighbours = 50",
        ) + "[run]\nt_end = 1e-7\n";
        let s = Scene::from_toml_str(&text).unwrap();
        assert_eq!(s.discretisation.kernel, KernelKind::CubicSpline);
        let n = 4.0 / 3.0 * std::f64::consts::PI * s.support_radius().powi(3) / 1e-18;
        assert!((n - 50.0).abs() < 1e-9);
        assert!((s.run.output_interval - 1e-8).abs() < 1e-20);
        let e = parse_err(&MINIMAL.replace("dx = 1e-6", "dx = 1e-6\nkernel = \"gauss\""));
        assert!(
            e.contains("discretisation.kernel") && e.contains("gauss"),
            "{e}"
        );
    }

    #[test]
    fn missing_key_is_named() {
        let e = parse_err(&MINIMAL.replace("density = 7870\n", ""));
        assert!(e.contains("materials.steel.density"), "{e}");
        assert!(e.contains("missing field `density`"), "{e}");
        // toml points at the header of the table that lacks the key.
        assert!(e.contains("line 7, column 1"), "{e}");
        let e = parse_err(&MINIMAL.replace("dx = 1e-6\n", ""));
        assert!(e.contains("discretisation.dx"), "{e}");
        let e = parse_err(&MINIMAL.replace("max = [4e-6, 4e-6, 4e-6]\n", ""));
        assert!(e.contains("bodies[0].max"), "{e}");
        let e = parse_err(&MINIMAL.replace("material = \"steel\"\n", ""));
        assert!(e.contains("bodies[0].material"), "{e}");
    }

    /// `[mechanics]` holds its own keys and the models' (after `gravity`, in registry order): the unknown-key
    /// message lists them all in that order, a model key's value has its type, and they serialise in that order.
    #[test]
    fn mechanics_keys_include_the_models() {
        let e = parse_err(&format!("{MINIMAL}[mechanics]\nav_alphaa = 1\n"));
        assert!(
            e.contains(
                "unknown field `av_alphaa`, expected one of `enabled`, `gravity`, `av_alpha`, `av_beta`, \
                 `av_compression_only`, `av_switch`, `av_eta2`, `hourglass`, `hourglass_reset_steps`, \
                 `density_diffusion`, `shifting`"
            ) && e.contains("mechanics.av_alphaa"),
            "{e}"
        );
        let e = parse_err(&format!("{MINIMAL}[mechanics]\nav_switch = 3\n"));
        assert!(
            e.contains("mechanics.av_switch") && e.contains("expected a boolean"),
            "{e}"
        );
        let text =
            format!("{MINIMAL}[mechanics]\nav_alpha = 0.5\nav_switch = true\nhourglass = 0.1\n");
        let scene = Scene::from_toml_str(&text).unwrap();
        let m = &scene.mechanics;
        use crate::physics::artificial_viscosity as av;
        assert_eq!(
            (av::alpha(m), av::beta(m), av::balsara(m)),
            (0.5, 0.0, true)
        );
        assert_eq!(m.hourglass, 0.1);
        let out = scene.to_toml_string();
        let keys: Vec<&str> = out
            .split("[mechanics]\n")
            .nth(1)
            .unwrap()
            .lines()
            .take_while(|l| !l.is_empty())
            .map(|l| l.split(" = ").next().unwrap())
            .collect();
        assert_eq!(
            keys,
            [
                "enabled",
                "gravity",
                "av_alpha",
                "av_beta",
                "av_compression_only",
                "av_switch",
                "av_eta2",
                "hourglass",
                "hourglass_reset_steps",
                "density_diffusion",
                "shifting"
            ]
        );
        assert_eq!(Scene::from_toml_str(&out).unwrap(), scene);
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = parse_err(&format!("colour = \"red\"\n{MINIMAL}"));
        assert!(e.contains("`colour`") && e.contains("unknown field"), "{e}");
        assert!(e.contains("line 1, column 1"), "{e}");
        let e =
            parse_err(&MINIMAL.replace("latent_heat = 84e3", "latent_heat = 84e3\nboiling = 3000"));
        assert!(e.contains("materials.steel.boiling"), "{e}");
        assert!(e.contains("line 17"), "{e}");
        let e = parse_err(&format!("{MINIMAL}spin = [0, 0, 1]\n"));
        assert!(e.contains("bodies[0].spin"), "{e}");
        let e = parse_err(&format!("{MINIMAL}radius = 1e-6\n"));
        assert!(
            e.contains("bodies[0].radius") && e.contains("not allowed"),
            "{e}"
        );
        let e = parse_err(&format!("{MINIMAL}[run]\nsteps = 5\n"));
        assert!(e.contains("run.steps"), "{e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = parse_err(&MINIMAL.replace("density = 7870", "density = \"heavy\""));
        assert!(e.contains("materials.steel.density"), "{e}");
        assert!(e.contains("invalid type"), "{e}");
        assert!(e.contains("line 8, column 11"), "{e}");
        let e = parse_err(&MINIMAL.replace("max = [4e-6, 4e-6, 4e-6]", "max = [4e-6, 4e-6]"));
        assert!(e.contains("bodies[0].max"), "{e}");
    }

    #[test]
    fn syntax_error_has_position() {
        let e = parse_err("name = \"x\"\n[discretisation\n");
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn invalid_values_are_named() {
        let e = parse_err(&MINIMAL.replace("density = 7870", "density = -1"));
        assert_eq!(
            e,
            "scene key `materials.steel.density`: must be > 0 (got -1)"
        );
        let e = parse_err(&MINIMAL.replace(
            "dx = 1e-6",
            "dx = 1e-6\nh_over_dx = 1.3\ntarget_neighbours = 60",
        ));
        assert!(
            e.contains("discretisation.h_over_dx")
                && e.contains("discretisation.target_neighbours"),
            "{e}"
        );
        let cases = [
            ("name = \"minimal\"", "name = \"\"", "`name`"),
            ("dx = 1e-6", "dx = 0", "discretisation.dx"),
            ("dx = 1e-6", "dx = nan", "discretisation.dx"),
            (
                "dx = 1e-6",
                "dx = 1e-6\nh_over_dx = 5",
                "discretisation.h_over_dx",
            ),
            (
                "dx = 1e-6",
                "dx = 1e-6\ntarget_neighbours = 2",
                "discretisation.target_neighbours",
            ),
            (
                "dx = 1e-6",
                "dx = 1e-6\njitter = 0.5",
                "discretisation.jitter",
            ),
            (
                "youngs_modulus = 200e9",
                "youngs_modulus = 300e9",
                "materials.steel.youngs_modulus",
            ),
            (
                "youngs_modulus = 200e9",
                "bulk_modulus = 1e9\nyoungs_modulus = 200e9",
                "materials.steel.youngs_modulus",
            ),
            ("youngs_modulus = 200e9", "", "materials.steel.bulk_modulus"),
            (
                "shear_modulus = 70e9",
                "shear_modulus = -1",
                "materials.steel.shear_modulus",
            ),
            (
                "shear_modulus = 70e9",
                "shear_modulus = 70e9\nsound_speed_scale = 0",
                "materials.steel.sound_speed_scale",
            ),
            (
                "shear_modulus = 70e9",
                "shear_modulus = 70e9\nsound_speed_scale = 1.5",
                "materials.steel.sound_speed_scale",
            ),
            (
                "heat_capacity = 560",
                "heat_capacity = 0",
                "materials.steel.heat_capacity",
            ),
            (
                "viscosity = 5.4e-3",
                "viscosity = -1",
                "materials.steel.viscosity",
            ),
            (
                "yield_stress = 1.2e6",
                "yield_stress = inf",
                "materials.steel.yield_stress",
            ),
            (
                "material = \"steel\"",
                "material = \"lead\"",
                "bodies[0].material",
            ),
            (
                "max = [4e-6, 4e-6, 4e-6]",
                "max = [4e-6, 1e-6, 4e-6]",
                "bodies[0].max",
            ),
            (
                "name = \"cube\"",
                "name = \"cube\"\ntemperature = -300",
                "bodies[0].temperature",
            ),
            (
                "name = \"cube\"",
                "name = \"cube\"\nvelocity = [0, inf, 0]",
                "bodies[0].velocity[1]",
            ),
        ];
        for (from, to, key) in cases {
            let e = parse_err(&MINIMAL.replace(from, to));
            assert!(e.contains(key), "{to:?}: {e}");
        }
        let e = parse_err(&format!("{MINIMAL}[correction]\ncondition_threshold = 1\n"));
        assert!(e.contains("correction.condition_threshold"), "{e}");
        let e = parse_err(&format!("{MINIMAL}[neighbours]\nmax_neighbours = 0\n"));
        assert!(e.contains("neighbours.max_neighbours"), "{e}");
        let e = parse_err(&format!("{MINIMAL}[run]\nt_end = -1\n"));
        assert!(e.contains("run.t_end"), "{e}");
        let e = parse_err(&format!("{MINIMAL}[run]\nreadback_interval = 0\n"));
        assert!(e.contains("run.readback_interval"), "{e}");
        let no_bodies = &MINIMAL[..MINIMAL.find("[[bodies]]").unwrap()];
        assert!(parse_err(no_bodies).contains("`bodies`"));
        let sphere = "[[bodies]]\nname = \"s\"\nshape = \"sphere\"\ncenter = [0, 0, 0]\n\
                      radius = 5e-7\nmaterial = \"steel\"\n";
        let e = parse_err(&format!("{no_bodies}{sphere}"));
        assert!(
            e.contains("bodies[0].radius") && e.contains("smaller than the bodies"),
            "{e}"
        );
    }

    #[test]
    fn overlapping_bodies_are_rejected() {
        let second = |z: f64| {
            format!(
                "{MINIMAL}[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [2e-6, 2e-6, {z:e}]\n\
                 radius = 2e-6\nmaterial = \"steel\"\n"
            )
        };
        // Gap 0.4 dx: too close.
        let e = parse_err(&second(6.4e-6));
        assert!(
            e.contains("bodies[1]") && e.contains("\"drop\"") && e.contains("\"cube\""),
            "{e}"
        );
        // Gap 1 dx: fine.
        Scene::from_toml_str(&second(7e-6)).unwrap();
        // Two boxes sharing a face are in ideal contact (their lattices sit dx/2 inside each face): fine.
        let box_at = |x0: f64| {
            format!(
                "{MINIMAL}[[bodies]]\nname = \"cube2\"\nshape = \"box\"\nmin = [{x0:e}, 0, 0]\n\
                 max = [8e-6, 4e-6, 4e-6]\nmaterial = \"steel\"\n"
            )
        };
        Scene::from_toml_str(&box_at(4e-6)).unwrap();
        // Overlapping boxes are not.
        let e = parse_err(&box_at(3e-6));
        assert!(e.contains("overlaps") && e.contains("\"cube2\""), "{e}");
    }

    #[test]
    fn overrides_apply() {
        let s = Scene::from_toml_str_with_overrides(
            MINIMAL,
            &overrides(&[
                "discretisation.dx=2e-6",
                "bodies.0.velocity=[0,0,-5]",
                "name = renamed",
                "run.t_end=1e-6",
                "discretisation.kernel=cubic_spline",
            ]),
        )
        .unwrap();
        assert_eq!(s.discretisation.dx, 2e-6);
        assert_eq!(s.bodies[0].velocity, [0.0, 0.0, -5.0]);
        assert_eq!(s.name, "renamed");
        assert_eq!(s.run.t_end, 1e-6);
        assert_eq!(s.discretisation.kernel, KernelKind::CubicSpline);
    }

    #[test]
    fn bad_overrides_are_named() {
        for bad in [
            "discretisation.dx",
            "=3",
            "a..b=1",
            "name.x=1",
            "bodies.x.name=a",
            "bodies.5.name=a",
        ] {
            let e = Scene::from_toml_str_with_overrides(MINIMAL, &overrides(&[bad]))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("--set `{bad}`")), "{bad}: {e}");
        }
        let e = Scene::from_toml_str_with_overrides(
            MINIMAL,
            &overrides(&["materials.steel.density=-2"]),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("materials.steel.density"), "{e}");
        let e = Scene::from_toml_str_with_overrides(MINIMAL, &overrides(&["discretisation.dxx=1"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("discretisation.dxx"), "{e}");
    }

    #[test]
    fn toml_round_trip() {
        let text = MINIMAL.replace("dx = 1e-6", "dx = 1e-6\njitter = 0.1\nseed = 99")
            + "[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [2e-6, 2e-6, 9e-6]\n\
               radius = 2e-6\nmaterial = \"steel\"\nvelocity = [0, 0, -200]\ntemperature = 1380\n\
               fixed_below = -1.0\n[run]\nt_end = 2e-7\n";
        let s = Scene::from_toml_str(&text).unwrap();
        let out = s.to_toml_string();
        let back = Scene::from_toml_str(&out).unwrap_or_else(|e| panic!("{e}\n{out}"));
        assert_eq!(s, back, "{out}");
        assert_eq!(back.to_toml_string(), out);
    }

    #[test]
    fn file_errors_name_the_file() {
        let missing = Path::new("/nonexistent/scene.toml");
        let e = Scene::from_file(missing).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/scene.toml"), "{e}");
        let dir = std::env::temp_dir().join(format!("scene_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.toml");
        std::fs::write(&path, MINIMAL.replace("density = 7870", "density = -1")).unwrap();
        let err = Scene::from_file(&path).unwrap_err();
        assert_eq!(err.key(), Some("materials.steel.density"));
        let e = err.to_string();
        assert!(
            e.contains("bad.toml") && e.contains("materials.steel.density"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn config(name: &str) -> Scene {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name);
        Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn shipped_configs_parse() {
        let tiny = config("tiny_box.toml");
        assert_eq!(generate_particles(&tiny).unwrap().len(), 216);

        let coarse = config("paper_steel_coarse.toml");
        let p = generate_particles(&coarse).unwrap();
        let per_body = |b: u32| p.body.iter().filter(|&&x| x == b).count();
        println!(
            "paper_steel_coarse: {} particles ({} + {}), {} fixed",
            p.len(),
            per_body(0),
            per_body(1),
            p.fixed.iter().filter(|&&f| f).count()
        );
        assert_eq!((per_body(0), per_body(1)), (1064, 40 * 40 * 4));

        let paper = config("paper_steel_200ms.toml");
        assert_eq!(paper.discretisation.dx, 2e-6);
        assert_eq!(paper.run.t_end, 200e-9);
        let p = generate_particles(&paper).unwrap();
        let per_body = |b: u32| p.body.iter().filter(|&&x| x == b).count();
        println!(
            "paper_steel_200ms: {} particles ({} + {}), {} fixed",
            p.len(),
            per_body(0),
            per_body(1),
            p.fixed.iter().filter(|&&f| f).count()
        );
        assert_eq!((per_body(0), per_body(1)), (28_768, 160 * 160 * 20));
        assert_eq!(p.fixed.iter().filter(|&&f| f).count(), 2 * 160 * 160);
    }
}
