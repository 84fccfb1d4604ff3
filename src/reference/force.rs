//! Twin of `shaders/force.wgsl` (with `viscosity_av.wgsl` and `hourglass.wgsl`) in f64:
//! m a = A sigma + F_av + F_hg + m b, and L = G v_h with the same weights (docs/method.md sections 1, 2 and 5), from
//! which `material_book` ([`super::mechanics::material_book`]) books the second kick's stress power.
use super::kernel::kernel_wf;
use super::mechanics::Mat3;
use super::operators::OperatorInputs;
use super::{dot3, sub3};

/// Per-particle inputs of the force pass (besides positions, volumes, neighbours and B in [`OperatorInputs`]).
pub struct ForceInputs<'a> {
    /// sigma (row-major).
    pub sigma: &'a [Mat3],
    /// Half-step velocities v_h.
    pub vel: &'a [[f64; 3]],
    pub mass: &'a [f64],
    pub rho: &'a [f64],
    /// Liquid now; without a reference configuration (melted since the last reference reset: excluded from the
    /// hourglass restraint); body id.
    pub liquid: &'a [bool],
    pub unreferenced: &'a [bool],
    pub body: &'a [u32],
    /// Deviator s (symmetric, row-major).
    pub dev: &'a [Mat3],
    /// Reference positions and deformation gradients of the hourglass restraint.
    pub refpos: &'a [[f64; 3]],
    pub defgrad: &'a [Mat3],
    /// Per particle: the material's sound speed and shear modulus.
    pub sound_speed: &'a [f64],
    pub shear: &'a [f64],
}

/// The pass's switches and parameters (WGSL override constants and Params fields).
#[derive(Debug, Clone, Copy)]
pub struct ForceParams {
    pub gravity: [f64; 3],
    pub av: bool,
    pub av_switch: bool,
    pub av_alpha: f64,
    pub av_beta: f64,
    pub av_eta2: f64,
    pub av_compression_only: bool,
    /// Hourglass coefficient (0: off).
    pub hourglass: f64,
}

/// Outputs per particle: acceleration, artificial-viscosity force, hourglass force, and L = G v_h (rows) with the
/// force's weights.
#[derive(Debug, Clone, Copy, Default)]
pub struct ForceOut {
    pub acc: [f64; 3],
    pub f_av: [f64; 3],
    pub f_hg: [f64; 3],
    pub velgrad: Mat3,
}

/// Guard of the Balsara switch's denominator, in units of c / h (WGSL `BALSARA_EPS`).
const BALSARA_EPS: f64 = 1e-4;

fn balsara(l: &Mat3, c: f64, h: f64) -> f64 {
    let div = (l[0][0] + l[1][1] + l[2][2]).abs();
    let curl = [l[2][1] - l[1][2], l[0][2] - l[2][0], l[1][0] - l[0][1]];
    let curl = dot3(curl, curl).sqrt();
    div / (div + curl + BALSARA_EPS * c / h)
}

fn mat_vec(m: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [dot3(m[0], v), dot3(m[1], v), dot3(m[2], v)]
}

/// force: every particle's outputs.
pub fn force(inp: &OperatorInputs, f: &ForceInputs, p: &ForceParams) -> Vec<ForceOut> {
    let n = inp.pos.len();
    // L with the force's weights first: the artificial viscosity's Balsara switch reads the L the force wrote.
    let velgrad: Vec<Mat3> = (0..n)
        .map(|i| {
            let mut l = [[0.0; 3]; 3];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let pij = inp.pair_psi(i, inp.vol[j], sub3(inp.pos[j], inp.pos[i]));
                let dv = sub3(f.vel[j], f.vel[i]);
                for r in 0..3 {
                    for c in 0..3 {
                        l[r][c] += dv[r] * pij[1 + c];
                    }
                }
            }
            l
        })
        .collect();
    (0..n)
        .map(|i| {
            let mut out = ForceOut {
                velgrad: velgrad[i],
                ..Default::default()
            };
            let mut fsum = [0.0; 3];
            let hg_i = p.hourglass > 0.0 && !f.liquid[i] && !f.unreferenced[i];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let d = sub3(inp.pos[j], inp.pos[i]);
                let pij = inp.pair_psi(i, inp.vol[j], d);
                let pji = inp.pair_psi(j, inp.vol[i], sub3(inp.pos[i], inp.pos[j]));
                let gij = [pij[1], pij[2], pij[3]];
                let gji = [pji[1], pji[2], pji[3]];
                let a = mat_vec(&f.sigma[i], gij);
                let b = mat_vec(&f.sigma[j], gji);
                for k in 0..3 {
                    fsum[k] += inp.vol[i] * a[k] - inp.vol[j] * b[k];
                }
                if hg_i && !f.liquid[j] && !f.unreferenced[j] && f.body[j] == f.body[i] {
                    let dref = sub3(f.refpos[j], f.refpos[i]);
                    let mut fsum_def = [[0.0; 3]; 3];
                    for r in 0..3 {
                        for c in 0..3 {
                            fsum_def[r][c] = 0.5 * (f.defgrad[i][r][c] + f.defgrad[j][r][c]);
                        }
                    }
                    let mapped = mat_vec(&fsum_def, dref);
                    let e = sub3(d, mapped);
                    let r = dot3(d, d).sqrt();
                    let r2ref = dot3(dref, dref);
                    if r > 0.0 && r2ref > 0.0 {
                        let nrm = [d[0] / r, d[1] / r, d[2] / r];
                        let g = 0.5 * (f.shear[i] + f.shear[j]);
                        let w = kernel_wf(r, inp.h, inp.kernel).0;
                        let kappa = p.hourglass * g * inp.vol[i] * inp.vol[j] * w / r2ref;
                        let en = dot3(e, nrm);
                        for k in 0..3 {
                            out.f_hg[k] += kappa * en * nrm[k];
                        }
                    }
                }
                if p.av {
                    let xij = sub3(inp.pos[i], inp.pos[j]);
                    let vij = sub3(f.vel[i], f.vel[j]);
                    let vr = dot3(vij, xij);
                    if vr < 0.0 || !p.av_compression_only {
                        let r2 = dot3(xij, xij);
                        let mu = inp.h * vr / (r2 + p.av_eta2 * inp.h * inp.h);
                        let cbar = 0.5 * (f.sound_speed[i] + f.sound_speed[j]);
                        let rbar = 0.5 * (f.rho[i] + f.rho[j]);
                        let mut pi = (-p.av_alpha * cbar * mu + p.av_beta * mu * mu) / rbar;
                        if p.av_switch {
                            pi *= 0.5
                                * (balsara(&velgrad[i], f.sound_speed[i], inp.h)
                                    + balsara(&velgrad[j], f.sound_speed[j], inp.h));
                        }
                        let wf = kernel_wf(r2.sqrt(), inp.h, inp.kernel).1;
                        for k in 0..3 {
                            out.f_av[k] -= f.mass[i] * f.mass[j] * pi * wf * xij[k];
                        }
                    }
                }
            }
            for k in 0..3 {
                out.acc[k] = (fsum[k] + out.f_av[k] + out.f_hg[k]) / f.mass[i] + p.gravity[k];
            }
            out
        })
        .collect()
}
