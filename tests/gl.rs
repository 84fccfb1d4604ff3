//! The GL backend (llvmpipe's GL on these machines: 16 storage buffers per stage, no f64, no subgroups): the tiny
//! scene, moving and with a temperature field, runs there with every pass, and agrees with the Vulkan run.
mod common;
use common::*;
use splat::gpu::{AdapterRequest, GpuContext};
use splat::scene::Scene;
use splat::sim::Simulation;
use std::sync::Arc;

/// Positions of the two backends may differ by f32 rounding in the sums (different compilers), far below dx.
const POSITION_AGREEMENT_DX: f64 = 1e-4;
/// Conservation on GL: the goals of the Vulkan runs (momentum 1e-6, energy 1e-3 of KE0).
const MOMENTUM_DRIFT_MAX: f64 = 1e-6;
const ENERGY_ERROR_MAX: f64 = 1e-3;

fn run(ctx: Arc<GpuContext>) -> (Vec<[f32; 4]>, splat::sim::Drifts) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/tiny_box.toml");
    let scene = Scene::from_file_with_overrides(
        &path,
        &[
            "bodies.0.velocity=[30.0, 0.0, -20.0]".into(),
            "run.t_end=2e-9".into(),
        ],
    )
    .unwrap();
    let t_end = scene.run.t_end;
    let mut sim = Simulation::new(ctx, scene).unwrap();
    let state = sim.advance_to(t_end, |_| {}).unwrap();
    let d = sim.drifts(&sim.totals(&state));
    (state.pos, d)
}

#[test]
fn tiny_scene_runs_on_gl_and_agrees_with_vulkan() {
    let gl = GpuContext::new(&AdapterRequest {
        backends: Some(wgpu::Backends::GL),
        ..Default::default()
    })
    .expect("a GL adapter (llvmpipe: libgl1-mesa-dri, libegl-mesa0)");
    assert_eq!(gl.summary.backend, "Gl", "{}", gl.summary);
    assert!(
        gl.limits.max_storage_buffers_per_shader_stage <= 16,
        "the test is meant for GL's limit"
    );
    let (p_gl, d_gl) = run(Arc::new(gl));
    let (p_vk, d_vk) = run(gpu());
    println!(
        "GL: momentum {:.2e}, energy {:.2e} of KE0; Vulkan: momentum {:.2e}, energy {:.2e}",
        d_gl.momentum_drift_rel,
        d_gl.energy_error_rel_kinetic,
        d_vk.momentum_drift_rel,
        d_vk.energy_error_rel_kinetic
    );
    assert!(d_gl.momentum_drift_rel.abs() <= MOMENTUM_DRIFT_MAX);
    assert!(d_gl.energy_error_rel_kinetic.abs() <= ENERGY_ERROR_MAX);
    // The states come back in the caller's (initial) particle order on both backends.
    let dx = 1.0e-6;
    let mut worst = 0.0f64;
    for (x, y) in p_gl.iter().zip(&p_vk) {
        for k in 0..3 {
            worst = worst.max((x[k] as f64 - y[k] as f64).abs() / dx);
        }
    }
    println!("largest GL - Vulkan position difference: {worst:.2e} dx");
    assert!(
        worst <= POSITION_AGREEMENT_DX,
        "GL and Vulkan disagree by {worst:.2e} dx"
    );
}
