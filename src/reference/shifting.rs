//! Twin of `shaders/shifting.wgsl` in f64: Lind et al. (2012) particle shifting of the melt with the free-surface
//! treatment.
use super::kernel::kernel_wf;
use super::operators::OperatorInputs;
use super::{dot3, sub3};

/// Kernel sum below which a particle counts as at a free surface (WGSL `SHIFT_SURFACE_C`).
pub const SHIFT_SURFACE_C: f64 = 0.9;
/// Largest shift per step in units of h (WGSL `SHIFT_MAX_H`).
pub const SHIFT_MAX_H: f64 = 0.1;

/// shift_rate: the displacement of each liquid, free particle for a step dt.
pub fn shift_rate(
    inp: &OperatorInputs,
    coeff: f64,
    dt: f64,
    vel: &[[f64; 3]],
    liquid: &[bool],
    fixed: &[bool],
) -> Vec<[f64; 3]> {
    (0..inp.pos.len())
        .map(|i| {
            if !liquid[i] || fixed[i] {
                return [0.0; 3];
            }
            let mut c = inp.vol[i] * kernel_wf(0.0, inp.h, inp.kernel).0;
            let mut gc = [0.0; 3];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                if !liquid[j] {
                    continue;
                }
                let xij = sub3(inp.pos[i], inp.pos[j]);
                let (w, f) = kernel_wf(dot3(xij, xij).sqrt(), inp.h, inp.kernel);
                c += inp.vol[j] * w;
                for k in 0..3 {
                    gc[k] += inp.vol[j] * f * xij[k];
                }
            }
            let s = coeff * inp.h * dot3(vel[i], vel[i]).sqrt() * dt;
            let mut dr = [-s * gc[0], -s * gc[1], -s * gc[2]];
            let g = dot3(gc, gc).sqrt();
            if c < SHIFT_SURFACE_C && g > 0.0 {
                let n = [-gc[0] / g, -gc[1] / g, -gc[2] / g];
                let dn = dot3(dr, n);
                for k in 0..3 {
                    dr[k] -= dn * n[k];
                }
            }
            let l = dot3(dr, dr).sqrt();
            if l > SHIFT_MAX_H * inp.h {
                let a = SHIFT_MAX_H * inp.h / l;
                dr = dr.map(|x| x * a);
            }
            dr
        })
        .collect()
}
