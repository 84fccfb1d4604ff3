//! Materials on the host: their GPU form, the equation of state's stored energy, the enthalpy and the phase.

use crate::gpu::layout::{pword, GpuMaterial};
use crate::scene::{EosKind, Material};

/// The GPU form of a scene material.
pub fn gpu_material(m: &Material) -> GpuMaterial {
    let k = m.bulk_modulus();
    GpuMaterial {
        rho0: m.density as f32,
        bulk: k as f32,
        shear: m.shear() as f32,
        yield_stress: m.yield_stress.map(|y| y as f32).unwrap_or(f32::MAX),
        hardening: m.hardening_modulus as f32,
        viscosity: m.viscosity as f32,
        eos: match m.eos {
            EosKind::Linear => 0,
            EosKind::Tait => 1,
        },
        gamma: m.tait_exponent as f32,
        p_floor: m.tension_cutoff.map(|p| -p as f32).unwrap_or(-f32::MAX),
        sound_speed: m.sound_speed() as f32,
        conductivity: m.conductivity as f32,
        heat_capacity: m.heat_capacity as f32,
        melting_temperature: m.melting_temperature as f32,
        latent_heat: m.latent_heat as f32,
        _pad0: 0.0,
        _pad1: 0.0,
    }
}

/// Stored energy per unit mass of the equation of state at density rho, J/kg: e(rho) = int_rho0^rho p / r^2 dr,
/// with the tension cutoff (a constant pressure floor below the density where p reaches it).
pub fn eos_energy(m: &Material, rho: f64) -> f64 {
    let k = m.bulk_modulus();
    let r0 = m.density;
    let g = m.tait_exponent;
    // Antiderivative of p(r) / r^2 without cutoff.
    let prim = |r: f64| match m.eos {
        EosKind::Linear => k * ((r / r0).ln() / r0 + 1.0 / r),
        EosKind::Tait => {
            k / g * ((r / r0).powf(g) / (r * (g - 1.0)).max(f64::MIN_POSITIVE) + 1.0 / r)
        }
    };
    let p = |r: f64| match m.eos {
        EosKind::Linear => k * (r / r0 - 1.0),
        EosKind::Tait => k / g * ((r / r0).powf(g) - 1.0),
    };
    let tait1 = m.eos == EosKind::Tait && (g - 1.0).abs() < 1e-12;
    if tait1 {
        // gamma = 1 is the linear law.
        let lin = Material {
            eos: EosKind::Linear,
            ..m.clone()
        };
        return eos_energy(&lin, rho);
    }
    match m.tension_cutoff {
        Some(pc) if p(rho) < -pc => {
            // Density at which p = -pc, by bisection on [rho, rho0] (p increases with rho).
            let (mut lo, mut hi) = (rho, r0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if p(mid) < -pc {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let rc = 0.5 * (lo + hi);
            (prim(rc) - prim(r0)) + pc * (1.0 / rho - 1.0 / rc)
        }
        _ => prim(rho) - prim(r0),
    }
}

/// Initial specific enthalpy of conduction of a particle at temperature `t` (deg C) of material `m`, J/kg,
/// measured from the solid at 0 deg C (docs/method.md section 3): c_p T, plus L at or above the melting point.
pub fn initial_enthalpy(m: &Material, t: f64) -> f64 {
    if t >= m.melting_temperature {
        m.heat_capacity * t + m.latent_heat
    } else {
        m.heat_capacity * t
    }
}

/// Temperature (deg C) and liquid fraction of specific enthalpy `h` (J/kg): the host form of WGSL `phase_of`.
pub fn phase_of(m: &Material, h: f64) -> (f64, f64) {
    let hs = m.heat_capacity * m.melting_temperature;
    if h <= hs {
        (h / m.heat_capacity, 0.0)
    } else if h < hs + m.latent_heat {
        (m.melting_temperature, (h - hs) / m.latent_heat)
    } else {
        ((h - m.latent_heat) / m.heat_capacity, 1.0)
    }
}

/// Phase history codes (snapshot field `phase`): melt now.
pub const PHASE_MELT: u32 = 0;
/// Material that was liquid and has solidified (the droplet's splat).
pub const PHASE_SOLIDIFIED: u32 = 1;
/// Solid that never melted (the substrate).
pub const PHASE_NEVER_MELTED: u32 = 2;

/// The phase history code of a particle word.
pub fn phase_code(w: u32) -> u32 {
    if w & pword::LIQUID != 0 {
        PHASE_MELT
    } else if w & pword::MELTED != 0 {
        PHASE_SOLIDIFIED
    } else {
        PHASE_NEVER_MELTED
    }
}
