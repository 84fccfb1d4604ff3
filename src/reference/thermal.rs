//! Twins of `shaders/thermal.wgsl` in f64: the enthalpy method's temperature, the three conduction forms and the
//! heat update with the phase switch (docs/method.md section 3).
use super::operators::OperatorInputs;
use super::{dot3, sub3};
use crate::gpu::layout::GpuMaterial;
use crate::scene::ConductionForm;

/// (T, f) of specific enthalpy `h` (WGSL `phase_of`).
pub fn phase_of(m: &GpuMaterial, h: f64) -> (f64, f64) {
    let (cp, tm, l) = (
        m.heat_capacity as f64,
        m.melting_temperature as f64,
        m.latent_heat as f64,
    );
    let hs = cp * tm;
    if h <= hs {
        (h / cp, 0.0)
    } else if h < hs + l {
        (tm, (h - hs) / l)
    } else {
        ((h - l) / cp, 1.0)
    }
}

/// temperature: T_i from the enthalpies.
pub fn temperature(materials: &[GpuMaterial], material: &[u32], h: &[f64]) -> Vec<f64> {
    h.iter()
        .zip(material)
        .map(|(h, m)| phase_of(&materials[*m as usize], *h).0)
        .collect()
}

/// Settings of the conduction operator (WGSL override constants).
#[derive(Debug, Clone, Copy)]
pub struct Conduction {
    pub form: ConductionForm,
    pub residual_coeff: f64,
    pub pairwise_eta2: f64,
}

fn pair_conductance(
    inp: &OperatorInputs,
    c: &Conduction,
    i: usize,
    j: usize,
    li: f64,
    lj: f64,
) -> f64 {
    let ls = li + lj;
    if ls <= 0.0 {
        return 0.0;
    }
    let lij = 4.0 * li * lj / ls;
    let d = sub3(inp.pos[j], inp.pos[i]);
    let r2 = dot3(d, d);
    let f = super::kernel::kernel_wf(r2.sqrt(), inp.h, inp.kernel).1;
    inp.vol[i] * inp.vol[j] * lij * f * r2 / (r2 + c.pairwise_eta2 * inp.h * inp.h)
}

/// The thermal contacts of a scene for the twins: each particle's body and the contact table
/// ([`crate::contact::conductance_table`]).
#[derive(Debug, Clone, Copy)]
pub struct Contacts<'a> {
    pub body: &'a [u32],
    pub table: &'a [f32],
    /// (kappa, n) of each particle ([`super::correction::CorrectionThermal::geom`]); only [`heat_rate`] reads it.
    pub geom: &'a [[f64; 4]],
}

impl Contacts<'_> {
    /// The contact conductance between particles i and j, W/(m^2 K); None when they are one medium (WGSL
    /// `contact_h`).
    pub fn h(&self, i: usize, j: usize) -> Option<f64> {
        let (a, b) = (self.body[i] as usize, self.body[j] as usize);
        if a == b {
            return None;
        }
        let nb = (self.table.len() as f64).sqrt().round() as usize;
        let h = self.table[a * nb + b];
        (h >= 0.0).then_some(h as f64)
    }
}

/// heat_rate: m_i dH_i/dt (W) of conduction; `lambda` per particle, `t` temperatures, `gt` = (G T). With
/// `contacts`, a pair across a conductance interface exchanges the contact flux instead
/// ([`crate::scene::contact::interface_conductance`]), and `inp.b` is the heat operators' own correction
/// ([`super::correction::correction_thermal`]).
pub fn heat_rate(
    inp: &OperatorInputs,
    c: &Conduction,
    lambda: &[f64],
    t: &[f64],
    gt: &[[f64; 3]],
    contacts: Option<&Contacts>,
) -> Vec<f64> {
    (0..inp.pos.len())
        .map(|i| {
            let mut rate = 0.0;
            for &j in &inp.nbrs[i] {
                let j = j as usize;
                if let Some((ct, h)) = contacts.and_then(|ct| ct.h(i, j).map(|h| (ct, h))) {
                    let (li, lj) = (lambda[i], lambda[j]);
                    let d = sub3(inp.pos[j], inp.pos[i]);
                    let r = dot3(d, d).sqrt();
                    if li + lj > 0.0 && h > 0.0 && r > 0.0 {
                        let lij = 2.0 * li * lj / (li + lj);
                        let (gi, gj) = (ct.geom[i], ct.geom[j]);
                        let dw = -super::kernel::kernel_wf(r, inp.h, inp.kernel).1 * r;
                        let a = (gi[0] + gj[0]) * dw;
                        let nn = [gi[1] - gj[1], gi[2] - gj[2], gi[3] - gj[3]];
                        let len = dot3(nn, nn).sqrt();
                        let dz = if len > 0.0 {
                            dot3(d, nn).abs() / len
                        } else {
                            r
                        };
                        let dz = dz.max(crate::scene::contact::CONTACT_MIN_PATH * inp.h);
                        rate += crate::scene::contact::interface_conductance(a, dz, lij, h)
                            * (t[j] - t[i]);
                    }
                    continue;
                }
                if c.form != ConductionForm::Pairwise {
                    let d = sub3(inp.pos[j], inp.pos[i]);
                    let pij = inp.pair_psi(i, inp.vol[j], d);
                    let pji = inp.pair_psi(j, inp.vol[i], sub3(inp.pos[i], inp.pos[j]));
                    let gij = [pij[1], pij[2], pij[3]];
                    let gji = [pji[1], pji[2], pji[3]];
                    rate += inp.vol[i] * lambda[i] * dot3(gt[i], gij)
                        - inp.vol[j] * lambda[j] * dot3(gt[j], gji);
                }
                match c.form {
                    ConductionForm::Pairwise => {
                        rate +=
                            pair_conductance(inp, c, i, j, lambda[i], lambda[j]) * (t[i] - t[j]);
                    }
                    ConductionForm::AdjointResidual => {
                        let d = sub3(inp.pos[j], inp.pos[i]);
                        let gsum = [
                            gt[i][0] + gt[j][0],
                            gt[i][1] + gt[j][1],
                            gt[i][2] + gt[j][2],
                        ];
                        let resid = (t[j] - t[i]) - 0.5 * dot3(gsum, d);
                        rate -= c.residual_coeff
                            * pair_conductance(inp, c, i, j, lambda[i], lambda[j])
                            * resid;
                    }
                    ConductionForm::Adjoint => {}
                }
            }
            rate
        })
        .collect()
}

/// The per-particle state heat_apply updates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatState {
    /// H_c, J/kg.
    pub h_c: f64,
    /// Heat absorbed while held, J/kg.
    pub absorbed: f64,
    /// Time of the first solidification, s (-1: never).
    pub t_solid: f64,
    pub liquid: bool,
    pub melted: bool,
    pub hold: bool,
    /// Deviatoric stress (sxx, syy, szz, sxy, sxz, syz), Pa, and plastic strain.
    pub dev: [f64; 6],
    pub eps_p: f64,
    /// Plastic heat, J/kg (receives the elastic energy released at melting).
    pub q_plastic: f64,
}

/// Inputs of heat_apply besides the state.
#[derive(Debug, Clone, Copy)]
pub struct HeatStep {
    pub dt: f64,
    /// Time at the start of the step, s.
    pub time: f64,
    pub rate: f64,
    pub mass: f64,
    pub rho: f64,
    /// Dissipated heat Q counted in the enthalpy, J/kg.
    pub dissipated: f64,
    pub liquid_switch: f64,
    /// Hysteresis band of the switch, in liquid fraction.
    pub switch_band: f64,
    pub cfl_thermal: f64,
    pub h: f64,
}

/// heat_apply: H_c += dt rate / m (or absorbed, if held), the phase switch; returns the thermal dt candidate.
pub fn heat_apply(st: &mut HeatState, m: &GpuMaterial, s: &HeatStep) -> Option<f64> {
    let dq = s.dt * s.rate / s.mass;
    if st.hold {
        st.absorbed += dq;
    } else {
        st.h_c += dq;
        let f = phase_of(m, st.h_c + s.dissipated).1;
        if st.liquid && f <= s.liquid_switch - 0.5 * s.switch_band {
            st.liquid = false;
            st.dev = [0.0; 6];
            st.eps_p = 0.0;
            if st.t_solid < 0.0 {
                st.t_solid = s.time + s.dt;
            }
        } else if !st.liquid && f > s.liquid_switch + 0.5 * s.switch_band {
            st.liquid = true;
            st.melted = true;
            let g = m.shear as f64;
            if g > 0.0 {
                let d = &st.dev;
                let ss = d[0] * d[0]
                    + d[1] * d[1]
                    + d[2] * d[2]
                    + 2.0 * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]);
                st.q_plastic += ss / (4.0 * g * s.rho);
            }
            st.dev = [0.0; 6];
            st.eps_p = 0.0;
        }
    }
    let lam = m.conductivity as f64;
    if lam > 0.0 {
        Some(s.cfl_thermal * s.rho * m.heat_capacity as f64 * s.h * s.h / lam)
    } else {
        None
    }
}
