//! Shared helpers of the tests that drive the `splat` binary: the command, the shipped configs, scratch output
//! folders, and checks of a finished command.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `splat` binary of this build.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_splat"))
}

/// A shipped config, `configs/<name>`.
pub fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name)
}

/// An empty scratch folder path for this test binary and process (removed if it exists, not created).
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "splat_{}_{name}_{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `out` when the command succeeded; otherwise panics with its status, stdout and stderr.
pub fn ok(out: Output, what: &str) -> Output {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The run.json of the run in `dir`.
pub fn run_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).expect("run.json"))
        .expect("run.json parses")
}

/// A 4 um steel cube at 1400 C, 300 m/s, onto a 6 x 6 x 2 um plate at 20 C, dx = 1 um (64 + 72 particles), run to
/// `t_end` s with an output every ns.
pub fn tiny_impact(t_end: f64) -> String {
    format!("{TINY_IMPACT_BODIES}[run]\nt_end = {t_end:e}\noutput_interval = 1e-9\nreadback_interval = 50\n")
}

/// The scene of [`tiny_impact`] without its `[run]` section.
const TINY_IMPACT_BODIES: &str = r#"
name = "tiny_impact"
[discretisation]
dx = 1.0e-6
h_over_dx = 1.2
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
min = [1.0e-6, 1.0e-6, 3.0e-6]
max = [5.0e-6, 5.0e-6, 7.0e-6]
material = "steel"
velocity = [0.0, 0.0, -300.0]
temperature = 1400
[[bodies]]
name = "plate"
shape = "box"
min = [0.0, 0.0, 0.0]
max = [6.0e-6, 6.0e-6, 2.0e-6]
material = "steel"
velocity = [0.0, 0.0, 0.0]
temperature = 20
"#;
