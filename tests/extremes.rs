//! Stability at the extremes (issue: each case either runs stably or stops with a clear message, never NaN in
//! the output), and the run outputs: .vtp snapshots that round-trip, a non-trivial rendered frame, run.json keys.
// Index loops over particles read like the physics; `!(a <= b)` is deliberate where NaN must fail.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::app::run::{run_scene, RunOptions};
use splat::scene::Scene;

/// validation.md / docs/method.md section 4: the energy error of a run that completes stays within 0.1 % of KE0.
const ENERGY_TOL: f64 = 1e-3;

fn coarse(overrides: &[&str]) -> Scene {
    let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    o.push("output.frames=false".into());
    Scene::from_file_with_overrides(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper_steel_coarse.toml"),
        &o,
    )
    .unwrap()
}

/// Runs a scene into a temporary folder; returns the status line of run.json and checks that every written
/// snapshot is free of NaN/Inf.
fn run_checked(name: &str, scene: Scene) -> String {
    run_measured(name, scene).0
}

/// [`run_checked`], also returning the final energy error (of KE0) of a run that completed.
fn run_measured(name: &str, scene: Scene) -> (String, Option<f64>) {
    let dir = std::env::temp_dir().join(format!("splat_test_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let result = run_scene(gpu(), scene, &dir, &RunOptions::default());
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("run.json")).expect("run.json is always written"),
    )
    .unwrap();
    let status = json["status"].as_str().unwrap().to_string();
    for entry in std::fs::read_dir(dir.join("particles")).unwrap() {
        let path = entry.unwrap().path();
        let d = splat::io::snapshot::read_vtp(&path).unwrap();
        assert!(
            d.points.iter().flatten().all(|v| v.is_finite()),
            "{name}: non-finite position in {}",
            path.display()
        );
        for (k, a) in &d.arrays {
            if let splat::io::snapshot::ArrayData::F32 { values, .. } = a {
                assert!(
                    values.iter().all(|v| v.is_finite()),
                    "{name}: non-finite `{k}` in {}",
                    path.display()
                );
            }
        }
    }
    match &result {
        Ok(s) => println!(
            "{name}: {} ({} steps, energy error {:.2e} KE0)",
            s.status, s.steps, s.conservation.energy_error_rel_kinetic
        ),
        Err(e) => {
            println!("{name}: {e}");
            assert!(
                status.starts_with("stopped: "),
                "{name}: a failed run says why in run.json"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let energy = result
        .ok()
        .map(|s| s.conservation.energy_error_rel_kinetic.abs());
    (status, energy)
}

/// The run completed and its energy closed within [`ENERGY_TOL`].
fn assert_completed_and_closed(name: &str, (status, energy): (String, Option<f64>)) {
    assert_eq!(status, "completed", "{name}");
    let e = energy.expect("a completed run reports its energy error");
    assert!(e <= ENERGY_TOL, "{name}: energy error {e:.2e} of KE0");
}

#[test]
fn impact_at_1_and_1000_m_per_s() {
    // Measured: 2.2e-8 KE0 at 1 m/s (80 steps), 2.2e-4 at 1000 m/s (183 steps).
    assert_completed_and_closed(
        "slow",
        run_measured(
            "slow",
            coarse(&[
                "bodies.0.velocity=[0,0,-1]",
                "run.t_end=20e-9",
                "run.output_interval=10e-9",
            ]),
        ),
    );
    assert_completed_and_closed(
        "fast",
        run_measured(
            "fast",
            coarse(&[
                "bodies.0.velocity=[0,0,-1000]",
                "run.t_end=40e-9",
                "run.output_interval=10e-9",
            ]),
        ),
    );
}

#[test]
fn lone_particle_flies_off_ballistically() {
    let dx = 1e-3;
    let text = format!(
        "name = \"lone\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = 1e-3\noutput_interval = 5e-4\nreadback_interval = 10\n\
         [output]\nframes = false\n{}\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [4e-3, 4e-3, 4e-3]\nmaterial = \"m\"\n\
         [[bodies]]\nname = \"lone\"\nshape = \"sphere\"\ncenter = [2e-3, 2e-3, 10e-3]\nradius = 1e-3\nmaterial = \"m\"\n\
         velocity = [0.0, 0.0, 50.0]\n",
        material_toml("m", 0.0, None)
    );
    let scene = scene_from(&text);
    let status = run_checked("lone", scene.clone());
    assert_eq!(status, "completed");
    // The few-particle body has no full neighbourhood: it moves at its initial speed (fallback path, no NaN).
    let mut sim = splat::sim::Simulation::new(gpu(), scene).unwrap();
    let s = sim.advance_to(1e-3, |_| {}).unwrap();
    let zmax = s.pos.iter().map(|p| p[2] as f64).fold(f64::MIN, f64::max);
    assert!(
        (zmax - (11e-3 + 50.0 * 1e-3)).abs() < 2e-3,
        "lone body at z = {zmax}"
    );
}

#[test]
fn cfl_constant_past_stability_stops_cleanly() {
    let status = run_checked(
        "cfl",
        coarse(&[
            "time.cfl_acoustic=3.0",
            "time.cfl_force=3.0",
            "run.t_end=60e-9",
            "run.output_interval=20e-9",
        ]),
    );
    println!("cfl 3.0: {status}");
    assert!(
        status.starts_with("stopped: ") && status.contains("runaway"),
        "an unstable run must stop: {status}"
    );
}

#[test]
fn few_and_many_neighbours() {
    // h/dx 0.75: ~14 neighbours (the paper's 11-16); h/dx 1.25: ~65. Measured: energy error 1.6e-5 and 7.2e-6 of
    // KE0 to 60 ns.
    for (h, name) in [(0.75, "few"), (1.25, "many")] {
        assert_completed_and_closed(
            name,
            run_measured(
                name,
                coarse(&[
                    &format!("discretisation.h_over_dx={h}"),
                    "run.t_end=60e-9",
                    "run.output_interval=20e-9",
                ]),
            ),
        );
    }
}

#[test]
fn outputs_are_whole_and_the_frame_is_not_trivial() {
    let dx = 1e-3;
    let text = format!(
        "name = \"frame\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = 4e-4\noutput_interval = 2e-4\nreadback_interval = 10\n\
         [output]\nwidth = 320\nheight = 240\n{}\n\
         [[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 5e-3]\nradius = 3e-3\nmaterial = \"m\"\n\
         velocity = [0.0, 0.0, -5.0]\ntemperature = 150\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [-8e-3, -8e-3, -3e-3]\nmax = [8e-3, 8e-3, 0.0]\nmaterial = \"m\"\n",
        material_toml("m", 0.2, None)
    );
    let dir = std::env::temp_dir().join(format!("splat_test_frame_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = run_scene(gpu(), scene_from(&text), &dir, &RunOptions::default()).unwrap();
    assert_eq!(summary.status, "completed");
    // run.json keys that scripts rely on.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    for key in [
        "scene",
        "adapter",
        "particles",
        "steps",
        "t_end_s",
        "wall_s",
        "particle_steps_per_s",
        "conservation",
        "dissipation",
        "status",
    ] {
        assert!(!json[key].is_null(), "run.json lacks `{key}`");
    }
    for key in [
        "momentum_drift_rel",
        "angular_momentum_drift_rel",
        "energy_error_rel_total",
        "energy_error_rel_kinetic",
    ] {
        assert!(
            json["conservation"][key].is_number(),
            "run.json conservation lacks `{key}`"
        );
    }
    assert!(json["adapter"]["name"].is_string() && json["adapter"]["backend"].is_string());
    // The time series and each snapshot round-trip with the documented fields.
    let pvd = splat::io::snapshot::read_pvd(&dir.join("particles.pvd")).unwrap();
    assert_eq!(pvd.len(), 3);
    for (_, file) in &pvd {
        let d = splat::io::snapshot::read_vtp(&dir.join(file)).unwrap();
        assert_eq!(d.points.len(), summary.particles);
        for f in [
            "velocity",
            "density",
            "pressure",
            "von_mises",
            "plastic_strain",
            "material",
        ] {
            assert!(d.arrays.contains_key(f), "{file} lacks `{f}`");
        }
    }
    let (header, rows) = splat::io::snapshot::read_csv(&dir.join("diagnostics.csv")).unwrap();
    // One row per readback (every run.readback_interval steps), from t = 0 to the end.
    assert_eq!(header[0], "step");
    assert!(rows.len() >= pvd.len(), "{} rows", rows.len());
    assert_eq!(rows[0][0], 0.0);
    assert!(
        rows.windows(2).all(|w| w[1][0] >= w[0][0]),
        "steps increase"
    );
    assert!(
        (rows.last().unwrap()[1] - 4e-4).abs() < 1e-9,
        "the last row is at t_end"
    );
    // The last frame: particles visible in the plot area, a colour bar in the right margin.
    let img = image::open(dir.join("frames").join("frame_000002.png"))
        .unwrap()
        .to_rgba8();
    let (w, h) = img.dimensions();
    let plot_w = (w as f64 * 0.8) as u32;
    let mut ink = 0usize;
    for y in 0..h {
        for x in 0..plot_w {
            let p = img.get_pixel(x, y);
            if p[0] < 240 || p[1] < 240 || p[2] < 240 {
                ink += 1;
            }
        }
    }
    let frac = ink as f64 / (plot_w * h) as f64;
    let mut bar_colours = std::collections::BTreeSet::new();
    for y in 0..h {
        for x in plot_w..w {
            let p = img.get_pixel(x, y);
            bar_colours.insert((p[0], p[1], p[2]));
        }
    }
    println!(
        "frame: {:.1} % of the plot area covered, {} distinct colours in the bar margin",
        100.0 * frac,
        bar_colours.len()
    );
    assert!(frac > 0.02 && frac < 0.95, "plot coverage {frac}");
    assert!(
        bar_colours.len() >= 20,
        "colour bar colours {}",
        bar_colours.len()
    );
    // No temporary files left behind.
    for sub in ["", "particles", "frames"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                !name.contains(".tmp"),
                "temporary file {name} left in {sub}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run.stop_when_solidified`: a droplet just above its melting point on a cold held plate (heat only) stops at
/// the first readback whose solid mass fraction reaches the threshold, well before t_end.
#[test]
fn run_stops_when_the_droplet_has_solidified() {
    let dx = 1e-3;
    let threshold = 0.5;
    // A good conductor (50 W/(m K)) so that the sparse contact freezes half the droplet in a few seconds (measured
    // 3.2 s, 150 readbacks).
    let t_end = 20.0;
    let text = format!(
        "name = \"freeze_stop\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n\
         [run]\nt_end = {t_end:e}\noutput_interval = {t_end:e}\nreadback_interval = 5\n\
         stop_when_solidified = {threshold}\n[output]\nframes = false\nsnapshots = false\n{}\n\
         [[bodies]]\nname = \"drop\"\nrole = \"droplet\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 4e-3]\n\
         radius = 3e-3\nmaterial = \"m\"\ntemperature = 100.5\n\
         [[bodies]]\nname = \"plate\"\nshape = \"box\"\nmin = [-5e-3, -5e-3, -3e-3]\nmax = [5e-3, 5e-3, 0.0]\n\
         material = \"m\"\ntemperature = 0\nhold_temperature = true\n",
        material_toml("m", 0.2, None).replace("conductivity = 1\n", "conductivity = 50\n")
    );
    let dir = std::env::temp_dir().join(format!("splat_test_freeze_stop_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = run_scene(gpu(), scene_from(&text), &dir, &RunOptions::default()).unwrap();
    assert_eq!(summary.status, "completed");
    assert!(
        summary.stop_reason.starts_with("solidified"),
        "stop reason: {}",
        summary.stop_reason
    );
    let splat = summary
        .splat
        .as_ref()
        .expect("a droplet on a plate has splat figures");
    let solid = splat.figures.solidified_fraction;
    assert!(solid >= threshold, "stopped at solid fraction {solid}");
    assert!(
        summary.t_end_s < 0.5 * t_end,
        "stopped at t = {} s",
        summary.t_end_s
    );
    // The readback before the stop had not reached it: the run stops at the first one that does.
    let csv = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "splat_solidified_fraction")
        .unwrap();
    let fractions: Vec<f64> = lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    let n = fractions.len();
    assert!(n >= 3, "a few readbacks before the stop: {fractions:?}");
    assert!(
        fractions[n - 2] < threshold && fractions[n - 1] >= threshold,
        "the last two readbacks bracket the threshold: {:?}",
        &fractions[n.saturating_sub(4)..]
    );
    println!(
        "stopped at t = {:.3} s, solid fraction {solid:.3} ({n} readbacks; {})",
        summary.t_end_s, summary.stop_reason
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The fragment tracker on a scene that fragments by construction: a droplet resting on a block and a second
/// droplet body 4 mm above it flying up at 3 m/s, both at rest otherwise and isothermal (no heat, no gravity).
/// The flyer is one fragment from the first readback on, with the mass fraction, size and velocity of its
/// construction; `run.json` lists it at every analysis and `diagnostics.csv` carries its size and speed.
#[test]
fn fragments_are_tracked_with_size_and_velocity() {
    let dx = 1e-3;
    let text = format!(
        "name = \"fragments\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = 3e-4\noutput_interval = 1.5e-4\n\
         readback_interval = 10\n[heat]\nenabled = false\n[output]\nframes = false\n{}\n\
         [[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 3.5e-3]\nradius = 3e-3\n\
         material = \"m\"\ntemperature = 150\nrole = \"droplet\"\n\
         [[bodies]]\nname = \"flyer\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 1.2e-2]\nradius = 2e-3\n\
         material = \"m\"\nvelocity = [0.0, 0.0, 3.0]\ntemperature = 150\nrole = \"droplet\"\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [-6e-3, -6e-3, -3e-3]\nmax = [6e-3, 6e-3, 0.0]\n\
         material = \"m\"\nrole = \"substrate\"\nfixed_below = -2e-3\n",
        material_toml("m", 0.2, None)
    );
    let scene = scene_from(&text);
    // The flyer's construction: its particles' mass and volume from the lattice fill.
    let parts = splat::scene::generate_particles(&scene).unwrap();
    let (mut m_fly, mut v_fly, mut m_drop) = (0.0, 0.0, 0.0);
    for (b, (m, rho)) in parts.body.iter().zip(parts.mass.iter().zip(&parts.density)) {
        match b {
            1 => {
                m_fly += m;
                v_fly += m / rho;
            }
            0 => m_drop += m,
            _ => {}
        }
    }
    let dir = std::env::temp_dir().join(format!("splat_test_fragments_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = run_scene(gpu(), scene, &dir, &RunOptions::default()).unwrap();
    assert_eq!(summary.status, "completed");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    let history = json["splat"]["fragment_history"].as_array().unwrap();
    assert!(history.len() > 2, "a record per analysis");
    let expect_fraction = m_fly / (m_fly + m_drop);
    let expect_d = (6.0 * v_fly / std::f64::consts::PI).cbrt();
    for h in history {
        assert_eq!(
            h["count"].as_u64(),
            Some(1),
            "one fragment at {}",
            h["time_s"]
        );
        let frac = h["mass_fraction"].as_f64().unwrap();
        assert!(
            (frac - expect_fraction).abs() < 1e-6 * expect_fraction,
            "mass fraction {frac} vs {expect_fraction}"
        );
        let d = h["diameters_m"][0].as_f64().unwrap();
        // Volumes change with density only (no compression of a free flyer beyond f32 rounding).
        assert!(
            (d - expect_d).abs() < 1e-4 * expect_d,
            "diameter {d} vs {expect_d}"
        );
        let speed = h["speeds_m_s"][0].as_f64().unwrap();
        assert!((speed - 3.0).abs() < 1e-3, "speed {speed} m/s");
    }
    let (header, rows) = splat::io::snapshot::read_csv(&dir.join("diagnostics.csv")).unwrap();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let last = rows.last().unwrap();
    assert!((last[col("splat_fragment_max_speed_m_s")] - 3.0).abs() < 1e-3);
    assert!((last[col("splat_fragment_largest_diameter_m")] - expect_d).abs() < 1e-4 * expect_d);
    println!(
        "flyer: mass fraction {expect_fraction:.4}, diameter {:.3} mm, {} analyses",
        expect_d * 1e3,
        history.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
