//! Heat conduction and phase change (docs/method.md section 3) on the fallback adapter: the thermal passes against
//! their f64 twins, conservation of heat, the contact temperature of two bodies (erf solution) at three spacings,
//! checkerboard damping of the three conduction forms, the one-phase Stefan and two-phase Neumann problems, and
//! the energy balance of a hot droplet freezing on a cold block with dissipation heating on.
// Index loops mirror the twins; `!(a <= b)` is deliberate where NaN must fail.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
use splat::reference::operators::{grad_temperature, OperatorInputs};
use splat::reference::thermal::{heat_apply, heat_rate, phase_of, Conduction, HeatState, HeatStep};
use splat::scene::ConductionForm;
use splat::sim::{HostState, Simulation};

/// Conduction moves heat and makes none: the conducted heat sum m H_c (+ absorbed) may change by the rounding of
/// the compensated per-particle sums only, relative to sum m |H_c| (measured: <= 3e-10 without held bodies; the
/// absorbed heat of held particles is a plain f32 sum, measured 1.6e-8).
const HEAT_CONSERVATION_TOL: f64 = 1e-7;
/// validation.md: the contact problem within 1 % of the temperature jump.
const CONTACT_TOL: f64 = 0.01;
/// validation.md: the freezing front within 5 % of the analytic one by 20 dx from the wall.
const FRONT_TOL: f64 = 0.05;
/// validation.md / docs/method.md section 4: total energy error <= 0.1 % of the initial kinetic energy.
const ENERGY_TOL: f64 = 1e-3;

// ---------------------------------------------------------------------------------------------------------------
// Reference functions (validation.md), computed here from their formulas.

use splat::analysis::analytic::erf;

fn bisect(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    splat::analysis::analytic::bisect(f, lo, hi).expect("bisection bracket")
}

/// One-phase Stefan: lambda e^(lambda^2) erf(lambda) = Ste / sqrt(pi).
fn stefan_lambda(ste: f64) -> f64 {
    let sp = std::f64::consts::PI.sqrt();
    bisect(|l| l * (l * l).exp() * erf(l) - ste / sp, 1e-9, 5.0)
}

/// Two-phase Neumann (equal properties): e^(-l^2)/erf(l) - r e^(-l^2)/erfc(l) = l sqrt(pi) / Ste,
/// r = (T_l - T_m) / (T_m - T_0).
fn neumann_lambda(ste: f64, r: f64) -> f64 {
    let sp = std::f64::consts::PI.sqrt();
    bisect(
        |l| (-l * l).exp() / erf(l) - r * (-l * l).exp() / (1.0 - erf(l)) - l * sp / ste,
        1e-9,
        5.0,
    )
}

#[test]
fn reference_functions_reproduce_validation_values() {
    // validation.md: lambda = 0.2200 at Ste = 0.1, 0.6201 at Ste = 1.
    assert!(
        (stefan_lambda(0.1) - 0.2200).abs() < 1e-4,
        "{}",
        stefan_lambda(0.1)
    );
    assert!(
        (stefan_lambda(1.0) - 0.6201).abs() < 1e-4,
        "{}",
        stefan_lambda(1.0)
    );
    // Without superheat the Neumann problem is the Stefan one.
    assert!((neumann_lambda(1.0, 0.0) - stefan_lambda(1.0)).abs() < 1e-9);
    assert!((erf(0.5) - 0.520_499_877_813_046_5).abs() < 1e-13);
    assert!((erf(3.0) - 0.999_977_909_503_001_4).abs() < 1e-13);
}

// ---------------------------------------------------------------------------------------------------------------
// Scenes.

/// Steel of the paper (docs/method.md section 7) with a chosen latent heat and melting point.
fn steel(name: &str, latent: f64, t_melt: f64) -> String {
    format!(
        "[materials.{name}]\ndensity = 7870\nyoungs_modulus = 200e9\nshear_modulus = 70e9\nyield_stress = 1.2e6\n\
         viscosity = 5.4e-3\nconductivity = 28\nheat_capacity = 560\nmelting_temperature = {t_melt}\n\
         latent_heat = {latent:e}\n"
    )
}

const RHO: f64 = 7870.0;
const CP: f64 = 560.0;
const LAMBDA: f64 = 28.0;
const LATENT: f64 = 84e3;
const T_MELT: f64 = 1280.0;

fn alpha() -> f64 {
    LAMBDA / (RHO * CP)
}

/// A heat-only column along x of `nyz` x `nyz` particles: body "a" on x in [-la, 0] at `ta`, body "b" on
/// [0, lb] at `tb`; `hold_a` holds a's temperature (an isothermal wall).
#[allow(clippy::too_many_arguments)]
fn column(
    dx: f64,
    nyz: usize,
    la: f64,
    lb: f64,
    ta: f64,
    tb: f64,
    hold_a: bool,
    material: &str,
    extra: &str,
) -> splat::scene::Scene {
    let w = nyz as f64 * dx;
    scene_from(&format!(
        "name = \"column\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n[run]\nreadback_interval = 50\n\
         [output]\nframes = false\nsnapshots = false\n{material}\n\
         [[bodies]]\nname = \"a\"\nshape = \"box\"\nmin = [{xa:e}, 0.0, 0.0]\nmax = [0.0, {w:e}, {w:e}]\nmaterial = \"steel\"\n\
         temperature = {ta}\nhold_temperature = {hold_a}\n\
         [[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{lb:e}, {w:e}, {w:e}]\nmaterial = \"steel\"\n\
         temperature = {tb}\n{extra}",
        xa = -la,
    ))
}

fn temperatures(sim: &Simulation, s: &HostState) -> (Vec<f32>, Vec<f32>) {
    s.phase(&sim.materials, sim.features.dissipation_heating)
}

fn heat_error(sim: &Simulation, s: &HostState) -> f64 {
    sim.drifts(&sim.totals(s)).heat_error_rel.abs()
}

// ---------------------------------------------------------------------------------------------------------------
// GPU against the f64 twins.

#[test]
fn thermal_passes_match_twin() {
    let ctx = gpu();
    let dx = 1e-6;
    let mut pos = lattice([7, 7, 7], dx, [0.0; 3]);
    jitter(&mut pos, 0.2 * dx, 5);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let n = pos.len();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Two materials (conductivity jump 4), both with a phase change; temperatures around the melting point so
    // that both switches occur.
    let base = steel_gpu_material();
    let mats = [
        base,
        GpuMaterial {
            conductivity: 7.0,
            heat_capacity: 700.0,
            ..base
        },
    ];
    let material: Vec<u32> = (0..n).map(|i| (i % 3 == 0) as u32).collect();
    let hs = |m: u32| {
        mats[m as usize].heat_capacity as f64 * mats[m as usize].melting_temperature as f64
    };
    // Enthalpies straddling the mushy range: a smooth gradient plus noise.
    let h0: Vec<f64> = (0..n)
        .map(|i| {
            let m = material[i];
            hs(m) + 4.2e4 + 3e4 * (pos[i][0] / dx - 3.0) + rng.gen_range(-3e4..3e4)
        })
        .collect();
    let liquid0: Vec<bool> = (0..n)
        .map(|i| phase_of(&mats[material[i] as usize], h0[i]).1 > 0.5)
        .collect();
    // Flip the initial phase of some particles so the switch is exercised in both directions.
    let liquid0: Vec<bool> = liquid0
        .iter()
        .enumerate()
        .map(|(i, l)| if i % 5 == 0 { !l } else { *l })
        .collect();
    let hold: Vec<bool> = (0..n).map(|i| i % 11 == 0).collect();
    let dev0: Vec<[f32; 8]> = (0..n)
        .map(|_| {
            let mut d = [0.0f32; 8];
            for k in 0..6 {
                d[k] = rng.gen_range(-1e5..1e5);
            }
            d[2] = -d[0] - d[1];
            d
        })
        .collect();
    let mass: Vec<f32> = (0..n)
        .map(|_| (7870.0 * dx * dx * dx * rng.gen_range(0.9..1.1)) as f32)
        .collect();
    for form in [
        ConductionForm::Adjoint,
        ConductionForm::Pairwise,
        ConductionForm::AdjointResidual,
    ] {
        let state = ParticleState {
            pos: pf.clone(),
            vel: vec![[0.0; 3]; n],
            mass: mass.clone(),
            rho: vec![7870.0; n],
            pword: (0..n)
                .map(|i| {
                    pword::pack(material[i], false, liquid0[i], 0)
                        | if hold[i] { pword::HOLD_T } else { 0 }
                })
                .collect(),
            heat: h0.iter().map(|h| *h as f32).collect(),
        };
        let features = Features {
            heat: true,
            conduction: form,
            residual: 0.3,
            pairwise_eta2: 0.01,
            dissipation_heating: true,
            ..Default::default()
        };
        let physics = PhysicsConfig::default();
        let cfg = config(1.2 * dx);
        let mut e =
            splat::gpu::Engine::with_state(ctx.clone(), &cfg, &physics, features, &state, &mats)
                .unwrap();
        e.run(&[Stage::Search, Stage::Correction]).unwrap();
        // Deviators in slot order, and a step of dt at time t.
        let order = e.order().to_vec();
        let mut dev_slot = vec![0.0f32; 8 * n];
        for (slot, id) in order.iter().enumerate() {
            dev_slot[8 * slot..8 * slot + 8].copy_from_slice(&dev0[*id as usize]);
        }
        e.write_f32("dev", &dev_slot);
        let dt = 2e-9;
        let time = 1e-7;
        e.write_step(&GpuStep {
            dt: dt as f32,
            t_hi: time as f32,
            ..Default::default()
        });
        e.reset_status();
        e.run(&[Stage::Heat]).unwrap();
        // Twin, from the GPU's own B and neighbour lists.
        let ops = gpu_operands(&e);
        let (nb, vol) = (&ops.nbrs, &ops.vol);
        let inp = OperatorInputs {
            pos: &p64,
            vol,
            nbrs: nb,
            b: &ops.b,
            h: cfg.h,
            kernel: cfg.kernel,
        };
        let h_in: Vec<f64> = h0.iter().map(|h| *h as f32 as f64).collect();
        let t_twin = splat::reference::thermal::temperature(&mats, &material, &h_in);
        let lam: Vec<f64> = material
            .iter()
            .map(|m| mats[*m as usize].conductivity as f64)
            .collect();
        let gt_twin: Vec<[f64; 3]> = grad_temperature(&inp, &t_twin, &lam)
            .iter()
            .map(|g| [g[1], g[2], g[3]])
            .collect();
        let c = Conduction {
            form,
            residual_coeff: 0.3,
            pairwise_eta2: 0.01,
        };
        let rate_twin = heat_rate(&inp, &c, &lam, &t_twin, &gt_twin, None);
        let t_gpu = e.field::<1>("temp").unwrap();
        let rate_gpu = e.field::<1>("heat_rate").unwrap();
        let heat_gpu = e.field::<4>("heat").unwrap();
        let dev_gpu = e.field::<8>("dev").unwrap();
        let pw_gpu: Vec<u32> = {
            let raw = e.read_u32("pword", n).unwrap();
            let mut out = vec![0; n];
            for (slot, id) in order.iter().enumerate() {
                out[*id as usize] = raw[slot];
            }
            out
        };
        let rate_scale = rate_twin.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let mut worst_rate: f64 = 0.0;
        let (mut froze, mut melted) = (0, 0);
        for i in 0..n {
            assert_close("temp", i, t_gpu[i][0] as f64, t_twin[i], 1e-3, 1e-6);
            // The rate is a sum of pair terms that largely cancel: compare against the largest rate.
            let err = (rate_gpu[i][0] as f64 - rate_twin[i]).abs() / rate_scale;
            worst_rate = worst_rate.max(err);
            assert!(
                err < 1e-4,
                "{form:?}: heat_rate[{i}] gpu {} twin {} ({err:.2e} of the largest)",
                rate_gpu[i][0],
                rate_twin[i]
            );
            let mut st = HeatState {
                h_c: h_in[i],
                absorbed: 0.0,
                t_solid: -1.0,
                liquid: liquid0[i],
                melted: liquid0[i],
                hold: hold[i],
                dev: std::array::from_fn(|k| dev0[i][k] as f64),
                eps_p: 0.0,
                q_plastic: 0.0,
            };
            let m = &mats[material[i] as usize];
            let step = HeatStep {
                dt,
                time,
                rate: rate_gpu[i][0] as f64,
                mass: mass[i] as f64,
                rho: 7870.0,
                dissipated: 0.0,
                liquid_switch: physics.liquid_switch,
                switch_band: physics.switch_band,
                cfl_thermal: physics.cfl_thermal,
                h: cfg.h,
            };
            heat_apply(&mut st, m, &step);
            let hg = heat_gpu[i][0] as f64 + heat_gpu[i][1] as f64;
            assert_close("heat.h_c", i, hg, st.h_c, 1e-3, 1e-7);
            assert_close(
                "heat.absorbed",
                i,
                heat_gpu[i][2] as f64,
                st.absorbed,
                1e-3,
                1e-5,
            );
            assert_close(
                "heat.t_solid",
                i,
                heat_gpu[i][3] as f64,
                st.t_solid,
                1e-15,
                1e-6,
            );
            let liquid_gpu = pw_gpu[i] & pword::LIQUID != 0;
            assert_eq!(liquid_gpu, st.liquid, "{form:?}: phase of particle {i}");
            assert_eq!(
                pw_gpu[i] & pword::MELTED != 0,
                st.melted,
                "{form:?}: history of {i}"
            );
            for k in 0..6 {
                assert_close("dev", i, dev_gpu[i][k] as f64, st.dev[k], 1e-3, 1e-6);
            }
            if liquid0[i] && !st.liquid {
                froze += 1;
            }
            if !liquid0[i] && st.liquid {
                melted += 1;
            }
        }
        println!(
            "{form:?}: {n} particles, worst heat-rate error {worst_rate:.2e} of the largest; {froze} froze, {melted} melted"
        );
        assert!(froze > 0 && melted > 0, "both phase switches exercised");

        // The fused loops of a mechanics step with heat (this engine's features): T before the correction,
        // (G T) in the correction's loop, the rate in the force's loop. The twins see the GPU's T and B.
        assert!(features.fused_heat());
        e.run(&[Stage::CorrectionGradients, Stage::Force]).unwrap();
        let ops = gpu_operands(&e);
        let inp = OperatorInputs {
            pos: &p64,
            vol: &ops.vol,
            nbrs: &ops.nbrs,
            b: &ops.b,
            h: cfg.h,
            kernel: cfg.kernel,
        };
        let t_f: Vec<f64> = e
            .field::<1>("temp")
            .unwrap()
            .iter()
            .map(|t| t[0] as f64)
            .collect();
        let g_f = grad_temperature(&inp, &t_f, &lam);
        let gt_f: Vec<[f64; 3]> = g_f.iter().map(|g| [g[1], g[2], g[3]]).collect();
        let tgrad_gpu = e.field::<4>("tgrad").unwrap();
        let g_scale = gt_f.iter().flatten().fold(0.0f64, |m, g| m.max(g.abs()));
        let rate_f = heat_rate(&inp, &c, &lam, &t_f, &gt_f, None);
        let rate_f_gpu = e.field::<1>("heat_rate").unwrap();
        let f_scale = rate_f.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        for i in 0..n {
            for k in 0..3 {
                assert_close(
                    "fused (G T)",
                    i,
                    tgrad_gpu[i][k + 1] as f64,
                    gt_f[i][k],
                    1e-4 * g_scale,
                    1e-4,
                );
            }
            let err = (rate_f_gpu[i][0] as f64 - rate_f[i]).abs() / f_scale;
            assert!(
                err < 1e-4,
                "{form:?}: fused heat_rate[{i}] gpu {} twin {} ({err:.2e} of the largest)",
                rate_f_gpu[i][0],
                rate_f[i]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Contact of two bodies (Carslaw & Jaeger): T_c = (e1 T1 + e2 T2) / (e1 + e2), erf profiles.

/// Result of one contact run: (max error / jump, L2 error / jump, contact-temperature error / jump, heat error).
fn contact_run(dx: f64, form: &str, t_end: f64, half_length: f64) -> (f64, f64, f64, f64) {
    let (t1, t2) = (1380.0, 0.0);
    let scene = column(
        dx,
        4,
        half_length,
        half_length,
        t1,
        t2,
        false,
        // No latent heat and a melting point out of reach: pure conduction.
        &steel("steel", 0.0, 1e4),
        &format!("[heat]\nconduction = \"{form}\"\n"),
    );
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let s = sim.advance_to(t_end, |_| {}).unwrap();
    let t = s.step.time();
    let (temp, _) = temperatures(&sim, &s);
    // Equal effusivities: T_c is the mean; each side T_c + (T_i - T_c) erf(|x| / (2 sqrt(alpha t))).
    let e = (LAMBDA * RHO * CP).sqrt();
    let tc = (e * t1 + e * t2) / (e + e);
    let jump = t1 - t2;
    let (mut worst, mut sum2, mut nsum) = (0.0f64, 0.0, 0.0);
    let (mut near_sum, mut near_n) = (0.0, 0.0);
    for i in 0..s.len() {
        let x = s.pos[i][0] as f64;
        let ti = if x < 0.0 { t1 } else { t2 };
        let exact = tc + (ti - tc) * erf(x.abs() / (2.0 * (alpha() * t).sqrt()));
        let err = (temp[i] as f64 - exact).abs() / jump;
        worst = worst.max(err);
        sum2 += err * err;
        nsum += 1.0;
        // The interface value from the two layers beside it (their mean estimates T at x = 0).
        if x.abs() < dx {
            near_sum += temp[i] as f64 - (exact - tc);
            near_n += 1.0;
        }
    }
    let contact_err = (near_sum / near_n - tc).abs() / jump;
    (
        worst,
        (sum2 / nsum).sqrt(),
        contact_err,
        heat_error(&sim, &s),
    )
}

#[test]
fn contact_temperature_matches_erf_solution_and_converges() {
    // Diffusion length 2 sqrt(alpha t) = 8 dx0 at the end; each block 4 diffusion lengths long.
    let dx0: f64 = 1e-6;
    let t_end = (4.0 * dx0).powi(2) / alpha();
    let half = 32.0 * dx0;
    let mut errs = Vec::new();
    for form in ["adjoint_residual", "adjoint", "pairwise"] {
        for k in 0..3 {
            let dx = dx0 / 2f64.powi(k);
            let (worst, l2, contact, heat) = contact_run(dx, form, t_end, half);
            println!(
                "contact {form:<16} dx = {:.3} um: max error {:.3e}, L2 {:.3e}, contact temperature {:.3e} of the \
                 jump; heat error {heat:.1e}",
                dx * 1e6,
                worst,
                l2,
                contact
            );
            assert!(heat < HEAT_CONSERVATION_TOL, "{form}: heat error {heat:e}");
            errs.push((form, k, worst, l2));
        }
    }
    let default: Vec<_> = errs.iter().filter(|e| e.0 == "adjoint_residual").collect();
    for w in default.windows(2) {
        println!(
            "adjoint_residual observed order (L2) {:.2}",
            (w[0].3 / w[1].3).log2()
        );
        assert!(
            w[1].3 < w[0].3,
            "L2 error must fall when dx halves: {:?}",
            default
        );
    }
    for e in &default {
        assert!(
            e.2 < CONTACT_TOL,
            "max error {:.3e} of the jump at dx level {}",
            e.2,
            e.1
        );
    }
}

/// Pure copper at 300 K (Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, Table A.1): rho 8933 kg/m^3,
/// c_p 385 J/(kg K), lambda 401 W/(m K): 14.3 times steel's conductivity.
const CU_RHO: f64 = 8933.0;
const CU_CP: f64 = 385.0;
const CU_LAMBDA: f64 = 401.0;

/// Tolerances of the dissimilar contact at the finest of the three resolutions: the interface
/// temperature within 1 % of the jump (validation.md's contact tolerance), the heat crossed within 1 % of the exact
/// Q(t), and the observed order of the profile's L2 error at least 1.5 over the last halving.
const DISSIMILAR_CONTACT_TOL: f64 = 0.01;
const DISSIMILAR_HEAT_TOL: f64 = 0.01;
const DISSIMILAR_MIN_ORDER: f64 = 1.5;

/// One dissimilar contact run: a steel column (x < 0, T1) joined at t = 0 to a copper column (x > 0, T2), no phase
/// change. Returns (L2 error / jump, interface-temperature error / jump, heat-crossed error relative to the exact
/// Q(t), heat conservation error).
fn dissimilar_run(dx: f64, t_end: f64, la: f64, lb: f64) -> (f64, f64, f64, f64) {
    let (t1, t2) = (1380.0, 0.0);
    let nyz = 4;
    let w = nyz as f64 * dx;
    let copper = format!(
        "[materials.copper]\ndensity = {CU_RHO}\nyoungs_modulus = 117e9\nshear_modulus = 44e9\nconductivity = {CU_LAMBDA}\n\
         heat_capacity = {CU_CP}\nphase = \"solid\"\n"
    );
    let scene = scene_from(&format!(
        "name = \"dissimilar\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n[run]\nreadback_interval = 50\n\
         [output]\nframes = false\nsnapshots = false\n{}{copper}\
         [[bodies]]\nname = \"a\"\nshape = \"box\"\nmin = [{xa:e}, 0.0, 0.0]\nmax = [0.0, {w:e}, {w:e}]\nmaterial = \"steel\"\n\
         temperature = {t1}\n\
         [[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{lb:e}, {w:e}, {w:e}]\nmaterial = \"copper\"\n\
         temperature = {t2}\n",
        steel("steel", 0.0, 1e4),
        xa = -la,
    ));
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let s = sim.advance_to(t_end, |_| {}).unwrap();
    let t = s.step.time();
    let (temp, _) = temperatures(&sim, &s);
    // Carslaw & Jaeger (1959) section 2.15: T_c = (e1 T1 + e2 T2) / (e1 + e2), each side
    // T_c + (T_i - T_c) erf(|x| / (2 sqrt(alpha_i t))); heat crossed per unit area Q = 2 (T1 - T2) e1 e2 /
    // (e1 + e2) sqrt(t / pi).
    let e1 = (LAMBDA * RHO * CP).sqrt();
    let e2 = (CU_LAMBDA * CU_RHO * CU_CP).sqrt();
    let a1 = alpha();
    let a2 = CU_LAMBDA / (CU_RHO * CU_CP);
    let tc = (e1 * t1 + e2 * t2) / (e1 + e2);
    let jump = t1 - t2;
    let (mut sum2, mut nsum) = (0.0, 0.0);
    let (mut near_sum, mut near_n) = (0.0, 0.0);
    let mut q = 0.0;
    for i in 0..s.len() {
        let x = s.pos[i][0] as f64;
        let (ti, ai) = if x < 0.0 { (t1, a1) } else { (t2, a2) };
        let exact = tc + (ti - tc) * erf(x.abs() / (2.0 * (ai * t).sqrt()));
        let err = (temp[i] as f64 - exact) / jump;
        sum2 += err * err;
        nsum += 1.0;
        if x.abs() < dx {
            near_sum += temp[i] as f64 - (exact - tc);
            near_n += 1.0;
        }
        if x > 0.0 {
            q += s.mass[i] as f64 * CU_CP * (temp[i] as f64 - t2);
        }
    }
    let q_exact = 2.0 * jump * e1 * e2 / (e1 + e2) * (t / std::f64::consts::PI).sqrt() * w * w;
    (
        (sum2 / nsum).sqrt(),
        (near_sum / near_n - tc) / jump,
        q / q_exact - 1.0,
        heat_error(&sim, &s),
    )
}

/// Heat across dissimilar materials (steel on copper, conductivity ratio 14.3) against the exact erf solution, at
/// three resolutions: the interface temperature, the heat crossed and the convergence order of the profile.
#[test]
fn dissimilar_contact_matches_erf_solution_at_second_order() {
    let dx0: f64 = 1e-6;
    // Diffusion length 2 sqrt(alpha t) = 4 dx0 in the steel (17 dx0 in the copper) at the end; each block more than
    // 3 of its diffusion lengths long (erfc(3) = 2e-5).
    let t_end = (2.0 * dx0).powi(2) / alpha();
    let (la, lb) = (16.0 * dx0, 52.0 * dx0);
    let mut runs = Vec::new();
    for k in 0..3 {
        let dx = dx0 / 2f64.powi(k);
        let (l2, contact, heat, cons) = dissimilar_run(dx, t_end, la, lb);
        println!(
            "dissimilar dx = {:.3} um: L2 {:.3e}, interface temperature {:+.3e} of the jump, heat crossed {:+.3e} of \
             the exact, conservation {cons:.1e}",
            dx * 1e6,
            l2,
            contact,
            heat
        );
        assert!(cons < HEAT_CONSERVATION_TOL, "heat error {cons:e}");
        runs.push((l2, contact, heat));
    }
    let orders: Vec<f64> = runs.windows(2).map(|w| (w[0].0 / w[1].0).log2()).collect();
    println!("dissimilar observed orders (L2): {orders:?}");
    let last = runs[2];
    assert!(
        last.1.abs() <= DISSIMILAR_CONTACT_TOL,
        "interface temperature off by {:+.3e} of the jump",
        last.1
    );
    assert!(
        last.2.abs() <= DISSIMILAR_HEAT_TOL,
        "heat crossed off by {:+.3e}",
        last.2
    );
    assert!(
        orders[1] >= DISSIMILAR_MIN_ORDER,
        "observed order {:.2} below {DISSIMILAR_MIN_ORDER}",
        orders[1]
    );
}

/// A checkerboard temperature perturbation on a lattice block: the amplitude left after t = dx^2 / alpha under
/// each form (docs/method.md section 3: the adjoint form cannot see it, the residual term damps it).
#[test]
fn checkerboard_modes_are_damped_by_the_residual_term() {
    let dx = 1e-6;
    let n = 10;
    let mut amps = Vec::new();
    for form in ["adjoint", "adjoint_residual", "pairwise"] {
        let l = n as f64 * dx;
        let scene = scene_from(&format!(
            "name = \"checker\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n[heat]\nenabled = true\n\
             conduction = \"{form}\"\n[run]\nreadback_interval = 50\n{mat}\n\
             [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l:e}, {l:e}, {l:e}]\n\
             material = \"steel\"\ntemperature = 500\n",
            mat = steel("steel", 0.0, 1e4)
        ));
        let mut sim = Simulation::new(gpu(), scene).unwrap();
        // T = 500 + A (-1)^(i+j+k), written as enthalpy in slot order.
        let amp0 = 10.0;
        let sign = |p: [f64; 3]| {
            let k: i64 = p.iter().map(|x| (x / dx).floor() as i64).sum();
            if k % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        };
        let order = sim.engine.order().to_vec();
        let mut heat = vec![0.0f32; 4 * order.len()];
        for (slot, id) in order.iter().enumerate() {
            let p = sim.particles.pos[*id as usize];
            heat[4 * slot] = (CP * (500.0 + amp0 * sign(p))) as f32;
            heat[4 * slot + 3] = -1.0;
        }
        sim.engine.write_f32("heat", &heat);
        let s = sim.advance_to(dx * dx / alpha(), |_| {}).unwrap();
        let (temp, _) = temperatures(&sim, &s);
        // Amplitude over the interior (two layers in from every face).
        let (mut a, mut c) = (0.0, 0.0);
        for i in 0..s.len() {
            let p = [s.pos[i][0] as f64, s.pos[i][1] as f64, s.pos[i][2] as f64];
            if p.iter().all(|x| *x > 2.0 * dx && *x < l - 2.0 * dx) {
                a += (temp[i] as f64 - 500.0) * sign(p);
                c += 1.0;
            }
        }
        let left = a / c / amp0;
        println!(
            "checkerboard after dx^2/alpha, {form}: {:.3} of the amplitude left ({} steps)",
            left, s.step.steps
        );
        amps.push(left);
    }
    assert!(
        amps[1] < 0.5 * amps[0],
        "residual term must damp the checkerboard: {amps:?}"
    );
}

// ---------------------------------------------------------------------------------------------------------------
// Phase change: freezing fronts from a cold isothermal wall.

/// Front position (m) from the interpolated liquid fraction: the frozen thickness sum (1 - f) V / A of body b.
fn front(s: &HostState, liq: &[f32], area: f64) -> f64 {
    (0..s.len())
        .filter(|&i| s.pword[i] >> pword::BODY_SHIFT == 1)
        .map(|i| (1.0 - liq[i] as f64) * s.vol[i] as f64)
        .sum::<f64>()
        / area
}

/// Runs a freezing problem (wall at T_0 held, liquid at t_l) and returns (s / dx, lag / dx, relative error) at
/// the analytic front depths `depths` (dx).
fn freezing(
    dx: f64,
    t0: f64,
    t_l: f64,
    lambda: f64,
    depths: &[f64],
    liquid_length: f64,
    form: &str,
) -> Vec<(f64, f64, f64)> {
    let nyz = 4;
    let scene = column(
        dx,
        nyz,
        4.0 * dx,
        liquid_length,
        t0,
        t_l,
        true,
        &steel("steel", LATENT, T_MELT),
        &format!("[heat]\nconduction = \"{form}\"\n"),
    );
    let area = (nyz as f64 * dx).powi(2);
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let mut out = Vec::new();
    for d in depths {
        // s(t) = 2 lambda sqrt(alpha t) = d dx.
        let t = (d * dx / (2.0 * lambda)).powi(2) / alpha();
        let s = sim.advance_to(t, |_| {}).unwrap();
        let (_, liq) = temperatures(&sim, &s);
        let exact = 2.0 * lambda * (alpha() * s.step.time()).sqrt();
        let got = front(&s, &liq, area);
        let herr = heat_error(&sim, &s);
        assert!(herr < HEAT_CONSERVATION_TOL, "heat error {herr:e}");
        println!("  front at {:.1} dx: heat error {herr:.1e}", exact / dx);
        out.push((exact / dx, (exact - got) / dx, got / exact - 1.0));
    }
    out
}

#[test]
fn one_phase_stefan_front() {
    let dx = 1e-6;
    // Ste = c_p (T_m - T_0) / L = 1.
    let ste = 1.0;
    let t0 = T_MELT - ste * LATENT / CP;
    let lambda = stefan_lambda(ste);
    let depths = [5.0, 10.0, 15.0, 20.0];
    for form in ["adjoint_residual", "adjoint", "pairwise"] {
        let res = freezing(dx, t0, T_MELT, lambda, &depths, 28.0 * dx, form);
        for (s, lag, rel) in &res {
            println!(
                "Stefan Ste = {ste}, {form:<16}: front at {s:5.1} dx: lag {lag:+.3} dx ({:+.2} %)",
                100.0 * rel
            );
        }
        let last = res.last().unwrap();
        if form == "adjoint_residual" {
            assert!(
                last.2.abs() < FRONT_TOL,
                "front error {:+.3} at 20 dx",
                last.2
            );
        }
    }
}

#[test]
fn two_phase_neumann_front() {
    let dx = 1e-6;
    let ste = 1.0;
    let t0 = T_MELT - ste * LATENT / CP;
    // Superheat 100 K, as the paper's droplet.
    let t_l = T_MELT + 100.0;
    let r = (t_l - T_MELT) / (T_MELT - t0);
    let lambda = neumann_lambda(ste, r);
    let depths = [5.0, 10.0, 15.0, 20.0];
    // The liquid's thermal layer reaches ~4 diffusion lengths 2 sqrt(alpha t) = s / lambda past the wall.
    let length = (20.0 + 4.0 * 20.0 / lambda).ceil() * dx;
    let res = freezing(dx, t0, t_l, lambda, &depths, length, "adjoint_residual");
    for (s, lag, rel) in &res {
        println!(
            "Neumann Ste = {ste}, superheat ratio {r:.3}, lambda {lambda:.4}: front at {s:5.1} dx: lag {lag:+.3} dx ({:+.2} %)",
            100.0 * rel
        );
    }
    let last = res.last().unwrap();
    assert!(
        last.2.abs() < FRONT_TOL,
        "front error {:+.3} at 20 dx",
        last.2
    );
}

// ---------------------------------------------------------------------------------------------------------------
// The full thermo-mechanical impact: energy closes with dissipation heating on, the droplet freezes.

#[test]
fn hot_droplet_freezes_on_cold_block_and_energy_closes() {
    let dx = 1e-3;
    let r = 4.0 * dx;
    let v = 5.0;
    let t_end = 2.0 * r / v;
    // The test material, with a conductivity that freezes the contact layer within the impact time.
    let mat =
        material_toml("m", 0.2, Some(2e4)).replace("conductivity = 1\n", "conductivity = 2000\n");
    let text = format!(
        "name = \"freeze\"\n[discretisation]\ndx = {dx:e}\n[run]\nt_end = {t_end:e}\nreadback_interval = 25\n\
         [output]\nframes = false\nsnapshots = false\n[mechanics]\nhourglass = 0\n{mat}\n\
         [[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = [0.0, 0.0, {cz:e}]\nradius = {r:e}\n\
         material = \"m\"\nvelocity = [0.0, 0.0, {vz:e}]\ntemperature = 110\n\
         [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [{lo:e}, {lo:e}, {zb:e}]\nmax = [{hi:e}, {hi:e}, 0.0]\n\
         material = \"m\"\ntemperature = 20\n",
        cz = r + 1.5 * dx,
        vz = -v,
        lo = -2.5 * r,
        hi = 2.5 * r,
        zb = -4.0 * dx,
    );
    let mut sim = Simulation::new(gpu(), scene_from(&text)).unwrap();
    assert!(sim.features.heat && sim.features.elasticity && sim.features.viscosity);
    let mut worst_e: f64 = 0.0;
    let mut worst_h: f64 = 0.0;
    let mut last = None;
    for k in 1..=6 {
        let s = sim.advance_to(t_end * k as f64 / 6.0, |_| {}).unwrap();
        let t = sim.totals(&s);
        let d = sim.drifts(&t);
        worst_e = worst_e.max(d.energy_error_rel_kinetic.abs());
        worst_h = worst_h.max(d.heat_error_rel.abs());
        last = Some((s, t));
    }
    let (s, t) = last.unwrap();
    let ke0 = sim.initial.kinetic;
    let frozen = (0..s.len())
        .filter(|&i| splat::sim::phase_code(s.pword[i]) == splat::sim::PHASE_SOLIDIFIED)
        .count();
    println!(
        "freezing impact: {} particles, {} steps, energy error {worst_e:.2e} KE0, heat error {worst_h:.2e}; \
         {frozen} droplet particles solidified, droplet liquid fraction {:.3}; viscous {:.3}, plastic {:.3} KE0",
        s.len(),
        t.step,
        t.droplet_liquid_fraction,
        t.viscous / ke0,
        t.plastic / ke0
    );
    assert!(frozen > 0, "the contact layer must freeze");
    assert!(worst_e < ENERGY_TOL, "energy error {worst_e:e} of KE0");
    assert!(worst_h < HEAT_CONSERVATION_TOL, "heat error {worst_h:e}");
}

/// An isothermal wall (a held body at T_0) against a body at T_1: the Dirichlet solution
/// T = T_0 + (T_1 - T_0) erf(x / (2 sqrt(alpha t))) with the wall at the bodies' shared face x = 0. Reports the
/// error and the wall position x_0 that fits best (the held particles impose T_0 at their centres, so the discrete
/// wall may sit inside the held body); it is one part of the freezing fronts' lag.
#[test]
fn held_wall_matches_dirichlet_erf() {
    let dx: f64 = 1e-6;
    let (t0, t1) = (0.0, 1000.0);
    let scene = column(
        dx,
        4,
        4.0 * dx,
        40.0 * dx,
        t0,
        t1,
        true,
        &steel("steel", 0.0, 1e4),
        "",
    );
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let s = sim
        .advance_to((6.0 * dx).powi(2) / alpha(), |_| {})
        .unwrap();
    let t = s.step.time();
    let (temp, _) = temperatures(&sim, &s);
    let err_at = |x0: f64| {
        let mut worst = 0.0f64;
        for i in 0..s.len() {
            let x = s.pos[i][0] as f64;
            if x < 0.0 {
                continue;
            }
            let exact = t0 + (t1 - t0) * erf((x - x0) / (2.0 * (alpha() * t).sqrt()));
            worst = worst.max((temp[i] as f64 - exact).abs() / (t1 - t0));
        }
        worst
    };
    let e0 = err_at(0.0);
    // Best wall position by golden-section search on [-dx, dx].
    let (mut a, mut b) = (-dx, dx);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if err_at(c) < err_at(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let x0 = 0.5 * (a + b);
    println!(
        "held wall: max error {e0:.3e} of the jump with the wall at the face; best wall position {:+.3} dx \
         (error {:.3e}); heat error {:.1e}",
        x0 / dx,
        err_at(x0),
        heat_error(&sim, &s)
    );
    assert!(heat_error(&sim, &s) < HEAT_CONSERVATION_TOL);
    // The profile is the erf solution about a wall inside the held body, within a cell of the face.
    assert!(x0.abs() < dx, "held wall position {:+.3} dx", x0 / dx);
    assert!(
        err_at(x0) < CONTACT_TOL,
        "held wall: {:e} of the jump",
        err_at(x0)
    );
}

/// Three-region Neumann problem: a liquid at T_l in ideal contact with a cold substrate of the same material at
/// T_s (no held wall, no ghost particles: the paper's configuration). With equal properties the substrate and
/// the solid form one medium, T = T_s + B (1 + erf(x / (2 sqrt(alpha t)))) for x < s, B = (T_m - T_s) /
/// (1 + erf lambda), the liquid T_l - C erfc(x / (2 sqrt(alpha t))), C = (T_l - T_m) / erfc lambda, and the
/// Stefan condition gives lambda sqrt(pi) e^(lambda^2) = (c_p / L) (B - C). The interface stays at
/// T_s + B (docs/method.md section 7: 741 C for the paper's case) and the front is s = 2 lambda sqrt(alpha t).
#[test]
fn three_region_contact_freezing() {
    let dx: f64 = 1e-6;
    let (t_s, t_l) = (0.0, 1380.0);
    let sp = std::f64::consts::PI.sqrt();
    let b_of = |l: f64| (T_MELT - t_s) / (1.0 + erf(l));
    let c_of = |l: f64| (t_l - T_MELT) / (1.0 - erf(l));
    let lambda = bisect(
        |l| l * sp * (l * l).exp() - CP / LATENT * (b_of(l) - c_of(l)),
        1e-6,
        3.0,
    );
    let t_interface = t_s + b_of(lambda);
    println!("three-region Neumann: lambda {lambda:.4}, interface temperature {t_interface:.1} C");
    assert!(
        (t_interface - 741.0).abs() < 1.0,
        "docs/method.md section 7 quotes ~741 C"
    );
    let depths = [5.0, 10.0, 15.0, 20.0];
    let s_max = 20.0 * dx;
    // Both sides reach ~4 diffusion lengths 2 sqrt(alpha t) = s / lambda.
    let reach = (4.0 * s_max / lambda / dx).ceil() * dx;
    let nyz = 4;
    let scene = column(
        dx,
        nyz,
        reach,
        s_max + reach,
        t_s,
        t_l,
        false,
        &steel("steel", LATENT, T_MELT),
        "",
    );
    let area = (nyz as f64 * dx).powi(2);
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let mut last = 0.0;
    for d in depths {
        let t = (d * dx / (2.0 * lambda)).powi(2) / alpha();
        let s = sim.advance_to(t, |_| {}).unwrap();
        let (temp, liq) = temperatures(&sim, &s);
        let exact = 2.0 * lambda * (alpha() * s.step.time()).sqrt();
        let got = front(&s, &liq, area);
        // The interface value from the two layers beside it.
        let (mut ti, mut n) = (0.0, 0.0);
        for i in 0..s.len() {
            if (s.pos[i][0] as f64).abs() < dx {
                ti += temp[i] as f64;
                n += 1.0;
            }
        }
        let herr = heat_error(&sim, &s);
        assert!(herr < HEAT_CONSERVATION_TOL, "heat error {herr:e}");
        last = got / exact - 1.0;
        println!(
            "three-region: front at {:5.1} dx: lag {:+.3} dx ({:+.2} %), interface {:.1} C vs {t_interface:.1} C",
            exact / dx,
            (exact - got) / dx,
            100.0 * last,
            ti / n
        );
    }
    assert!(last.abs() < FRONT_TOL, "front error {last:+.3} at 20 dx");
}

/// 3D Gaussian pulse in a body much larger than the pulse (validation.md): T - T_0 = A (s0^2 / s^2)^(3/2)
/// exp(-r^2 / (2 s^2)), s^2 = s0^2 + 2 alpha t, until the variance has doubled. The default form against it with
/// the pulse 2 dx and 4 dx wide (the same as halving dx; the block, 5 s0 to each side, scales with the pulse).
#[test]
fn gaussian_pulse_spreads_at_the_analytic_rate() {
    let mut errs = Vec::new();
    let dx = 1e-6f64;
    for (k, s0_dx) in [2.0, 4.0].iter().enumerate() {
        let s0 = s0_dx * dx;
        let half = 5.0 * s0;
        let (t0, amp) = (500.0, 100.0);
        let scene = scene_from(&format!(
            "name = \"pulse\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n[heat]\nenabled = true\n\
             [run]\nreadback_interval = 50\n{mat}\n\
             [[bodies]]\nname = \"block\"\nshape = \"box\"\nmin = [{a:e}, {a:e}, {a:e}]\nmax = [{b:e}, {b:e}, {b:e}]\n\
             material = \"steel\"\ntemperature = {t0}\n",
            mat = steel("steel", 0.0, 1e4),
            a = -half,
            b = half,
        ));
        let mut sim = Simulation::new(gpu(), scene).unwrap();
        let order = sim.engine.order().to_vec();
        let mut heat = vec![0.0f32; 4 * order.len()];
        for (slot, id) in order.iter().enumerate() {
            let p = sim.particles.pos[*id as usize];
            let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
            heat[4 * slot] = (CP * (t0 + amp * (-r2 / (2.0 * s0 * s0)).exp())) as f32;
            heat[4 * slot + 3] = -1.0;
        }
        sim.engine.write_f32("heat", &heat);
        // The conservation reference is the state with the pulse.
        sim.initial = sim.totals(&sim.read_state().unwrap());
        // Until the variance has doubled.
        let s = sim.advance_to(s0 * s0 / (2.0 * alpha()), |_| {}).unwrap();
        let t = s.step.time();
        let s2 = s0 * s0 + 2.0 * alpha() * t;
        let (temp, _) = temperatures(&sim, &s);
        let mut worst = 0.0f64;
        for i in 0..s.len() {
            let p = [s.pos[i][0] as f64, s.pos[i][1] as f64, s.pos[i][2] as f64];
            let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
            let exact = t0 + amp * (s0 * s0 / s2).powf(1.5) * (-r2 / (2.0 * s2)).exp();
            worst = worst.max((temp[i] as f64 - exact).abs() / amp);
        }
        let herr = heat_error(&sim, &s);
        println!(
            "Gaussian pulse, s0 = {s0_dx} dx ({} particles, {} steps): max error {worst:.3e} of the amplitude, heat error {herr:.1e}",
            s.len(),
            s.step.steps
        );
        assert!(herr < HEAT_CONSERVATION_TOL, "heat error {herr:e}");
        errs.push(worst);
        if k == 1 {
            assert!(
                errs[1] < errs[0],
                "error must fall when dx halves: {errs:?}"
            );
            assert!(worst < CONTACT_TOL, "max error {worst:e} of the amplitude");
        }
    }
}

/// The phase switch's hysteresis band (`heat.switch_band`): a particle whose enthalpy oscillates around the
/// switch by less than half the band switches once and stays; without a band it flips at every oscillation. The
/// expected flips follow from the band's definition (freeze at f <= s - b/2, melt at f > s + b/2), counted
/// independently of the shader on the liquid fractions the rates produce.
#[test]
fn switch_band_stops_flip_flop_near_the_melting_point() {
    let ctx = gpu();
    let dx = 1e-6;
    let pos = lattice([3, 3, 3], dx, [0.0; 3]);
    let pf = to_f32(&pos);
    let n = pos.len();
    let mat = steel_gpu_material();
    let l = mat.latent_heat as f64;
    let hs = mat.heat_capacity as f64 * mat.melting_temperature as f64;
    let switch = 0.5;
    // The enthalpy swings by 2 AMPLITUDE of the latent heat: less than the default band of 0.1.
    const AMPLITUDE: f64 = 0.03;
    const CYCLES: usize = 6;
    let mass = 7870.0 * dx * dx * dx;
    let dt = 1e-9;
    for band in [0.0, 0.1] {
        // Liquid, AMPLITUDE above the freezing edge: the first half cycle freezes it.
        let f0 = switch - 0.5 * band + AMPLITUDE;
        let state = ParticleState {
            pos: pf.clone(),
            vel: vec![[0.0; 3]; n],
            mass: vec![mass as f32; n],
            rho: vec![7870.0; n],
            pword: (0..n).map(|_| pword::pack(0, false, true, 0)).collect(),
            heat: vec![(hs + f0 * l) as f32; n],
        };
        let features = Features {
            mechanics: true,
            heat: true,
            dissipation_heating: false,
            ..Default::default()
        };
        assert!(features.fused_heat());
        let physics = PhysicsConfig {
            liquid_switch: switch,
            switch_band: band,
            ..PhysicsConfig::default()
        };
        let mut e = splat::gpu::Engine::with_state(
            ctx.clone(),
            &config(1.2 * dx),
            &physics,
            features,
            &state,
            &[mat],
        )
        .unwrap();
        e.run(&[Stage::Search, Stage::Correction]).unwrap();
        e.write_step(&GpuStep {
            dt: dt as f32,
            t_hi: 1e-7,
            ..Default::default()
        });
        // Each half cycle moves the enthalpy by 2 AMPLITUDE L: down through the switch, then back up.
        let rate = 2.0 * AMPLITUDE * l * mass / dt;
        let (mut flips, mut expected) = (0, 0);
        let mut liquid = true;
        let mut gpu_prev = true;
        let mut f = f0;
        for k in 0..2 * CYCLES {
            let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
            e.write_f32("heat_rate", &vec![(sign * rate) as f32; n]);
            e.run(&[Stage::HeatApply]).unwrap();
            f += sign * 2.0 * AMPLITUDE;
            let now = if liquid {
                f > switch - 0.5 * band
            } else {
                f > switch + 0.5 * band
            };
            if now != liquid {
                expected += 1;
            }
            liquid = now;
            let pw = e.read_u32("pword", n).unwrap();
            let gpu_liquid = pw[0] & pword::LIQUID != 0;
            assert!(
                pw.iter().all(|w| (w & pword::LIQUID != 0) == gpu_liquid),
                "band {band}: all particles alike"
            );
            if gpu_liquid != gpu_prev {
                flips += 1;
            }
            gpu_prev = gpu_liquid;
            assert_eq!(gpu_liquid, liquid, "band {band}, half cycle {k}: phase");
        }
        println!("band {band}: {flips} switches in {CYCLES} cycles of +-{AMPLITUDE} L (expected {expected})");
        assert_eq!(flips, expected, "band {band}");
        if band == 0.0 {
            assert_eq!(flips, 2 * CYCLES, "no band: a flip at every half cycle");
        } else {
            assert_eq!(flips, 1, "band {band}: one freeze, then no flip-flop");
        }
    }
}
