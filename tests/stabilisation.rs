//! Stabilisation by measurement (docs/method.md sections 1-2): an off-centre collision of two jittered elastic cubes,
//! with and without the hourglass restraint and with artificial viscosity. Reports the closest approach between
//! the bodies (dx), the rebound kinetic energy, the heat booked by each term and the checkerboard energy.
// Index loops over particles read like the physics; `!(a <= b)` is deliberate where NaN must fail.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::sim::{HostState, Simulation};

/// Closest approach allowed between two colliding solids, in dx (the lattice spacing is 1 dx; the prototype's
/// interpenetrating run reached 0.11 dx, its restrained runs 1.24-1.33 dx).
const MIN_APPROACH_DX: f64 = 0.5;

struct Outcome {
    approach_dx: f64,
    ke_fraction: f64,
    hourglass_heat: f64,
    av_heat: f64,
    checkerboard: f64,
}

/// Kinetic energy of the velocity fluctuation about the mean of each particle's neighbours (a grid-scale noise
/// measure: zero for any linear velocity field on a regular lattice interior), relative to KE0.
fn checkerboard_energy(s: &HostState, nbrs: &[Vec<u32>], ke0: f64) -> f64 {
    let mut e = 0.0;
    for i in 0..s.len() {
        if nbrs[i].is_empty() {
            continue;
        }
        let mut mean = [0.0f64; 3];
        for &j in &nbrs[i] {
            for k in 0..3 {
                mean[k] += s.vel[j as usize][k] as f64 / nbrs[i].len() as f64;
            }
        }
        let d2: f64 = (0..3).map(|k| (s.vel[i][k] as f64 - mean[k]).powi(2)).sum();
        e += 0.5 * s.mass[i] as f64 * d2;
    }
    e / ke0
}

fn collide(hourglass: f64, av_alpha: f64) -> Outcome {
    collide_with(hourglass, av_alpha, false)
}

fn collide_with(hourglass: f64, av_alpha: f64, av_switch: bool) -> Outcome {
    let dx = 1e-3;
    let l = 6.0 * dx;
    let text = format!(
        "name = \"cubes\"\n[discretisation]\ndx = {dx:e}\njitter = 0.1\nseed = 7\n[run]\nreadback_interval = 5\n\
         [mechanics]\nhourglass = {hourglass}\nav_alpha = {av_alpha}\nav_switch = {av_switch}\n{}\n\
         [[bodies]]\nname = \"a\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l:e}, {l:e}, {l:e}]\nmaterial = \"m\"\n\
         velocity = [2.0, 0.0, 0.0]\n\
         [[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [{x0:e}, {y0:e}, 0.0]\nmax = [{x1:e}, {y1:e}, {l:e}]\n\
         material = \"m\"\nvelocity = [-2.0, 0.0, 0.0]\n",
        material_toml("m", 0.0, None),
        x0 = l + 1.0 * dx,
        x1 = 2.0 * l + 1.0 * dx,
        y0 = 0.5 * l,
        y1 = 1.5 * l,
    );
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene_from(&text)).unwrap();
    let body: Vec<u32> = sim.particles.body.clone();
    let ke0 = sim.initial.kinetic;
    let mut approach = f64::MAX;
    let t_end = 1.6e-3;
    let samples = 80;
    let mut last = None;
    for k in 1..=samples {
        let s = sim
            .advance_to(t_end * k as f64 / samples as f64, |_| {})
            .unwrap();
        for i in 0..s.len() {
            if body[i] != 0 {
                continue;
            }
            for j in 0..s.len() {
                if body[j] == 1 {
                    let d2: f64 = (0..3)
                        .map(|c| (s.pos[i][c] as f64 - s.pos[j][c] as f64).powi(2))
                        .sum();
                    approach = approach.min(d2.sqrt() / dx);
                }
            }
        }
        last = Some(s);
    }
    let s = last.unwrap();
    let t = sim.totals(&s);
    sim.engine.search_and_correct().unwrap();
    let nbrs = sim.engine.neighbour_lists().unwrap();
    let o = Outcome {
        approach_dx: approach,
        ke_fraction: t.kinetic / ke0,
        hourglass_heat: t.hourglass / ke0,
        av_heat: t.artificial_viscosity / ke0,
        checkerboard: checkerboard_energy(&s, &nbrs, ke0),
    };
    let d = sim.drifts(&t);
    println!(
        "hourglass {hourglass}, AV alpha {av_alpha} (switch {av_switch}): closest approach {:.2} dx, KE after {:.3} KE0, hourglass work {:.3}, \
         AV heat {:.3}, checkerboard {:.2e} KE0; momentum drift {:.1e}, energy error {:.1e} KE0",
        o.approach_dx, o.ke_fraction, o.hourglass_heat, o.av_heat, o.checkerboard, d.momentum_drift_rel,
        d.energy_error_rel_kinetic
    );
    o
}

#[test]
fn jittered_elastic_cubes_rebound_without_interpenetration() {
    let default = splat::scene::Mechanics::default().hourglass;
    let none = collide(0.0, 0.0);
    let restrained = collide(default, 0.0);
    let stiff = collide(1.0, 0.0);
    let av = collide(0.0, 1.0);
    let switched = collide_with(0.0, 1.0, true);
    // Without a restraint the hourglass modes at the contact faces let the cubes interpenetrate.
    assert!(
        none.approach_dx < MIN_APPROACH_DX,
        "unrestrained approach {:.2} dx",
        none.approach_dx
    );
    // The default restraint keeps them about a lattice spacing apart and they rebound with most of the kinetic
    // energy (measured 0.99 dx, 0.66 KE0); a stiffer one leaves less grid-scale noise (measured 0.12 vs 0.22 KE0).
    assert!(
        restrained.approach_dx >= MIN_APPROACH_DX,
        "approach {:.2} dx",
        restrained.approach_dx
    );
    assert!(
        restrained.ke_fraction > 0.6,
        "rebound KE {:.3}",
        restrained.ke_fraction
    );
    assert!(restrained.checkerboard < none.checkerboard);
    assert!(stiff.checkerboard < restrained.checkerboard);
    // Artificial viscosity also separates them, but by turning half the kinetic energy into heat.
    assert!(av.approach_dx >= MIN_APPROACH_DX && av.av_heat > 0.3);
    // The Balsara switch keeps the artificial viscosity in this compressive contact (reported).
    println!(
        "switched AV: heat {:.3} KE0 vs {:.3} unswitched",
        switched.av_heat, av.av_heat
    );
    assert!(switched.av_heat <= av.av_heat + 1e-9);
    let _ = restrained.hourglass_heat;
}

/// The restraint's work is energy stored in the restraint, not heat: two jittered elastic cubes at one uniform
/// temperature collide with the restraint on and heat on. Nothing else dissipates (elastic, no AV) and no heat
/// flows (uniform T), so every particle keeps its temperature exactly, while the work the restraint stored would
/// have moved temperatures by max |w| / c_p had it been booked as heat; the energy balance still closes with the
/// restraint's work in it.
#[test]
fn restraint_work_is_stored_energy_not_heat() {
    let dx = 1e-3;
    let l = 6.0 * dx;
    let t0 = 20.0;
    let text = format!(
        "name = \"cubes_heat\"\n[discretisation]\ndx = {dx:e}\njitter = 0.1\nseed = 7\n[run]\nreadback_interval = 5\n\
         [mechanics]\nhourglass = 0.2\n[heat]\nenabled = true\n{}\n\
         [[bodies]]\nname = \"a\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l:e}, {l:e}, {l:e}]\nmaterial = \"m\"\n\
         velocity = [2.0, 0.0, 0.0]\ntemperature = {t0}\n\
         [[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [{x0:e}, 0.0, 0.0]\nmax = [{x1:e}, {l:e}, {l:e}]\n\
         material = \"m\"\nvelocity = [-2.0, 0.0, 0.0]\ntemperature = {t0}\n",
        material_toml("m", 0.0, None),
        x0 = l + 1.0 * dx,
        x1 = 2.0 * l + 1.0 * dx,
    );
    // The same collision without heat: the reference for the energy balance (the heat machinery must add nothing
    // to it when nothing heats).
    let cold = {
        assert!(text.contains("[heat]\nenabled = true"));
        let text = text.replace("[heat]\nenabled = true", "[heat]\nenabled = false");
        let mut sim = Simulation::new(gpu(), scene_from(&text)).unwrap();
        let s = sim.advance_to(1.2e-3, |_| {}).unwrap();
        sim.drifts(&sim.totals(&s)).energy_error_rel_kinetic
    };
    let mut sim = Simulation::new(gpu(), scene_from(&text)).unwrap();
    let c_p = sim.materials[0].heat_capacity;
    let s = sim.advance_to(1.2e-3, |_| {}).unwrap();
    let t = sim.totals(&s);
    let d = sim.drifts(&t);
    let (temp, _) = s.phase(&sim.materials, true);
    let dt_max = temp
        .iter()
        .map(|x| (*x as f64 - t0).abs())
        .fold(0.0f64, f64::max);
    let w_max = s
        .energy2
        .iter()
        .map(|e| e[0].abs() as f64)
        .fold(0.0f64, f64::max);
    let other_heat = s
        .energy
        .iter()
        .map(|e| (e[1].abs() + e[2].abs() + e[3].abs()) as f64)
        .fold(0.0f64, f64::max);
    println!(
        "restraint work {:.3e} KE0 (largest {w_max:.3e} J/kg = {:.3e} K of c_p); largest temperature change \
         {dt_max:.3e} K; other dissipation {other_heat:.1e} J/kg; energy error {:.1e} KE0",
        t.hourglass / sim.initial.kinetic,
        w_max / c_p,
        d.energy_error_rel_kinetic
    );
    assert_eq!(
        other_heat, 0.0,
        "elastic solids without AV dissipate nothing"
    );
    // The restraint worked enough for a heat booking to show (f32 resolves ~2e-6 K at 20 C).
    assert!(w_max / c_p > 1e-4, "restraint work {w_max:e} J/kg");
    assert!(dt_max == 0.0, "temperatures moved by {dt_max:e} K");
    // The balance closes with the restraint's work in it. The error left, 2.3e-3 KE0, is the time integration of
    // this violent contact (1.0e-3 to 1.4e-3 KE0 in the collisions above); it is the same with heat off, while an
    // unbooked restraint would add its work, 3.3e-2 KE0.
    let work = t.hourglass / sim.initial.kinetic;
    println!(
        "energy error with heat {:.4e} KE0, without heat {cold:.4e} KE0",
        d.energy_error_rel_kinetic
    );
    assert!(
        (d.energy_error_rel_kinetic - cold).abs() < 1e-3 * work.abs(),
        "energy error {:e} KE0 with heat vs {cold:e} without (restraint work {work:e} KE0)",
        d.energy_error_rel_kinetic
    );
}

/// Material that freezes takes a reference for the hourglass restraint (WGSL `reference_frozen`): on a block
/// deformed affinely, x = A X0, whose layers 4 and 5 (of 0..7 along x) have just frozen (no reference) while the
/// rest kept theirs (X0, F = A), the frozen layers must get back X0 and A (the analytic answer for an affine field)
/// and the restraint's force must vanish; the naive per-particle reset (X = x, F = I) leaves forces at the seams.
#[test]
fn frozen_material_takes_a_reference_consistent_with_its_neighbours() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial};
    let ctx = gpu();
    let dx = 1e-6;
    let x0 = lattice([8, 8, 8], dx, [0.0; 3]);
    let n = x0.len();
    // A stretch with shear and a small rotation (det > 0).
    let a = [
        [1.02, 0.03, -0.01],
        [-0.02, 0.99, 0.04],
        [0.015, -0.01, 1.01],
    ];
    let map = |p: &[f64; 3]| -> [f64; 3] {
        std::array::from_fn(|r| a[r][0] * p[0] + a[r][1] * p[1] + a[r][2] * p[2])
    };
    let x: Vec<[f64; 3]> = x0.iter().map(map).collect();
    let fresh: Vec<bool> = x0
        .iter()
        .map(|p| p[0] > 3.5 * dx && p[0] < 5.5 * dx)
        .collect();
    // Elastic (no yield): the restraint's forces alone.
    let mat = GpuMaterial {
        yield_stress: GpuMaterial::unit().yield_stress,
        ..steel_gpu_material()
    };
    let features = Features {
        mechanics: true,
        elasticity: true,
        heat: true,
        hourglass: 0.5,
        ..Default::default()
    };
    assert!(features.fused_heat());
    // `naive`: the frozen layers get X = x, F = I and their reference flag by hand, and no step runs before the
    // force; otherwise they are unreferenced and the step's heat_apply stage references them.
    let run = |naive: bool| {
        let state = ParticleState {
            pos: to_f32(&x),
            vel: vec![[0.0; 3]; n],
            mass: vec![(7870.0 * dx * dx * dx) as f32; n],
            rho: vec![7870.0; n],
            pword: (0..n)
                .map(|i| {
                    let w = pword::pack(0, false, false, 0);
                    if fresh[i] && !naive {
                        (w | pword::MELTED) & !pword::REFERENCED
                    } else {
                        w
                    }
                })
                .collect(),
            // Solid at 20 deg C: no phase change in the step.
            heat: vec![(560.0 * 20.0) as f32; n],
        };
        let mut e = splat::gpu::Engine::with_state(
            ctx.clone(),
            &config(1.2 * dx),
            &PhysicsConfig::default(),
            features,
            &state,
            &[mat],
        )
        .unwrap();
        e.run(&[Stage::Search, Stage::Correction]).unwrap();
        let order = e.order().to_vec();
        let mut refpos = vec![0.0f32; 4 * n];
        let mut defgrad = vec![0.0f32; 12 * n];
        for (slot, id) in order.iter().enumerate() {
            let id = *id as usize;
            let ident = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let (xr, f) = match (fresh[id], naive) {
                (false, _) => (x0[id], a),
                (true, true) => (x[id], ident),
                // Garbage that the reference pass must overwrite.
                (true, false) => (
                    [-7.0 * dx; 3],
                    [[0.5, 0.2, 0.0], [0.0, 1.5, 0.0], [0.1, 0.0, 0.8]],
                ),
            };
            for k in 0..3 {
                refpos[4 * slot + k] = xr[k] as f32;
                for c in 0..3 {
                    defgrad[12 * slot + 4 * k + c] = f[k][c] as f32;
                }
            }
        }
        e.write_f32("refpos", &refpos);
        e.write_f32("defgrad", &defgrad);
        if !naive {
            e.run(&[Stage::HeatApply]).unwrap();
        }
        e.run(&[Stage::Force]).unwrap();
        e
    };
    let e = run(false);
    let pw = e.read_u32("pword", n).unwrap();
    assert!(
        pw.iter().all(|w| w & pword::REFERENCED != 0),
        "every solid is referenced after the step"
    );
    let xr = e.field::<4>("refpos").unwrap();
    let f = e.field::<12>("defgrad").unwrap();
    let (mut worst_x, mut worst_f) = (0.0f64, 0.0f64);
    for i in (0..n).filter(|&i| fresh[i]) {
        for k in 0..3 {
            worst_x = worst_x.max((xr[i][k] as f64 - x0[i][k]).abs() / dx);
            for c in 0..3 {
                worst_f = worst_f.max((f[i][4 * k + c] as f64 - a[k][c]).abs());
            }
        }
    }
    let max_force = |e: &splat::gpu::Engine| {
        e.field::<4>("f_hg")
            .unwrap()
            .iter()
            .map(|v| (v[0] as f64).hypot(v[1] as f64).hypot(v[2] as f64))
            .fold(0.0f64, f64::max)
    };
    let (mapped, naive) = (max_force(&e), max_force(&run(true)));
    println!(
        "frozen layers: worst |X - X0| {worst_x:.2e} dx, worst |F - A| {worst_f:.2e}; largest restraint force \
         {mapped:.3e} N (naive reset {naive:.3e} N)"
    );
    // f32 positions of about 8 dx carry ~1e-6 dx of rounding.
    assert!(
        worst_x < 1e-5,
        "X of the frozen layers: {worst_x:e} dx from X0"
    );
    assert!(worst_f < 1e-5, "F of the frozen layers: {worst_f:e} from A");
    assert!(naive > 0.0, "the naive reset leaves forces at the seams");
    assert!(
        mapped < 1e-3 * naive,
        "restraint force {mapped:e} N with the consistent reference, {naive:e} N naive"
    );
}
