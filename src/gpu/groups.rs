//! The bind groups of the engine: which buffer each binding of a pass binds, the override constants each pass is
//! compiled with, and the building of the groups.

use super::config::Features;

/// A bind group of the engine: its key, the pass, and the bindings that take a buffer of another name.
pub(super) type GroupSpec = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// The bind groups of the run. A binding binds the buffer of its own WGSL name unless renamed here.
pub(super) const GROUPS: &[GroupSpec] = &[
    ("grid_plan", "grid_plan", &[]),
    ("grid_key", "grid_key", &[]),
    ("grid_scan", "grid_scan", &[]),
    ("grid_scatter", "grid_scatter", &[]),
    ("grid_sort_cells", "grid_sort_cells", &[]),
    ("neighbours", "neighbours", &[]),
    ("correction", "correction", &[]),
    (
        "grad_vel",
        "gradient",
        &[("in_v", "vel"), ("out_v", "velgrad")],
    ),
    (
        "grad_rho",
        "gradient",
        &[("in_s", "rho"), ("out_s", "rho_grad")],
    ),
    (
        "grad_temp",
        "gradient",
        &[("in_s", "temp"), ("out_s", "tgrad")],
    ),
    ("material", "material", &[]),
    ("force", "force", &[]),
    ("hourglass", "hourglass", &[]),
    ("integrate", "integrate", &[]),
    ("density_diffusion", "density_diffusion", &[]),
    ("shifting", "shifting", &[]),
    ("thermal", "thermal", &[("rate_w", "heat_rate")]),
    // The conduction rate of a scene with thermal contacts: with the heat operators' own correction.
    (
        "thermal_contacts",
        "thermal",
        &[("rate_w", "heat_rate"), ("bmat", "bmat_t")],
    ),
    ("correction_thermal", "correction", &[]),
    ("contact_force", "contact_force", &[]),
];

/// The bind groups of the operator scratch (tests, bench, diagnostics), built when the scratch is allocated.
pub(super) const SCRATCH_GROUPS: &[GroupSpec] = &[
    ("gradient", "gradient", &[]),
    ("adjoint", "adjoint", &[]),
    ("correction_diag", "correction", &[]),
];

/// The override constants of a pass for `features`.
pub(super) fn pass_constants(name: &str, features: &Features) -> Vec<(&'static str, f64)> {
    let mut c = own_constants(name, features);
    c.extend(crate::physics::constants(name, &features.models));
    c
}

/// The override constants of a pass that the engine itself sets (the models add theirs).
fn own_constants(name: &str, features: &Features) -> Vec<(&'static str, f64)> {
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    match name {
        "material" => vec![
            ("HAS_ELASTICITY", b(features.elasticity)),
            ("HAS_PLASTICITY", b(features.plasticity)),
            ("HAS_VISCOSITY", b(features.viscosity)),
            ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
        ],
        "hourglass" => vec![("HOURGLASS_COEFF", features.hourglass as f64)],
        "integrate" => vec![
            ("HAS_HOURGLASS", b(features.hourglass > 0.0)),
            ("HAS_CLAMP", b(features.clamped)),
            ("HAS_SHIFT", b(features.shifting > 0.0)),
        ],
        "neighbours" => vec![("HAS_SEPARATION", b(features.separation))],
        "contact_force" => vec![("HAS_CONTACT_HEAT", b(features.separation && features.heat))],
        "density_diffusion" => vec![("DIFFUSION_DELTA", features.density_diffusion as f64)],
        "shifting" => vec![("SHIFT_COEFF", features.shifting as f64)],
        "correction" => vec![("GRAD_TEMP", b(features.fused_heat()))],
        "totals" => vec![
            ("HAS_MECHANICS", b(features.mechanics)),
            ("HAS_CLAMP", b(features.mechanics && features.clamped)),
            ("HAS_ENERGY2", b(features.energy2())),
            ("HAS_CONTACT", b(features.mechanics && features.separation)),
            ("HAS_HEAT", b(features.heat)),
            ("DISSIPATION_HEATING", b(features.dissipation_heating)),
        ],
        "force" => {
            let mut c = conduction_constants(features);
            c.push(("HAS_HEAT", b(features.fused_heat())));
            c
        }
        "thermal" => {
            let mut c = conduction_constants(features);
            c.extend([
                ("DISSIPATION_HEATING", b(features.dissipation_heating)),
                ("HAS_CONTACTS", b(features.thermal_contacts)),
                ("HAS_ENERGY2", b(features.energy2())),
            ]);
            c
        }
        _ => vec![],
    }
}

/// The conduction operator's override constants (`shaders/common/conduction.wgsl`).
fn conduction_constants(features: &Features) -> Vec<(&'static str, f64)> {
    vec![
        ("CONDUCTION", features.conduction.gpu_id() as f64),
        ("RESIDUAL_COEFF", features.residual as f64),
        ("PAIRWISE_ETA2", features.pairwise_eta2 as f64),
    ]
}

/// Key of the bind group of entry point `entry` in group `group`.
pub(super) fn group_key(group: &str, entry: &str) -> String {
    format!("{group}/{entry}")
}

/// The reorder pass's gather and copy-back entry points for a field of `words` 32-bit words per particle.
pub(super) fn reorder_entries(words: u32) -> (&'static str, &'static str) {
    match words {
        1 => ("reorder_x1", "copy_x1"),
        4 => ("reorder_x4", "copy_x4"),
        8 => ("reorder_x8", "copy_x8"),
        12 => ("reorder_x12", "copy_x12"),
        _ => unreachable!("no reorder entry for {words} words"),
    }
}
