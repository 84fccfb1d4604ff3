//! The physics models that the engine runs when a scene asks for them, one module per model, and their registry
//! [`REGISTRY`].
//!
//! A model is a plain [`Model`]: data, and functions of its own keys' values, that say everything the scene, the
//! engine, the schedule and the run records need from it. The module stands below both the scene
//! ([`crate::scene`]) and the engine ([`crate::gpu`]): it names neither, and both iterate the registry instead of
//! naming the models. What a model hands the engine is written in the engine's own words, [`hooks`].
//!
//! - scene keys: [`Model::keys`] names the model's keys under its TOML section (a user contract: the paths do
//!   not change when a model moves), with their defaults and the [`Rule`] the scene validation holds each to; the
//!   section's (de)serialisation keeps their values in a [`Values`] (for `[mechanics]`:
//!   `scene::Mechanics::models`) that the model reads through its own accessors;
//! - feature switch: [`Model::switch`] reads the values into the model's entry of [`Switches`] (0: off; other bits
//!   are the model's own options), which the engine's `Features` carries and the pipelines are keyed by;
//! - GPU: [`Model::passes`] (its WGSL files), [`Model::groups`] (their bind groups), [`Model::buffers`] (the
//!   buffers a mechanics step needs while the model is on, bytes per particle), [`Model::constants`] (override
//!   constants it adds to any pass, its own and others'), [`Model::uniforms`] (its members of the uniform block),
//!   [`Model::dispatches`] (what it runs in each stage, with the reason `splat check` prints) and
//!   [`Model::reason_values`] (the `{name}`s of its reasons);
//! - records: [`Model::energy`], the totals slots it books its dissipated energy in, with their record names;
//! - [`Model::twin`]: the f64 CPU twin (`src/reference/`) that the tests hold its WGSL against.
//!
//! A new term modelled on one of these takes its module here, its WGSL, its twin and one line in [`REGISTRY`].
//! Coefficients of a new term go to the GPU as override constants of its pass ([`Model::constants`]): the uniform
//! block (`gpu::layout::GpuParams`, WGSL `Params`) holds only the members of the models that predate it.

pub mod artificial_viscosity;
pub mod hooks;
pub mod keys;

pub use keys::{Value, Values};

use hooks::{Dispatch, PassDef, Stage};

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

/// A scene key of a model: its name under [`Model::section`], what it means, its default (whose type is the key's)
/// and the rule its value keeps. The section's (de)serialisation reads and writes it into the section's
/// [`Values`], from which the model reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    pub name: &'static str,
    pub doc: &'static str,
    pub default: Value,
    pub rule: Rule,
}

/// What the scene validation ([`crate::scene::validate`]) holds a model key's value to; a number must also be
/// finite. The error names the key as `section.key`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any value of the key's type.
    Any,
    /// A number > 0.
    Positive,
    /// A number >= 0.
    NonNegative,
}

/// A model's value for a member of the uniform block (WGSL `Params`, `gpu::layout::GpuParams`), by the member's
/// name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uniform {
    pub member: &'static str,
    pub value: UniformValue,
}

/// The value of a [`Uniform`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UniformValue {
    /// The value of an `f32` member.
    F32(f32),
    /// Bits or-ed into a `u32` member (the `flags` word).
    Bits(u32),
}

/// A totals slot in which a model books energy, with the names the run records give it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnergySlot {
    /// The totals slot's name (`gpu::plan::totals_slot`, WGSL `SLOT_<name>`).
    pub slot: &'static str,
    /// Field of [`crate::sim::Totals`] and of the dissipation record.
    pub name: &'static str,
    /// Column of the energy (J) in diagnostics.csv.
    pub column: &'static str,
    /// Column of its fraction of the initial kinetic energy.
    pub fraction_column: &'static str,
}

/// One physics model: what the scene, the engine, the schedule and the records need from it. Its functions take
/// the values of its section's keys ([`Values`]) or its own switch.
pub struct Model {
    /// The model's name (its module's).
    pub name: &'static str,
    /// The TOML section its keys live in.
    pub section: &'static str,
    /// Its keys, in the section's order.
    pub keys: &'static [Key],
    /// Its entry of [`Switches`] for its section's values (0: off).
    pub switch: fn(&Values) -> u32,
    /// Its WGSL passes.
    pub passes: &'static [PassDef],
    /// The bind groups of its passes.
    pub groups: &'static [GroupDef],
    /// The buffers a mechanics step needs while it is on.
    pub buffers: &'static [BufferDef],
    /// The override constants it adds to pass `name`, given its switch.
    pub constants: fn(name: &str, switch: u32) -> Vec<(&'static str, f64)>,
    /// Its members of the uniform block, whether it is on or not.
    pub uniforms: fn(&Values) -> Vec<Uniform>,
    /// Its dispatches in stage `stage` (after the stage's own) while it is on, given its switch, each with its
    /// reason.
    pub dispatches: fn(Stage, switch: u32) -> Vec<Dispatch>,
    /// The values its reasons name as `{name}`.
    pub reason_values: fn(&Values) -> Vec<(&'static str, String)>,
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
    /// The switches for the values of the models' sections (`values(section)`).
    pub fn of<'a>(values: impl Fn(&'static str) -> &'a Values) -> Self {
        let mut s = [0; COUNT];
        for (k, m) in REGISTRY.iter().enumerate() {
            s[k] = (m.switch)(values(m.section));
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

/// The models that `s` switches on, with their switches.
pub fn active(s: &Switches) -> impl Iterator<Item = (&'static Model, u32)> + '_ {
    REGISTRY
        .iter()
        .zip(s.0)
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

/// The override constants that the models add to pass `name` for switches `s`.
pub fn constants(name: &str, s: &Switches) -> Vec<(&'static str, f64)> {
    REGISTRY
        .iter()
        .zip(s.0)
        .flat_map(|(m, switch)| (m.constants)(name, switch))
        .collect()
}

/// The dispatches the models that `s` switches on add to stage `stage`, in registry order.
pub fn dispatches(stage: Stage, s: &Switches) -> Vec<Dispatch> {
    active(s)
        .flat_map(|(m, switch)| (m.dispatches)(stage, switch))
        .collect()
}

/// Every model's members of the uniform block, for the values of the models' sections (`values(section)`).
pub fn uniforms<'a>(values: impl Fn(&'static str) -> &'a Values) -> Vec<Uniform> {
    REGISTRY
        .iter()
        .flat_map(|m| (m.uniforms)(values(m.section)))
        .collect()
}

/// The values that the models' reasons name, for the values of the models' sections (`values(section)`).
pub fn reason_values<'a>(
    values: impl Fn(&'static str) -> &'a Values,
) -> Vec<(&'static str, String)> {
    REGISTRY
        .iter()
        .flat_map(|m| (m.reason_values)(values(m.section)))
        .collect()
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
                        .any(|(name, _)| *name == e.slot),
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
