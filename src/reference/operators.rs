//! Twins of `shaders/gradient.wgsl` and `shaders/adjoint.wgsl` in f64: the corrected gradient G (difference form)
//! and its adjoint A (pair form), docs/method.md section 1.
use super::kernel::kernel_w4;
use super::{mat4_mul_vec, sub3, Mat4};
use crate::scene::KernelKind;

/// Inputs shared by every operator: positions, volumes, neighbour lists (self excluded), B matrices.
pub struct OperatorInputs<'a> {
    pub pos: &'a [[f64; 3]],
    pub vol: &'a [f64],
    pub nbrs: &'a [Vec<u32>],
    pub b: &'a [Mat4],
    pub h: f64,
    pub kernel: KernelKind,
}

impl OperatorInputs<'_> {
    /// psi = V_j B_k w(d) (WGSL `pair_psi`).
    pub fn pair_psi(&self, k: usize, vol_j: f64, d: [f64; 3]) -> [f64; 4] {
        let p = mat4_mul_vec(&self.b[k], kernel_w4(d, self.h, self.kernel));
        [vol_j * p[0], vol_j * p[1], vol_j * p[2], vol_j * p[3]]
    }

    fn g(&self, owner: usize, other: usize) -> [f64; 3] {
        let d = sub3(self.pos[other], self.pos[owner]);
        let p = self.pair_psi(owner, self.vol[other], d);
        [p[1], p[2], p[3]]
    }
}

/// grad_scalar: (f~_i, (G f)_i).
pub fn grad_scalar(inp: &OperatorInputs, f: &[f64]) -> Vec<[f64; 4]> {
    scalar_gradient(inp, f, |_, _| 1.0)
}

/// (f~_i, (G f)_i) with neighbour j's difference weighted by `weight(i, j)` (WGSL `scalar_gradient`).
fn scalar_gradient(
    inp: &OperatorInputs,
    f: &[f64],
    weight: impl Fn(usize, usize) -> f64,
) -> Vec<[f64; 4]> {
    (0..inp.pos.len())
        .map(|i| {
            let mut value = inp.pair_psi(i, inp.vol[i], [0.0; 3])[0] * f[i];
            let mut g = [0.0; 3];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let psi = inp.pair_psi(i, inp.vol[j], sub3(inp.pos[j], inp.pos[i]));
                value += psi[0] * f[j];
                let df = weight(i, j) * (f[j] - f[i]);
                for a in 0..3 {
                    g[a] += df * psi[a + 1];
                }
            }
            [value, g[0], g[1], g[2]]
        })
        .collect()
}

/// The weight of a neighbour's temperature difference in the temperature gradient of particle i (WGSL
/// `harmonic_weight`, common.wgsl): 2 lambda_j / (lambda_i + lambda_j), 1 where the conductivities are equal or both
/// zero. T_j - T_i times it is the difference that i's own side of a flux-continuous piecewise-linear profile would
/// have at x_j, with the interface halfway between the two: so (G T)_i is exact for such a profile across an
/// interface between materials (docs/heat.md "Dissimilar materials").
pub fn harmonic_weight(li: f64, lj: f64) -> f64 {
    let sum = li + lj;
    if li == lj || sum.is_nan() || sum <= 0.0 {
        1.0
    } else {
        2.0 * lj / (li + lj)
    }
}

/// grad_temperature: (T~_i, (G T)_i) with each neighbour's difference weighted by [`harmonic_weight`] of the
/// conductivities `lambda` (WGSL `grad_temperature`).
pub fn grad_temperature(inp: &OperatorInputs, t: &[f64], lambda: &[f64]) -> Vec<[f64; 4]> {
    scalar_gradient(inp, t, |i, j| harmonic_weight(lambda[i], lambda[j]))
}

/// grad_vector: L_i row-major, L_ab = sum_j (v_j - v_i)_a (g_ij)_b.
pub fn grad_vector(inp: &OperatorInputs, v: &[[f64; 3]]) -> Vec<[f64; 9]> {
    (0..inp.pos.len())
        .map(|i| {
            let mut l = [0.0; 9];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let g = inp.g(i, j);
                for a in 0..3 {
                    for b in 0..3 {
                        l[3 * a + b] += (v[j][a] - v[i][a]) * g[b];
                    }
                }
            }
            l
        })
        .collect()
}

/// adjoint_vector: (A F)_i = sum_j V_i F_i . g_ij - V_j F_j . g_ji.
pub fn adjoint_vector(inp: &OperatorInputs, f: &[[f64; 3]]) -> Vec<f64> {
    (0..inp.pos.len())
        .map(|i| {
            let mut acc = 0.0;
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let gij = inp.g(i, j);
                let gji = inp.g(j, i);
                let a: f64 = (0..3).map(|k| f[i][k] * gij[k]).sum();
                let b: f64 = (0..3).map(|k| f[j][k] * gji[k]).sum();
                acc += inp.vol[i] * a - inp.vol[j] * b;
            }
            acc
        })
        .collect()
}

/// adjoint_tensor: (A s)_i = sum_j V_i s_i g_ij - V_j s_j g_ji (s row-major).
pub fn adjoint_tensor(inp: &OperatorInputs, s: &[[f64; 9]]) -> Vec<[f64; 3]> {
    (0..inp.pos.len())
        .map(|i| {
            let mut acc = [0.0; 3];
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                let gij = inp.g(i, j);
                let gji = inp.g(j, i);
                for a in 0..3 {
                    let ta: f64 = (0..3).map(|b| s[i][3 * a + b] * gij[b]).sum();
                    let tb: f64 = (0..3).map(|b| s[j][3 * a + b] * gji[b]).sum();
                    acc[a] += inp.vol[i] * ta - inp.vol[j] * tb;
                }
            }
            acc
        })
        .collect()
}
