//! The pass schedule, built from the scene as data: what runs, in order, and why. `splat check` prints it.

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
    /// The schedule a scene requires: the neighbour search and correction always; the time step's passes when
    /// `[mechanics]` is enabled, each compiled with only the physics the scene's bodies need.
    pub fn for_scene(scene: &Scene) -> Self {
        let p = |pass, entries: &[&'static str], reason: String| ScheduledPass {
            pass,
            entries: entries.to_vec(),
            reason,
        };
        let f = crate::sim::features(scene);
        let mut passes = vec![
            p(
                "grid_plan",
                &["grid_plan"],
                "re-sort when a particle may have moved half the skin (decided on the GPU)".into(),
            ),
            p(
                "grid_key",
                &["grid_bounds", "grid_setup", "grid_key"],
                "cell grid: occupied box, dimensions, cell and rank per particle".into(),
            ),
            p(
                "grid_scan",
                &["scan_reduce", "scan_blocks", "scan_apply"],
                "cell grid: prefix sum of cell counts".into(),
            ),
            p(
                "grid_scatter",
                &["grid_scatter"],
                "cell grid: counting-sort scatter".into(),
            ),
            p(
                "grid_sort_cells",
                &["grid_sort_cells"],
                "cell grid: deterministic order in cells".into(),
            ),
            p(
                "reorder",
                &["reorder_xN", "copy_xN"],
                "surviving particle fields into cell order, through one scratch buffer".into(),
            ),
            p(
                "neighbours",
                &["neighbours"],
                "candidate masks over the 25 rows of 5 cells (radius 2h + skin)".into(),
            ),
            p(
                "correction",
                &["correction"],
                "T_i, B_i = T_i^-1, condition check and fallback".into(),
            ),
        ];
        if scene.mechanics.enabled && scene.run.t_end > 0.0 {
            let on = |b: bool| if b { "on" } else { "off" };
            passes.insert(0, p("integrate", &["kick1"], "v_h = v + dt/2 a".into()));
            passes.insert(
                1,
                p(
                    "gradient",
                    &["grad_vector"],
                    "L = G v_h (positions n)".into(),
                ),
            );
            passes.insert(
                2,
                p(
                    "material",
                    &["material_half1"],
                    format!(
                        "book dt/2 V sigma:L, advance rho, s by dt/2 (elasticity {}, plasticity {}, viscosity {})",
                        on(f.elasticity),
                        on(f.plasticity),
                        on(f.viscosity)
                    ),
                ),
            );
            let mut at = 3;
            if f.shifting > 0.0 {
                passes.insert(
                    at,
                    p(
                        "shifting",
                        &["shift_rate"],
                        format!("melt particle shifting, A {}", f.shifting),
                    ),
                );
                at += 1;
            }
            passes.insert(
                at,
                p("integrate", &["drift"], "x += dt v_h (+ shift)".into()),
            );
            passes.push(p(
                "gradient",
                &["grad_vector"],
                "L = G v_h (positions n+1)".into(),
            ));
            passes.push(p(
                "material",
                &["material_half2"],
                "advance rho, s by dt/2; sigma = -p I + s".into(),
            ));
            passes.push(p(
                "force",
                &["force"],
                "m a = A sigma + m b; book dt/2 V sigma:L".into(),
            ));
            if f.artificial_viscosity {
                passes.push(p(
                    "viscosity_av",
                    &["viscosity_av"],
                    format!(
                        "m a += F_av (alpha {}{})",
                        scene.mechanics.av_alpha,
                        if f.av_switch { ", Balsara switch" } else { "" }
                    ),
                ));
            }
            if f.hourglass > 0.0 {
                passes.push(p(
                    "hourglass",
                    &["hourglass"],
                    format!("m a += F_hg (restraint c_hg {})", f.hourglass),
                ));
            }
            passes.push(p(
                "integrate",
                &["kick2", "step_advance"],
                "v = v_h + dt/2 a; next dt".into(),
            ));
        }
        if f.heat && scene.run.t_end > 0.0 {
            let heat = vec![
                p(
                    "thermal",
                    &["temperature"],
                    "T from the enthalpy H = H_c + dissipated heat".into(),
                ),
                p("gradient", &["grad_scalar"], "(G T)".into()),
                p(
                    "thermal",
                    &["heat_rate"],
                    format!(
                        "conduction m dH/dt ({:?}{})",
                        f.conduction,
                        if f.conduction == crate::scene::ConductionForm::AdjointResidual {
                            format!(", residual coefficient {}", f.residual)
                        } else {
                            String::new()
                        }
                    ),
                ),
                p(
                    "thermal",
                    &["heat_apply"],
                    format!(
                        "H_c += dt rate / m, phase switch at liquid fraction {}, thermal dt limit{}",
                        scene.heat.liquid_fraction_switch,
                        if f.dissipation_heating {
                            "; dissipation heats"
                        } else {
                            ""
                        }
                    ),
                ),
            ];
            if scene.mechanics.enabled {
                // After the correction at the new positions, before the second material half step.
                let at = passes
                    .iter()
                    .position(|q| q.pass == "correction")
                    .map_or(passes.len(), |k| k + 1);
                for (k, q) in heat.into_iter().enumerate() {
                    passes.insert(at + k, q);
                }
            } else {
                passes.extend(heat);
                passes.push(p(
                    "integrate",
                    &["step_advance"],
                    "next dt (heat only: static particles)".into(),
                ));
            }
        }
        Self { passes }
    }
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
