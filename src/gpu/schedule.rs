//! The pass schedule, built from the scene as data: what runs, in order, and why. `splat check` prints it.

use super::config::{features, Features};
use super::stages::{sorts_only, stage_dispatches, step_stages, Stage};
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

/// The ordered passes of a run: the initial evaluation, then one time step.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Schedule {
    /// The passes of the initial evaluation (the second half of a step with dt = 0), run once.
    pub initial: Vec<ScheduledPass>,
    /// The passes of one time step.
    pub passes: Vec<ScheduledPass>,
}

impl Schedule {
    /// The schedule a scene runs ([`step_stages`]: mechanics and heat, or heat alone): its initial
    /// evaluation and one time step, each dispatch from [`stage_dispatches`], the list the engine encodes, with the
    /// reason listed beside it.
    pub fn for_scene(scene: &Scene) -> Self {
        let f = features(scene);
        let (initial, step) = step_stages(scene);
        Self {
            initial: scheduled(initial, scene, &f),
            passes: scheduled(step, scene, &f),
        }
    }
}

/// The dispatches of `stages` with their reasons filled in for the scene.
fn scheduled(stages: &[Stage], scene: &Scene, f: &Features) -> Vec<ScheduledPass> {
    let mut passes = Vec::new();
    for stage in stages {
        for d in stage_dispatches(*stage, f) {
            let sorts = if sorts_only(*stage, &d) {
                " (when grid_plan sorts)"
            } else {
                ""
            };
            passes.push(ScheduledPass {
                pass: d.pass,
                entries: vec![d.entry],
                reason: format!("{}{sorts}", fill(d.reason, scene, f)),
            });
        }
    }
    passes
}

/// The scene's values that a dispatch's reason names as `{name}`.
fn reason_values(scene: &Scene, f: &Features) -> Vec<(&'static str, String)> {
    let on = |b: bool| if b { "on" } else { "off" }.to_string();
    let conduction = if f.conduction == crate::scene::ConductionForm::AdjointResidual {
        format!("{:?}, residual coefficient {}", f.conduction, f.residual)
    } else {
        format!("{:?}", f.conduction)
    };
    let mut values = vec![
        ("skin", scene.neighbours.skin.to_string()),
        (
            "mode",
            format!("{:?}", scene.neighbours.mode).to_lowercase(),
        ),
        ("elasticity", on(f.elasticity)),
        ("plasticity", on(f.plasticity)),
        ("viscosity", on(f.viscosity)),
        ("shifting", f.shifting.to_string()),
        ("density_diffusion", f.density_diffusion.to_string()),
        ("conduction", conduction),
        (
            "liquid_fraction_switch",
            scene.heat.liquid_fraction_switch.to_string(),
        ),
        ("switch_band", scene.heat.switch_band.to_string()),
        ("hourglass", f.hourglass.to_string()),
    ];
    values.extend(crate::physics::reason_values(|s| scene.models(s)));
    values
}

/// A dispatch's reason with the scene's values in place of its `{name}`s ([`reason_values`]).
fn fill(reason: &str, scene: &Scene, f: &Features) -> String {
    let mut text = reason.to_string();
    if text.contains('{') {
        for (name, value) in reason_values(scene, f) {
            text = text.replace(&format!("{{{name}}}"), &value);
        }
    }
    text
}

impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (title, passes) in [
            ("initial evaluation, once", &self.initial),
            ("each time step", &self.passes),
        ] {
            writeln!(f, "  {title}:")?;
            for (k, p) in passes.iter().enumerate() {
                writeln!(
                    f,
                    "  {:>2}. {:<16} [{}]  {}",
                    k + 1,
                    p.pass,
                    p.entries.join(", "),
                    p.reason
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::stages::dispatch_tests::feature_cases;

    fn scene(file: &str, set: &[&str]) -> Scene {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(file);
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        Scene::from_file_with_overrides(&path, &set).unwrap()
    }

    /// Every `{name}` in a reason is a value of the scene: none is left in the text.
    #[test]
    fn reasons_name_only_scene_values() {
        let s = scene("tiny_box.toml", &[]);
        for f in feature_cases() {
            for stage in Stage::ALL {
                for d in stage_dispatches(*stage, &f) {
                    let text = fill(d.reason, &s, &f);
                    assert!(
                        !text.contains('{') && !text.contains('}'),
                        "{stage:?}: {}.{}: `{text}`",
                        d.pass,
                        d.entry
                    );
                }
            }
        }
    }

    /// The printed schedule covers the initial evaluation and the step, every pass with its reason, for
    /// mechanics with heat, heat alone, symmetry planes, separating contacts and the stabilisations.
    #[test]
    fn the_schedule_has_both_evaluations_with_reasons() {
        let cases = [
            ("paper_steel_coarse.toml", vec![]),
            ("freezing_column.toml", vec![]),
            ("paper_steel_splat.toml", vec![]),
            ("bounce_sphere.toml", vec![]),
            (
                "tiny_box.toml",
                vec![
                    "mechanics.av_alpha=0.1",
                    "mechanics.hourglass=0.05",
                    "mechanics.density_diffusion=0.1",
                    "mechanics.shifting=0.02",
                ],
            ),
        ];
        for (file, set) in cases {
            let sched = Schedule::for_scene(&scene(file, &set));
            assert!(!sched.initial.is_empty(), "{file}: no initial evaluation");
            assert!(!sched.passes.is_empty(), "{file}: no step");
            for p in sched.initial.iter().chain(&sched.passes) {
                assert!(
                    !p.reason.trim().is_empty() && !p.reason.contains('{'),
                    "{file}: {} [{}] `{}`",
                    p.pass,
                    p.entries.join(", "),
                    p.reason
                );
            }
            let printed = sched.to_string();
            assert!(printed.contains("initial evaluation") && printed.contains("each time step"));
        }
    }
}
