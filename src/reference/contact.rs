//! Twin of `shaders/contact_force.wgsl` (the contact potential across separating contacts, src/contact.rs), in f64,
//! over all pairs within 2h (no cell grid: the twin does not share the GPU's search).
use super::kernel::kernel_wf;
use crate::scene::contact::{MECH_BONDED, MECH_ENTRY, MECH_FRICTION};
use crate::scene::KernelKind;

/// What the contact passes read: positions, velocities, masses, reference densities rho0 (per particle), bodies,
/// and the mechanics table ([`crate::contact::mechanics_table`]) of `n_bodies` bodies.
pub struct ContactInputs<'a> {
    pub pos: &'a [[f64; 3]],
    pub vel: &'a [[f64; 3]],
    pub mass: &'a [f64],
    pub rho0: &'a [f64],
    pub body: &'a [u32],
    pub table: &'a [[f32; 4]],
    pub n_bodies: usize,
    pub h: f64,
    pub kernel: KernelKind,
}

impl ContactInputs<'_> {
    /// The first table entry of a pair across a separating contact, None for one continuum.
    fn separated(&self, i: usize, j: usize) -> Option<usize> {
        let (a, b) = (self.body[i] as usize, self.body[j] as usize);
        if a == b {
            return None;
        }
        let k = MECH_ENTRY * (a * self.n_bodies + b);
        (self.table[k][0] != MECH_BONDED).then_some(k)
    }

    /// The separated partners of i within 2h.
    fn partners(&self, i: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let r2max = 4.0 * self.h * self.h;
        (0..self.pos.len()).filter_map(move |j| {
            if j == i {
                return None;
            }
            let k = self.separated(i, j)?;
            let d = super::sub3(self.pos[i], self.pos[j]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2max).then_some((j, k))
        })
    }

    fn ref_volume(&self, k: usize) -> f64 {
        self.mass[k] / self.rho0[k]
    }
}

/// (phi_i, grad phi_i) of every particle (WGSL `contact_field`).
pub fn contact_field(inp: &ContactInputs) -> Vec<[f64; 4]> {
    (0..inp.pos.len())
        .map(|i| {
            let mut out = [0.0; 4];
            for (j, _) in inp.partners(i) {
                let d = super::sub3(inp.pos[i], inp.pos[j]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let (w, wf) = kernel_wf(r, inp.h, inp.kernel);
                let v0 = inp.ref_volume(j);
                out[0] += v0 * w;
                for c in 0..3 {
                    out[c + 1] += v0 * wf * d[c];
                }
            }
            out
        })
        .collect()
}

/// The contact passes' results of one particle.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactForce {
    /// The contact force, N.
    pub force: [f64; 3],
    /// The particle's stored contact potential U_i, J.
    pub stored: f64,
    /// Its stable-step candidate, s (infinite where it has no contact stiffness).
    pub dt: f64,
}

/// The contact force of every particle from the field `phi` of [`contact_field`] (WGSL `contact_force`), with the
/// acoustic CFL constant `cfl` of the step candidate.
pub fn contact_force(inp: &ContactInputs, phi: &[[f64; 4]], cfl: f64) -> Vec<ContactForce> {
    (0..inp.pos.len())
        .map(|i| {
            let mut out = ContactForce {
                dt: f64::INFINITY,
                ..Default::default()
            };
            let ci = phi[i];
            let v0i = inp.ref_volume(i);
            let mut first = true;
            for (j, k) in inp.partners(i) {
                let e = inp.table[k].map(|v| v as f64);
                let phi0 = inp.table[k + 1][0] as f64;
                let modulus = e[2];
                if first {
                    let ex = (ci[0] - phi0).max(0.0) / phi0;
                    out.stored = 0.5 * modulus * v0i * ex * ex;
                    let g2 = ci[1] * ci[1] + ci[2] * ci[2] + ci[3] * ci[3];
                    let stiffness = 2.0 * modulus * v0i * g2 / (phi0 * phi0);
                    if stiffness > 0.0 {
                        out.dt = cfl * (inp.mass[i] / stiffness).sqrt();
                    }
                    first = false;
                }
                // The force on i: -(a_i V0_j + a_j V0_i) W'(r) x_ij / r.
                let a = |p: usize| {
                    modulus * inp.ref_volume(p) * (phi[p][0] - phi0).max(0.0) / (phi0 * phi0)
                };
                let d = super::sub3(inp.pos[i], inp.pos[j]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let (_, wf) = kernel_wf(r, inp.h, inp.kernel);
                let s = -(a(i) * inp.ref_volume(j) + a(j) * v0i) * wf;
                let mut f = [s * d[0], s * d[1], s * d[2]];
                if e[0] == MECH_FRICTION as f64 && e[1] > 0.0 {
                    // The interface normal from i's side: normalize(g_i - g_j); the friction on i drags it along
                    // j's tangential motion.
                    let gn: [f64; 3] = std::array::from_fn(|c| ci[c + 1] - phi[j][c + 1]);
                    let gl = (gn[0] * gn[0] + gn[1] * gn[1] + gn[2] * gn[2]).sqrt();
                    if gl > 0.0 {
                        let n = gn.map(|v| v / gl);
                        let load = (f[0] * n[0] + f[1] * n[1] + f[2] * n[2]).abs();
                        let vr = super::sub3(inp.vel[j], inp.vel[i]);
                        let vn = vr[0] * n[0] + vr[1] * n[1] + vr[2] * n[2];
                        let vt: [f64; 3] = std::array::from_fn(|c| vr[c] - vn * n[c]);
                        let speed = (vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]).sqrt();
                        let scale = e[1] * load / speed.max(e[3]);
                        for c in 0..3 {
                            f[c] += scale * vt[c];
                        }
                    }
                }
                for c in 0..3 {
                    out.force[c] += f[c];
                }
            }
            out
        })
        .collect()
}

/// The area shares kappa_i = V0_i |g_i| psi_full / (2 S psi_i sum_j |W'_ij|) of every particle (WGSL
/// `contact_field` with HAS_CONTACT_HEAT), psi_i = sum_j V0_j W_ij over every particle within 2h (self included);
/// 0 without partners.
pub fn contact_kappa(inp: &ContactInputs, phi: &[[f64; 4]]) -> Vec<f64> {
    (0..inp.pos.len())
        .map(|i| {
            let mut wsum = 0.0;
            let (mut slope2, mut full) = (0.0, 0.0);
            for (j, k) in inp.partners(i) {
                let d = super::sub3(inp.pos[i], inp.pos[j]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                wsum += kernel_wf(r, inp.h, inp.kernel).1.abs() * r;
                slope2 = inp.table[k + 1][2] as f64;
                full = inp.table[k + 1][3] as f64;
            }
            let psi: f64 = (0..inp.pos.len())
                .map(|j| {
                    let d = super::sub3(inp.pos[i], inp.pos[j]);
                    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    inp.ref_volume(j) * kernel_wf(r, inp.h, inp.kernel).0
                })
                .sum();
            if wsum > 0.0 {
                let g = phi[i];
                inp.ref_volume(i) * (g[1] * g[1] + g[2] * g[2] + g[3] * g[3]).sqrt() * full
                    / (psi * slope2 * wsum)
            } else {
                0.0
            }
        })
        .collect()
}

/// The heat rate across the separating contacts, m dH/dt in W, of every particle at temperatures `temp` (deg C)
/// with conductivities `lambda` (W/(m K)) (WGSL `contact_heat`): Q_ij = C_ij (T_j - T_i),
/// C_ij = (kappa_i + kappa_j) |W'_ij| / (1 / h_c + dz_ij / lambda_ij).
pub fn contact_heat(
    inp: &ContactInputs,
    phi: &[[f64; 4]],
    kappa: &[f64],
    temp: &[f64],
    lambda: &[f64],
) -> Vec<f64> {
    (0..inp.pos.len())
        .map(|i| {
            let mut q = 0.0;
            for (j, k) in inp.partners(i) {
                let hc = inp.table[k + 1][1];
                let d = super::sub3(inp.pos[i], inp.pos[j]);
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let wabs = kernel_wf(r, inp.h, inp.kernel).1.abs() * r;
                let gn: [f64; 3] = std::array::from_fn(|c| phi[i][c + 1] - phi[j][c + 1]);
                let gl = (gn[0] * gn[0] + gn[1] * gn[1] + gn[2] * gn[2]).sqrt();
                let dz = if gl > 0.0 {
                    ((d[0] * gn[0] + d[1] * gn[1] + d[2] * gn[2]) / gl).abs()
                } else {
                    r
                };
                let dz = dz.max(crate::scene::contact::CONTACT_MIN_PATH * inp.h);
                let lam = 2.0 * lambda[i] * lambda[j] / (lambda[i] + lambda[j]);
                let mut resist = dz / lam;
                if hc != crate::scene::contact::MECH_IDEAL_CONDUCTANCE {
                    resist += 1.0 / hc as f64;
                }
                q += (kappa[i] + kappa[j]) * wabs / resist * (temp[j] - temp[i]);
            }
            q
        })
        .collect()
}
