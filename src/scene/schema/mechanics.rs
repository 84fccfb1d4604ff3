//! The `[mechanics]` section's TOML form, written by hand: its own keys and, between them, the keys of the
//! physics models (`src/physics/`, in registry order), so that a model owns its keys and an unknown key is still
//! refused by name with the whole list.

use super::*;

/// The TOML section of [`Mechanics`].
pub(super) const MECHANICS: &str = "mechanics";
/// [`Mechanics`]' own fields before the models' keys.
const MECHANICS_HEAD: [&str; 2] = ["enabled", "gravity"];
/// [`Mechanics`]' own fields after the models' keys.
const MECHANICS_TAIL: [&str; 4] = [
    "hourglass",
    "hourglass_reset_steps",
    "density_diffusion",
    "shifting",
];

impl Mechanics {
    /// The section's keys in order: its own and the models'.
    fn fields() -> &'static [&'static str] {
        static FIELDS: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
        FIELDS.get_or_init(|| {
            crate::physics::keys::fields(&MECHANICS_HEAD, MECHANICS, &MECHANICS_TAIL)
        })
    }
}

impl Serialize for Mechanics {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Mechanics", Self::fields().len())?;
        st.serialize_field("enabled", &self.enabled)?;
        st.serialize_field("gravity", &self.gravity)?;
        self.models.write(&mut st)?;
        st.serialize_field("hourglass", &self.hourglass)?;
        st.serialize_field("hourglass_reset_steps", &self.hourglass_reset_steps)?;
        st.serialize_field("density_diffusion", &self.density_diffusion)?;
        st.serialize_field("shifting", &self.shifting)?;
        st.end()
    }
}

impl<'de> Deserialize<'de> for Mechanics {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Mechanics;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("struct Mechanics")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Mechanics, A::Error> {
                let fields = Mechanics::fields();
                let (head, models) = (MECHANICS_HEAD.len(), Mechanics::default().models.len());
                let mut m = Mechanics::default();
                while let Some(i) = map.next_key_seed(crate::physics::keys::FieldSeed(fields))? {
                    if (head..head + models).contains(&i) {
                        m.models.read(i - head, &mut map)?;
                        continue;
                    }
                    match fields[i] {
                        "enabled" => m.enabled = map.next_value()?,
                        "gravity" => m.gravity = map.next_value()?,
                        "hourglass" => m.hourglass = map.next_value()?,
                        "hourglass_reset_steps" => m.hourglass_reset_steps = map.next_value()?,
                        "density_diffusion" => m.density_diffusion = map.next_value()?,
                        "shifting" => m.shifting = map.next_value()?,
                        other => unreachable!("field `{other}` of [mechanics]"),
                    }
                }
                Ok(m)
            }
        }
        d.deserialize_struct("Mechanics", Self::fields(), V)
    }
}
