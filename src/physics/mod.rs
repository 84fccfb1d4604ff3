//! The physics models that the engine runs when a scene asks for them, one module per model, and their registry
//! [`REGISTRY`].
//!
//! A model is a plain [`Model`]: data and function pointers that say everything the engine, the schedule, the
//! scene validation and the run records need from it. The engine ([`crate::gpu::stages`], [`crate::gpu::plan`],
//! [`crate::gpu::config`], [`crate::gpu::passes`], the bind groups), the schedule ([`crate::gpu::schedule`]) and the
//! validation ([`crate::scene::validate`]) iterate the registry instead of naming the models.
//!
//! - scene keys: [`Model::keys`] names the model's keys under its TOML section (a user contract: the paths do
//!   not change when a model moves), with their defaults; the section's (de)serialisation keeps their values in
//!   a [`Values`] (for `[mechanics]`: [`crate::scene::Mechanics::models`]) that the model reads through its own
//!   accessors; [`Model::validate`] checks them;
//! - feature switch: [`Model::switch`] reads the scene into the model's entry of [`Switches`] (0: off; other bits
//!   are the model's own options), which [`crate::gpu::config::Features`] carries and the pipelines are keyed by;
//! - GPU: [`Model::passes`] (its WGSL files), [`Model::groups`] (their bind groups), [`Model::buffers`] (the
//!   buffers a mechanics step needs while the model is on, bytes per particle), [`Model::constants`] (override
//!   constants it adds to any pass, its own and others'), [`Model::uniforms`] (its fields of the uniform block),
//!   [`Model::dispatches`] (what it runs in each stage, with the reason `splat check` prints) and
//!   [`Model::reason_values`] (the `{name}`s of its reasons);
//! - records: [`Model::energy`], the totals slots it books its dissipated energy in, with their record names;
//! - [`Model::twin`]: the f64 CPU twin (`src/reference/`) that the tests hold its WGSL against.
//!
//! A new term modelled on one of these takes its module here, its WGSL, its twin and one line in [`REGISTRY`].
//! Coefficients of a new term go to the GPU as override constants of its pass ([`Model::constants`]): the uniform
//! block ([`crate::gpu::layout::GpuParams`], WGSL `Params`) holds only the fields of the models that predate it.

pub mod artificial_viscosity;
pub mod keys;

pub use keys::{Value, Values};

use crate::gpu::config::{Features, PhysicsConfig};
use crate::gpu::layout::GpuParams;
use crate::gpu::passes::PassDef;
use crate::gpu::stages::{Dispatch, Stage};
use crate::scene::{Scene, SceneError};

/// A bind group of a model's pass: key, pass, and the bindings that take a buffer of another name (the engine's
/// `GroupSpec`).
pub type GroupDef = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// A GPU buffer that a model needs while it is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferDef {
    /// The buffer's WGSL name.
    pub name: &'static str,
    /// Bytes per particle.
    pub bytes_per_particle: u64,
    /// The group the buffer plan lists it under.
    pub group: &'static str,
}

/// A scene key of a model: its name under [`Model::section`], what it means and its default (whose type is the
/// key's). The section's (de)serialisation reads and writes it into the section's [`Values`], from which the model
/// reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    pub name: &'static str,
    pub doc: &'static str,
    pub default: Value,
}

/// A totals slot in which a model books energy, with the names the run records give it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnergySlot {
    /// Index into the GPU totals ([`crate::gpu::plan::totals_slot`]).
    pub slot: usize,
    /// Field of [`crate::sim::Totals`] and of the dissipation record.
    pub name: &'static str,
    /// Column of the energy (J) in diagnostics.csv.
    pub column: &'static str,
    /// Column of its fraction of the initial kinetic energy.
    pub fraction_column: &'static str,
}

/// One physics model: what the engine, the schedule, the validation and the records need from it.
pub struct Model {
    /// The model's name (its module's).
    pub name: &'static str,
    /// The TOML section its keys live in.
    pub section: &'static str,
    /// Its keys, in the section's order.
    pub keys: &'static [Key],
    /// Checks its keys; the error names the offending key (`section.key`).
    pub validate: fn(&Scene) -> Result<(), SceneError>,
    /// Its entry of [`Switches`] for a scene (0: off), given the features decided so far.
    pub switch: fn(&Scene, &Features) -> u32,
    /// Its WGSL passes.
    pub passes: &'static [PassDef],
    /// The bind groups of its passes.
    pub groups: &'static [GroupDef],
    /// The buffers a mechanics step needs while it is on.
    pub buffers: &'static [BufferDef],
    /// The override constants it adds to pass `name` for features `f`.
    pub constants: fn(name: &str, f: &Features) -> Vec<(&'static str, f64)>,
    /// Writes its fields of the uniform block.
    pub uniforms: fn(&PhysicsConfig, &mut GpuParams),
    /// Its dispatches in stage `stage` (after the stage's own), each with its reason.
    pub dispatches: fn(Stage, &Features) -> Vec<Dispatch>,
    /// The scene's values its reasons name as `{name}`.
    pub reason_values: fn(&Scene) -> Vec<(&'static str, String)>,
    /// The totals slots it books its energy in.
    pub energy: &'static [EnergySlot],
    /// Its f64 CPU twin, as a path from the repository root.
    pub twin: &'static str,
}

/// The models, in the order the engine runs their dispatches within a stage and the validation checks their keys.
pub const REGISTRY: &[&Model] = &[&artificial_viscosity::MODEL];

/// The number of models in [`REGISTRY`].
pub const COUNT: usize = REGISTRY.len();

/// Each model's switch, in [`REGISTRY`] order: 0 when off, else bits the model defines (bit 0: on).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Switches(pub [u32; COUNT]);

/// Bit 0 of a model's switch: the model is on.
pub const ON: u32 = 1;

impl Switches {
    /// The switches of a scene, given the features decided so far.
    pub fn of(scene: &Scene, f: &Features) -> Self {
        let mut s = [0; COUNT];
        for (k, m) in REGISTRY.iter().enumerate() {
            s[k] = (m.switch)(scene, f);
        }
        Switches(s)
    }

    /// The switch of model `m`.
    pub fn get(&self, m: &Model) -> u32 {
        self.0[index(m)]
    }

    /// Model `m` is on.
    pub fn on(&self, m: &Model) -> bool {
        self.get(m) & ON != 0
    }

    /// These switches with model `m`'s set to `value`.
    pub fn with(mut self, m: &Model, value: u32) -> Self {
        self.0[index(m)] = value;
        self
    }
}

/// The position of model `m` in [`REGISTRY`].
pub fn index(m: &Model) -> usize {
    REGISTRY
        .iter()
        .position(|r| r.name == m.name)
        .unwrap_or_else(|| panic!("model `{}` is not in the registry", m.name))
}

/// The models that `f` switches on, with their switches.
pub fn active(f: &Features) -> impl Iterator<Item = (&'static Model, u32)> + '_ {
    REGISTRY
        .iter()
        .zip(f.models.0)
        .filter(|(_, s)| s & ON != 0)
        .map(|(m, s)| (*m, s))
}

/// Every model's passes.
pub fn passes() -> impl Iterator<Item = &'static PassDef> {
    REGISTRY.iter().flat_map(|m| m.passes.iter())
}

/// Every model's bind groups.
pub fn groups() -> impl Iterator<Item = &'static GroupDef> {
    REGISTRY.iter().flat_map(|m| m.groups.iter())
}

/// Every model's buffers (the buffers that only some scenes have).
pub fn buffers() -> impl Iterator<Item = &'static BufferDef> {
    REGISTRY.iter().flat_map(|m| m.buffers.iter())
}

/// The override constants that the models add to pass `name` for features `f`.
pub fn constants(name: &str, f: &Features) -> Vec<(&'static str, f64)> {
    REGISTRY
        .iter()
        .flat_map(|m| (m.constants)(name, f))
        .collect()
}

/// The dispatches the active models add to stage `stage`, in registry order.
pub fn dispatches(stage: Stage, f: &Features) -> Vec<Dispatch> {
    active(f)
        .flat_map(|(m, _)| (m.dispatches)(stage, f))
        .collect()
}

/// Checks every model's keys, in registry order.
pub fn validate(scene: &Scene) -> Result<(), SceneError> {
    REGISTRY.iter().try_for_each(|m| (m.validate)(scene))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`COUNT`] is the registry's length, names are unique, and every twin, pass and energy slot exists.
    #[test]
    fn registry_is_consistent() {
        assert_eq!(REGISTRY.len(), COUNT);
        for (k, m) in REGISTRY.iter().enumerate() {
            assert_eq!(index(m), k, "{}: duplicate name", m.name);
            let twin = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(m.twin);
            assert!(twin.is_file(), "{}: no twin at {}", m.name, m.twin);
            for (_, pass, _) in m.groups {
                assert!(
                    crate::gpu::passes::all_passes().any(|p| p.name == *pass),
                    "{}: group of unknown pass {pass}",
                    m.name
                );
            }
            for e in m.energy {
                assert!(
                    crate::gpu::plan::totals_slot::NAMED
                        .iter()
                        .any(|(_, s)| *s == e.slot),
                    "{}: energy slot {} is not a totals slot",
                    m.name,
                    e.slot
                );
                assert!(
                    crate::analysis::records::CSV_HEADER.contains(&e.column)
                        && crate::analysis::records::CSV_HEADER.contains(&e.fraction_column),
                    "{}: energy {} has no record columns",
                    m.name,
                    e.name
                );
            }
            // Each key is a key of its section (with its default), documented.
            let section = match m.section {
                "mechanics" => toml::Table::try_from(crate::scene::Mechanics::default()).unwrap(),
                other => panic!("{}: no default for section [{other}]", m.name),
            };
            for key in m.keys {
                let path = format!("{}.{}", m.section, key.name);
                let default = match key.default {
                    Value::F64(v) => toml::Value::Float(v),
                    Value::Bool(v) => toml::Value::Boolean(v),
                };
                assert_eq!(
                    section.get(key.name),
                    Some(&default),
                    "{path}: not a key of the section with its default"
                );
                assert_eq!(
                    keys::section_keys(m.section)
                        .filter(|(_, k)| k.name == key.name)
                        .count(),
                    1,
                    "{path}: a key of two models"
                );
                assert!(!key.doc.is_empty(), "{path}: undocumented");
            }
        }
    }
}
