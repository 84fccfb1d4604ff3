//! Impact mechanics on the fallback adapter: conservation of momentum, angular momentum and energy, the
//! time-step convergence of the energy error, and the shadow energy (docs/method.md sections 1, 4, 5).
// Index loops over particles read like the physics; `!(a <= b)` is deliberate where NaN must fail.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::sim::{Simulation, Totals};

/// Linear and angular momentum drift allowed (validation.md: "<= 1e-6 relative, reachable in f32").
const MOMENTUM_TOL: f64 = 1e-6;
/// Total energy error allowed, relative to the initial kinetic energy (validation.md: 0.1 %).
const ENERGY_TOL: f64 = 1e-3;

/// A droplet (radius `r` dx, liquid or solid by `temperature`) at speed `v` onto a free block.
fn impact_scene(
    name: &str,
    r: f64,
    v: f64,
    temperature: f64,
    yield_: Option<f64>,
    extra: &str,
) -> String {
    let dx = 1e-3;
    let rr = r * dx;
    format!(
        "name = \"{name}\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = {t:e}\noutput_interval = {t:e}\nreadback_interval = 25\n\
         {mat}\n[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, {cz:e}]\nradius = {rr:e}\n\
         material = \"m\"\nvelocity = [0.0, 0.0, {vz:e}]\ntemperature = {temperature}\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [{lo:e}, {lo:e}, {zb:e}]\nmax = [{hi:e}, {hi:e}, 0.0]\n\
         material = \"m\"\ntemperature = 20\n{extra}",
        t = 2.0 * rr / v,
        mat = material_toml("m", 0.2, yield_),
        cz = rr + 1.5 * dx,
        vz = -v,
        lo = -2.5 * rr,
        hi = 2.5 * rr,
        zb = -4.0 * dx,
    )
}

fn run(text: &str, t_end: f64) -> (Simulation, Totals, Vec<Totals>) {
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene_from(text)).unwrap();
    let n_out = 8;
    let mut history = vec![sim.initial.clone()];
    for k in 1..=n_out {
        let s = sim
            .advance_to(t_end * k as f64 / n_out as f64, |_| {})
            .unwrap();
        history.push(sim.totals(&s));
    }
    let last = history.last().unwrap().clone();
    (sim, last, history)
}

fn report(name: &str, sim: &Simulation, hist: &[Totals]) -> (f64, f64, f64) {
    let mut worst_e: f64 = 0.0;
    let mut worst_p: f64 = 0.0;
    let mut worst_l: f64 = 0.0;
    for t in hist {
        let d = sim.drifts(t);
        worst_e = worst_e.max(d.energy_error_rel_kinetic.abs());
        worst_p = worst_p.max(d.momentum_drift_rel);
        worst_l = worst_l.max(d.angular_momentum_drift_rel);
    }
    let last = hist.last().unwrap();
    let ke0 = sim.initial.kinetic;
    println!(
        "{name}: {} particles, {} steps; worst momentum drift {worst_p:.2e}, angular {worst_l:.2e}, energy error \
         {worst_e:.2e} KE0; KE left {:.3}, viscous {:.3}, plastic {:.3}, AV {:.3}, stored gap {:.2e} KE0",
        sim.particles.len(),
        last.step,
        last.kinetic / ke0,
        last.viscous / ke0,
        last.plastic / ke0,
        last.artificial_viscosity / ke0,
        (last.stored_integrated - last.stored_closed_form) / ke0
    );
    (worst_p, worst_l, worst_e)
}

#[test]
fn liquid_droplet_on_free_block_conserves_momentum_and_energy() {
    let text = impact_scene("liquid_impact", 4.0, 4.0, 150.0, None, "");
    let t_end = scene_from(&text).run.t_end;
    let (sim, last, hist) = run(&text, t_end);
    let (p, _, e) = report("liquid droplet impact", &sim, &hist);
    assert!(
        last.kinetic < 0.98 * sim.initial.kinetic,
        "the droplet must have hit the block"
    );
    assert!(p <= MOMENTUM_TOL, "momentum drift {p:e}");
    assert!(e <= ENERGY_TOL, "energy error {e:e} of KE0");
}

#[test]
fn elastic_plastic_impact_conserves_energy_and_books_plastic_work() {
    let text = impact_scene("plastic_impact", 4.0, 4.0, 20.0, Some(2e4), "");
    let t_end = scene_from(&text).run.t_end;
    let (sim, last, hist) = run(&text, t_end);
    let (p, _, e) = report("elastic-plastic impact", &sim, &hist);
    assert!(
        last.plastic > 0.01 * sim.initial.kinetic,
        "yielding must occur"
    );
    assert!(p <= MOMENTUM_TOL, "momentum drift {p:e}");
    assert!(e <= ENERGY_TOL, "energy error {e:e} of KE0");
}

#[test]
fn spinning_body_conserves_angular_momentum() {
    let dx = 1e-3;
    let text = format!(
        "name = \"spin\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = 2e-3\noutput_interval = 2e-3\nreadback_interval = 25\n{}\n\
         [[bodies]]\nname = \"cube\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [6e-3, 6e-3, 6e-3]\nmaterial = \"m\"\n\
         angular_velocity = [300.0, 500.0, 1000.0]\nvelocity = [1.0, -2.0, 0.5]\n",
        material_toml("m", 0.0, None)
    );
    let (sim, _, hist) = run(&text, 2e-3);
    let (p, l, e) = report("spinning cube", &sim, &hist);
    assert!(l <= MOMENTUM_TOL, "angular momentum drift {l:e}");
    assert!(p <= MOMENTUM_TOL, "momentum drift {p:e}");
    assert!(e <= ENERGY_TOL, "energy error {e:e}");
}

/// Fixed dt: the plain energy error is O(dt^2) (halving dt divides it by ~4), while the shadow energy
/// KE + E_int - dt^2/8 sum |F|^2/m is conserved to rounding.
#[test]
fn energy_error_is_second_order_and_shadow_energy_holds() {
    let base = impact_scene("dt_study", 3.0, 4.0, 150.0, None, "");
    let scene = scene_from(&base);
    let dt0 = 0.3 * 1.2e-3 / scene.materials["m"].sound_speed();
    // Whole numbers of steps between outputs, so that dt never changes (the shadow energy is exact for fixed dt).
    let t_end = (0.6 * scene.run.t_end / (8.0 * dt0)).round() * 8.0 * dt0;
    let mut errs = Vec::new();
    for (k, dt) in [dt0, 0.5 * dt0].iter().enumerate() {
        let text = format!("{base}[time]\ndt_fixed = {dt:e}\n");
        let (sim, _, hist) = run(&text, t_end);
        let (_, _, e) = report(&format!("fixed dt {dt:.3e}"), &sim, &hist);
        let shadow = hist
            .iter()
            .map(|t| sim.drifts(t).shadow_error_rel_kinetic.abs())
            .fold(0.0, f64::max);
        println!("  dt {dt:.3e}: worst plain energy error {e:.3e} KE0, worst shadow error {shadow:.3e} KE0");
        errs.push((e, shadow));
        if k == 0 {
            assert!(
                shadow < 0.1 * e,
                "the shadow energy must be conserved far better than the plain energy"
            );
        }
    }
    let ratio = errs[0].0 / errs[1].0;
    println!("energy error ratio for dt halving: {ratio:.2} (second order: 4)");
    assert!((3.0..=5.5).contains(&ratio), "ratio {ratio}");
}

/// Density diffusion on the melt: a conservative redistribution booked as heat; momentum and energy still close.
#[test]
fn density_diffusion_keeps_conservation_and_books_its_heat() {
    let text = impact_scene(
        "diffusion",
        4.0,
        4.0,
        150.0,
        None,
        "[mechanics]\ndensity_diffusion = 0.1\n",
    );
    let t_end = scene_from(&text).run.t_end;
    let (sim, last, hist) = run(&text, t_end);
    let (p, _, e) = report("liquid impact with density diffusion 0.1", &sim, &hist);
    let ke0 = sim.initial.kinetic;
    println!(
        "  density diffusion heat {:.3e} KE0; stored energy gap {:.2e} KE0",
        last.density_diffusion / ke0,
        (last.stored_integrated - last.stored_closed_form) / ke0
    );
    assert!(p <= MOMENTUM_TOL, "momentum drift {p:e}");
    assert!(e <= ENERGY_TOL, "energy error {e:e} of KE0");
    assert!(
        last.density_diffusion > 0.0,
        "the smoothing removes stored energy"
    );
    assert!(((last.stored_integrated - last.stored_closed_form) / ke0).abs() < 5e-3);
}

/// Particle shifting of the melt moves positions only: linear momentum and energy still close.
#[test]
fn particle_shifting_keeps_momentum_and_energy() {
    let text = impact_scene(
        "shifting",
        4.0,
        4.0,
        150.0,
        None,
        "[mechanics]\nshifting = 2.0\n",
    );
    let t_end = scene_from(&text).run.t_end;
    let (sim, last, hist) = run(&text, t_end);
    let (p, _, e) = report("liquid impact with particle shifting 2.0", &sim, &hist);
    // The shift must actually act (a regression: a missing pipeline constant once left it at zero): the run differs
    // from the unshifted one.
    let plain = impact_scene("shifting", 4.0, 4.0, 150.0, None, "");
    let (_, last_plain, _) = run(&plain, t_end);
    println!(
        "  KE {:.6e} vs {:.6e} unshifted",
        last.kinetic, last_plain.kinetic
    );
    assert!(
        last.kinetic != last_plain.kinetic,
        "shifting changed nothing"
    );
    assert!(p <= MOMENTUM_TOL, "momentum drift {p:e}");
    assert!(e <= ENERGY_TOL, "energy error {e:e} of KE0");
}

/// Slow uniform compression, |dt tr L| ~ 1e-8 per half step: below an f32 ulp of the density (6e-8 of it), so a
/// plain rho *= exp(-dt/2 tr L) never changes rho and the pressure stays 0. Carried with its remainder, the density
/// accumulates, and after N half steps p = K expm1(N dt/2 |tr L|) per particle (computed here in f64 from each
/// particle's own tr L).
#[test]
fn slow_uniform_compression_accumulates_below_an_ulp() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{GpuMaterial, GpuStep};
    use splat::gpu::Engine;
    /// Half steps of the compression.
    const HALF_STEPS: usize = 4000;
    /// |dt/2 tr L| per half step.
    const STRAIN_PER_HALF_STEP: f64 = 1e-8;
    /// Relative pressure error accepted: f32 rounding of the accumulated increments and of L.
    const PRESSURE_REL_TOL: f64 = 1e-3;
    let dx = 1e-6;
    let pos = to_f32(&lattice([8, 8, 8], dx, [0.0; 3]));
    let n = pos.len();
    let c = 3.5 * dx as f32;
    let dt = 1e-9f32;
    // v = -eps (x - c): tr L = -3 eps, dt/2 tr L = -1e-8.
    let eps = (STRAIN_PER_HALF_STEP / (3.0 * 0.5 * dt as f64)) as f32;
    let vel: Vec<[f32; 3]> = pos
        .iter()
        .map(|p| [-eps * (p[0] - c), -eps * (p[1] - c), -eps * (p[2] - c)])
        .collect();
    let rho0 = 7870.0f32;
    let bulk = 466.7e9f32;
    let vol = (dx * dx * dx) as f32;
    let state = ParticleState {
        pos: pos.clone(),
        vel,
        mass: vec![rho0 * vol; n],
        rho: vec![rho0; n],
        pword: vec![0; n],
        heat: Vec::new(),
    };
    let mat = GpuMaterial {
        rho0,
        bulk,
        ..GpuMaterial::unit()
    };
    let features = Features {
        clamped: false,
        elasticity: false,
        plasticity: false,
        viscosity: false,
        ..Features::default()
    };
    let mut e = Engine::with_state(
        gpu(),
        &config(1.2 * dx),
        &PhysicsConfig::default(),
        features,
        &state,
        &[mat],
    )
    .unwrap();
    e.run(&[Stage::Search, Stage::Correction, Stage::VelocityGradient])
        .unwrap();
    e.write_step(&GpuStep {
        dt,
        t_stop: 1.0,
        ..GpuStep::default()
    });
    e.run_repeated(&[Stage::MaterialHalf2], HALF_STEPS).unwrap();
    let l = e.field::<12>("velgrad").unwrap();
    let p = e.field::<1>("pressure").unwrap();
    let mut worst = 0.0f64;
    let mut p_mean = 0.0;
    for i in 0..n {
        let trl = l[i][0] + l[i][5] + l[i][10];
        let x = -(0.5 * dt * trl) as f64 * HALF_STEPS as f64;
        let p_ref = bulk as f64 * x.exp_m1();
        worst = worst.max((p[i][0] as f64 - p_ref).abs() / p_ref.abs());
        p_mean += p[i][0] as f64 / n as f64;
    }
    println!(
        "slow compression: {HALF_STEPS} half steps of 1e-8: mean p {:.4e} Pa (K x {:.2e} = {:.4e}), worst \
         relative error {worst:.2e}",
        p_mean,
        STRAIN_PER_HALF_STEP * HALF_STEPS as f64,
        bulk as f64 * (STRAIN_PER_HALF_STEP * HALF_STEPS as f64).exp_m1()
    );
    assert!(
        worst <= PRESSURE_REL_TOL,
        "pressure off by {worst:.2e} of K expm1(N dt/2 |tr L|)"
    );
}

/// Jaumann objectivity, independent of the shader's formula: a pre-stressed solid block spun rigidly
/// (v = omega x r, so L = G v is the spin W exactly, by the correction's first-order consistency) must carry its
/// deviatoric stress round with it, s(t) = R(theta) s0 R(theta)^T with theta = omega t about the spin axis, and keep
/// its invariants J2 = s:s / 2 and J3 = det s. The positions stay put (no drift) so that only the constitutive
/// update is tested; a sign error in the spin terms rotates the stress the wrong way and fails by ~2 sin(theta).
#[test]
fn prestressed_block_spun_rigidly_carries_its_stress_round() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    // The spin's rotation is a Cayley transform (exactly orthogonal), whose angle 2 atan(omega dt / 4) per half step
    // lags omega dt / 2 by (omega dt)^3 / 96: over one radian at omega dt = 0.01 that is 1e-5 rad. 1e-4 of |s0| is
    // ten times that; the wrong-sign error is 2 sin(1) = 1.7 |s0|. (The explicit update s += hdt (W s - s W) that
    // this replaced was off by 7.1e-3 of |s0| here and grew J2 by 1.3 % and J3 by 2.6 %.)
    const ROTATION_TOL: f64 = 1e-4;
    // The invariants are kept up to the f32 rounding of Q s Q^T: at most one ulp (f32::EPSILON relative) per half
    // step, however it accumulates (measured 1.1e-5 after 200 half steps, about half that).
    let dx = 1e-6;
    let pos = lattice([6, 6, 6], dx, [-2.5e-6, -2.5e-6, -2.5e-6]);
    let n = pos.len();
    let omega = 1e5; // rad/s about z
    let vel: Vec<[f32; 3]> = pos
        .iter()
        .map(|p| [(-omega * p[1]) as f32, (omega * p[0]) as f32, 0.0])
        .collect();
    let steel = GpuMaterial {
        yield_stress: 1e12, // elastic: the test is about the rotation, not the return map
        ..steel_gpu_material()
    };
    let state = ParticleState {
        pos: to_f32(&pos),
        vel,
        mass: vec![(7870.0 * dx * dx * dx) as f32; n],
        rho: vec![7870.0; n],
        pword: (0..n).map(|_| pword::pack(0, false, false, 0)).collect(),
        heat: Vec::new(),
    };
    let features = Features {
        elasticity: true,
        plasticity: true,
        viscosity: false,
        ..Default::default()
    };
    // s0: a general traceless symmetric deviator, Pa (xx, yy, zz, xy, xz, yz).
    let s0 = [3e8, -1e8, -2e8, 1.5e8, 0.7e8, -0.4e8];
    let as_m = |d: &[f64; 6]| [[d[0], d[3], d[4]], [d[3], d[1], d[5]], [d[4], d[5], d[2]]];
    let m0 = as_m(&s0);
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let j2 = |m: &[[f64; 3]; 3]| 0.5 * m.iter().flatten().map(|x| x * x).sum::<f64>();
    let scale = j2(&m0).sqrt();
    let theta = 1.0;
    let mut errs = Vec::new();
    for steps in [100usize, 200] {
        let dt = theta / omega / steps as f64;
        let mut e = splat::gpu::Engine::with_state(
            gpu(),
            &config(1.2 * dx),
            &PhysicsConfig::default(),
            features,
            &state,
            &[steel],
        )
        .unwrap();
        e.run(&[Stage::Search, Stage::CorrectionGradients]).unwrap();
        // L = W everywhere, surface particles included.
        let l = e.field::<12>("velgrad").unwrap();
        let w = [[0.0, -omega, 0.0], [omega, 0.0, 0.0], [0.0, 0.0, 0.0]];
        for i in 0..n {
            for a in 0..3 {
                for b in 0..3 {
                    assert_close("L", i, l[i][4 * a + b] as f64, w[a][b], 1e-4 * omega, 0.0);
                }
            }
        }
        // The update itself is under test: L = W exactly (f32 rounding of G v, ~1e-7 omega, would add an elastic
        // increment 2 G D' that accumulates over the steps).
        let mut lw = vec![0.0f32; 12 * n];
        let mut dev = vec![0.0f32; 8 * n];
        for i in 0..n {
            for a in 0..3 {
                for b in 0..3 {
                    lw[12 * i + 4 * a + b] = w[a][b] as f32;
                }
            }
            for k in 0..6 {
                dev[8 * i + k] = s0[k] as f32;
            }
        }
        e.write_f32("velgrad", &lw);
        e.write_f32("dev", &dev);
        e.write_step(&GpuStep {
            dt: dt as f32,
            ..Default::default()
        });
        e.run_repeated(&[Stage::MaterialHalf1, Stage::MaterialHalf2], steps)
            .unwrap();
        let g = e.field::<8>("dev").unwrap();
        // R s0 R^T, R the rotation by theta about z (counter-clockwise: the sense of omega).
        let (c, s) = (theta.cos(), theta.sin());
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let mut want = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                for p in 0..3 {
                    for q in 0..3 {
                        want[a][b] += r[a][p] * m0[p][q] * r[b][q];
                    }
                }
            }
        }
        let (mut worst, mut worst_j2, mut worst_j3) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..n {
            let got = as_m(&std::array::from_fn(|k| g[i][k] as f64));
            for a in 0..3 {
                for b in 0..3 {
                    worst = worst.max((got[a][b] - want[a][b]).abs() / scale);
                }
            }
            worst_j2 = worst_j2.max((j2(&got) / j2(&m0) - 1.0).abs());
            worst_j3 = worst_j3.max((det(&got) / det(&m0) - 1.0).abs());
        }
        println!(
            "Jaumann, omega dt = {:.4}: rotated stress off by {worst:.2e} of |s0|; J2 {worst_j2:.2e}, J3 \
             {worst_j3:.2e} (relative)",
            omega * dt
        );
        assert!(
            worst < ROTATION_TOL,
            "stress not carried round: {worst:.3e}"
        );
        let invariant_tol = (2 * steps) as f64 * f32::EPSILON as f64;
        assert!(
            worst_j2 < invariant_tol && worst_j3 < invariant_tol,
            "invariants drift: J2 {worst_j2:.2e}, J3 {worst_j3:.2e} (bound {invariant_tol:.2e})"
        );
        errs.push(worst);
    }
    // Both errors are f32 rounding (they grow with the step count); the rotation's truncation error, about
    // 2e-6 of |s0| at omega dt = 0.01, is below it.
    println!(
        "Jaumann: errors {:.2e} and {:.2e} at omega dt = 0.01, 0.005 (rounding-dominated)",
        errs[0], errs[1]
    );
}

/// Plastic booking against the analytic elastic-plastic response, independent of the return map's code: pure shear
/// at a constant rate (L = D, D_xy = D_yx = gdot / 2) to five times the yield strain. The equivalent stress
/// J = sqrt(3/2 s:s) = sqrt(3) s_xy grows as 3 G eps (eps = gamma / sqrt(3), gamma the engineering shear) to Y, then
/// with linear hardening H as J = Y + (3 G H / (3 G + H)) (eps - eps_y); the plastic strain is (J - Y) / H (for
/// H = 0: eps - eps_y) and the plastic work per unit volume (J^2 - Y^2) / (2 H) (for H = 0: Y (eps - eps_y)). The
/// stored elastic energy s:s / (4 G rho) must close the booked stress power minus the plastic work (the stored-energy
/// gap).
#[test]
fn plastic_work_in_pure_shear_matches_the_analytic_response() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    // The return map is exact for proportional loading; the plastic work is booked with the end-of-step yield
    // stress, first order in the step: with 400 steps to 5 eps_y its relative error is about (1 / 400) H / (3 G),
    // 8e-5 for H = G / 10 (measured 9.3e-5; the stored-energy gap -8.0e-5, and 2e-7 for H = 0). The tolerance is
    // ten times that. The stress and plastic strain are exact but for f32 rounding (measured 3e-6).
    const STRESS_TOL: f64 = 1e-4;
    const WORK_TOL: f64 = 1e-3;
    let (rho, g, y) = (7870.0f64, 7e10f64, 2e8f64);
    let mats: Vec<GpuMaterial> = [0.0, 7e9]
        .iter()
        .map(|h| GpuMaterial {
            rho0: rho as f32,
            bulk: 1.6e11,
            shear: g as f32,
            yield_stress: y as f32,
            hardening: *h as f32,
            ..GpuMaterial::unit()
        })
        .collect();
    let n = 2;
    let state = ParticleState {
        pos: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        vel: vec![[0.0; 3]; n],
        mass: vec![rho as f32; n], // V = 1 m^3: a unit lattice for config(1.2)
        rho: vec![rho as f32; n],
        pword: (0..n)
            .map(|i| pword::pack(i as u32, false, false, 0))
            .collect(),
        heat: Vec::new(),
    };
    let features = Features {
        elasticity: true,
        plasticity: true,
        viscosity: false,
        ..Default::default()
    };
    let mut e = splat::gpu::Engine::with_state(
        gpu(),
        &config(1.2),
        &PhysicsConfig::default(),
        features,
        &state,
        &mats,
    )
    .unwrap();
    let eps_y = y / (3.0 * g);
    let eps_end = 5.0 * eps_y;
    let steps = 400;
    let gdot = 1e4; // 1/s
                    // eps = gamma / sqrt(3) = gdot t / sqrt(3).
    let t_end = eps_end * 3f64.sqrt() / gdot;
    let dt = t_end / steps as f64;
    let mut l = vec![0.0f32; 12 * n];
    for i in 0..n {
        l[12 * i + 1] = (0.5 * gdot) as f32;
        l[12 * i + 4] = (0.5 * gdot) as f32;
    }
    e.write_f32("velgrad", &l);
    e.write_step(&GpuStep {
        dt: dt as f32,
        ..Default::default()
    });
    e.run_repeated(
        &[
            Stage::MaterialHalf1,
            Stage::MaterialHalf2,
            Stage::MaterialBook,
        ],
        steps,
    )
    .unwrap();
    let dev = e.field::<8>("dev").unwrap();
    let en = e.field::<4>("energy").unwrap();
    for (i, m) in mats.iter().enumerate() {
        let h = m.hardening as f64;
        let j = y + 3.0 * g * h / (3.0 * g + h) * (eps_end - eps_y);
        let (eps_p, w_p) = if h > 0.0 {
            ((j - y) / h, (j * j - y * y) / (2.0 * h))
        } else {
            (eps_end - eps_y, y * (eps_end - eps_y))
        };
        let s_xy = dev[i][3] as f64;
        let got_eps_p = dev[i][6] as f64;
        let got_wp = en[i][2] as f64 * rho;
        let booked = en[i][0] as f64 * rho;
        let ss = 2.0 * s_xy * s_xy
            + (0..3).map(|k| (dev[i][k] as f64).powi(2)).sum::<f64>()
            + 2.0 * ((dev[i][4] as f64).powi(2) + (dev[i][5] as f64).powi(2));
        let stored = ss / (4.0 * g);
        let w_total = w_p + (j / 3f64.sqrt()).powi(2) / (2.0 * g);
        println!(
            "pure shear, H = {h:.1e} Pa: s_xy {s_xy:.5e} (analytic {:.5e}), eps_p {got_eps_p:.5e} ({eps_p:.5e}), \
             plastic work {got_wp:.5e} ({w_p:.5e}) J/m^3; booked {booked:.5e} ({w_total:.5e}), stored gap {:.2e} of it",
            j / 3f64.sqrt(),
            (booked - got_wp - stored) / booked
        );
        assert!((s_xy / (j / 3f64.sqrt()) - 1.0).abs() < STRESS_TOL, "s_xy");
        assert!((got_eps_p / eps_p - 1.0).abs() < STRESS_TOL, "eps_p");
        assert!((got_wp / w_p - 1.0).abs() < WORK_TOL, "plastic work");
        assert!(
            (booked / w_total - 1.0).abs() < WORK_TOL,
            "booked stress power"
        );
        assert!(
            ((booked - got_wp - stored) / booked).abs() < WORK_TOL,
            "stored-energy gap"
        );
    }
}
