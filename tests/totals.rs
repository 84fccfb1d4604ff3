//! The conservation totals reduced on the GPU (`shaders/totals.wgsl`, f64) against the host's reduction of a full
//! readback (`Simulation::totals`, its twin), on a scene that has every category: a hot liquid droplet on a block
//! with a clamped base, heat on, the hourglass restraint (the second energy record), gravity.
mod common;
use common::*;
use splat::sim::{Simulation, Totals};

/// Relative tolerance of the sums formed in f64 from the same f32 state on both sides: they differ only in the
/// order of summation (a few ulps of f64 times the condition of the sum).
const SUM_RTOL: f64 = 1e-12;
/// Quantities the GPU forms through f32 (the EOS energy per particle, the host's own f32 liquid fraction and
/// temperature): a few f32 roundings, relative.
const F32_RTOL: f64 = 1e-6;

fn scene() -> String {
    scene_with(1.0, 150.0)
}

/// The scene with the material's conductivity (W/(m K)) and the droplet's temperature (deg C) set. Density
/// diffusion is off, as the scene was built (its "auto" default would turn it on for the hot droplet). With it on,
/// the closed-form stored energy of GPU and host differed by 1.1e-6 of itself at 1e-4 s, above [`F32_RTOL`]; that
/// gap is not explained yet.
fn scene_with(conductivity: f64, drop_temperature: f64) -> String {
    let dx = 1e-3;
    format!(
        "name = \"totals\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = 1e-4\noutput_interval = 1e-4\n\
         readback_interval = 10\n[mechanics]\nhourglass = 0.05\ndensity_diffusion = 0.0\n\
         gravity = [0.0, 0.0, -9.81]\n{mat}\n\
         [[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, 4.5e-3]\nradius = 3e-3\n\
         material = \"m\"\nvelocity = [0.0, 0.0, -20.0]\ntemperature = {drop_temperature:e}\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [-6e-3, -6e-3, -5e-3]\nmax = [6e-3, 6e-3, 0.0]\n\
         material = \"m\"\ntemperature = 20\nfixed_below = -4e-3\n",
        mat = material_toml("m", 0.2, Some(2e4))
            .replace("conductivity = 1\n", &format!("conductivity = {conductivity:e}\n")),
    )
}

fn check(what: &str, gpu: f64, host: f64, scale: f64, rtol: f64) {
    let err = (gpu - host).abs();
    assert!(
        err <= rtol * scale.abs().max(f64::MIN_POSITIVE) || (gpu.is_nan() && host.is_nan()),
        "{what}: GPU {gpu:e} vs host {host:e} (error {err:e}, allowed {rtol:e} of {scale:e})"
    );
}

fn compare(g: &Totals, h: &Totals) {
    let p_scale = h.momentum_scale;
    for k in 0..3 {
        check("momentum", g.momentum[k], h.momentum[k], p_scale, SUM_RTOL);
        check(
            "particle momentum",
            g.particle_momentum[k],
            h.particle_momentum[k],
            p_scale,
            SUM_RTOL,
        );
        check(
            "angular momentum",
            g.angular_momentum[k],
            h.angular_momentum[k],
            h.angular_momentum_scale,
            SUM_RTOL,
        );
    }
    let e = h.kinetic.abs() + h.internal.abs() + h.heat_scale + h.body_force_potential.abs();
    for (what, a, b) in [
        ("mass", g.mass, h.mass),
        ("momentum scale", g.momentum_scale, h.momentum_scale),
        ("kinetic", g.kinetic, h.kinetic),
        ("internal", g.internal, h.internal),
        ("viscous", g.viscous, h.viscous),
        ("plastic", g.plastic, h.plastic),
        ("hourglass", g.hourglass, h.hourglass),
        ("heat", g.heat, h.heat),
        ("heat absorbed", g.heat_absorbed, h.heat_absorbed),
        (
            "body-force potential",
            g.body_force_potential,
            h.body_force_potential,
        ),
        ("total", g.total, h.total),
        ("shadow", g.shadow, h.shadow),
    ] {
        check(what, a, b, e, SUM_RTOL);
    }
    check(
        "heat scale",
        g.heat_scale,
        h.heat_scale,
        h.heat_scale,
        SUM_RTOL,
    );
    check(
        "droplet mass",
        g.droplet_mass,
        h.droplet_mass,
        h.droplet_mass,
        SUM_RTOL,
    );
    check(
        "droplet liquid fraction",
        g.droplet_liquid_fraction,
        h.droplet_liquid_fraction,
        1.0,
        F32_RTOL,
    );
    check(
        "stored energy (closed form)",
        g.stored_closed_form,
        h.stored_closed_form,
        h.stored_closed_form,
        F32_RTOL,
    );
    check(
        "largest substrate temperature",
        g.max_substrate_temperature,
        h.max_substrate_temperature,
        h.max_substrate_temperature,
        F32_RTOL,
    );
    assert_eq!(g.outside, h.outside, "particles outside the region");
    // The splat probes are minima, maxima and counts of f32 values: exact in f64.
    assert_eq!(g.droplet_z_min, h.droplet_z_min, "lowest droplet z");
    assert_eq!(g.substrate_z_max, h.substrate_z_max, "highest substrate z");
    assert_eq!(
        g.first_solidification, h.first_solidification,
        "first solidification"
    );
    assert_eq!(
        g.solidified_particles, h.solidified_particles,
        "solidified particles"
    );
    check(
        "droplet solid volume",
        g.droplet_solid_volume,
        h.droplet_solid_volume,
        h.droplet_solid_volume,
        SUM_RTOL,
    );
    assert_eq!(
        g.spread_radius, h.spread_radius,
        "spread radius (host, both)"
    );
}

#[test]
fn gpu_totals_match_the_host_reduction_and_repeat_exactly() {
    let ctx = gpu();
    if !ctx.summary.f64 {
        println!(
            "adapter without f64 ({}): the host reduces, nothing to compare",
            ctx.summary
        );
        return;
    }
    let mut sim = Simulation::new(ctx, scene_from(&scene())).unwrap();
    let t_end = sim.scene.run.t_end;
    let mut compared = 0;
    for k in 1..=4 {
        let s = sim.advance_to(t_end * k as f64 / 4.0, |_| {}).unwrap();
        let g = sim
            .gpu_totals(&s)
            .unwrap()
            .expect("f64 adapter: GPU totals");
        let h = sim.totals(&s);
        compare(&g, &h);
        // Deterministic: the same state reduces to the same bits.
        let again = sim.gpu_totals(&s).unwrap().unwrap();
        assert_eq!(
            g.total.to_bits(),
            again.total.to_bits(),
            "repeat of the reduction"
        );
        assert_eq!(g.momentum, again.momentum, "repeat of the reduction");
        compared += 1;
        println!(
            "t = {:.3e} s: KE {:.6e} J (GPU - host {:.1e}), stored {:.6e} J (GPU - host {:.1e}), heat {:.6e} J \
             (GPU - host {:.1e}), droplet liquid fraction {:.4}",
            g.time,
            g.kinetic,
            g.kinetic - h.kinetic,
            g.stored_closed_form,
            g.stored_closed_form - h.stored_closed_form,
            g.heat,
            g.heat - h.heat,
            g.droplet_liquid_fraction
        );
    }
    // The clamped base absorbed impulse, and each batch moved it from the f32 records into the f64 base.
    let s = sim.read_state().unwrap();
    assert!(
        sim.impulse_base.iter().any(|p| *p != 0.0),
        "impulse flushed to the host"
    );
    assert!(
        s.impulse.iter().all(|p| p[..3] == [0.0; 3]),
        "the GPU records restart after every batch"
    );
    let last = sim.totals(&s);
    assert!(
        last.plastic > 0.0 && last.hourglass != 0.0 && last.max_substrate_temperature > 20.0,
        "the scene exercises plastic work ({:e}), the restraint ({:e}) and heating of the substrate ({})",
        last.plastic,
        last.hourglass,
        last.max_substrate_temperature
    );
    assert!(compared == 4);
}

/// The splat probes (lowest droplet z, highest substrate z, first solidification, solidified particles) on a drop
/// that freezes on the block: a droplet just above its melting point (100 deg C) on a block at 20 deg C, with a
/// conductivity that freezes the contact layer within the run.
#[test]
fn splat_probes_match_the_host_on_a_freezing_drop() {
    let ctx = gpu();
    if !ctx.summary.f64 {
        println!("adapter without f64 ({}): nothing to compare", ctx.summary);
        return;
    }
    let mut sim = Simulation::new(ctx, scene_from(&scene_with(1e4, 100.5))).unwrap();
    let t_end = sim.scene.run.t_end;
    let s = sim.advance_to(t_end, |_| {}).unwrap();
    let g = sim
        .gpu_totals(&s)
        .unwrap()
        .expect("f64 adapter: GPU totals");
    let h = sim.totals(&s);
    compare(&g, &h);
    println!(
        "probes: droplet z min {:e} m, substrate z max {:e} m, first solidification {:?} s, {} solidified",
        g.droplet_z_min, g.substrate_z_max, g.first_solidification, g.solidified_particles
    );
    assert!(
        g.solidified_particles > 0
            && g.first_solidification
                .is_some_and(|t| t > 0.0 && t <= t_end),
        "the drop freezes in the run: {} solidified particles, first at {:?} s",
        g.solidified_particles,
        g.first_solidification
    );
}
