use super::*;

fn steel() -> Material {
    Material {
        density: 7870.0,
        bulk_modulus: None,
        youngs_modulus: Some(200e9),
        shear_modulus: 70e9,
        yield_stress: Some(1.2e6),
        viscosity: 5.4e-3,
        conductivity: 28.0,
        heat_capacity: 560.0,
        melting_temperature: 1280.0,
        latent_heat: 84e3,
        eos: EosKind::Linear,
        tait_exponent: 7.0,
        tension_cutoff: None,
        hardening_modulus: 0.0,
        phase: None,
        sound_speed_scale: 1.0,
    }
}

#[test]
fn bulk_modulus_from_e_and_g() {
    let m = steel();
    let k = m.bulk_modulus();
    // K = E G / (3 (3G - E)) = 200e9 * 70e9 / (3 * 10e9)
    assert!((k - 200e9 * 70e9 / 30e9).abs() < 1.0);
    let c = m.sound_speed();
    assert!((c - ((k + 4.0 * 70e9 / 3.0) / 7870.0).sqrt()).abs() < 1e-9);
    let given = Material {
        bulk_modulus: Some(1e9),
        youngs_modulus: None,
        ..m
    };
    assert_eq!(given.bulk_modulus(), 1e9);
}

#[test]
fn sound_speed_scale_slows_every_wave_and_keeps_poisson_ratio() {
    let m = steel();
    let half = Material {
        sound_speed_scale: 0.5,
        ..m.clone()
    };
    assert!((half.sound_speed() / m.sound_speed() - 0.5).abs() < 1e-12);
    // Shear waves too: sqrt(G / rho) halves.
    assert!(((half.shear() / m.shear()).sqrt() - 0.5).abs() < 1e-12);
    // Poisson's ratio nu = (3K - 2G) / (2 (3K + G)) is that of the given E and G: E / (2G) - 1.
    let nu = |k: f64, g: f64| (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let nu_given = 200e9 / (2.0 * 70e9) - 1.0;
    assert!((nu(half.bulk_modulus(), half.shear()) - nu_given).abs() < 1e-12);
    assert_eq!(half.yield_stress, m.yield_stress);
}

#[test]
fn h_over_dx_resolution() {
    let mut d = Discretisation {
        dx: 1.0,
        h_over_dx: None,
        target_neighbours: None,
        kernel: KernelKind::default(),
        jitter: 0.0,
        seed: 1,
    };
    assert_eq!(d.resolved_h_over_dx(), DEFAULT_H_OVER_DX);
    d.target_neighbours = Some(100.0);
    let ratio = d.resolved_h_over_dx();
    let n = 4.0 / 3.0 * std::f64::consts::PI * (2.0 * ratio).powi(3);
    assert!((n - 100.0).abs() < 1e-9);
    d.h_over_dx = Some(1.5);
    assert_eq!(d.resolved_h_over_dx(), 1.5);
}
