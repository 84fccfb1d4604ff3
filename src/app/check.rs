//! `splat check`: what a scene would allocate, schedule and cost, its operators at t = 0 and its first step,
//! without running it.

use std::sync::Arc;

use anyhow::Result;

pub use crate::app::runner::{engine_for, print_scene_summary};
use crate::gpu::engine::buffer_plan;
use crate::gpu::schedule::Schedule;
use crate::gpu::{GpuContext, OperatorConfig};
use crate::scene::{generate_particles, Scene};

/// `splat check` of `scene`: on `ctx`'s adapter, or, with none (`no_gpu`), from the counts alone.
pub fn check(ctx: Option<Arc<GpuContext>>, scene: &Scene, no_gpu: bool) -> Result<()> {
    let scene = scene.clone();
    let limit = ctx
        .as_ref()
        .map_or(crate::gpu::context::ANY_ADAPTER_BINDING_LIMIT, |c| {
            c.binding_limit()
        });
    crate::sim::check_sizes(&scene, limit).map_err(|e| {
        let whose = if no_gpu {
            " (with --no-gpu the limit is the largest storage binding any adapter offers)"
        } else {
            ""
        };
        anyhow::anyhow!("refused: {e}{whose}")
    })?;
    let parts = generate_particles(&scene)?;
    print_scene_summary(&scene, &parts);
    let cfg = OperatorConfig::from_scene(&scene);
    let dx = scene.discretisation.dx;
    let plan = buffer_plan(
        &cfg,
        &crate::gpu::config::features(&scene),
        parts.len(),
        dx * dx * dx,
        scene.materials.len(),
        scene.bodies.len(),
    );
    print!("{}", crate::gpu::engine::format_plan(&plan, parts.len()));
    println!(
        "neighbour candidates: {} (neighbours.mode = \"{}\"; auto assumes a {} MiB storage binding here, \
         the run uses the adapter's)",
        match cfg.nbr_layout(parts.len(), dx * dx * dx) {
            crate::gpu::engine::NbrLayout::List { cap } => format!("lists of {cap}"),
            crate::gpu::engine::NbrLayout::Mask { words } => format!("masks of {words} words"),
        },
        format!("{:?}", scene.neighbours.mode).to_lowercase(),
        cfg.binding_limit >> 20
    );
    println!("pass schedule:\n{}", Schedule::for_scene(&scene));
    let gpu_bytes = crate::gpu::engine::plan_bytes(&plan);
    let final_splat = crate::analysis::resolution::scene_splat(&scene);
    // The rate is measured (below) only where a resolving case's wall time needs it.
    let needs_rate = matches!(&final_splat, Some(Ok(sp)) if !sp.resolved);
    let report = |dt0: Option<f64>,
                  diag: Option<&crate::analysis::diagnostics::OperatorDiagnostics>,
                  rate: Option<&Result<crate::analysis::cost::Rate, crate::sim::SimError>>|
     -> Result<()> {
        let est = crate::analysis::cost::estimate(&scene, parts.len(), gpu_bytes, dt0);
        print!("{}", crate::analysis::cost::format(&est));
        print_final_splat(&scene, &final_splat, parts.len(), est.steps, rate);
        for w in crate::analysis::cost::warnings(&scene, &parts, &est, diag) {
            println!("warning: {w}");
        }
        if let Some(w) = final_splat
            .as_ref()
            .and_then(|r| r.as_ref().ok())
            .and_then(crate::analysis::resolution::unresolved_warning)
        {
            println!("warning: {w}");
        }
        // What `splat run` refuses, check refuses too.
        match crate::analysis::cost::refusal(&scene, &est) {
            Some(why) => Err(anyhow::anyhow!("refused: {why}")),
            None => Ok(()),
        }
    };
    let Some(ctx) = ctx else {
        return report(None, None, None);
    };
    let diag = {
        let mut eng = engine_for(&ctx, &scene, &parts)?;
        eng.search_and_correct()?;
        crate::analysis::diagnostics::evaluate(&mut eng)?
    };
    println!("operators at t = 0:\n{diag}");
    diag.status.check(scene.neighbours.max_neighbours)?;
    // The initial step: the simulation's first stages (no output is written).
    let (dt0, rate) = if scene.mechanics.enabled || scene.heat_enabled() {
        let mut sim = crate::sim::Simulation::new(ctx.clone(), scene.clone())?;
        let dt0 = sim.engine.read_step()?.dt_cfl as f64;
        // The adapter's rate on this scene: a few timed steps.
        let rate = needs_rate.then(|| crate::analysis::cost::measure_rate(&mut sim));
        (Some(dt0), rate)
    } else {
        (None, None)
    };
    report(dt0, Some(&diag), rate.as_ref())?;
    Ok(())
}

/// What `splat check` prints of the final splat (`resolution::scene_splat`): the estimate, and where the scene does
/// not resolve it the cost of the case that would, from the scene's `steps` at the initial dt and the `rate`
/// measured on it.
fn print_final_splat(
    scene: &Scene,
    final_splat: &Option<Result<crate::analysis::resolution::SceneSplat, String>>,
    particles: usize,
    steps: Option<f64>,
    rate: Option<&Result<crate::analysis::cost::Rate, crate::sim::SimError>>,
) {
    let sp = match final_splat {
        None => {
            println!(
                "final splat: no estimate (the scene has no droplet body on a substrate body)"
            );
            return;
        }
        Some(Err(why)) => {
            println!("final splat: no estimate: {why}");
            return;
        }
        Some(Ok(sp)) => sp,
    };
    let r = rate.and_then(|r| r.as_ref().ok());
    let own = match (steps, r) {
        (Some(n), Some(r)) => Some(n * particles as f64 / r.particle_steps_per_s),
        _ => None,
    };
    let cost = (!sp.resolved).then(|| {
        crate::analysis::resolution::scaled_cost(scene, sp.resolving_dx_m, particles, steps, r)
    });
    print!(
        "{}",
        crate::analysis::resolution::format(sp, cost.as_ref(), own)
    );
    if let Some(Err(e)) = rate {
        println!("  rate not measured: {e}");
    }
}
