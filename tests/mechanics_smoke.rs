mod common;
use common::*;
use splat::scene::Scene;
use splat::sim::Simulation;

#[test]
fn coarse_paper_case_runs_a_little() {
    let scene = Scene::from_file_with_overrides(
        std::path::Path::new("configs/paper_steel_coarse.toml"),
        &["run.readback_interval=20".to_string()],
    )
    .unwrap();
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene).unwrap();
    println!("initial {:?}", sim.initial);
    let t0 = std::time::Instant::now();
    let st = sim
        .advance_to(5e-9, |s| {
            println!("t {:.3e} steps {} dt {:.3e}", s.time(), s.steps, s.dt_cfl)
        })
        .unwrap();
    let t = sim.totals(&st);
    println!("wall {:?}", t0.elapsed());
    println!("{t:?}");
    println!("{:?}", sim.drifts(&t));
}
