//! Every shipped scene parses, validates and evaluates its operators on the GPU (small ones), and malformed scenes
//! give errors that name the key.
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::gpu::Engine;
use splat::gpu::OperatorConfig;
use splat::scene::{generate_particles, Scene};

/// Scenes small enough to evaluate on the fallback adapter in the test suite (particles).
const GPU_EVAL_MAX_PARTICLES: usize = 20_000;

#[test]
fn every_config_parses_validates_and_evaluates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let ctx = gpu();
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        seen += 1;
        // Sweep and trade files name a scene and list its cases; a scene file does neither.
        let table: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if table.contains_key("parameters") {
            // A sweep file: every case's scene validates.
            let sweep = splat::app::sweep::Sweep::from_file(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            for case in sweep.cases() {
                Scene::from_file_with_overrides(&sweep.scene, &case.overrides)
                    .unwrap_or_else(|e| panic!("{} {}: {e}", path.display(), case.name));
            }
            continue;
        }
        if table.contains_key("settings") {
            // A trade file: every setting's scene validates.
            let trade = splat::app::trade::Trade::from_file(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            for case in trade.cases() {
                Scene::from_file_with_overrides(&trade.scene, &case.overrides)
                    .unwrap_or_else(|e| panic!("{} {}: {e}", path.display(), case.name));
            }
            continue;
        }
        let scene = Scene::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let parts = generate_particles(&scene).unwrap();
        assert!(!parts.is_empty());
        if parts.len() > GPU_EVAL_MAX_PARTICLES {
            println!(
                "{}: {} particles (GPU evaluation skipped here)",
                path.display(),
                parts.len()
            );
            continue;
        }
        let cfg = OperatorConfig::from_scene(&scene);
        let pos = to_f32(&parts.pos);
        let vol: Vec<f32> = parts
            .mass
            .iter()
            .zip(&parts.density)
            .map(|(m, r)| (m / r) as f32)
            .collect();
        let mut e = Engine::new(ctx.clone(), &cfg, &pos, &vol).unwrap();
        e.search_and_correct().unwrap();
        let d = splat::analysis::diagnostics::evaluate(&mut e).unwrap();
        d.status.check(cfg.max_neighbours).unwrap();
        println!("{}:\n{d}", path.display());
        assert!(
            d.linear_gradient_error_rel < 1e-5,
            "{}: linear gradient {:e}",
            path.display(),
            d.linear_gradient_error_rel
        );
    }
    assert!(seen >= 3);
}

const GOOD: &str = r#"
name = "t"
[discretisation]
dx = 1e-6
[materials.steel]
density = 7870
youngs_modulus = 200e9
shear_modulus = 70e9
viscosity = 5.4e-3
conductivity = 28
heat_capacity = 560
melting_temperature = 1280
latent_heat = 84e3
[[bodies]]
name = "cube"
shape = "box"
min = [0, 0, 0]
max = [6e-6, 6e-6, 6e-6]
material = "steel"
"#;

fn err_of(text: &str) -> String {
    Scene::from_toml_str(text)
        .expect_err("must be rejected")
        .to_string()
}

#[test]
fn malformed_scenes_name_the_key() {
    assert!(Scene::from_toml_str(GOOD).is_ok());
    let missing = GOOD.replace("density = 7870\n", "");
    assert!(err_of(&missing).contains("density"), "{}", err_of(&missing));
    let unknown = GOOD.replace("[discretisation]\n", "[discretisation]\nspacing = 2\n");
    assert!(err_of(&unknown).contains("spacing"), "{}", err_of(&unknown));
    let negative = GOOD.replace("density = 7870", "density = -7870");
    assert!(
        err_of(&negative).contains("materials.steel.density"),
        "{}",
        err_of(&negative)
    );
    let wrong = GOOD.replace("density = 7870", "density = \"heavy\"");
    assert!(err_of(&wrong).contains("density"), "{}", err_of(&wrong));
    let small = GOOD.replace("max = [6e-6, 6e-6, 6e-6]", "max = [6e-6, 6e-6, 1e-6]");
    assert!(err_of(&small).contains("bodies[0]"), "{}", err_of(&small));
    let bad_mat = GOOD.replace("material = \"steel\"", "material = \"tin\"");
    assert!(
        err_of(&bad_mat).contains("bodies[0].material"),
        "{}",
        err_of(&bad_mat)
    );
}

/// GPU memory of the paper's coarse case (heat on): the plan that `splat check` prints equals what the engine
/// allocates (summed over the wgpu buffers), and meets the memory budget for large cases.
#[test]
fn memory_plan_equals_allocation_and_meets_the_budget() {
    use splat::gpu::engine::{buffer_plan, plan_bytes};
    /// Budget for the paper's case with heat, bytes per particle (the engine's target for large cases).
    const BUDGET_B_PER_PARTICLE: f64 = 400.0;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper_steel_coarse.toml");
    let ctx = gpu();
    // The lean layout (candidate masks) meets the budget; the default (lists where they fit one binding) is
    // planned as exactly, and is larger.
    for mode in ["mask", "auto"] {
        let scene =
            Scene::from_file_with_overrides(&path, &[format!("neighbours.mode=\"{mode}\"")])
                .unwrap();
        let n = generate_particles(&scene).unwrap().len();
        let dx = scene.discretisation.dx;
        let mut cfg = OperatorConfig::from_scene(&scene);
        cfg.binding_limit = ctx.binding_limit();
        let plan = buffer_plan(
            &cfg,
            &splat::gpu::config::features(&scene),
            n,
            dx * dx * dx,
            scene.materials.len(),
            scene.bodies.len(),
        );
        let sim = splat::sim::Simulation::new(ctx.clone(), scene).unwrap();
        let allocated = sim.engine.memory_bytes();
        let per = allocated as f64 / n as f64;
        println!(
            "paper coarse, neighbours.mode = {mode} ({:?}): {n} particles, plan {} B, allocated {allocated} B, \
             {per:.0} B/particle",
            cfg.nbr_layout(n, dx * dx * dx),
            plan_bytes(&plan),
        );
        assert_eq!(
            plan_bytes(&plan),
            allocated,
            "{mode}: the estimate is what the engine allocates"
        );
        if mode == "mask" {
            assert!(
                per <= BUDGET_B_PER_PARTICLE,
                "{per:.0} B/particle over the budget"
            );
        }
    }
}

/// One schedule: the dispatches the engine encodes for a time step are, pass by pass, the list `splat check` prints,
/// for a mechanics + heat scene, a heat-only scene, and one with the artificial viscosity and hourglass restraint.
#[test]
fn printed_schedule_is_what_the_engine_runs() {
    use splat::gpu::schedule::Schedule;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let cases: [(&str, Vec<String>); 3] = [
        ("paper_steel_coarse.toml", vec![]),
        ("freezing_column.toml", vec![]),
        (
            "tiny_box.toml",
            vec![
                "mechanics.av_alpha=0.1".into(),
                "mechanics.hourglass=0.05".into(),
            ],
        ),
    ];
    let ctx = gpu();
    for (file, set) in cases {
        let scene = Scene::from_file_with_overrides(&dir.join(file), &set).unwrap();
        let printed: Vec<(&str, &str)> = Schedule::for_scene(&scene)
            .passes
            .iter()
            .map(|p| (p.pass, p.entries[0]))
            .collect();
        let sim = splat::sim::Simulation::new(ctx.clone(), scene).unwrap();
        let run: Vec<(&str, &str)> = sim
            .step_stages
            .iter()
            .flat_map(|s| sim.engine.dispatches(*s))
            .map(|d| (d.pass, d.entry))
            .collect();
        assert!(!run.is_empty(), "{file}: a step runs something");
        assert_eq!(
            printed, run,
            "{file}: printed schedule vs the engine's step"
        );
        println!("{file}: {} dispatches per step", run.len());
    }
}

/// Batches encode the steps their stop needs: a run advanced to many stops (each a few steps apart, fewer than
/// `run.readback_interval`) encodes at most one no-op step per batch (the rounding step). The estimate uses the
/// stable step dt_cfl: the dt a batch ends with was shortened to land on its stop (then 0), and sizing the next
/// batch by it encoded the whole interval after every stop (measured 18 % no-op steps in the default run).
#[test]
fn batches_encode_only_the_steps_their_stops_need() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/tiny_box.toml"),
    )
    .unwrap()
    .replace("velocity = [0.0, 0.0, 0.0]", "velocity = [5.0, 0.0, 0.0]");
    let mut scene = Scene::from_toml_str(&text).unwrap();
    scene.run.readback_interval = 50;
    let mut sim = splat::sim::Simulation::new(gpu(), scene).unwrap();
    let dt = sim.engine.read_step().unwrap().dt_cfl as f64;
    let stops = 10;
    let mut batches = 0;
    for k in 1..=stops {
        // About 7.3 steps per stop.
        sim.advance_to(7.3 * dt * k as f64, |_| batches += 1)
            .unwrap();
    }
    let done = sim.engine.read_step().unwrap().steps as u64;
    let no_ops = sim.encoded_steps - done;
    println!(
        "{done} steps in {batches} batches to {stops} stops; {} encoded, {no_ops} no-op",
        sim.encoded_steps
    );
    assert!(done >= 70, "{done} steps");
    assert!(
        no_ops <= batches as u64,
        "{no_ops} no-op steps in {batches} batches"
    );
}

#[test]
fn non_finite_numbers_are_refused_by_key_and_value() {
    // In the file and through an override alike, NaN and infinities are refused as themselves: not as a missing
    // key, and not as a material that never melts.
    for (key, value) in [
        ("melting_temperature", "nan"),
        ("viscosity", "nan"),
        ("latent_heat", "nan"),
        ("density", "inf"),
        ("conductivity", "-inf"),
    ] {
        let line = GOOD
            .lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .unwrap_or_else(|| panic!("GOOD sets {key}"));
        let e = err_of(&GOOD.replace(line, &format!("{key} = {value}")));
        let full = format!("materials.steel.{key}");
        assert!(
            e.contains(&full) && e.to_lowercase().contains(&format!("got {value}")),
            "{key} = {value}: {e}"
        );
        assert!(!e.contains("missing"), "{key} = {value}: {e}");
        let e = Scene::from_toml_str_with_overrides(GOOD, &[format!("{full}={value}")])
            .expect_err("must be rejected")
            .to_string();
        assert!(
            e.contains(&format!("--set `{full}={value}`"))
                && e.to_lowercase().contains(&format!("got {value}")),
            "--set {full}={value}: {e}"
        );
    }
    // Every float of the scene, also inside arrays and elsewhere than the materials.
    let e = err_of(&format!("{GOOD}[mechanics]\ngravity = [0.0, 0.0, nan]\n"));
    assert!(e.contains("mechanics.gravity[2]"), "{e}");
    let e = err_of(&format!("{GOOD}[run]\nt_end = inf\n"));
    assert!(e.contains("run.t_end"), "{e}");
}
