use super::*;

const MINIMAL: &str = r#"
name = "minimal"

[discretisation]
dx = 1e-6

[materials.steel]
density = 7870
youngs_modulus = 200e9
shear_modulus = 70e9
yield_stress = 1.2e6
viscosity = 5.4e-3
conductivity = 28
heat_capacity = 560
melting_temperature = 1280
latent_heat = 84e3

[[bodies]]
name = "cube"
shape = "box"
min = [0, 0, 0]
max = [4e-6, 4e-6, 4e-6]
material = "steel"
"#;

fn parse_err(text: &str) -> String {
    Scene::from_toml_str(text).unwrap_err().to_string()
}

#[test]
fn materials_state_only_what_the_scene_uses() {
    let water = "name = \"drop\"\n[discretisation]\ndx = 1e-6\n[materials.water]\ndensity = 1000\n\
                     bulk_modulus = 2.2e9\nviscosity = 1e-3\nphase = \"liquid\"\n[[bodies]]\nname = \"drop\"\n\
                     shape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 4e-6\nmaterial = \"water\"\n";
    // An isothermal liquid: no shear modulus, yield, latent heat, melting point or thermal keys.
    let s = Scene::from_toml_str(water).unwrap();
    let m = &s.materials["water"];
    assert_eq!(m.melting_temperature, ALWAYS_LIQUID_C);
    assert_eq!(
        (m.shear_modulus, m.latent_heat, m.conductivity),
        (0.0, 0.0, 0.0)
    );
    assert!(
        crate::gpu::config::features(&s).viscosity && !crate::gpu::config::features(&s).elasticity
    );
    // The file written out reads back the same.
    let again = Scene::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(again, s);
    // A liquid needs its viscosity; a declared phase has no melting point.
    let e = parse_err(&water.replace("viscosity = 1e-3\n", ""));
    assert!(
        e.contains("materials.water.viscosity") && e.contains("liquid"),
        "{e}"
    );
    let e = parse_err(&water.replace(
        "phase = \"liquid\"\n",
        "phase = \"liquid\"\nmelting_temperature = 0\n",
    ));
    assert!(e.contains("materials.water.melting_temperature"), "{e}");
    // A cold solid without heat needs no viscosity or thermal keys.
    let solid = MINIMAL.replace("viscosity = 5.4e-3\n", "").replace(
        "conductivity = 28\nheat_capacity = 560\nmelting_temperature = 1280\nlatent_heat = 84e3\n",
        "",
    );
    let s = Scene::from_toml_str(&solid).unwrap();
    assert_eq!(s.materials["steel"].melting_temperature, NEVER_MELTS_C);
    assert_eq!(s.materials["steel"].viscosity, 0.0);
    assert_eq!(Scene::from_toml_str(&s.to_toml_string()).unwrap(), s);
    // Heat (two temperatures) needs the thermal keys, and a melting point its latent heat.
    let hot = format!(
            "{MINIMAL}\n[[bodies]]\nname = \"hot\"\nshape = \"box\"\nmin = [0, 0, 5e-6]\nmax = [4e-6, 4e-6, 9e-6]\n\
             material = \"steel\"\ntemperature = 500\n"
        );
    assert!(Scene::from_toml_str(&hot).is_ok());
    let e = parse_err(&hot.replace("conductivity = 28\n", ""));
    assert!(
        e.contains("materials.steel.conductivity") && e.contains("conducts heat"),
        "{e}"
    );
    let e = parse_err(&hot.replace("latent_heat = 84e3\n", ""));
    assert!(e.contains("materials.steel.latent_heat"), "{e}");
    let e = parse_err(&hot.replace("viscosity = 5.4e-3\n", ""));
    assert!(
        e.contains("materials.steel.viscosity") && e.contains("may become liquid"),
        "{e}"
    );
}

fn overrides(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn minimal_scene_parses_with_defaults() {
    let s = Scene::from_toml_str(MINIMAL).unwrap();
    assert_eq!(s.name, "minimal");
    assert_eq!(s.description, None);
    let d = &s.discretisation;
    assert_eq!((d.dx, d.h_over_dx, d.target_neighbours), (1e-6, None, None));
    assert_eq!(d.kernel, KernelKind::WendlandC2);
    assert_eq!((d.jitter, d.seed), (0.0, 1));
    assert!((s.smoothing_length() - 1.2e-6).abs() < 1e-18);
    assert!((s.support_radius() - 2.4e-6).abs() < 1e-18);
    assert_eq!(s.correction, Correction::default());
    assert_eq!(s.correction.condition_threshold, 20.0);
    assert_eq!(s.neighbours.max_neighbours, 128);
    assert_eq!(s.neighbours.hash_load, 2.0);
    assert_eq!(s.run, Run::default());
    assert_eq!(s.run.readback_interval, 50);
    let b = &s.bodies[0];
    assert_eq!(b.velocity, [0.0; 3]);
    assert_eq!(b.temperature, 20.0);
    assert_eq!(b.fixed_below, None);
    assert_eq!(
        b.shape,
        Shape::Box {
            min: [0.0; 3],
            max: [4e-6; 3]
        }
    );
    let m = &s.materials["steel"];
    assert_eq!(m.yield_stress, Some(1.2e6));
    assert!(m.sound_speed() > 8000.0 && m.sound_speed() < 9000.0);
}

#[test]
fn kernel_and_run_defaults() {
    let text = MINIMAL.replace(
        "dx = 1e-6",
        "dx = 1e-6\nkernel = \"cubic_spline\"\ntarget_neighbours = 50",
    ) + "[run]\nt_end = 1e-7\n";
    let s = Scene::from_toml_str(&text).unwrap();
    assert_eq!(s.discretisation.kernel, KernelKind::CubicSpline);
    let n = 4.0 / 3.0 * std::f64::consts::PI * s.support_radius().powi(3) / 1e-18;
    assert!((n - 50.0).abs() < 1e-9);
    assert!((s.run.output_interval - 1e-8).abs() < 1e-20);
    let e = parse_err(&MINIMAL.replace("dx = 1e-6", "dx = 1e-6\nkernel = \"gauss\""));
    assert!(
        e.contains("discretisation.kernel") && e.contains("gauss"),
        "{e}"
    );
}

#[test]
fn missing_key_is_named() {
    let e = parse_err(&MINIMAL.replace("density = 7870\n", ""));
    assert!(e.contains("materials.steel.density"), "{e}");
    assert!(e.contains("missing field `density`"), "{e}");
    // toml points at the header of the table that lacks the key.
    assert!(e.contains("line 7, column 1"), "{e}");
    let e = parse_err(&MINIMAL.replace("dx = 1e-6\n", ""));
    assert!(e.contains("discretisation.dx"), "{e}");
    let e = parse_err(&MINIMAL.replace("max = [4e-6, 4e-6, 4e-6]\n", ""));
    assert!(e.contains("bodies[0].max"), "{e}");
    let e = parse_err(&MINIMAL.replace("material = \"steel\"\n", ""));
    assert!(e.contains("bodies[0].material"), "{e}");
}

/// `[mechanics]` holds its own keys and the models' (after `gravity`, in registry order): the unknown-key
/// message lists them all in that order, a model key's value has its type, and they serialise in that order.
#[test]
fn mechanics_keys_include_the_models() {
    let e = parse_err(&format!("{MINIMAL}[mechanics]\nav_alphaa = 1\n"));
    assert!(
            e.contains(
                "unknown field `av_alphaa`, expected one of `enabled`, `gravity`, `av_alpha`, `av_beta`, \
                 `av_compression_only`, `av_switch`, `av_eta2`, `hourglass`, `hourglass_reset_steps`, \
                 `density_diffusion`, `shifting`"
            ) && e.contains("mechanics.av_alphaa"),
            "{e}"
        );
    let e = parse_err(&format!("{MINIMAL}[mechanics]\nav_switch = 3\n"));
    assert!(
        e.contains("mechanics.av_switch") && e.contains("expected a boolean"),
        "{e}"
    );
    let text = format!("{MINIMAL}[mechanics]\nav_alpha = 0.5\nav_switch = true\nhourglass = 0.1\n");
    let scene = Scene::from_toml_str(&text).unwrap();
    let m = &scene.mechanics.models;
    use crate::physics::artificial_viscosity as av;
    assert_eq!(
        (av::alpha(m), av::beta(m), av::balsara(m)),
        (0.5, 0.0, true)
    );
    assert_eq!(scene.mechanics.hourglass, 0.1);
    let out = scene.to_toml_string();
    let keys: Vec<&str> = out
        .split("[mechanics]\n")
        .nth(1)
        .unwrap()
        .lines()
        .take_while(|l| !l.is_empty())
        .map(|l| l.split(" = ").next().unwrap())
        .collect();
    assert_eq!(
        keys,
        [
            "enabled",
            "gravity",
            "av_alpha",
            "av_beta",
            "av_compression_only",
            "av_switch",
            "av_eta2",
            "hourglass",
            "hourglass_reset_steps",
            "density_diffusion",
            "shifting"
        ]
    );
    assert_eq!(Scene::from_toml_str(&out).unwrap(), scene);
}

#[test]
fn unknown_keys_are_named() {
    let e = parse_err(&format!("colour = \"red\"\n{MINIMAL}"));
    assert!(e.contains("`colour`") && e.contains("unknown field"), "{e}");
    assert!(e.contains("line 1, column 1"), "{e}");
    let e = parse_err(&MINIMAL.replace("latent_heat = 84e3", "latent_heat = 84e3\nboiling = 3000"));
    assert!(e.contains("materials.steel.boiling"), "{e}");
    assert!(e.contains("line 17"), "{e}");
    let e = parse_err(&format!("{MINIMAL}spin = [0, 0, 1]\n"));
    assert!(e.contains("bodies[0].spin"), "{e}");
    let e = parse_err(&format!("{MINIMAL}radius = 1e-6\n"));
    assert!(
        e.contains("bodies[0].radius") && e.contains("not allowed"),
        "{e}"
    );
    let e = parse_err(&format!("{MINIMAL}[run]\nsteps = 5\n"));
    assert!(e.contains("run.steps"), "{e}");
}

#[test]
fn wrong_type_is_named() {
    let e = parse_err(&MINIMAL.replace("density = 7870", "density = \"heavy\""));
    assert!(e.contains("materials.steel.density"), "{e}");
    assert!(e.contains("invalid type"), "{e}");
    assert!(e.contains("line 8, column 11"), "{e}");
    let e = parse_err(&MINIMAL.replace("max = [4e-6, 4e-6, 4e-6]", "max = [4e-6, 4e-6]"));
    assert!(e.contains("bodies[0].max"), "{e}");
}

#[test]
fn syntax_error_has_position() {
    let e = parse_err("name = \"x\"\n[discretisation\n");
    assert!(e.contains("line 2"), "{e}");
}

#[test]
fn invalid_values_are_named() {
    let e = parse_err(&MINIMAL.replace("density = 7870", "density = -1"));
    assert_eq!(
        e,
        "scene key `materials.steel.density`: must be > 0 (got -1)"
    );
    let e = parse_err(&MINIMAL.replace(
        "dx = 1e-6",
        "dx = 1e-6\nh_over_dx = 1.3\ntarget_neighbours = 60",
    ));
    assert!(
        e.contains("discretisation.h_over_dx") && e.contains("discretisation.target_neighbours"),
        "{e}"
    );
    let cases = [
        ("name = \"minimal\"", "name = \"\"", "`name`"),
        ("dx = 1e-6", "dx = 0", "discretisation.dx"),
        ("dx = 1e-6", "dx = nan", "discretisation.dx"),
        (
            "dx = 1e-6",
            "dx = 1e-6\nh_over_dx = 5",
            "discretisation.h_over_dx",
        ),
        (
            "dx = 1e-6",
            "dx = 1e-6\ntarget_neighbours = 2",
            "discretisation.target_neighbours",
        ),
        (
            "dx = 1e-6",
            "dx = 1e-6\njitter = 0.5",
            "discretisation.jitter",
        ),
        (
            "youngs_modulus = 200e9",
            "youngs_modulus = 300e9",
            "materials.steel.youngs_modulus",
        ),
        (
            "youngs_modulus = 200e9",
            "bulk_modulus = 1e9\nyoungs_modulus = 200e9",
            "materials.steel.youngs_modulus",
        ),
        ("youngs_modulus = 200e9", "", "materials.steel.bulk_modulus"),
        (
            "shear_modulus = 70e9",
            "shear_modulus = -1",
            "materials.steel.shear_modulus",
        ),
        (
            "shear_modulus = 70e9",
            "shear_modulus = 70e9\nsound_speed_scale = 0",
            "materials.steel.sound_speed_scale",
        ),
        (
            "shear_modulus = 70e9",
            "shear_modulus = 70e9\nsound_speed_scale = 1.5",
            "materials.steel.sound_speed_scale",
        ),
        (
            "heat_capacity = 560",
            "heat_capacity = 0",
            "materials.steel.heat_capacity",
        ),
        (
            "viscosity = 5.4e-3",
            "viscosity = -1",
            "materials.steel.viscosity",
        ),
        (
            "yield_stress = 1.2e6",
            "yield_stress = inf",
            "materials.steel.yield_stress",
        ),
        (
            "material = \"steel\"",
            "material = \"lead\"",
            "bodies[0].material",
        ),
        (
            "max = [4e-6, 4e-6, 4e-6]",
            "max = [4e-6, 1e-6, 4e-6]",
            "bodies[0].max",
        ),
        (
            "name = \"cube\"",
            "name = \"cube\"\ntemperature = -300",
            "bodies[0].temperature",
        ),
        (
            "name = \"cube\"",
            "name = \"cube\"\nvelocity = [0, inf, 0]",
            "bodies[0].velocity[1]",
        ),
    ];
    for (from, to, key) in cases {
        let e = parse_err(&MINIMAL.replace(from, to));
        assert!(e.contains(key), "{to:?}: {e}");
    }
    let e = parse_err(&format!("{MINIMAL}[correction]\ncondition_threshold = 1\n"));
    assert!(e.contains("correction.condition_threshold"), "{e}");
    let e = parse_err(&format!("{MINIMAL}[neighbours]\nmax_neighbours = 0\n"));
    assert!(e.contains("neighbours.max_neighbours"), "{e}");
    let e = parse_err(&format!("{MINIMAL}[run]\nt_end = -1\n"));
    assert!(e.contains("run.t_end"), "{e}");
    let e = parse_err(&format!("{MINIMAL}[run]\nreadback_interval = 0\n"));
    assert!(e.contains("run.readback_interval"), "{e}");
    let no_bodies = &MINIMAL[..MINIMAL.find("[[bodies]]").unwrap()];
    assert!(parse_err(no_bodies).contains("`bodies`"));
    let sphere = "[[bodies]]\nname = \"s\"\nshape = \"sphere\"\ncenter = [0, 0, 0]\n\
                      radius = 5e-7\nmaterial = \"steel\"\n";
    let e = parse_err(&format!("{no_bodies}{sphere}"));
    assert!(
        e.contains("bodies[0].radius") && e.contains("smaller than the bodies"),
        "{e}"
    );
}

#[test]
fn overlapping_bodies_are_rejected() {
    let second = |z: f64| {
        format!(
                "{MINIMAL}[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [2e-6, 2e-6, {z:e}]\n\
                 radius = 2e-6\nmaterial = \"steel\"\n"
            )
    };
    // Gap 0.4 dx: too close.
    let e = parse_err(&second(6.4e-6));
    assert!(
        e.contains("bodies[1]") && e.contains("\"drop\"") && e.contains("\"cube\""),
        "{e}"
    );
    // Gap 1 dx: fine.
    Scene::from_toml_str(&second(7e-6)).unwrap();
    // Two boxes sharing a face are in ideal contact (their lattices sit dx/2 inside each face): fine.
    let box_at = |x0: f64| {
        format!(
            "{MINIMAL}[[bodies]]\nname = \"cube2\"\nshape = \"box\"\nmin = [{x0:e}, 0, 0]\n\
                 max = [8e-6, 4e-6, 4e-6]\nmaterial = \"steel\"\n"
        )
    };
    Scene::from_toml_str(&box_at(4e-6)).unwrap();
    // Overlapping boxes are not.
    let e = parse_err(&box_at(3e-6));
    assert!(e.contains("overlaps") && e.contains("\"cube2\""), "{e}");
}

#[test]
fn overrides_apply() {
    let s = Scene::from_toml_str_with_overrides(
        MINIMAL,
        &overrides(&[
            "discretisation.dx=2e-6",
            "bodies.0.velocity=[0,0,-5]",
            "name = renamed",
            "run.t_end=1e-6",
            "discretisation.kernel=cubic_spline",
        ]),
    )
    .unwrap();
    assert_eq!(s.discretisation.dx, 2e-6);
    assert_eq!(s.bodies[0].velocity, [0.0, 0.0, -5.0]);
    assert_eq!(s.name, "renamed");
    assert_eq!(s.run.t_end, 1e-6);
    assert_eq!(s.discretisation.kernel, KernelKind::CubicSpline);
}

#[test]
fn bad_overrides_are_named() {
    for bad in [
        "discretisation.dx",
        "=3",
        "a..b=1",
        "name.x=1",
        "bodies.x.name=a",
        "bodies.5.name=a",
    ] {
        let e = Scene::from_toml_str_with_overrides(MINIMAL, &overrides(&[bad]))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("--set `{bad}`")), "{bad}: {e}");
    }
    let e =
        Scene::from_toml_str_with_overrides(MINIMAL, &overrides(&["materials.steel.density=-2"]))
            .unwrap_err()
            .to_string();
    assert!(e.contains("materials.steel.density"), "{e}");
    let e = Scene::from_toml_str_with_overrides(MINIMAL, &overrides(&["discretisation.dxx=1"]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("discretisation.dxx"), "{e}");
}

#[test]
fn toml_round_trip() {
    let text = MINIMAL.replace("dx = 1e-6", "dx = 1e-6\njitter = 0.1\nseed = 99")
        + "[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [2e-6, 2e-6, 9e-6]\n\
               radius = 2e-6\nmaterial = \"steel\"\nvelocity = [0, 0, -200]\ntemperature = 1380\n\
               fixed_below = -1.0\n[run]\nt_end = 2e-7\n";
    let s = Scene::from_toml_str(&text).unwrap();
    let out = s.to_toml_string();
    let back = Scene::from_toml_str(&out).unwrap_or_else(|e| panic!("{e}\n{out}"));
    assert_eq!(s, back, "{out}");
    assert_eq!(back.to_toml_string(), out);
}

#[test]
fn file_errors_name_the_file() {
    let missing = Path::new("/nonexistent/scene.toml");
    let e = Scene::from_file(missing).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/scene.toml"), "{e}");
    let dir = std::env::temp_dir().join(format!("scene_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, MINIMAL.replace("density = 7870", "density = -1")).unwrap();
    let err = Scene::from_file(&path).unwrap_err();
    assert_eq!(err.key(), Some("materials.steel.density"));
    let e = err.to_string();
    assert!(
        e.contains("bad.toml") && e.contains("materials.steel.density"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn config(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name);
    Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn shipped_configs_parse() {
    let tiny = config("tiny_box.toml");
    assert_eq!(generate_particles(&tiny).unwrap().len(), 216);

    let coarse = config("paper_steel_coarse.toml");
    let p = generate_particles(&coarse).unwrap();
    let per_body = |b: u32| p.body.iter().filter(|&&x| x == b).count();
    println!(
        "paper_steel_coarse: {} particles ({} + {}), {} fixed",
        p.len(),
        per_body(0),
        per_body(1),
        p.fixed.iter().filter(|&&f| f).count()
    );
    assert_eq!((per_body(0), per_body(1)), (1064, 40 * 40 * 4));

    let paper = config("paper_steel_200ms.toml");
    assert_eq!(paper.discretisation.dx, 2e-6);
    assert_eq!(paper.run.t_end, 200e-9);
    let p = generate_particles(&paper).unwrap();
    let per_body = |b: u32| p.body.iter().filter(|&&x| x == b).count();
    println!(
        "paper_steel_200ms: {} particles ({} + {}), {} fixed",
        p.len(),
        per_body(0),
        per_body(1),
        p.fixed.iter().filter(|&&f| f).count()
    );
    assert_eq!((per_body(0), per_body(1)), (28_768, 160 * 160 * 20));
    assert_eq!(p.fixed.iter().filter(|&&f| f).count(), 2 * 160 * 160);
}

/// `mechanics.density_diffusion` reads a number or "auto" (the default), refuses other words by name, and
/// writes back what it read.
#[test]
fn density_diffusion_is_a_number_or_auto() {
    let scene = Scene::from_toml_str(MINIMAL).unwrap();
    assert_eq!(scene.mechanics.density_diffusion, Auto::Auto);
    for (text, want) in [
        ("\"auto\"", Auto::Auto),
        ("0.05", Auto::Value(0.05)),
        ("0", Auto::Value(0.0)),
    ] {
        let s = Scene::from_toml_str(&format!(
            "{MINIMAL}[mechanics]\ndensity_diffusion = {text}\n"
        ))
        .unwrap();
        assert_eq!(s.mechanics.density_diffusion, want, "{text}");
        let back = Scene::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(
            back.mechanics.density_diffusion, want,
            "{text} written back"
        );
    }
    let e = parse_err(&format!(
        "{MINIMAL}[mechanics]\ndensity_diffusion = \"on\"\n"
    ));
    assert!(e.contains("density_diffusion") && e.contains("auto"), "{e}");
    let e = parse_err(&format!("{MINIMAL}[mechanics]\ndensity_diffusion = 2.0\n"));
    assert!(e.contains("mechanics.density_diffusion"), "{e}");
}

/// "auto" turns density diffusion on for the melts that the stability matrix saw fail bare (water at 10 m/s,
/// c = 100 m/s) and off for the one it saw stable bare (the glycerol-like melt at c0), and never without a melt.
#[test]
fn auto_density_diffusion_follows_the_melt_cell_reynolds_number() {
    // The matrix's drop: D = 50 um at R = 8 dx, h = 1.2 dx.
    let drop = |rho: f64, c0: f64, mu: f64, scale: f64| {
        let k = rho * c0 * c0;
        format!(
            "name = \"drop\"\n[discretisation]\ndx = 3.125e-6\n[materials.liquid]\ndensity = {rho}\n\
             bulk_modulus = {k}\nviscosity = {mu}\nphase = \"liquid\"\nsound_speed_scale = {scale}\n\
             [[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 25e-6\n\
             material = \"liquid\"\n"
        )
    };
    let water_10 = Scene::from_toml_str(&drop(1000.0, 1480.0, 1e-3, 100.0 / 1480.0)).unwrap();
    let glycerol_1000 = Scene::from_toml_str(&drop(1260.0, 1900.0, 1.0, 1.0)).unwrap();
    // rho c h / mu by hand: 1000 * 100 * 3.75e-6 / 1e-3 = 375 and 1260 * 1900 * 3.75e-6 / 1 = 8.98.
    assert!((water_10.melt_cell_reynolds() - 375.0).abs() < 1e-6 * 375.0);
    assert!((glycerol_1000.melt_cell_reynolds() - 8.9775).abs() < 1e-6 * 9.0);
    assert_eq!(water_10.density_diffusion(), DENSITY_DIFFUSION_AUTO);
    assert_eq!(glycerol_1000.density_diffusion(), 0.0);
    // A number is taken as given.
    let text = format!(
        "{}[mechanics]\ndensity_diffusion = 0.02\n",
        drop(1260.0, 1900.0, 1.0, 1.0)
    );
    assert_eq!(
        Scene::from_toml_str(&text).unwrap().density_diffusion(),
        0.02
    );
    // A solid below its melting point is no melt: nothing to diffuse.
    let cold = Scene::from_toml_str(MINIMAL).unwrap();
    assert_eq!(cold.melt_cell_reynolds(), 0.0);
    assert_eq!(cold.density_diffusion(), 0.0);
}
