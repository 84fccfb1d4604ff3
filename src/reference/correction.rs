//! Twin of `shaders/correction.wgsl`: T_i, its h-scaled condition number, B_i = T_i^-1 or the plain-kernel
//! fallback, and the gradients `correction_grad` forms in the same loop, in f64.
use super::kernel::kernel_w4;
use super::{dot3, sub3, Mat4};
use crate::scene::KernelKind;

/// One particle's correction.
#[derive(Debug, Clone, Copy)]
pub struct Correction {
    pub t: Mat4,
    pub b: Mat4,
    /// 2-norm condition number of S T S^-1 (f64::INFINITY when singular).
    pub cond: f64,
    /// On the plain-kernel fallback path.
    pub fallback: bool,
}

/// Gauss-Jordan inverse with partial pivoting (WGSL `invert4`).
pub fn invert4(a_in: &Mat4) -> Option<Mat4> {
    let mut a = *a_in;
    let mut inv = [[0.0; 4]; 4];
    for (r, row) in inv.iter_mut().enumerate() {
        row[r] = 1.0;
    }
    for col in 0..4 {
        let mut piv = col;
        let mut best = a[col][col].abs();
        for (r, row) in a.iter().enumerate().skip(col + 1) {
            if row[col].abs() > best {
                best = row[col].abs();
                piv = r;
            }
        }
        if best.is_nan() || best <= 0.0 || !best.is_finite() {
            return None;
        }
        a.swap(col, piv);
        inv.swap(col, piv);
        let s = 1.0 / a[col][col];
        for c in 0..4 {
            a[col][c] *= s;
            inv[col][c] *= s;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                for c in 0..4 {
                    a[r][c] -= f * a[col][c];
                    inv[r][c] -= f * inv[col][c];
                }
            }
        }
    }
    Some(inv)
}

/// Eigenvalues of a symmetric 4x4 matrix by cyclic Jacobi (WGSL `sym_eigenvalues4`).
pub fn sym_eigenvalues4(m: &Mat4) -> [f64; 4] {
    let mut a = *m;
    for _sweep in 0..12 {
        for p in 0..3 {
            for q in p + 1..4 {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let sgn = if theta >= 0.0 { 1.0 } else { -1.0 };
                let t = sgn / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                for k in 0..4 {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    [a[0][0], a[1][1], a[2][2], a[3][3]]
}

/// M = S T S^-1, S = diag(1, h, h, h) (WGSL `scale_h`).
pub fn scale_h(t: &Mat4, h: f64) -> Mat4 {
    let s = [1.0, h, h, h];
    let mut m = [[0.0; 4]; 4];
    for r in 0..4 {
        for c in 0..4 {
            m[r][c] = t[r][c] * s[r] / s[c];
        }
    }
    m
}

/// T^-1 = S^-1 M^-1 S (WGSL `unscale_h`).
pub fn unscale_h(minv: &Mat4, h: f64) -> Mat4 {
    let s = [1.0, h, h, h];
    let mut b = [[0.0; 4]; 4];
    for r in 0..4 {
        for c in 0..4 {
            b[r][c] = minv[r][c] * s[c] / s[r];
        }
    }
    b
}

/// 2-norm condition number of the scaled matrix M (WGSL `scaled_condition`).
pub fn scaled_condition(m: &Mat4) -> f64 {
    let mut mtm = [[0.0; 4]; 4];
    for r in 0..4 {
        for c in 0..4 {
            mtm[r][c] = (0..4).map(|k| m[k][r] * m[k][c]).sum();
        }
    }
    let ev = sym_eigenvalues4(&mtm);
    let lmax = ev.iter().cloned().fold(f64::MIN, f64::max);
    let lmin = ev.iter().cloned().fold(f64::MAX, f64::min);
    if lmin.is_nan() || lmin <= 0.0 || !lmax.is_finite() {
        return f64::INFINITY;
    }
    (lmax / lmin).sqrt()
}

/// correction: per particle T, cond, B (self term included; neighbours exclude self).
pub fn correction(
    pos: &[[f64; 3]],
    vol: &[f64],
    nbrs: &[Vec<u32>],
    h: f64,
    kernel: KernelKind,
    cond_max: f64,
) -> Vec<Correction> {
    (0..pos.len())
        .map(|i| {
            let mut t = [[0.0; 4]; 4];
            let mut add = |w: [f64; 4], p: [f64; 4], v: f64| {
                for r in 0..4 {
                    for c in 0..4 {
                        t[r][c] += v * w[r] * p[c];
                    }
                }
            };
            add(kernel_w4([0.0; 3], h, kernel), [1.0, 0.0, 0.0, 0.0], vol[i]);
            for &j in &nbrs[i] {
                let d = sub3(pos[j as usize], pos[i]);
                add(
                    kernel_w4(d, h, kernel),
                    [1.0, d[0], d[1], d[2]],
                    vol[j as usize],
                );
            }
            let m = scale_h(&t, h);
            let mut cond = scaled_condition(&m);
            let mut b = None;
            if cond <= cond_max {
                b = invert4(&m).map(|minv| unscale_h(&minv, h));
                if b.is_none() {
                    cond = f64::INFINITY;
                }
            }
            let fallback = b.is_none();
            let b = b.unwrap_or([
                [1.0 / t[0][0], 0.0, 0.0, 0.0],
                [0.0, -1.0, 0.0, 0.0],
                [0.0, 0.0, -1.0, 0.0],
                [0.0, 0.0, 0.0, -1.0],
            ]);
            Correction {
                t,
                b,
                cond,
                fallback,
            }
        })
        .collect()
}

/// Outputs of [`correction_grad`] per particle.
#[derive(Debug, Clone, Copy)]
pub struct CorrectionGrad {
    pub correction: Correction,
    /// L = G v (rows), WGSL `velgrad`.
    pub velgrad: [f64; 9],
    /// (f, G f) of the scalar field when one is given, WGSL `tgrad` (the field's own value beside its gradient).
    pub scalar: Option<[f64; 4]>,
}

/// correction_grad: the correction, and with its B the velocity gradient G v and, when `scalar` is given, (f, G f)
/// of that field, each summed per pair as the separate operators define them ([`super::operators`]); the WGSL
/// pass takes B out of the sums, this twin does not.
// The arguments of `correction` and the two fields the pass differentiates.
#[allow(clippy::too_many_arguments)]
pub fn correction_grad(
    pos: &[[f64; 3]],
    vol: &[f64],
    nbrs: &[Vec<u32>],
    h: f64,
    kernel: KernelKind,
    cond_max: f64,
    vel: &[[f64; 3]],
    temperature: Option<(&[f64], &[f64])>,
) -> Vec<CorrectionGrad> {
    let corr = correction(pos, vol, nbrs, h, kernel, cond_max);
    let b: Vec<Mat4> = corr.iter().map(|c| c.b).collect();
    let inp = super::operators::OperatorInputs {
        pos,
        vol,
        nbrs,
        b: &b,
        h,
        kernel,
    };
    let l = super::operators::grad_vector(&inp, vel);
    let g = temperature.map(|(t, lambda)| super::operators::grad_temperature(&inp, t, lambda));
    (0..pos.len())
        .map(|i| CorrectionGrad {
            correction: corr[i],
            velgrad: l[i],
            scalar: g
                .as_ref()
                .zip(temperature)
                .map(|(g, (t, _))| [t[i], g[i][1], g[i][2], g[i][3]]),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(a: f64, p: usize, q: usize) -> Mat4 {
        let mut r = [[0.0; 4]; 4];
        for (k, row) in r.iter_mut().enumerate() {
            row[k] = 1.0;
        }
        r[p][p] = a.cos();
        r[q][q] = a.cos();
        r[p][q] = -a.sin();
        r[q][p] = a.sin();
        r
    }

    fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
        let mut c = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        c
    }

    #[test]
    fn condition_of_a_rotated_diagonal_matrix() {
        // M = Q diag(1, 2, 3, 8) with Q orthogonal: singular values 1..8, 2-norm condition 8.
        let q = mul(&mul(&rot(0.3, 0, 1), &rot(1.1, 1, 3)), &rot(-0.7, 2, 0));
        let mut d = [[0.0; 4]; 4];
        for (k, v) in [1.0, 2.0, 3.0, 8.0].iter().enumerate() {
            d[k][k] = *v;
        }
        let m = mul(&q, &d);
        let c = scaled_condition(&m);
        assert!((c - 8.0).abs() < 1e-9, "condition {c}");
        let inv = invert4(&m).unwrap();
        let id = mul(&m, &inv);
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        let mut sing = m;
        sing[3] = sing[2];
        assert!(scaled_condition(&sing) > 1e6);
    }

    #[test]
    fn scaling_round_trips() {
        let mut t = [[0.0; 4]; 4];
        for (r, row) in t.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = (r * 4 + c) as f64 + if r == c { 10.0 } else { 0.0 };
            }
        }
        let h = 3.0e-6;
        let m = scale_h(&t, h);
        let b = unscale_h(&invert4(&m).unwrap(), h);
        let id = mul(&t, &b);
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!(
                    (v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-9,
                    "T B [{i}][{j}] = {v}"
                );
            }
        }
    }
}

/// Outputs of [`correction_thermal`] per particle.
#[derive(Debug, Clone, Copy)]
pub struct CorrectionThermal {
    /// The heat operators' correction (WGSL `bmat_t`).
    pub correction: Correction,
    /// (T_i, (G T)_i) over the neighbours in ideal thermal contact (WGSL `tgrad`).
    pub tgrad: [f64; 4],
    /// (kappa_i, n_i): interface area per unit sum |W'| of the pairs across conductance contacts, and the unit
    /// normal towards the far side (WGSL `contact_geom`; zeros without such pairs).
    pub geom: [f64; 4],
}

/// correction_thermal: the heat operators' correction where some pair of bodies has a thermal contact
/// conductance: B over the neighbours in ideal thermal contact only (`contacts`), and with it (T_i, (G T)_i) over
/// the same neighbours; and from the run's correction `b_run` (all neighbours) the colour gradient
/// (G c)_i = sum_{j across} g_ij, giving kappa_i = V_i |(G c)_i| / sum_{j across} |W'_ij| and n_i. The fallback
/// is the correction's.
#[allow(clippy::too_many_arguments)]
pub fn correction_thermal(
    pos: &[[f64; 3]],
    vol: &[f64],
    nbrs: &[Vec<u32>],
    h: f64,
    kernel: KernelKind,
    cond_max: f64,
    contacts: &super::thermal::Contacts,
    temp: &[f64],
    lambda: &[f64],
    b_run: &[Mat4],
) -> Vec<CorrectionThermal> {
    let joined: Vec<Vec<u32>> = nbrs
        .iter()
        .enumerate()
        .map(|(i, list)| {
            list.iter()
                .copied()
                .filter(|&j| contacts.h(i, j as usize).is_none())
                .collect()
        })
        .collect();
    let corr = correction(pos, vol, &joined, h, kernel, cond_max);
    let b: Vec<Mat4> = corr.iter().map(|c| c.b).collect();
    let inp = super::operators::OperatorInputs {
        pos,
        vol,
        nbrs: &joined,
        b: &b,
        h,
        kernel,
    };
    let grad = super::operators::grad_temperature(&inp, temp, lambda);
    let run = super::operators::OperatorInputs { b: b_run, ..inp };
    (0..pos.len())
        .map(|i| {
            let (mut gc, mut dw) = ([0.0; 3], 0.0);
            for &j in &nbrs[i] {
                let j = j as usize;
                if contacts.h(i, j).is_none() {
                    continue;
                }
                let d = sub3(pos[j], pos[i]);
                let p = run.pair_psi(i, vol[j], d);
                for k in 0..3 {
                    gc[k] += p[k + 1];
                }
                let r = dot3(d, d).sqrt();
                dw -= super::kernel::kernel_wf(r, h, kernel).1 * r;
            }
            let len = dot3(gc, gc).sqrt();
            let a = vol[i] * len;
            let geom = if dw > 0.0 && a > 0.0 {
                [a / dw, gc[0] / len, gc[1] / len, gc[2] / len]
            } else {
                [0.0; 4]
            };
            CorrectionThermal {
                correction: corr[i],
                tgrad: [temp[i], grad[i][1], grad[i][2], grad[i][3]],
                geom,
            }
        })
        .collect()
}
