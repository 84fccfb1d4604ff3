//! `splat run` and `splat resume`: a scene run into its folder (by [`crate::app::runner`]) and what it reports.
//! The runner's items are re-exported here under their former paths.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::gpu::GpuContext;
use crate::scene::Scene;

pub use crate::app::runner::*;

/// `splat run` of `scene` into `out` (default `runs/NAME`): sizes are refused from the counts, before a particle
/// exists or the folder is taken; a scene with nothing to advance has its operators evaluated once and reported.
pub fn run_command(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: Option<PathBuf>,
    opts: &RunOptions,
) -> anyhow::Result<()> {
    crate::sim::check_sizes(&scene, ctx.binding_limit())
        .map_err(|e| anyhow::anyhow!("refused: {e}"))?;
    let parts = crate::scene::generate_particles(&scene)?;
    print_scene_summary(&scene, &parts);
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&scene.name));
    if (!scene.mechanics.enabled && !scene.heat_enabled()) || scene.run.t_end <= 0.0 {
        // Nothing to advance: evaluate the operators once and report them.
        let mut eng = engine_for(&ctx, &scene, &parts)?;
        eng.search_and_correct()?;
        let diag = crate::analysis::diagnostics::evaluate(&mut eng)?;
        println!("operators at t = 0:\n{diag}");
        diag.status.check(scene.neighbours.max_neighbours)?;
        return Ok(());
    }
    println!(
        "running to t = {:.3e} s, output every {:.3e} s, into {}",
        scene.run.t_end,
        scene.run.output_interval,
        out.display()
    );
    install_interrupt_handler().map_err(anyhow::Error::msg)?;
    let summary = run_scene(ctx, scene, &out, opts)?;
    print_run_summary(&summary, &out);
    Ok(())
}

/// `splat resume` of the run in `dir`, to `t_end` if given.
pub fn resume_command(
    ctx: Arc<GpuContext>,
    dir: &Path,
    t_end: Option<f64>,
    opts: &RunOptions,
) -> anyhow::Result<()> {
    install_interrupt_handler().map_err(anyhow::Error::msg)?;
    println!("resuming the run in {}", dir.display());
    let summary = resume_run(ctx, dir, t_end, opts)?;
    print_run_summary(&summary, dir);
    Ok(())
}

/// Prints what a finished run reports.
pub fn print_run_summary(summary: &RunSummary, out: &Path) {
    println!(
        "{}: {} steps to t = {:.3e} s in {:.1} s ({:.3e} particle-steps/s)",
        summary.status,
        summary.steps,
        summary.t_end_s,
        summary.wall_s,
        summary.particle_steps_per_s
    );
    let c = &summary.conservation;
    println!(
        "  momentum drift {:.2e}, angular {:.2e}, energy error {:.2e} of KE0 ({:.2e} of E0)",
        c.momentum_drift_rel,
        c.angular_momentum_drift_rel,
        c.energy_error_rel_kinetic,
        c.energy_error_rel_total
    );
    let d = &summary.dissipation;
    println!(
        "  dissipated (fraction of KE0): viscosity {:.3}, plasticity {:.3}, artificial viscosity {:.3}; \
         kinetic remaining {:.3}",
        d.viscosity, d.plasticity, d.artificial_viscosity, d.kinetic_energy_fraction_remaining
    );
    println!("wrote {}", out.display());
}
