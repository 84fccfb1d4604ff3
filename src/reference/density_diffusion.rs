//! Twin of `shaders/density_diffusion.wgsl` in f64: delta-SPH density diffusion of the melt with the
//! corrected-gradient form of Antuono's correction, and its application with the stored-energy booking.
use super::kernel::kernel_wf;
use super::operators::OperatorInputs;
use super::{dot3, sub3};

/// density_rate: d rho_i / dt for liquid particles (liquid neighbours only); `grad_rho` = (G rho).
pub fn density_rate(
    inp: &OperatorInputs,
    delta: f64,
    rho: &[f64],
    grad_rho: &[[f64; 3]],
    liquid: &[bool],
    sound_speed: &[f64],
) -> Vec<f64> {
    (0..inp.pos.len())
        .map(|i| {
            if !liquid[i] {
                return 0.0;
            }
            let mut rate = 0.0;
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                if !liquid[j] {
                    continue;
                }
                let xji = sub3(inp.pos[j], inp.pos[i]);
                let r2 = dot3(xji, xji);
                if r2 <= 0.0 {
                    continue;
                }
                let gsum = [
                    grad_rho[i][0] + grad_rho[j][0],
                    grad_rho[i][1] + grad_rho[j][1],
                    grad_rho[i][2] + grad_rho[j][2],
                ];
                let resid = (rho[j] - rho[i]) - 0.5 * dot3(gsum, xji);
                let f = kernel_wf(r2.sqrt(), inp.h, inp.kernel).1;
                let cbar = 0.5 * (sound_speed[i] + sound_speed[j]);
                // psi . grad_i W = (2 resid / r^2) x_ji . (-f x_ji) = -2 resid f.
                rate += delta * inp.h * cbar * inp.vol[j] * (-2.0 * resid * f);
            }
            rate
        })
        .collect()
}

/// Floor of the diffused density as a fraction of rho0 (WGSL `DIFFUSION_RHO_FLOOR`).
pub const DIFFUSION_RHO_FLOOR: f64 = 1e-6;

/// density_apply: rho += dt rate (floored), V = m / rho, and the stored energy removed, -(p/rho^2) d rho at the
/// midpoint density, booked as heat. Returns (rho, V, heat increment per unit mass).
pub fn density_apply(
    rho: f64,
    mass: f64,
    rate: f64,
    dt: f64,
    rho0: f64,
    pressure: impl Fn(f64) -> f64,
) -> (f64, f64, f64) {
    let d = dt * rate;
    if d == 0.0 {
        return (rho, mass / rho, 0.0);
    }
    let r1 = (rho + d).max(DIFFUSION_RHO_FLOOR * rho0);
    let rm = 0.5 * (rho + r1);
    (r1, mass / r1, -pressure(rm) / (rm * rm) * (r1 - rho))
}
