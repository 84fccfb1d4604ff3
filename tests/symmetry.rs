//! Symmetry planes: the GPU's mirrored passes against their f64 twins run on the unfolded whole (every particle
//! and its explicit mirror copies: a different discretisation of the same images), and a quarter run against the
//! full run it stands for.
#![allow(clippy::needless_range_loop)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat::reference::correction::correction;
use splat::reference::operators::{
    adjoint_tensor, adjoint_vector, grad_scalar, grad_vector, OperatorInputs,
};
use splat::reference::{mat4_from_gpu, Mat4};
use splat::sim::Simulation;
use splat::symmetry::split_entry;
use splat::symmetry::Planes;

/// B, G and A against the twins: the f32 rounding of T (a sum of ~60 products, 1e-7 each) amplified by the
/// condition number (<= 20), as tests/twin.rs: 1e-4 of the field's largest entry.
const DERIVED_TOL: f64 = 1e-4;

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

/// The reflection's signs of image mask m.
fn signs(m: u32) -> [f64; 3] {
    Planes::reflect_vector(m, [1.0; 3])
}

/// The unfolded whole of `part`: image m of particle i at index m n + i (mask 0: the part itself).
fn unfold_points(planes: &Planes, part: &[[f64; 3]]) -> Vec<[f64; 3]> {
    (0..8u32)
        .flat_map(|m| part.iter().map(move |p| (m, *p)))
        .map(|(m, p)| {
            if m & !planes.mask == 0 {
                planes.reflect_point(m, p)
            } else {
                // Masks outside the group: far away, so they are nobody's neighbour.
                [1e9 * (m as f64 + 1.0); 3]
            }
        })
        .collect()
}

#[test]
fn mirrored_operators_match_the_twins_on_the_unfolded_whole() {
    let ctx = gpu();
    let dx = 1.0;
    // A quarter (planes x = 0 and y = 0) of a jittered block: lattice points at (k + 1/2) dx from the planes, so
    // none lies on one; the jitter keeps them on the computed side.
    let mut part = lattice([5, 5, 6], dx, [0.5 * dx, 0.5 * dx, 0.5 * dx]);
    jitter(&mut part, 0.2 * dx, 23);
    // Degenerate neighbourhoods near the planes, on the fallback path: a lone particle beside the plane x = 0 (its
    // own image its only neighbour), a pair across from their images, and one in the corner.
    part.push([0.3 * dx, 30.0 * dx, 0.5 * dx]);
    part.push([0.4 * dx, 40.0 * dx, 0.5 * dx]);
    part.push([0.4 * dx, 40.0 * dx, 1.3 * dx]);
    part.push([0.35 * dx, 0.45 * dx, 40.0 * dx]);
    let planes = Planes {
        mask: 0b011,
        at: [0.0; 3],
    };
    let pf = to_f32(&part);
    let p64 = as_f64(&pf);
    let n = part.len();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let vol: Vec<f32> = (0..n).map(|_| rng.gen_range(0.8..1.2)).collect();
    let cfg = splat::gpu::engine::OperatorConfig {
        symmetry: planes,
        ..config(1.2 * dx)
    };
    let mut e = engine(&ctx, &cfg, &pf, &vol);

    // The whole: 8 n slots (masks outside the group parked far away), volumes and brute-force neighbours.
    let whole = unfold_points(&planes, &p64);
    let wf: Vec<[f32; 3]> = whole
        .iter()
        .map(|x| [x[0] as f32, x[1] as f32, x[2] as f32])
        .collect();
    let wvol: Vec<f64> = (0..8 * n).map(|k| vol[k % n] as f64).collect();
    let support = 2.0 * cfg.h;
    let wnb = splat::reference::grid::brute_force_neighbours(&wf, support);

    // The neighbour lists: the GPU's entries (slot, image mask) are the whole's neighbours of the part.
    let nb = e.neighbour_lists().unwrap();
    let mut images = 0;
    for i in 0..n {
        let mut got: Vec<u32> = nb[i]
            .iter()
            .map(|&en| {
                let (j, m) = split_entry(en);
                images += (m != 0) as usize;
                m * n as u32 + j
            })
            .collect();
        let mut want = wnb[i].clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "neighbours of particle {i}");
    }
    assert!(images > n, "the planes give images ({images} entries)");

    // The correction over the whole, the twin's B of every copy.
    let twin = correction(
        &whole,
        &wvol,
        &wnb,
        cfg.h,
        cfg.kernel,
        cfg.condition_threshold,
    );
    let b_gpu = e.bmat().unwrap();
    for i in 0..n {
        let bg = mat4_from_gpu(&b_gpu[i]);
        let bw: &Mat4 = &twin[i].b;
        let scale = max_abs(bw.iter().flatten().cloned());
        for r in 0..4 {
            for c in 0..4 {
                assert_close(
                    &format!("B[{r}][{c}]"),
                    i,
                    bg[r][c],
                    bw[r][c],
                    DERIVED_TOL * scale,
                    DERIVED_TOL,
                );
            }
        }
    }

    // G and A on random fields, mirrored onto the copies: scalars as they are, vectors R v, tensors R s R.
    let f: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let v: Vec<[f32; 3]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let s: Vec<[f32; 9]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let wf_s: Vec<f64> = (0..8 * n).map(|k| f[k % n] as f64).collect();
    let wv: Vec<[f64; 3]> = (0..8 * n)
        .map(|k| {
            let sg = signs((k / n) as u32);
            std::array::from_fn(|a| sg[a] * v[k % n][a] as f64)
        })
        .collect();
    let ws: Vec<[f64; 9]> = (0..8 * n)
        .map(|k| {
            let sg = signs((k / n) as u32);
            std::array::from_fn(|ab| sg[ab / 3] * sg[ab % 3] * s[k % n][ab] as f64)
        })
        .collect();
    let b_twin: Vec<Mat4> = twin.iter().map(|c| c.b).collect();
    let inp = OperatorInputs {
        pos: &whole,
        vol: &wvol,
        nbrs: &wnb,
        b: &b_twin,
        h: cfg.h,
        kernel: cfg.kernel,
    };
    let gs = e.grad_scalar(&f).unwrap();
    let gs_t = grad_scalar(&inp, &wf_s);
    let gv = e.grad_vector(&v).unwrap();
    let gv_t = grad_vector(&inp, &wv);
    let av = e.adjoint_vector(&v).unwrap();
    let av_t = adjoint_vector(&inp, &wv);
    let at = e.adjoint_tensor(&s).unwrap();
    let at_t = adjoint_tensor(&inp, &ws);
    let part_max = |x: &dyn Fn(usize) -> f64| (0..n).map(x).fold(0.0f64, |m, y| m.max(y.abs()));
    let s_gs = part_max(&|i| max_abs(gs_t[i].iter().cloned()));
    let s_gv = part_max(&|i| max_abs(gv_t[i].iter().cloned()));
    let s_av = part_max(&|i| av_t[i]);
    let s_at = part_max(&|i| max_abs(at_t[i].iter().cloned()));
    for i in 0..n {
        for k in 0..4 {
            let name = format!("grad_scalar[{k}]");
            assert_close(
                &name,
                i,
                gs[i][k] as f64,
                gs_t[i][k],
                DERIVED_TOL * s_gs,
                DERIVED_TOL,
            );
        }
        for k in 0..9 {
            let name = format!("grad_vector[{k}]");
            assert_close(
                &name,
                i,
                gv[i][k] as f64,
                gv_t[i][k],
                DERIVED_TOL * s_gv,
                DERIVED_TOL,
            );
        }
        assert_close(
            "adjoint_vector",
            i,
            av[i] as f64,
            av_t[i],
            DERIVED_TOL * s_av,
            DERIVED_TOL,
        );
        for k in 0..3 {
            let name = format!("adjoint_tensor[{k}]");
            assert_close(
                &name,
                i,
                at[i][k] as f64,
                at_t[i][k],
                DERIVED_TOL * s_at,
                DERIVED_TOL,
            );
        }
    }
    let fallback = e.read_status().unwrap().fallback;
    assert!(
        fallback >= 3,
        "the degenerate particles take the fallback ({fallback})"
    );
    // The whole's totals along the planes: the pair sum of A vanishes there (the planes' reaction is across them).
    let tz: f64 = (0..n).map(|i| at_t[i][2]).sum();
    let gz: f64 = (0..n).map(|i| at[i][2] as f64).sum();
    println!("{n} particles ({fallback} on the fallback path), {images} image entries; sum (A s)_z: GPU {gz:e}, twin {tz:e}");
}

/// A small impact with heat: a droplet just above a plate, both symmetric about x = 0 and y = 0.
fn impact_scene(symmetry: &str) -> String {
    format!(
        "name = \"sym\"\n{symmetry}\n[discretisation]\ndx = 1e-5\nh_over_dx = 1.2\n\
         [materials.steel]\ndensity = 7870\nyoungs_modulus = 200e9\nshear_modulus = 70e9\nyield_stress = 1.2e6\n\
         viscosity = 5.4e-3\nconductivity = 28\nheat_capacity = 560\nmelting_temperature = 1280\nlatent_heat = 84e3\n\
         [[bodies]]\nname = \"droplet\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 4.4e-5]\nradius = 3.8e-5\n\
         material = \"steel\"\nvelocity = [0.0, 0.0, -200.0]\ntemperature = 1380\n\
         [[bodies]]\nname = \"substrate\"\nshape = \"box\"\nmin = [-8e-5, -8e-5, -3e-5]\nmax = [8e-5, 8e-5, 0.0]\n\
         material = \"steel\"\ntemperature = 0\nfixed_below = -2e-5\n\
         [heat]\nenabled = true\n[time]\ndt_fixed = 1e-10\n[run]\nt_end = 4e-9\noutput_interval = 4e-9\n"
    )
}

const QUARTER: &str =
    "[[symmetry]]\nnormal = \"x\"\nat = 0.0\n[[symmetry]]\nnormal = \"y\"\nat = 0.0\n";

/// Steps of the quarter-against-full comparison (4 ns at the fixed 0.1 ns step: the droplet's lowest layer meets
/// the plate within it).
const COMPARE_T: f64 = 4e-9;
/// Per-element tolerance of the quarter against the full run, relative to each field's largest value: the two
/// sum the same pairs in different orders (f32, ~1e-7 a sum) over 40 steps, each step's error amplified by the
/// condition number of B (<= 20).
const QUARTER_TOL: f64 = 1e-4;

#[test]
fn quarter_run_equals_the_full_run_in_its_quarter() {
    compare_quarter("");
}

/// The same with every stabilisation pass on (artificial viscosity, the hourglass restraint of the solid plate,
/// the melt's density diffusion and shifting), so that each mirrored pass takes part.
#[test]
fn stabilised_quarter_run_equals_the_full_run_in_its_quarter() {
    compare_quarter(
        "[mechanics]\nav_alpha = 0.1\nhourglass = 0.2\ndensity_diffusion = 0.1\nshifting = 0.05\n",
    );
}

/// The droplet and the plate as separate continua: a Coulomb contact with a contact resistance, so that the
/// contact pass's field, force (with friction) and heat all sum over the mirror images at the planes.
#[test]
fn quarter_run_with_a_friction_contact_equals_the_full_run_in_its_quarter() {
    // The droplet's lowest layer starts 1.3 dx above the plate's top layer (the contact's rest spacing is dx) and
    // closes 0.4 dx in the 4 ns at 1000 m/s, so the contact pushes well within them.
    let contact = "[[contacts]]\nbodies = [\"droplet\", \"substrate\"]\nmechanics = \"friction\"\n\
                   friction_coefficient = 0.3\nconductance = 1e7\n";
    let closer = |s: String| {
        s.replace("center = [0.0, 0.0, 4.4e-5]", "center = [0.0, 0.0, 4.3e-5]")
            .replace(
                "velocity = [0.0, 0.0, -200.0]",
                "velocity = [0.0, 0.0, -1000.0]",
            )
    };
    compare_part(
        &(closer(impact_scene("")) + contact),
        &(closer(impact_scene(QUARTER)) + contact),
        4,
    );
}

fn compare_quarter(extra: &str) {
    compare_part(
        &(impact_scene("") + extra),
        &(impact_scene(QUARTER) + extra),
        4,
    );
}

/// Two droplets in a head-on collision: the octant (planes x = 0, y = 0 and z = 0) computes an eighth of one of
/// them, so every image of the group (the three planes, their three pairs and the corner) takes part.
fn collision_scene(octant: bool) -> String {
    let droplet = |name: &str, z: f64, v: f64| {
        format!(
            "[[bodies]]\nname = \"{name}\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, {z:e}]\nradius = 3.8e-5\n\
             material = \"steel\"\nvelocity = [0.0, 0.0, {v:e}]\ntemperature = 1380\n"
        )
    };
    let planes = if octant {
        format!("{QUARTER}[[symmetry]]\nnormal = \"z\"\nat = 0.0\n")
    } else {
        String::new()
    };
    let other = if octant {
        String::new()
    } else {
        droplet("lower", -4.4e-5, 200.0)
    };
    format!(
        "name = \"collision\"\n{planes}[discretisation]\ndx = 1e-5\nh_over_dx = 1.2\n\
         [materials.steel]\ndensity = 7870\nyoungs_modulus = 200e9\nshear_modulus = 70e9\nyield_stress = 1.2e6\n\
         viscosity = 5.4e-3\nconductivity = 28\nheat_capacity = 560\nmelting_temperature = 1280\n\
         latent_heat = 84e3\n{}{other}[heat]\nenabled = true\n[time]\ndt_fixed = 1e-10\n\
         [run]\nt_end = 4e-9\noutput_interval = 4e-9\n",
        droplet("upper", 4.4e-5, -200.0)
    )
}

#[test]
fn octant_collision_equals_the_full_collision_in_its_octant() {
    compare_part(&collision_scene(false), &collision_scene(true), 8);
}

/// Runs `full_text` and `part_text` (its part, `copies` of which make the whole) for [`COMPARE_T`] and compares
/// every particle of the part with its full-run twin.
fn compare_part(full_text: &str, part_text: &str, copies: usize) {
    let ctx = gpu();
    let mut full = Simulation::new(ctx.clone(), scene_from(full_text)).unwrap();
    let mut quarter = Simulation::new(ctx, scene_from(part_text)).unwrap();
    let nf = full.particles.len();
    let nq = quarter.particles.len();
    assert_eq!(
        nf,
        copies * nq,
        "the part holds 1/{copies} of the particles"
    );
    // The quarter's particles among the full run's: the same lattice points.
    let key = |p: [f64; 3]| p.map(|x| (x * 1e9).round() as i64);
    let index: std::collections::HashMap<[i64; 3], usize> =
        (0..nf).map(|i| (key(full.particles.pos[i]), i)).collect();
    let map: Vec<usize> = (0..nq)
        .map(|i| index[&key(quarter.particles.pos[i])])
        .collect();
    let sf = full.advance_to(COMPARE_T, |_| {}).unwrap();
    let sq = quarter.advance_to(COMPARE_T, |_| {}).unwrap();
    assert_eq!(sf.step.steps, sq.step.steps);
    let check = |name: &str, get: &dyn Fn(&splat::sim::HostState, usize) -> [f64; 3]| {
        let scale = (0..nf)
            .map(|i| max_abs(get(&sf, i).into_iter()))
            .fold(0.0, f64::max);
        let mut worst = 0.0f64;
        for i in 0..nq {
            let (a, b) = (get(&sq, i), get(&sf, map[i]));
            for c in 0..3 {
                worst = worst.max((a[c] - b[c]).abs() / scale);
            }
        }
        println!("{name}: worst difference {worst:.2e} of its scale {scale:.3e}");
        assert!(worst <= QUARTER_TOL, "{name}: {worst:e} > {QUARTER_TOL:e}");
    };
    let x0 = |s: &Simulation, i: usize| s.particles.pos[i];
    let (xq0, xf0): (Vec<_>, Vec<_>) = (
        (0..nq).map(|i| x0(&quarter, i)).collect(),
        (0..nf).map(|i| x0(&full, i)).collect(),
    );
    let disp = |s: &splat::sim::HostState, i: usize| {
        let x = if s.len() == nq { xq0[i] } else { xf0[i] };
        std::array::from_fn(|c| s.pos[i][c] as f64 - x[c])
    };
    check("displacement", &disp);
    check("velocity", &|s, i| {
        std::array::from_fn(|c| s.vel[i][c] as f64)
    });
    check("density", &|s, i| [s.rho[i] as f64, 0.0, 0.0]);
    check("enthalpy", &|s, i| [s.heat[i][0] as f64, 0.0, 0.0]);
    check("deviatoric stress", &|s, i| {
        std::array::from_fn(|c| s.dev[i][c] as f64)
    });
    // The bodies met: some particle of the second body was pushed.
    let moved = (0..nf)
        .filter(|&i| {
            full.particles.body[i] == 1
                && (sf.vel[i][2] as f64 - full.particles.vel[i][2]).abs() > 1.0
        })
        .count();
    assert!(moved > 0, "the impact reached the second body");
    // Conservation of the quarter, taken on its mirrored whole.
    let d = quarter.drifts(&quarter.totals(&sq));
    let dfull = full.drifts(&full.totals(&sf));
    println!(
        "quarter: momentum drift {:.2e}, energy error {:.2e} KE0; full: {:.2e}, {:.2e}",
        d.momentum_drift_rel,
        d.energy_error_rel_kinetic,
        dfull.momentum_drift_rel,
        dfull.energy_error_rel_kinetic
    );
    assert!(d.momentum_drift_rel < 1e-5, "momentum of the whole");
    assert!(
        (d.energy_error_rel_kinetic - dfull.energy_error_rel_kinetic).abs() < 1e-5,
        "energy error of the quarter is the full run's"
    );
}

mod cli;

/// The coarse paper case at dx = 10 um to 200 ns, full and quarter (`--set symmetry=[...]` on the same scene).
/// Returns (run.json, wall s) of each.
fn paper_pair() -> [(serde_json::Value, f64); 2] {
    let planes = "symmetry=[{normal=\"x\",at=0.0},{normal=\"y\",at=0.0}]";
    [None, Some(planes)].map(|sym| {
        let dir = cli::fresh_dir(if sym.is_some() { "quarter" } else { "full" });
        let mut cmd = cli::bin();
        cmd.args(["run"])
            .arg(cli::config("paper_steel_coarse.toml"))
            .args([
                "--set",
                "discretisation.dx=1e-5",
                "--set",
                "output.frames=false",
            ])
            .args(["--set", "output.snapshots=false", "--quiet", "--out"])
            .arg(&dir);
        if let Some(p) = sym {
            cmd.args(["--set", p]);
        }
        let t0 = std::time::Instant::now();
        cli::ok(cmd.output().unwrap(), "splat run");
        let wall = t0.elapsed().as_secs_f64();
        let j = cli::run_json(&dir);
        let _ = std::fs::remove_dir_all(&dir);
        (j, wall)
    })
}

/// Agreement of the quarter's figures (of its mirrored whole) with the full run's. The two differ only by the
/// order of the f32 sums (images against neighbours), about 1e-7 a step, grown over ~1000 steps: the splat
/// figures within 1e-4 (relative), the contact time within one readback, the substrate's peak temperature within
/// 1e-4 of its rise (at least 1 K), and both energy errors within 1e-3 of KE0 (the method's goal).
const FIGURE_REL: f64 = 1e-4;
const ENERGY_GOAL: f64 = 1e-3;

#[test]
fn quarter_and_full_coarse_paper_case_agree() {
    let [(full, wf), (quarter, wq)] = paper_pair();
    let f = |j: &serde_json::Value, k: &str| {
        j.pointer(k)
            .and_then(|v| v.as_f64())
            .unwrap_or_else(|| panic!("run.json {k}"))
    };
    assert_eq!(quarter["symmetry"]["multiplicity"], 4);
    println!(
        "full: {} particles, {wf:.1} s; quarter: {} particles, {wq:.1} s ({:.2}x)",
        full["particles"],
        quarter["particles"],
        wf / wq
    );
    let dt = f(&full, "/final_totals/dt") * 50.0;
    // (At dx = 10 um the discrete onset of freezing, ~16 ns (dx/um)^2, lies past 200 ns: not compared.)
    {
        let k = "/splat/first_contact_s";
        let (a, b) = (f(&full, k), f(&quarter, k));
        println!("{k}: full {a:e}, quarter {b:e}");
        assert!(
            (a - b).abs() <= dt,
            "{k}: {a:e} vs {b:e} (one readback {dt:e} s)"
        );
    }
    for k in [
        "/splat/max_spread_factor",
        "/splat/figures/spread_factor",
        "/splat/figures/solidified_fraction",
        "/splat/figures/thickness_m",
    ] {
        let (a, b) = (f(&full, k), f(&quarter, k));
        println!("{k}: full {a}, quarter {b}");
        assert!((a - b).abs() <= FIGURE_REL * a.abs(), "{k}: {a} vs {b}");
    }
    let k = "/splat/peak_substrate_temperature_c";
    let (a, b) = (f(&full, k), f(&quarter, k));
    println!("{k}: full {a}, quarter {b}");
    // The substrate starts at 0 C: the peak is its rise.
    assert!(
        (a - b).abs() <= FIGURE_REL * a.abs().max(1.0),
        "{k}: {a} vs {b}"
    );
    for j in [&full, &quarter] {
        let e = f(j, "/energy_error_rel_kinetic").abs();
        println!("energy error {e:.2e} KE0");
        assert!(e <= ENERGY_GOAL);
    }
}

#[test]
fn bad_symmetry_planes_are_refused_with_their_reason() {
    let base = impact_scene("");
    let with = |planes: &str, edit: &dyn Fn(String) -> String| {
        let text = edit(impact_scene(planes));
        splat::scene::Scene::from_toml_str(&text)
            .and_then(|s| splat::scene::generate_particles(&s).map(|_| ()))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let same = |s: String| s;
    let two_x = "[[symmetry]]\nnormal = \"x\"\nat = 0.0\n[[symmetry]]\nnormal = \"x\"\nat = 1e-5\n";
    assert!(with(two_x, &same).contains("at most one plane per axis"));
    let nan = "[[symmetry]]\nnormal = \"y\"\nat = nan\n";
    let nan_error = with(nan, &same);
    assert!(
        nan_error.contains("symmetry") && nan_error.contains("finite"),
        "{nan_error}"
    );
    // A plane through a lattice plane: x = 5e-6 is a droplet lattice plane ((k + 1/2) dx about 0).
    let on = "[[symmetry]]\nnormal = \"x\"\nat = 5e-6\n";
    assert!(
        with(on, &same).contains("between lattice planes"),
        "{}",
        with(on, &same)
    );
    let behind = "[[symmetry]]\nnormal = \"z\"\nat = 2e-4\n";
    assert!(with(behind, &same).contains("wholly behind"));
    let across = "[[symmetry]]\nnormal = \"z\"\nat = 4.4e-5\n";
    assert!(
        with(across, &same).contains("moves across it"),
        "{}",
        with(across, &same)
    );
    let spin = |s: String| {
        s.replace(
            "velocity = [0.0, 0.0, -200.0]",
            "velocity = [0.0, 0.0, -200.0]\nangular_velocity = [0.0, 0.0, 1e3]",
        )
    };
    assert!(with("[[symmetry]]\nnormal = \"x\"\nat = 0.0\n", &spin).contains("spin about"));
    let gravity = |s: String| s + "[mechanics]\ngravity = [1.0, 0.0, 0.0]\n";
    assert!(with("[[symmetry]]\nnormal = \"x\"\nat = 0.0\n", &gravity).contains("gravity"));
    let unknown = "[[symmetry]]\nnormal = \"w\"\nat = 0.0\n";
    assert!(!with(unknown, &same).is_empty());
    // The same scene without planes, and with the quarter's, is accepted.
    assert!(
        with("", &same).is_empty() && with(QUARTER, &same).is_empty(),
        "{base}"
    );
}

/// A particle that crossed a plane (x < 0 behind x = 0) beside one just past the search radius on the computed
/// side: image pairs are taken from both ends or from neither, so every image entry (i, j, m) has its partner
/// (j, i, m) and the pair terms cancel. (A one-sided entry here drove the momentum of a quarter splat off by 1e-3
/// and its energy by 1e-1 of KE0 once its rim crossed the planes.)
#[test]
fn image_pairs_are_symmetric_when_a_particle_crossed_a_plane() {
    let ctx = gpu();
    let dx = 1.0;
    let cfg = splat::gpu::engine::OperatorConfig {
        symmetry: Planes {
            mask: 0b001,
            at: [0.0; 3],
        },
        ..config(1.2 * dx)
    };
    let reach = 2.0 * cfg.h + cfg.skin;
    // i behind the plane by 0.5 dx; j at reach + 0.05 dx in front of it: j's image is 2.25 dx from i, within 2h.
    let mut pos = lattice([4, 4, 4], dx, [0.5 * dx, 0.5 * dx, 0.5 * dx]);
    pos.push([-0.5 * dx, 20.0 * dx, 0.0]);
    pos.push([reach + 0.05 * dx, 20.0 * dx, 0.0]);
    pos.push([-0.2 * dx, 2.0 * dx, 2.0 * dx]);
    let pf = to_f32(&pos);
    let vol = vec![1.0f32; pos.len()];
    let e = engine(&ctx, &cfg, &pf, &vol);
    let nb = e.neighbour_lists().unwrap();
    let mut entries = std::collections::HashSet::new();
    for (i, list) in nb.iter().enumerate() {
        for &en in list {
            let (j, m) = split_entry(en);
            entries.insert((i as u32, j, m));
        }
    }
    let mut images = 0;
    for &(i, j, m) in &entries {
        images += (m != 0) as usize;
        assert!(
            entries.contains(&(j, i, m)),
            "entry ({i}, {j}, mask {m}) has no partner"
        );
    }
    assert!(images > 0);
}

#[test]
fn cut_bodies_are_named_and_said_symmetric_or_not() {
    let quarter = scene_from(&impact_scene(QUARTER));
    let notes = splat::symmetry::cut_notes(&quarter);
    // Droplet and plate, each cut by both planes, each its own mirror image there.
    assert_eq!(notes.len(), 4, "{notes:?}");
    assert!(
        notes.iter().all(|n| n.contains("own mirror image")),
        "{notes:?}"
    );
    let off =
        scene_from(&impact_scene(QUARTER).replace("min = [-8e-5, -8e-5", "min = [-6e-5, -8e-5"));
    let notes = splat::symmetry::cut_notes(&off);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("`substrate`") && n.contains("NOT symmetric")),
        "{notes:?}"
    );
}
