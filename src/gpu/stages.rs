//! What runs: the stages of the initial evaluation and of a time step, and each stage's dispatches (pass, entry
//! point, bind group, size, and why it runs), the one list the engine encodes and `splat check` prints.

use super::config::Features;
use super::plan::{ARG_BLOCKS, ARG_CELLS, ARG_ONE, ARG_PARTICLES};

/// A full step that would leave less than this fraction of a step before the stop is stretched to land on the
/// stop instead (at most 1 + STOP_SNAP of the stable step), so no sliver of a step is left to take: the same rule
/// as WGSL `STOP_SNAP` in integrate.wgsl. Stops closer than it to the start are refused up front
/// (`run.t_end`, `run.output_interval`).
pub const STOP_SNAP: f64 = 1e-3;

/// A remainder to the stop below this fraction of the stop time counts as reached: the GPU keeps the stop in f32
/// (rounded by up to 6e-8 of it), so a remainder this small is rounding, not a step the f32 time could take. It is
/// below the host's [`crate::run::TIME_MATCH_REL`] (1e-6) by more than that rounding, so a stop the GPU counts as
/// reached the host does too. The same as WGSL `STOP_REACHED_REL` in integrate.wgsl.
pub const STOP_REACHED_REL: f64 = 5e-7;

/// The next step toward a stop `remaining` (s) away, of a stop time `t_stop` (s), with the stable step `dt` (s):
/// 0 when the stop is reached (within [`STOP_REACHED_REL`] of it), the remainder when it is less than
/// 1 + [`STOP_SNAP`] steps away (the last step lands on the stop), else `dt`. WGSL `step_advance` applies the same
/// rule in f32.
pub fn stop_step(remaining: f64, dt: f64, t_stop: f64) -> f64 {
    if remaining <= STOP_REACHED_REL * t_stop {
        0.0
    } else if remaining < (1.0 + STOP_SNAP) * dt {
        remaining
    } else {
        dt
    }
}

/// Per-pass encoding: which passes run, for the benchmark's per-pass timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sort into cell order and rebuild the candidate masks, always.
    Search,
    /// The same, when a particle may have moved half the skin since the last sort (decided on the GPU).
    Neighbours,
    Correction,
    /// The correction and, in its neighbour loop, L = G v_h into `velgrad` and, with [`Features::fused_heat`],
    /// (T, G T) into `tgrad` (the temperature pass first).
    CorrectionGradients,
    /// The correction, also writing the condition numbers and T (operator scratch).
    CorrectionDiagnostics,
    GradScalar,
    GradVector,
    AdjointVector,
    AdjointTensor,
    /// v_h = v + dt/2 a.
    Kick1,
    /// L = G v_h into `velgrad`.
    VelocityGradient,
    MaterialHalf1,
    /// x += dt v_h.
    Drift,
    MaterialHalf2,
    /// m a = A sigma + m b, and L = G v_h with the force's own weights into `velgrad` (with
    /// [`Features::fused_heat`] also the conduction rate).
    Force,
    /// The second kick's stress power, dt/2 V sigma:L, with the force's L.
    MaterialBook,
    /// v = v_h + dt/2 a, dt candidate.
    Kick2,
    StepAdvance,
    /// (G rho) into `rho_grad`, then the density-diffusion rate and its application with dt.
    DensityDiffusion,
    /// Particle-shifting displacement of the melt, applied by the next drift.
    Shift,
    /// Conduction and phase change: T from H, (G T), the conduction rate, H += dt rate / m and the phase switch
    /// (with [`Features::fused_heat`] the step runs none of it: the correction and the force do the first three,
    /// [`Stage::HeatApply`] the rest).
    Heat,
    /// H += dt rate / m and the phase switch with the rate the previous step's force summed
    /// ([`Features::fused_heat`]; nothing otherwise).
    HeatApply,
    /// The separating contacts' field (phi, grad phi and, with heat, the area shares) at the step's positions, for
    /// both the contact heat and the contact force ([`Features::separation`]; nothing otherwise).
    ContactField,
}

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

/// How many workgroups a dispatch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    /// One thread per particle.
    Particles,
    /// A single workgroup.
    One,
    /// Indirect, from `grid_args` at this byte offset (written by `grid_plan`: zeros when the step does not sort).
    Indirect(u64),
    /// The reorder: a gather and a copy-back per reordered field, indirect over the particles.
    Reorder,
}

/// One dispatch of the schedule: a pass's entry point with a bind group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dispatch {
    pub pass: &'static str,
    pub entry: &'static str,
    pub group: &'static str,
    pub size: Size,
}

const fn dispatch(
    pass: &'static str,
    entry: &'static str,
    group: &'static str,
    size: Size,
) -> Dispatch {
    Dispatch {
        pass,
        entry,
        group,
        size,
    }
}

/// The dispatches of a stage for a scene's physics `f`, in order: the one description of what runs. The engine
/// encodes exactly these, and `splat check` prints them ([`super::schedule::Schedule`]). Optional physics that the
/// scene does not use has none.
pub fn stage_dispatches(stage: Stage, f: &Features) -> Vec<Dispatch> {
    use Size::*;
    let pp = |pass, entry, group| dispatch(pass, entry, group, Particles);
    match stage {
        Stage::Search | Stage::Neighbours => vec![
            dispatch(
                "grid_plan",
                if stage == Stage::Search {
                    "grid_plan_force"
                } else {
                    "grid_plan"
                },
                "grid_plan",
                One,
            ),
            dispatch(
                "grid_key",
                "grid_bounds",
                "grid_key",
                Indirect(ARG_PARTICLES),
            ),
            dispatch("grid_key", "grid_setup", "grid_key", Indirect(ARG_ONE)),
            dispatch("grid_key", "grid_key", "grid_key", Indirect(ARG_PARTICLES)),
            dispatch(
                "grid_scan",
                "scan_reduce",
                "grid_scan",
                Indirect(ARG_BLOCKS),
            ),
            dispatch("grid_scan", "scan_blocks", "grid_scan", Indirect(ARG_ONE)),
            dispatch("grid_scan", "scan_apply", "grid_scan", Indirect(ARG_BLOCKS)),
            dispatch(
                "grid_scatter",
                "grid_scatter",
                "grid_scatter",
                Indirect(ARG_PARTICLES),
            ),
            dispatch(
                "grid_sort_cells",
                "grid_sort_cells",
                "grid_sort_cells",
                Indirect(ARG_CELLS),
            ),
            dispatch("reorder", "reorder_xN", "reorder", Reorder),
            dispatch(
                "neighbours",
                "neighbours",
                "neighbours",
                Indirect(ARG_PARTICLES),
            ),
        ],
        Stage::Correction => vec![pp("correction", "correction", "correction")],
        Stage::CorrectionGradients if f.fused_heat() => vec![
            pp("thermal", "temperature", "thermal"),
            pp("correction", "correction_grad", "correction"),
        ],
        Stage::CorrectionGradients => vec![pp("correction", "correction_grad", "correction")],
        Stage::CorrectionDiagnostics => {
            vec![pp("correction", "correction_diag", "correction_diag")]
        }
        Stage::GradScalar => vec![pp("gradient", "grad_scalar", "gradient")],
        Stage::GradVector => vec![pp("gradient", "grad_vector", "gradient")],
        Stage::AdjointVector => vec![pp("adjoint", "adjoint_vector", "adjoint")],
        Stage::AdjointTensor => vec![pp("adjoint", "adjoint_tensor", "adjoint")],
        Stage::VelocityGradient => vec![pp("gradient", "grad_vector", "grad_vel")],
        Stage::MaterialHalf1 => vec![pp("material", "material_half1", "material")],
        Stage::MaterialHalf2 => vec![pp("material", "material_half2", "material")],
        Stage::MaterialBook => vec![pp("material", "material_book", "material")],
        Stage::Shift if f.shifting > 0.0 => vec![pp("shifting", "shift_rate", "shifting")],
        Stage::Shift => vec![],
        Stage::DensityDiffusion if f.density_diffusion > 0.0 => vec![
            pp("gradient", "grad_scalar", "grad_rho"),
            pp("density_diffusion", "density_rate", "density_diffusion"),
            pp("density_diffusion", "density_apply", "density_diffusion"),
        ],
        Stage::DensityDiffusion => vec![],
        Stage::HeatApply if f.fused_heat() => {
            let mut d = vec![pp("thermal", "heat_apply", "thermal")];
            d.extend(frozen_reference(f));
            d
        }
        Stage::HeatApply => vec![],
        Stage::Heat if f.heat => {
            let (gradient, rate) = if f.thermal_contacts {
                (
                    pp("correction", "correction_thermal", "correction_thermal"),
                    pp("thermal", "heat_rate", "thermal_contacts"),
                )
            } else {
                (
                    pp("gradient", "grad_temperature", "grad_temp"),
                    pp("thermal", "heat_rate", "thermal"),
                )
            };
            let mut d = vec![pp("thermal", "temperature", "thermal"), gradient, rate];
            if f.separation {
                d.push(pp("contact_force", "contact_heat", "contact_force"));
            }
            d.push(pp("thermal", "heat_apply", "thermal"));
            d.extend(frozen_reference(f));
            d
        }
        Stage::Heat => vec![],
        Stage::Force => {
            let mut d = vec![pp("force", "force", "force")];
            if f.artificial_viscosity {
                d.push(pp("viscosity_av", "viscosity_av", "viscosity_av"));
            }
            if f.hourglass > 0.0 {
                d.push(pp("hourglass", "hourglass", "hourglass"));
            }
            if f.separation {
                d.push(pp("contact_force", "contact_force", "contact_force"));
            }
            d
        }
        Stage::ContactField if f.separation => {
            vec![pp("contact_force", "contact_field", "contact_force")]
        }
        Stage::ContactField => vec![],
        Stage::Kick1 => vec![pp("integrate", "kick1", "integrate")],
        Stage::Drift => vec![pp("integrate", "drift", "integrate")],
        Stage::Kick2 => vec![pp("integrate", "kick2", "integrate")],
        Stage::StepAdvance => vec![dispatch("integrate", "step_advance", "integrate", One)],
    }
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
            ),
            dispatch("hourglass", "reference_mark", "hourglass", Size::Particles),
        ]
    } else {
        Vec::new()
    }
}

#[cfg(test)]
mod stop_tests {
    use super::*;

    #[test]
    fn the_stop_rule_is_the_shaders_and_inside_the_hosts_tolerance() {
        let wgsl = include_str!("../../shaders/integrate.wgsl");
        let value = |name: &str| -> f64 {
            let line = wgsl
                .lines()
                .find(|l| l.starts_with(&format!("const {name}: f32 = ")))
                .unwrap_or_else(|| panic!("integrate.wgsl defines {name}"));
            line.split('=')
                .nth(1)
                .unwrap()
                .trim()
                .trim_end_matches(';')
                .parse()
                .unwrap()
        };
        assert_eq!(value("STOP_SNAP"), STOP_SNAP);
        assert_eq!(value("STOP_REACHED_REL"), STOP_REACHED_REL);
        // A stop the GPU counts as reached (its f32 stop time rounded by up to half an f32 epsilon) is reached
        // for the host too.
        assert!(STOP_REACHED_REL + f32::EPSILON as f64 / 2.0 < crate::run::TIME_MATCH_REL);
        // The last step lands on the stop: stretched by a sliver, clipped, or none left.
        let dt = 4e-11;
        assert_eq!(stop_step(dt * 1.0005, dt, 3e-9), dt * 1.0005);
        assert_eq!(stop_step(dt * 0.5, dt, 3e-9), dt * 0.5);
        assert_eq!(stop_step(dt * 2.0, dt, 3e-9), dt);
        assert_eq!(stop_step(1e-16, dt, 3e-9), 0.0);
        assert_eq!(stop_step(-1e-16, dt, 3e-9), 0.0);
        // A remainder below a thousandth of a step but above the f32 rounding is a step of its own.
        assert_eq!(stop_step(1e-14, dt, 3e-9), 1e-14);
    }
}
