//! Twin of `shaders/material.wgsl` in f64: the per-particle constitutive update of a half step.
use crate::gpu::layout::GpuMaterial;

/// 3x3, row-major: m[row][col].
pub type Mat3 = [[f64; 3]; 3];

/// One particle's material state.
#[derive(Debug, Clone, Copy)]
pub struct MaterialState {
    pub rho: f64,
    pub mass: f64,
    /// Deviatoric stress (symmetric).
    pub s: Mat3,
    pub eps_p: f64,
    /// (e, q_visc, q_plastic, q_av), J/kg.
    pub energy: [f64; 4],
    /// sigma of the last evaluation.
    pub sigma: Mat3,
    pub liquid: bool,
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn ddot(a: &Mat3, b: &Mat3) -> f64 {
    (0..3)
        .map(|i| (0..3).map(|j| a[i][j] * b[i][j]).sum::<f64>())
        .sum()
}

fn sym(l: &Mat3) -> Mat3 {
    let mut d = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            d[i][j] = 0.5 * (l[i][j] + l[j][i]);
        }
    }
    d
}

fn deviator(a: &Mat3) -> Mat3 {
    let tr = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let mut d = *a;
    for (k, row) in d.iter_mut().enumerate() {
        row[k] -= tr;
    }
    d
}

/// WGSL `eos_pressure`.
pub fn eos_pressure(m: &GpuMaterial, rho: f64) -> f64 {
    let ratio = rho / m.rho0 as f64;
    let p = if m.eos == 1 {
        m.bulk as f64 / m.gamma as f64 * (ratio.powf(m.gamma as f64) - 1.0)
    } else {
        m.bulk as f64 * (ratio - 1.0)
    };
    p.max(m.p_floor as f64)
}

/// WGSL `advance`: rho and s over hdt with velocity gradient l; returns the plastic work per unit mass.
pub fn advance(st: &mut MaterialState, m: &GpuMaterial, hdt: f64, l: &Mat3) -> f64 {
    let trl = l[0][0] + l[1][1] + l[2][2];
    st.rho *= (-hdt * trl).exp();
    let g = m.shear as f64;
    let mut work = 0.0;
    if !st.liquid && g > 0.0 {
        let d = deviator(&sym(l));
        let mut w = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                w[i][j] = 0.5 * (l[i][j] - l[j][i]);
            }
        }
        // The spin's rotation over hdt as the Cayley transform Q = I + 2 (B + B^2) / (1 + |b|^2), B = hdt W / 2
        // (Hughes-Winget), then the elastic increment.
        let mut b = w;
        for row in b.iter_mut() {
            for v in row.iter_mut() {
                *v *= 0.5 * hdt;
            }
        }
        let b2 = b[1][0] * b[1][0] + b[2][0] * b[2][0] + b[2][1] * b[2][1];
        let bb = mul(&b, &b);
        let mut q = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                q[i][j] = f64::from(i == j) + 2.0 * (b[i][j] + bb[i][j]) / (1.0 + b2);
            }
        }
        let mut qt = q;
        for i in 0..3 {
            for j in 0..3 {
                qt[i][j] = q[j][i];
            }
        }
        let rotated = mul(&mul(&q, &st.s), &qt);
        for i in 0..3 {
            for j in 0..3 {
                st.s[i][j] = rotated[i][j] + hdt * 2.0 * g * d[i][j];
            }
        }
        let h = m.hardening as f64;
        let y = m.yield_stress as f64 + h * st.eps_p;
        let j2 = (1.5 * ddot(&st.s, &st.s)).sqrt();
        if j2 > y {
            let de = (j2 - y) / (3.0 * g + h);
            let y_new = y + h * de;
            for row in st.s.iter_mut() {
                for v in row.iter_mut() {
                    *v *= y_new / j2;
                }
            }
            st.eps_p += de;
            work = y_new * de / st.rho;
        }
    }
    work
}

/// WGSL `material_half1`: books dt/2 V sigma:L (and the viscous part), then advances by dt/2.
pub fn material_half1(st: &mut MaterialState, m: &GpuMaterial, dt: f64, l: &Mat3) {
    let hdt = 0.5 * dt;
    let vm = 1.0 / st.rho;
    st.energy[0] += hdt * vm * ddot(&st.sigma, l);
    if st.liquid && m.viscosity > 0.0 {
        st.energy[1] += hdt * vm * ddot(&st.s, &sym(l));
    }
    st.energy[2] += advance(st, m, hdt, l);
}

/// WGSL `material_half2`: advances by dt/2 and evaluates sigma = -p I + s (liquid: s = 2 mu D').
pub fn material_half2(st: &mut MaterialState, m: &GpuMaterial, dt: f64, l: &Mat3) {
    st.energy[2] += advance(st, m, 0.5 * dt, l);
    if st.liquid && m.viscosity > 0.0 {
        let d = deviator(&sym(l));
        for i in 0..3 {
            for j in 0..3 {
                st.s[i][j] = 2.0 * m.viscosity as f64 * d[i][j];
            }
        }
    }
    let p = eos_pressure(m, st.rho);
    st.sigma = st.s;
    for k in 0..3 {
        st.sigma[k][k] -= p;
    }
}

/// WGSL `material_book`: books the second kick's dt/2 V sigma:L (and the viscous part) with the current stress
/// and the force's L.
pub fn material_book(st: &mut MaterialState, m: &GpuMaterial, dt: f64, l: &Mat3) {
    let hdt = 0.5 * dt;
    let vm = 1.0 / st.rho;
    st.energy[0] += hdt * vm * ddot(&st.sigma, l);
    if st.liquid && m.viscosity > 0.0 {
        st.energy[1] += hdt * vm * ddot(&st.s, &sym(l));
    }
}
