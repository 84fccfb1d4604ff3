//! JSON and text outputs, written whole or not at all (see [`crate::snapshot::write_atomic`]).

use std::path::Path;

pub use crate::snapshot::write_atomic;

/// Serialises `value` as pretty JSON and writes it atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    write_atomic(path, text.as_bytes())
}
