//! Physics against references (validation.md): the elastic precursor wave, plastic flow at the von Mises yield,
//! and the viscous decay of a shear wave.
// Index loops over particles read like the physics; `!(a <= b)` is deliberate where NaN must fail.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::gpu::engine::Stage;
use splat::sim::Simulation;

/// Tolerance of the wave speed and stress jump (validation.md: 2 %).
const WAVE_TOL: f64 = 0.02;
/// Tolerance of the viscous decay rate (validation.md: 2 %).
const DECAY_TOL: f64 = 0.02;

/// Symmetric impact at relative speed v, as one elastic plate whose halves z > 0 and z < 0 start at -v/2 and +v/2
/// (a bonded impact plane at z = 0): a uniaxial-strain wave of speed c_L = sqrt((K + 4G/3)/rho) and stress jump
/// rho c_L v / 2 runs into each half. Measured on the axis, before the lateral release from the plate edges arrives.
/// (Two separate plates need the 0.5 dx minimum gap between bodies; that contact layer leaves an odd-even
/// artefact in the profile, so the bonded plane is the clean reference.)
/// Returns (wave speed error, stress jump error), relative.
fn precursor_wave(av_alpha: f64) -> (f64, f64) {
    let dx = 1e-3;
    let half_w = 18.0 * dx;
    let half_t = 20.0 * dx;
    let v = 0.4;
    let text = format!(
        "name = \"plate\"\n[discretisation]\ndx = {dx:e}\n[run]\nreadback_interval = 5\n[mechanics]\nav_alpha = {av}\n{}\n\
         [[bodies]]\nname = \"plate\"\nshape = \"box\"\nmin = [{lo:e}, {lo:e}, {zb:e}]\nmax = [{hi:e}, {hi:e}, {zt:e}]\n\
         material = \"m\"\n",
        material_toml("m", 0.0, None),
        av = av_alpha,
        lo = -half_w,
        hi = half_w,
        zb = -half_t,
        zt = half_t,
    );
    let scene = scene_from(&text);
    let m = &scene.materials["m"];
    let c_l = m.sound_speed();
    let jump = m.density * c_l * v / 2.0;
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene).unwrap();
    let n = sim.particles.len();
    let mut v4 = vec![0.0f32; 4 * n];
    for (slot, id) in sim.engine.order().to_vec().iter().enumerate() {
        let z = sim.particles.pos[*id as usize][2];
        v4[4 * slot + 2] = if z > 0.0 { -0.5 * v } else { 0.5 * v } as f32;
    }
    sim.engine.write_f32("vel", &v4);
    let mut fronts = Vec::new();
    let mut plateaus = Vec::new();
    for &depth in &[8.0, 15.0] {
        let s = sim.advance_to(depth * dx / c_l, |_| {}).unwrap();
        // Axis columns of the lower half: compression -sigma_zz against depth below the impact plane.
        let mut prof: Vec<(f64, f64)> = (0..s.len())
            .filter(|&i| {
                let p = s.pos[i];
                (p[0] as f64).abs() < dx && (p[1] as f64).abs() < dx && p[2] < 0.0
            })
            .map(|i| (-(s.pos[i][2] as f64), -(s.sigma_zz(i) as f64)))
            .collect();
        prof.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let t_now = s.step.time();
        if std::env::var("SPLAT_DEBUG_PROFILE").is_ok() {
            for (d, c) in prof.iter().step_by(4) {
                println!("  depth {:.2} dx: {c:.4e}", d / dx);
            }
        }
        // Plateau: mean compression between 1 dx below the plane and 3 dx behind the expected front (the
        // unsmoothed jump rings, Gibbs-like; its mean is the jump).
        let expect = c_l * t_now;
        let plate: Vec<f64> = prof
            .iter()
            .filter(|(d, _)| *d > 1.0 * dx && *d < expect - 3.0 * dx)
            .map(|(_, s)| *s)
            .collect();
        let plateau = plate.iter().sum::<f64>() / plate.len() as f64;
        // Front: the last point where the compression falls through half the plateau, interpolated.
        let mut front = f64::NAN;
        for w in prof.windows(2) {
            if w[0].1 >= 0.5 * plateau && w[1].1 < 0.5 * plateau {
                let f = (w[0].1 - 0.5 * plateau) / (w[0].1 - w[1].1);
                front = w[0].0 + f * (w[1].0 - w[0].0);
            }
        }
        println!(
            "t = {t_now:.3e} s: plateau {plateau:.4e} Pa over {} particles (reference {jump:.4e}), front at \
             {:.2} dx (c_L t = {:.2} dx)",
            plate.len(),
            front / dx,
            expect / dx
        );
        fronts.push((t_now, front));
        plateaus.push(plateau);
    }
    let speed = (fronts[1].1 - fronts[0].1) / (fronts[1].0 - fronts[0].0);
    let e_speed = speed / c_l - 1.0;
    let e_jump = plateaus[1] / jump - 1.0;
    println!(
        "AV alpha {av_alpha}: wave speed {speed:.3} m/s vs c_L {c_l:.3} m/s ({:+.2} %); stress jump {:+.2} %",
        100.0 * e_speed,
        100.0 * e_jump
    );
    (e_speed, e_jump)
}

/// With the impact-shock artificial viscosity (alpha = 1, compression only) the profile is smooth and both the
/// speed and the jump are within 2 %.
#[test]
fn elastic_precursor_wave_speed_and_stress_jump() {
    let (e_speed, e_jump) = precursor_wave(1.0);
    assert!(e_speed.abs() <= WAVE_TOL, "wave speed error {e_speed:+.4}");
    assert!(e_jump.abs() <= WAVE_TOL, "stress jump error {e_jump:+.4}");
}

/// Without any artificial viscosity the front is as fast, but the undamped jump rings (Gibbs-like) and the
/// plateau mean is biased by the overshoot (measured +2.3 %); the speed is asserted, the jump reported.
#[test]
fn elastic_precursor_wave_speed_without_artificial_viscosity() {
    let (e_speed, e_jump) = precursor_wave(0.0);
    println!(
        "no AV: stress jump error {:+.2} % (reported, not asserted)",
        100.0 * e_jump
    );
    assert!(e_speed.abs() <= WAVE_TOL, "wave speed error {e_speed:+.4}");
}

/// A material point driven in simple shear at a constant rate: the von Mises stress rises elastically, reaches
/// the yield stress and stays on it; the booked stress power equals stored elastic energy plus plastic work, and
/// the plastic work equals Y eps_p (perfect plasticity).
#[test]
fn plastic_flow_reaches_and_holds_the_yield_stress() {
    let dx = 1e-3;
    let y = 2e4;
    let text = format!(
        "name = \"point\"\n[discretisation]\ndx = {dx:e}\n{}\n[[bodies]]\nname = \"cube\"\nshape = \"box\"\n\
         min = [0.0, 0.0, 0.0]\nmax = [2e-3, 2e-3, 2e-3]\nmaterial = \"m\"\n",
        material_toml("m", 0.0, Some(y))
    );
    let scene = scene_from(&text);
    let g = scene.materials["m"].shear_modulus;
    let rho = scene.materials["m"].density;
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene).unwrap();
    let n = sim.particles.len();
    let gamma_dot = 10.0; // 1/s
    let dt = 1e-6; // s; the elastic limit gamma = Y / (sqrt(3) G) = 0.023 is reached after 2300 steps
    let steps = 6000;
    // L = d v / d x: v_x = gamma_dot * y.
    let mut l = vec![0.0f32; 12 * n];
    for i in 0..n {
        l[12 * i + 1] = gamma_dot as f32;
    }
    let e = &mut sim.engine;
    e.write_f32("velgrad", &l);
    e.write_step(&splat::gpu::layout::GpuStep {
        dt: dt as f32,
        ..Default::default()
    });
    let mut history = Vec::new();
    for _ in 0..steps / 500 {
        // Half1 books with the old stress and advances dt/2; half2 advances dt/2 and writes sigma.
        e.run_repeated(&[Stage::MaterialHalf1, Stage::MaterialHalf2], 500)
            .unwrap();
        let dev = e.field::<8>("dev").unwrap();
        let en = e.field::<4>("energy").unwrap();
        let d = dev[0];
        let ss = d[0] * d[0]
            + d[1] * d[1]
            + d[2] * d[2]
            + 2.0 * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]);
        let vm = (1.5 * ss as f64).sqrt();
        history.push((vm, d[6] as f64, en[0], ss as f64));
    }
    for (k, (vm, eps, en, _)) in history.iter().enumerate() {
        println!("t = {:.1e} s: von Mises {vm:.5e} Pa (Y {y:.1e}), eps_p {eps:.4e}, e {:.4e}, q_plastic {:.4e} J/kg", (k + 1) as f64 * 500.0 * dt, en[0], en[2]);
    }
    let (vm_end, eps_end, en_end, ss_end) = *history.last().unwrap();
    assert!(
        (vm_end / y - 1.0).abs() < 1e-4,
        "von Mises {vm_end} must sit on the yield surface {y}"
    );
    assert!(
        history[history.len() - 3].0 / y > 1.0 - 1e-4,
        "it stays there"
    );
    assert!(history[0].0 < 0.9 * y, "elastic at first");
    let plastic = en_end[2] as f64;
    assert!(
        ((plastic * rho) / (y * eps_end) - 1.0).abs() < 1e-3,
        "plastic work {plastic} vs Y eps_p / rho"
    );
    // Energy balance: booked stress power = stored (s:s / 4G / rho) + plastic work, to the O(dt) of the booking.
    // material_half1 books the first kick's half of each step (the force pass books the other half in a full
    // step), so the booked power of this driver is twice the half-step bookings.
    let stored = ss_end / (4.0 * g * rho);
    let booked = 2.0 * en_end[0] as f64;
    let gap = (booked - stored - plastic) / booked;
    println!(
        "booked {booked:.5e} J/kg = stored {stored:.5e} + plastic {plastic:.5e} ({:+.2e} relative)",
        gap
    );
    assert!(
        gap.abs() < 1e-2,
        "energy balance of the material update: {gap:+e}"
    );
}

/// Viscous decay of a shear wave v_x = U cos(k z) in a liquid block whose free surfaces z = 0, lambda are the
/// mode's traction-free planes: the amplitude decays as exp(-nu k^2 t) (the kinetic energy as exp(-2 nu k^2 t);
/// the Taylor-Green rate 2b with b = -8 pi^2 nu / L^2 is the 2D analogue).
/// Returns the relative error of the decay rate of a shear wave of wavelength `waves_dx` dx.
fn shear_wave(waves_dx: f64, mu: f64) -> f64 {
    let dx = 1e-3;
    let lambda = waves_dx * dx;
    let u = 0.05;
    let text = format!(
        "name = \"shear\"\n[discretisation]\ndx = {dx:e}\n[run]\nreadback_interval = 20\n\
         [materials.m]\ndensity = 1000\nbulk_modulus = {kb:e}\nshear_modulus = 0\nviscosity = {mu:e}\nconductivity = 1\n\
         heat_capacity = 1000\nmelting_temperature = 0\nlatent_heat = 0\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{lx:e}, {ly:e}, {lz:e}]\n\
         material = \"m\"\ntemperature = 20\n",
        kb = 1e5,
        lx = SHEAR_BLOCK_LENGTH_DX * dx,
        ly = 3.0 * dx,
        lz = lambda,
    );
    let scene = scene_from(&text);
    let k = 2.0 * std::f64::consts::PI / lambda;
    let nu = mu / 1000.0;
    let rate = nu * k * k;
    // The initial velocity field goes in through the state: rebuild the simulation with it.
    let ctx = gpu();
    let mut sim = Simulation::new(ctx, scene).unwrap();
    let n = sim.particles.len();
    let mut v4 = vec![0.0f32; 4 * n];
    let order = sim.engine.order().to_vec();
    for (slot, id) in order.iter().enumerate() {
        let z = sim.particles.pos[*id as usize][2];
        v4[4 * slot] = (u * (k * z).cos()) as f32;
    }
    sim.engine.write_f32("vel", &v4);
    let amplitude = |s: &splat::sim::HostState| {
        // Least-squares amplitude of cos(kz) in v_x over the central half in x.
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..s.len() {
            let x = s.pos[i][0] as f64;
            let lx = SHEAR_BLOCK_LENGTH_DX * dx;
            if x < 0.25 * lx || x > 0.75 * lx {
                continue;
            }
            let c = (k * s.pos[i][2] as f64).cos();
            num += s.vel[i][0] as f64 * c;
            den += c * c;
        }
        num / den
    };
    let t1 = 0.3 / rate;
    let t2 = 1.3 / rate;
    let s1 = sim.advance_to(t1, |_| {}).unwrap();
    let a1 = amplitude(&s1);
    let s2 = sim.advance_to(t2, |_| {}).unwrap();
    let a2 = amplitude(&s2);
    let measured = (a1 / a2).ln() / (s2.step.time() - s1.step.time());
    let err = measured / rate - 1.0;
    println!(
        "shear wave lambda = {:.0} dx: decay rate {measured:.4} 1/s vs nu k^2 = {rate:.4} 1/s ({:+.2} %), amplitudes {a1:.4e} -> {a2:.4e} after {} steps",
        lambda / dx,
        100.0 * err,
        s2.step.steps
    );
    err
}

/// Length of the block along the flow (dx). Its free end faces cannot carry the shear stress and disturb the
/// mode near them; measured at lambda = 24 dx: -26 % with 24 dx, -3.1 % with 64 dx, -2.2 % with 128 dx (the
/// operator's own error, G then A on cos(kz), is -1.6 % at 24 dx and -0.5 % at 48 dx). Only the central half
/// is fitted.
const SHEAR_BLOCK_LENGTH_DX: f64 = 128.0;

#[test]
fn viscous_shear_wave_decays_at_the_analytic_rate() {
    // lambda = 32 dx; mu scaled with lambda^2 so the run has the same number of steps.
    let err = shear_wave(32.0, 1.0 * (32.0f64 / 24.0).powi(2));
    assert!(err.abs() <= DECAY_TOL, "decay rate error {err:+.4}");
}
