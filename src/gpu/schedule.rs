//! The pass schedule, built from the scene as data: what runs, in order, and why. `splat check` prints it.

use crate::gpu::engine::{stage_dispatches, Features, Stage};
use crate::scene::Scene;

/// One scheduled dispatch group: a pass of the table and the entry points it runs.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ScheduledPass {
    /// Name in the pass table (`shaders/<name>.wgsl`).
    pub pass: &'static str,
    pub entries: Vec<&'static str>,
    /// Why the scene needs it.
    pub reason: String,
}

/// The ordered passes of one evaluation.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Schedule {
    pub passes: Vec<ScheduledPass>,
}

impl Schedule {
    /// The schedule a scene runs: one time step ([`crate::sim::step_stages`]: mechanics and heat, or heat alone),
    /// each dispatch from [`stage_dispatches`], the list the engine encodes, with why the scene needs it.
    pub fn for_scene(scene: &Scene) -> Self {
        let f = crate::sim::features(scene);
        let mut passes = Vec::new();
        let (_, step) = crate::sim::step_stages(scene);
        for stage in step {
            for d in stage_dispatches(*stage, &f) {
                passes.push(ScheduledPass {
                    pass: d.pass,
                    entries: vec![d.entry],
                    reason: reason(*stage, d.entry, d.group, scene, &f),
                });
            }
        }
        Self { passes }
    }
}

/// Why the scene runs a dispatch, for the printed schedule.
fn reason(stage: Stage, entry: &str, group: &str, scene: &Scene, f: &Features) -> String {
    let on = |b: bool| if b { "on" } else { "off" };
    let sorts = if stage == Stage::Neighbours && entry != "grid_plan" {
        " (when grid_plan sorts)"
    } else {
        ""
    };
    let text: String = match (entry, group) {
        ("grid_plan", _) => "re-sort when a particle may have moved half the skin (decided on the GPU)".into(),
        ("grid_plan_force", _) => "sort now".into(),
        ("grid_bounds", _) => "cell grid: occupied box".into(),
        ("grid_setup", _) => "cell grid: dimensions, coarsening within the cell capacity".into(),
        ("grid_key", _) => "cell grid: cell and rank per particle".into(),
        ("scan_reduce", _) | ("scan_blocks", _) | ("scan_apply", _) => {
            "cell grid: prefix sum of cell counts".into()
        }
        ("grid_scatter", _) => "cell grid: counting-sort scatter".into(),
        ("grid_sort_cells", _) => "cell grid: deterministic order in cells".into(),
        ("reorder_xN", _) => "surviving particle fields into cell order, through one scratch buffer".into(),
        ("neighbours", _) => format!(
            "candidates within 2h + skin ({} h) over the 25 rows of 5 cells, as lists or masks (neighbours.mode \
             \"{}\"){}",
            scene.neighbours.skin,
            format!("{:?}", scene.neighbours.mode).to_lowercase(),
            if f.separation {
                "; lists, without the pairs across separating contacts"
            } else {
                ""
            }
        ),
        ("correction", _) => "T_i, B_i = T_i^-1, condition check and fallback".into(),
        ("correction_grad", _) => format!(
            "T_i, B_i = T_i^-1, condition check and fallback; in the same loop L = G v_h{}",
            if f.fused_heat() { " and (G T)" } else { "" }
        ),
        ("kick1", _) => "v_h = v + dt/2 a".into(),
        ("grad_vector", "grad_vel") => "L = G v_h".into(),
        ("material_half1", _) => format!(
            "book dt/2 V sigma:L, advance rho, s by dt/2 (elasticity {}, plasticity {}, viscosity {})",
            on(f.elasticity),
            on(f.plasticity),
            on(f.viscosity)
        ),
        ("shift_rate", _) => format!("melt particle shifting, A {}", f.shifting),
        ("drift", _) => "x += dt v_h (+ shift)".into(),
        ("grad_scalar", "grad_rho") => "(G rho) for the density diffusion".into(),
        ("density_rate", _) => format!("density diffusion rate, delta {}", f.density_diffusion),
        ("density_apply", _) => "rho += dt rate".into(),
        ("temperature", _) => format!(
            "T from the enthalpy H = H_c + dissipated heat{}",
            if f.fused_heat() { "; the conductivity" } else { "" }
        ),
        ("grad_temperature", "grad_temp") => {
            "(G T), the differences weighted 2 lambda_j / (lambda_i + lambda_j) across materials".into()
        }
        ("correction_thermal", _) => {
            "B_i and (G T) over the neighbours in ideal thermal contact ([[contacts]] conductance)".into()
        }
        ("heat_rate", _) => format!(
            "conduction m dH/dt ({:?}{}){}",
            f.conduction,
            if f.conduction == crate::scene::ConductionForm::AdjointResidual {
                format!(", residual coefficient {}", f.residual)
            } else {
                String::new()
            },
            if f.thermal_contacts {
                "; the contact flux across conductance interfaces"
            } else {
                ""
            }
        ),
        ("heat_apply", _) => format!(
            "H_c += dt rate / m, phase switch at liquid fraction {} (band {}), thermal dt limit{}",
            scene.heat.liquid_fraction_switch,
            scene.heat.switch_band,
            if f.dissipation_heating {
                "; dissipation heats"
            } else {
                ""
            }
        ),
        ("material_half2", _) => "advance rho, s by dt/2; sigma = -p I + s".into(),
        ("material_book", _) => "book dt/2 V sigma:L with the force's L".into(),
        ("force", _) => format!(
            "m a = A sigma + m b; L = G v_h with the same weights{}",
            if f.fused_heat() {
                "; in the same loop, with the same pair weights, the conduction rate m dH/dt"
            } else {
                ""
            }
        ),
        ("viscosity_av", _) => format!(
            "m a += F_av (alpha {}{})",
            scene.mechanics.av_alpha,
            if f.av_switch { ", Balsara switch" } else { "" }
        ),
        ("hourglass", _) => format!("m a += F_hg (restraint c_hg {})", f.hourglass),
        ("contact_field", _) => {
            "separating contacts ([[contacts]] frictionless/friction): the other body's presence phi and its \
             gradient, over the pairs the lists leave out"
                .into()
        }
        ("contact_heat", _) => {
            "m dH/dt += the pair flux across separating contacts (their conductance in series with the bulk path)"
                .into()
        }
        ("contact_force", _) => {
            "m a += F_c, the contact potential's force (and Coulomb friction); the contact's stable step".into()
        }
        ("reference_frozen", _) => {
            "material that froze takes a reference (X, F) consistent with its referenced neighbours".into()
        }
        ("reference_mark", _) => "every solid has a reference for the restraint".into(),
        ("kick2", _) => "v = v_h + dt/2 a".into(),
        ("step_advance", _) => "t += dt; next dt".into(),
        (e, g) => format!("{e} ({g})"),
    };
    format!("{text}{sorts}")
}

impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, p) in self.passes.iter().enumerate() {
            writeln!(
                f,
                "  {:>2}. {:<16} [{}]  {}",
                k + 1,
                p.pass,
                p.entries.join(", "),
                p.reason
            )?;
        }
        Ok(())
    }
}
