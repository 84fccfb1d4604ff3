//! What runs: the stages of the initial evaluation and of a time step, and each stage's dispatches (pass, entry
//! point, bind group, size, and why it runs), the one list the engine encodes and `splat check` prints.

use super::config::{features, Features};
use super::plan::{ARG_BLOCKS, ARG_CELLS, ARG_ONE, ARG_PARTICLES};
use crate::scene::Scene;

pub use crate::physics::hooks::{Dispatch, Size, Stage};

/// One time step (docs/method.md section 5).
pub const STEP: &[Stage] = &[
    Stage::Kick1,
    Stage::VelocityGradient,
    Stage::MaterialHalf1,
    Stage::Shift,
    Stage::Drift,
    Stage::Neighbours,
    Stage::CorrectionGradients,
    Stage::DensityDiffusion,
    Stage::ContactField,
    Stage::Heat,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// One time step with the heat's loops fused ([`Features::fused_heat`]): the temperature before the correction,
/// (G T) in the correction's loop, the conduction rate in the force's loop. Three neighbour loops per step (L at
/// the old positions, the correction, the force) instead of six.
///
/// The rate the force sums at the end of a step is the rate of the state it ends in, so the next step applies it
/// (H += dt rate / m and the phase switch, [`Stage::HeatApply`]) where the separate passes applied theirs: after the
/// first kick's booking and half step (which pair with the force that made a^n, from the old phase's stress) and
/// before the sort (the rates are in the slot order of the force that summed them) and the second half step.
pub const FUSED_HEAT_STEP: &[Stage] = &[
    Stage::Kick1,
    Stage::VelocityGradient,
    Stage::MaterialHalf1,
    Stage::HeatApply,
    Stage::Shift,
    Stage::Drift,
    Stage::Neighbours,
    Stage::CorrectionGradients,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// The initial evaluation with fused heat: [`INITIAL`] with the temperature, (G T) and the first conduction rate
/// (which the first step applies).
pub const FUSED_HEAT_INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::CorrectionGradients,
    Stage::MaterialHalf2,
    Stage::Force,
    Stage::MaterialBook,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// The time step of a mechanics scene with physics `f`: [`FUSED_HEAT_STEP`] when its heat fuses, else [`STEP`].
pub fn mechanics_step(f: &Features) -> &'static [Stage] {
    if f.fused_heat() {
        FUSED_HEAT_STEP
    } else {
        STEP
    }
}

/// The initial evaluation of a mechanics scene with physics `f` (the second half of a step with dt = 0).
pub fn mechanics_initial(f: &Features) -> &'static [Stage] {
    if f.fused_heat() {
        FUSED_HEAT_INITIAL
    } else {
        INITIAL
    }
}

/// The initial force evaluation: the second half of a step with dt = 0.
pub const INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::VelocityGradient,
    Stage::MaterialHalf2,
    Stage::ContactField,
    Stage::Force,
    Stage::Kick2,
    Stage::StepAdvance,
];

/// One time step of a heat-only scene (`[mechanics] enabled = false`): static particles, conduction alone.
pub const HEAT_STEP: &[Stage] = &[Stage::ContactField, Stage::Heat, Stage::StepAdvance];

/// The initial evaluation of a heat-only scene: neighbours, correction, the first thermal dt.
pub const HEAT_INITIAL: &[Stage] = &[
    Stage::Search,
    Stage::Correction,
    Stage::ContactField,
    Stage::Heat,
    Stage::StepAdvance,
];

/// The stages of a scene's initial evaluation and of one time step: mechanics (with heat when on), or heat alone.
pub fn step_stages(scene: &Scene) -> (&'static [Stage], &'static [Stage]) {
    if scene.mechanics.enabled {
        let f = features(scene);
        (mechanics_initial(&f), mechanics_step(&f))
    } else {
        (HEAT_INITIAL, HEAT_STEP)
    }
}

const fn dispatch(
    pass: &'static str,
    entry: &'static str,
    group: &'static str,
    size: Size,
    reason: &'static str,
) -> Dispatch {
    Dispatch {
        pass,
        entry,
        group,
        size,
        reason,
    }
}

/// A dispatch of `stage` that runs only when the step's `grid_plan` decides to sort: every dispatch of the
/// conditional search but the decision itself (they read zero workgroups from `grid_args` otherwise).
pub fn sorts_only(stage: Stage, d: &Dispatch) -> bool {
    stage == Stage::Neighbours && d.size != Size::One
}

/// The dispatches of a stage for a scene's physics `f`, in order: the one description of what runs and why. The
/// engine encodes exactly these, and `splat check` prints them ([`super::schedule::Schedule`]). Optional physics
/// that the scene does not use has none.
pub fn stage_dispatches(stage: Stage, f: &Features) -> Vec<Dispatch> {
    use Size::*;
    let pp = |pass, entry, group, reason| dispatch(pass, entry, group, Particles, reason);
    match stage {
        Stage::Search | Stage::Neighbours => vec![
            if stage == Stage::Search {
                dispatch("grid_plan", "grid_plan_force", "grid_plan", One, "sort now")
            } else {
                dispatch(
                    "grid_plan",
                    "grid_plan",
                    "grid_plan",
                    One,
                    "re-sort when a particle may have moved half the skin (decided on the GPU)",
                )
            },
            dispatch(
                "grid_key",
                "grid_bounds",
                "grid_key",
                Indirect(ARG_PARTICLES),
                "cell grid: occupied box",
            ),
            dispatch(
                "grid_key",
                "grid_setup",
                "grid_key",
                Indirect(ARG_ONE),
                "cell grid: dimensions, coarsening within the cell capacity",
            ),
            dispatch(
                "grid_key",
                "grid_key",
                "grid_key",
                Indirect(ARG_PARTICLES),
                "cell grid: cell and rank per particle",
            ),
            dispatch(
                "grid_scan",
                "scan_reduce",
                "grid_scan",
                Indirect(ARG_BLOCKS),
                "cell grid: prefix sum of cell counts",
            ),
            dispatch(
                "grid_scan",
                "scan_blocks",
                "grid_scan",
                Indirect(ARG_ONE),
                "cell grid: prefix sum of cell counts",
            ),
            dispatch(
                "grid_scan",
                "scan_apply",
                "grid_scan",
                Indirect(ARG_BLOCKS),
                "cell grid: prefix sum of cell counts",
            ),
            dispatch(
                "grid_scatter",
                "grid_scatter",
                "grid_scatter",
                Indirect(ARG_PARTICLES),
                "cell grid: counting-sort scatter",
            ),
            dispatch(
                "grid_sort_cells",
                "grid_sort_cells",
                "grid_sort_cells",
                Indirect(ARG_CELLS),
                "cell grid: deterministic order in cells",
            ),
            dispatch(
                "reorder",
                "reorder_xN",
                "reorder",
                Reorder,
                "surviving particle fields into cell order, through one scratch buffer",
            ),
            dispatch(
                "neighbours",
                "neighbours",
                "neighbours",
                Indirect(ARG_PARTICLES),
                if f.separation {
                    "candidates within 2h + skin ({skin} h) over the 25 rows of 5 cells, as lists or masks \
                     (neighbours.mode \"{mode}\"); lists, without the pairs across separating contacts"
                } else {
                    "candidates within 2h + skin ({skin} h) over the 25 rows of 5 cells, as lists or masks \
                     (neighbours.mode \"{mode}\")"
                },
            ),
        ],
        Stage::Correction => vec![pp(
            "correction",
            "correction",
            "correction",
            "T_i, B_i = T_i^-1, condition check and fallback",
        )],
        Stage::CorrectionGradients if f.fused_heat() => vec![
            pp(
                "thermal",
                "temperature",
                "thermal",
                "T from the enthalpy H = H_c + dissipated heat; the conductivity",
            ),
            pp(
                "correction",
                "correction_grad",
                "correction",
                "T_i, B_i = T_i^-1, condition check and fallback; in the same loop L = G v_h and (G T)",
            ),
        ],
        Stage::CorrectionGradients => vec![pp(
            "correction",
            "correction_grad",
            "correction",
            "T_i, B_i = T_i^-1, condition check and fallback; in the same loop L = G v_h",
        )],
        Stage::CorrectionDiagnostics => vec![pp(
            "correction",
            "correction_diag",
            "correction_diag",
            "the correction, also writing the condition numbers and T into the operator scratch (diagnostics)",
        )],
        Stage::GradScalar => vec![pp(
            "gradient",
            "grad_scalar",
            "gradient",
            "(f~, G f) of a scalar field in the operator scratch (tests, bench)",
        )],
        Stage::GradVector => vec![pp(
            "gradient",
            "grad_vector",
            "gradient",
            "G v of a vector field in the operator scratch (tests, bench)",
        )],
        Stage::AdjointVector => vec![pp(
            "adjoint",
            "adjoint_vector",
            "adjoint",
            "A F of a vector field in the operator scratch (tests, bench)",
        )],
        Stage::AdjointTensor => vec![pp(
            "adjoint",
            "adjoint_tensor",
            "adjoint",
            "A sigma of a tensor field in the operator scratch (tests, bench)",
        )],
        Stage::VelocityGradient => {
            vec![pp("gradient", "grad_vector", "grad_vel", "L = G v_h")]
        }
        Stage::MaterialHalf1 => vec![pp(
            "material",
            "material_half1",
            "material",
            "book dt/2 V sigma:L, advance rho, s by dt/2 (elasticity {elasticity}, plasticity {plasticity}, \
             viscosity {viscosity})",
        )],
        Stage::MaterialHalf2 => vec![pp(
            "material",
            "material_half2",
            "material",
            "advance rho, s by dt/2; sigma = -p I + s",
        )],
        Stage::MaterialBook => vec![pp(
            "material",
            "material_book",
            "material",
            "book dt/2 V sigma:L with the force's L",
        )],
        Stage::Shift if f.shifting > 0.0 => vec![pp(
            "shifting",
            "shift_rate",
            "shifting",
            "melt particle shifting, A {shifting}",
        )],
        Stage::Shift => vec![],
        Stage::DensityDiffusion if f.density_diffusion > 0.0 => vec![
            pp(
                "gradient",
                "grad_scalar",
                "grad_rho",
                "(G rho) for the density diffusion",
            ),
            pp(
                "density_diffusion",
                "density_rate",
                "density_diffusion",
                "density diffusion rate, delta {density_diffusion}",
            ),
            pp(
                "density_diffusion",
                "density_apply",
                "density_diffusion",
                "rho += dt rate",
            ),
        ],
        Stage::DensityDiffusion => vec![],
        Stage::HeatApply if f.fused_heat() => {
            let mut d = vec![heat_apply(f)];
            d.extend(frozen_reference(f));
            d
        }
        Stage::HeatApply => vec![],
        Stage::Heat if f.heat => {
            let (gradient, rate) = if f.thermal_contacts {
                (
                    pp(
                        "correction",
                        "correction_thermal",
                        "correction_thermal",
                        "B_i and (G T) over the neighbours in ideal thermal contact ([[contacts]] conductance)",
                    ),
                    pp(
                        "thermal",
                        "heat_rate",
                        "thermal_contacts",
                        "conduction m dH/dt ({conduction}); the contact flux across conductance interfaces",
                    ),
                )
            } else {
                (
                    pp(
                        "gradient",
                        "grad_temperature",
                        "grad_temp",
                        "(G T), the differences weighted 2 lambda_j / (lambda_i + lambda_j) across materials",
                    ),
                    pp(
                        "thermal",
                        "heat_rate",
                        "thermal",
                        "conduction m dH/dt ({conduction})",
                    ),
                )
            };
            let temperature = pp(
                "thermal",
                "temperature",
                "thermal",
                "T from the enthalpy H = H_c + dissipated heat",
            );
            let mut d = vec![temperature, gradient, rate];
            if f.separation {
                d.push(pp(
                    "contact_force",
                    "contact_heat",
                    "contact_force",
                    "m dH/dt += the pair flux across separating contacts (their conductance in series with the bulk \
                     path)",
                ));
            }
            d.push(heat_apply(f));
            d.extend(frozen_reference(f));
            d
        }
        Stage::Heat => vec![],
        Stage::Force => {
            let mut d = vec![pp(
                "force",
                "force",
                "force",
                if f.fused_heat() {
                    "m a = A sigma + m b; L = G v_h with the same weights; in the same loop, with the same pair \
                     weights, the conduction rate m dH/dt"
                } else {
                    "m a = A sigma + m b; L = G v_h with the same weights"
                },
            )];
            // The models' forces add to the force pass's sum, before the restraint and the contacts.
            d.extend(crate::physics::dispatches(Stage::Force, &f.models));
            if f.hourglass > 0.0 {
                d.push(pp(
                    "hourglass",
                    "hourglass",
                    "hourglass",
                    "m a += F_hg (restraint c_hg {hourglass})",
                ));
            }
            if f.separation {
                d.push(pp(
                    "contact_force",
                    "contact_force",
                    "contact_force",
                    "m a += F_c, the contact potential's force (and Coulomb friction); the contact's stable step",
                ));
            }
            d
        }
        Stage::ContactField if f.separation => vec![pp(
            "contact_force",
            "contact_field",
            "contact_force",
            "separating contacts ([[contacts]] frictionless/friction): the other body's presence phi and its \
             gradient, over the pairs the lists leave out",
        )],
        Stage::ContactField => vec![],
        Stage::Kick1 => vec![pp("integrate", "kick1", "integrate", "v_h = v + dt/2 a")],
        Stage::Drift => vec![pp("integrate", "drift", "integrate", "x += dt v_h (+ shift)")],
        Stage::Kick2 => vec![pp("integrate", "kick2", "integrate", "v = v_h + dt/2 a")],
        Stage::StepAdvance => vec![dispatch(
            "integrate",
            "step_advance",
            "integrate",
            One,
            "t += dt; next dt",
        )],
    }
}

/// The enthalpy update with the conduction rate and the phase switch (WGSL `heat_apply`).
fn heat_apply(f: &Features) -> Dispatch {
    dispatch(
        "thermal",
        "heat_apply",
        "thermal",
        Size::Particles,
        if f.dissipation_heating {
            "H_c += dt rate / m, phase switch at liquid fraction {liquid_fraction_switch} (band {switch_band}), \
             thermal dt limit; dissipation heats"
        } else {
            "H_c += dt rate / m, phase switch at liquid fraction {liquid_fraction_switch} (band {switch_band}), \
             thermal dt limit"
        },
    )
}

/// After the phase switch, with the hourglass restraint: material that froze takes its reference in the same step
/// (WGSL `reference_frozen`, then `reference_mark`).
fn frozen_reference(f: &Features) -> Vec<Dispatch> {
    if f.hourglass > 0.0 && f.mechanics {
        vec![
            dispatch(
                "hourglass",
                "reference_frozen",
                "hourglass",
                Size::Particles,
                "material that froze takes a reference (X, F) consistent with its referenced neighbours",
            ),
            dispatch(
                "hourglass",
                "reference_mark",
                "hourglass",
                Size::Particles,
                "every solid has a reference for the restraint",
            ),
        ]
    } else {
        Vec::new()
    }
}

#[cfg(test)]
pub(crate) mod dispatch_tests {
    use super::*;

    /// Physics switches that change the dispatch lists: heat (fused and not), contacts, the stabilisations.
    pub(crate) fn feature_cases() -> Vec<Features> {
        let base = Features::default();
        let heat = Features { heat: true, ..base };
        vec![
            base,
            heat,
            Features {
                dissipation_heating: false,
                ..heat
            },
            Features {
                density_diffusion: 0.1,
                shifting: 0.02,
                ..heat
            },
            Features {
                thermal_contacts: true,
                ..heat
            },
            Features {
                separation: true,
                ..heat
            },
            Features {
                separation: true,
                ..base
            },
            Features {
                models: crate::physics::Switches::default().with(
                    &crate::physics::artificial_viscosity::MODEL,
                    crate::physics::artificial_viscosity::on(true),
                ),
                ..base
            },
            Features {
                hourglass: 0.2,
                ..heat
            },
            Features {
                density_diffusion: 0.1,
                ..base
            },
            Features {
                shifting: 0.02,
                ..base
            },
            Features {
                mechanics: false,
                ..heat
            },
            Features {
                mechanics: false,
                ..base
            },
        ]
    }

    /// [`Stage::ALL`] lists every stage once: the match below stops compiling when a stage is added, to be
    /// listed there and in [`Stage::ALL`].
    #[test]
    fn every_stage_is_listed() {
        for s in Stage::ALL {
            match s {
                Stage::Search
                | Stage::Neighbours
                | Stage::Correction
                | Stage::CorrectionGradients
                | Stage::CorrectionDiagnostics
                | Stage::GradScalar
                | Stage::GradVector
                | Stage::AdjointVector
                | Stage::AdjointTensor
                | Stage::Kick1
                | Stage::VelocityGradient
                | Stage::MaterialHalf1
                | Stage::Drift
                | Stage::MaterialHalf2
                | Stage::Force
                | Stage::MaterialBook
                | Stage::Kick2
                | Stage::StepAdvance
                | Stage::DensityDiffusion
                | Stage::Shift
                | Stage::Heat
                | Stage::HeatApply
                | Stage::ContactField => {}
            }
        }
        for (k, s) in Stage::ALL.iter().enumerate() {
            assert!(!Stage::ALL[..k].contains(s), "{s:?} listed twice");
        }
    }

    #[test]
    fn every_dispatch_has_a_reason() {
        for f in feature_cases() {
            let mut count = 0;
            for stage in Stage::ALL {
                for d in stage_dispatches(*stage, &f) {
                    assert!(
                        !d.reason.trim().is_empty(),
                        "{stage:?}: {}.{} ({}) has no reason, with {f:?}",
                        d.pass,
                        d.entry,
                        d.group
                    );
                    count += 1;
                }
            }
            assert!(count > 0, "{f:?}: no dispatch at all");
        }
    }
}
