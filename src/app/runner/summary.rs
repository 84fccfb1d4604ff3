//! What `run` and `check` both do with a scene before it runs: print its summary, and build an engine on its
//! particles for the operators at t = 0.

use std::sync::Arc;

use anyhow::Result;

use crate::gpu::{Engine, GpuContext, OperatorConfig};
use crate::scene::{ParticleSet, Scene};

/// A fresh engine on `parts`, searched nowhere yet.
pub fn engine_for(ctx: &Arc<GpuContext>, scene: &Scene, parts: &ParticleSet) -> Result<Engine> {
    let cfg = OperatorConfig::from_scene(scene);
    let pos: Vec<[f32; 3]> = parts
        .pos
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    let vol: Vec<f32> = parts
        .mass
        .iter()
        .zip(&parts.density)
        .map(|(m, r)| (m / r) as f32)
        .collect();
    Ok(Engine::new(ctx.clone(), &cfg, &pos, &vol)?)
}

/// Prints the scene's bodies, particles and symmetry planes.
pub fn print_scene_summary(scene: &Scene, parts: &ParticleSet) {
    println!("scene `{}`", scene.name);
    println!(
        "  dx {:.3e} m, h {:.3e} m (h/dx {:.3}), kernel {:?}",
        scene.discretisation.dx,
        scene.smoothing_length(),
        scene.discretisation.resolved_h_over_dx(),
        scene.discretisation.kernel
    );
    for (b, body) in scene.bodies.iter().enumerate() {
        let n = parts.body.iter().filter(|x| **x as usize == b).count();
        let fixed = parts
            .body
            .iter()
            .zip(&parts.fixed)
            .filter(|(x, f)| **x as usize == b && **f)
            .count();
        println!("  body {b} `{}`: {n} particles ({fixed} fixed)", body.name);
    }
    println!("  particles {}", parts.len());
    if scene.mechanics.enabled
        && scene.mechanics.density_diffusion == crate::scene::Auto::Auto
        && scene.molten_bodies().next().is_some()
    {
        let re = scene.melt_cell_reynolds();
        let digits = if re < 100.0 { 2 } else { 0 };
        println!(
            "  density diffusion (auto): {} (melt cell Reynolds number rho c h / mu {re:.digits$}, {} {})",
            scene.density_diffusion(),
            if scene.density_diffusion() > 0.0 {
                "above"
            } else {
                "at or below"
            },
            crate::scene::MELT_CELL_REYNOLDS_STABLE
        );
    }
    if !scene.symmetry.is_empty() {
        let planes = crate::symmetry::Planes::new(&scene.symmetry);
        println!(
            "  symmetry planes: the particles are 1/{} of the mirrored whole",
            planes.multiplicity()
        );
        for note in crate::symmetry::cut_notes(scene) {
            println!("  {note}");
        }
    }
}
