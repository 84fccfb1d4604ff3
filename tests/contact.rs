//! Contacts between bodies (`[[contacts]]`, src/contact.rs) on the fallback adapter: the thermal-contact passes
//! against their f64 twins, and the heat crossed between two semi-infinite bodies joined through a contact
//! conductance against the exact solution, at two spacings and four conductances, with the ideal limit.
#![allow(clippy::needless_range_loop)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat::analysis::analytic::heat_crossed_exact;
use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
use splat::gpu::layout::{pword, GpuStep};
use splat::reference::correction::correction_thermal;
use splat::reference::operators::OperatorInputs;
use splat::reference::thermal::{heat_rate, temperature, Conduction, Contacts};
use splat::scene::ConductionForm;
use splat::sim::Simulation;

const RHO: f64 = 7870.0;
const CP: f64 = 560.0;
const LAMBDA: f64 = 28.0;

/// The conduction twin's tolerance on the rate, relative to the largest rate (tests/thermal.rs uses the same).
const RATE_TOL: f64 = 1e-4;
/// The heat crossed through a contact conductance within 3.5 % of the exact solution at 16 particles per diffusion
/// length 2 sqrt(alpha t) (no reference sets a figure). Measured: +0.8 % (resistance-dominated) to +2.9 % (near
/// ideal), from +1.1 to +4.8 % at 8 particles, so the excess falls at order 0.5-0.75 in dx / sqrt(alpha t) (the
/// same excess at dx = 1 um and four times the time as at dx = 0.5 um). The separate media's free-surface
/// treatment at the interface is first order.
const CROSSED_TOL: f64 = 0.035;
/// The ideal-contact run (one continuum, no entry) within 1 % of the exact heat crossed (measured -0.6 % at 8
/// particles per diffusion length; tests/thermal.rs checks its temperatures).
const IDEAL_TOL: f64 = 0.01;

// ---------------------------------------------------------------------------------------------------------------
// GPU against the f64 twins.

#[test]
fn thermal_contact_passes_match_twin() {
    let ctx = gpu();
    let dx = 1e-6;
    let mut pos = lattice([9, 6, 6], dx, [0.0; 3]);
    jitter(&mut pos, 0.2 * dx, 7);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let n = pos.len();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Three bodies along x: 0 | 1 | 2. Bodies 0 and 1 meet through h = 2e6 W/(m^2 K), 1 and 2 through h = 0
    // (adiabatic), 0 and 2 are in ideal contact (they do not touch, but the table must say so).
    let body: Vec<u32> = pos
        .iter()
        .map(|p| ((p[0] / dx + 0.5) as u32 / 3).min(2))
        .collect();
    let nb = 3;
    let mut table = vec![splat::contact::CONTINUUM; nb * nb];
    table[1] = 2e6;
    table[nb] = 2e6;
    table[nb + 2] = 0.0;
    table[2 * nb + 1] = 0.0;
    // Conductivity jump 4 between the materials; no phase change in reach.
    let base = steel_gpu_material();
    let mats = [
        splat::gpu::layout::GpuMaterial {
            melting_temperature: 1e4,
            ..base
        },
        splat::gpu::layout::GpuMaterial {
            conductivity: 7.0,
            heat_capacity: 700.0,
            melting_temperature: 1e4,
            ..base
        },
    ];
    let material: Vec<u32> = (0..n).map(|i| (i % 3 == 0) as u32).collect();
    let h0: Vec<f64> = (0..n)
        .map(|i| {
            let cp = mats[material[i] as usize].heat_capacity as f64;
            cp * (300.0
                + 400.0 * body[i] as f64
                + 50.0 * pos[i][1] / dx
                + rng.gen_range(-20.0..20.0))
        })
        .collect();
    let state = ParticleState {
        pos: pf.clone(),
        vel: vec![[0.0; 3]; n],
        mass: vec![(RHO * dx * dx * dx) as f32; n],
        rho: vec![RHO as f32; n],
        pword: (0..n)
            .map(|i| pword::pack(material[i], false, false, body[i]))
            .collect(),
        heat: h0.iter().map(|h| *h as f32).collect(),
    };
    let features = Features {
        heat: true,
        conduction: ConductionForm::AdjointResidual,
        thermal_contacts: true,
        ..Default::default()
    };
    assert!(
        !features.fused_heat(),
        "thermal contacts keep the separate heat passes"
    );
    let physics = PhysicsConfig {
        contact_table: table.clone(),
        ..PhysicsConfig::default()
    };
    let cfg = config(1.2 * dx);
    let mut e =
        splat::gpu::Engine::with_state(ctx, &cfg, &physics, features, &state, &mats).unwrap();
    e.run(&[Stage::Search, Stage::Correction]).unwrap();
    e.write_step(&GpuStep {
        dt: 1e-12,
        ..Default::default()
    });
    e.run(&[Stage::Heat]).unwrap();
    let ops = gpu_operands(&e);
    let h_in: Vec<f64> = h0.iter().map(|h| *h as f32 as f64).collect();
    let t_twin = temperature(&mats, &material, &h_in);
    let no_geom = vec![[0.0; 4]; n];
    let contacts = Contacts {
        body: &body,
        table: &table,
        geom: &no_geom,
    };
    let ct = correction_thermal(
        &p64,
        &ops.vol,
        &ops.nbrs,
        cfg.h,
        cfg.kernel,
        cfg.condition_threshold,
        &contacts,
        &t_twin,
        &material
            .iter()
            .map(|m| mats[*m as usize].conductivity as f64)
            .collect::<Vec<_>>(),
        &ops.b,
    );
    let corr: Vec<_> = ct.iter().map(|c| c.correction).collect();
    let tgrad_twin: Vec<[f64; 4]> = ct.iter().map(|c| c.tgrad).collect();
    let geom: Vec<[f64; 4]> = ct.iter().map(|c| c.geom).collect();
    let geom_gpu = e.field::<4>("contact_geom").unwrap();
    let k_scale = geom.iter().fold(0.0f64, |m, g| m.max(g[0]));
    let mut across = 0;
    for i in 0..n {
        assert_close(
            "contact_geom.kappa",
            i,
            geom_gpu[i][0] as f64,
            geom[i][0],
            1e-4 * k_scale,
            1e-4,
        );
        for k in 1..4 {
            assert_close(
                "contact_geom.n",
                i,
                geom_gpu[i][k] as f64,
                geom[i][k],
                1e-4,
                1e-4,
            );
        }
        across += (geom[i][0] > 0.0) as usize;
    }
    assert!(across > 0);
    let contacts = Contacts {
        geom: &geom,
        ..contacts
    };
    // The heat operators' B differs from the mechanics' B at the interfaces and agrees with it elsewhere.
    let bt_gpu = e.field::<16>("bmat_t").unwrap();
    let b_mech = &ops.b;
    let (mut differ, mut same) = (0, 0);
    for i in 0..n {
        let bt = splat::reference::mat4_from_gpu(&bt_gpu[i]);
        let scale = corr[i]
            .b
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for r in 0..4 {
            for c in 0..4 {
                assert_close("bmat_t", i, bt[r][c], corr[i].b[r][c], 1e-4 * scale, 1e-4);
            }
        }
        let gap = (0..4)
            .flat_map(|r| (0..4).map(move |c| (r, c)))
            .map(|(r, c)| (bt[r][c] - b_mech[i][r][c]).abs())
            .fold(0.0, f64::max);
        if gap > 1e-3 * scale {
            differ += 1;
        } else {
            same += 1;
        }
    }
    println!("bmat_t: {differ} particles differ from the mechanics' B (interfaces), {same} agree");
    assert!(differ > 0 && same > 0);
    let tgrad_gpu = e.field::<4>("tgrad").unwrap();
    let g_scale = tgrad_twin
        .iter()
        .flat_map(|g| g[1..].iter())
        .fold(0.0f64, |m, g| m.max(g.abs()));
    for i in 0..n {
        for k in 1..4 {
            assert_close(
                "tgrad",
                i,
                tgrad_gpu[i][k] as f64,
                tgrad_twin[i][k],
                1e-4 * g_scale,
                1e-4,
            );
        }
    }
    let b_t: Vec<_> = corr.iter().map(|c| c.b).collect();
    let inp = OperatorInputs {
        pos: &p64,
        vol: &ops.vol,
        nbrs: &ops.nbrs,
        b: &b_t,
        h: cfg.h,
        kernel: cfg.kernel,
    };
    let lam: Vec<f64> = material
        .iter()
        .map(|m| mats[*m as usize].conductivity as f64)
        .collect();
    let c = Conduction {
        form: ConductionForm::AdjointResidual,
        residual_coeff: 0.3,
        pairwise_eta2: 0.01,
    };
    let gt: Vec<[f64; 3]> = tgrad_twin.iter().map(|g| [g[1], g[2], g[3]]).collect();
    let rate_twin = heat_rate(&inp, &c, &lam, &t_twin, &gt, Some(&contacts));
    let rate_gpu = e.field::<1>("heat_rate").unwrap();
    let scale = rate_twin.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    for i in 0..n {
        let err = (rate_gpu[i][0] as f64 - rate_twin[i]).abs() / scale;
        assert!(
            err < RATE_TOL,
            "heat_rate[{i}] gpu {} twin {} ({err:.2e} of the largest)",
            rate_gpu[i][0],
            rate_twin[i]
        );
    }
    // The adiabatic contact (h = 0) passes no heat: the rate of body 2 sums to its internal conduction only,
    // zero overall; body 0 and 1 exchange heat with each other and nothing else.
    let body_rate =
        |b: u32| -> f64 { (0..n).filter(|i| body[*i] == b).map(|i| rate_twin[i]).sum() };
    let (r0, r1, r2) = (body_rate(0), body_rate(1), body_rate(2));
    println!("body rates (twin): {r0:.4e} {r1:.4e} {r2:.4e} W (largest particle rate {scale:.3e})");
    assert!(
        r2.abs() < 1e-9 * scale * n as f64,
        "adiabatic contact leaks {r2:e} W"
    );
    assert!((r0 + r1).abs() < 1e-9 * scale * n as f64 && r0 > 0.0);
}

// ---------------------------------------------------------------------------------------------------------------
// Two semi-infinite bodies joined through a contact conductance (the exact solution of src/contact.rs).

/// A heat-only column along x, `nyz` x `nyz` particles across: body "a" on [-half, 0] at `t1`, body "b" on
/// [0, half] at `t2`, joined through `conductance` (None: ideal contact, no entry); as TOML.
fn column_text(dx: f64, half: f64, t1: f64, t2: f64, conductance: Option<f64>) -> String {
    column_text_with(dx, half, t1, t2, conductance, None)
}

/// [`column_text`] with a contact `mechanics` ("frictionless", "friction"; None: bonded, and no entry
/// without a conductance).
fn column_text_with(
    dx: f64,
    half: f64,
    t1: f64,
    t2: f64,
    conductance: Option<f64>,
    mechanics: Option<&str>,
) -> String {
    let nyz = 4;
    let w = nyz as f64 * dx;
    let h_line = conductance.map_or(String::new(), |h| format!("conductance = {h:e}\n"));
    let contact = match (conductance, mechanics) {
        (None, None) => String::new(),
        (_, None) => format!("[[contacts]]\nbodies = [\"a\", \"b\"]\n{h_line}"),
        (_, Some(m)) => {
            format!("[[contacts]]\nbodies = [\"a\", \"b\"]\nmechanics = \"{m}\"\n{h_line}")
        }
    };
    format!(
        "name = \"contact_column\"\n[discretisation]\ndx = {dx:e}\n[mechanics]\nenabled = false\n\
         [run]\nreadback_interval = 50\n[output]\nframes = false\nsnapshots = false\n\
         [materials.steel]\ndensity = {RHO}\nyoungs_modulus = 200e9\nshear_modulus = 70e9\nviscosity = 0.0\nconductivity = {LAMBDA}\n\
         heat_capacity = {CP}\nmelting_temperature = 1e4\nlatent_heat = 0.0\n\
         [[bodies]]\nname = \"a\"\nshape = \"box\"\nmin = [{xa:e}, 0.0, 0.0]\nmax = [0.0, {w:e}, {w:e}]\n\
         material = \"steel\"\ntemperature = {t1}\n\
         [[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [{half:e}, {w:e}, {w:e}]\n\
         material = \"steel\"\ntemperature = {t2}\n{contact}",
        xa = -half,
    )
}

/// The heat (J/m^2) that body "b" (x > 0) has gained at the end of a run to `t_end`, and the time reached.
fn crossed(dx: f64, half: f64, conductance: Option<f64>, t_end: f64) -> (f64, f64) {
    crossed_with(dx, half, conductance, None, t_end)
}

/// [`crossed`] with a contact `mechanics` ([`column_text_with`]).
fn crossed_with(
    dx: f64,
    half: f64,
    conductance: Option<f64>,
    mechanics: Option<&str>,
    t_end: f64,
) -> (f64, f64) {
    let (t1, t2) = (1000.0, 0.0);
    let scene = scene_from(&column_text_with(dx, half, t1, t2, conductance, mechanics));
    let mut sim = Simulation::new(gpu(), scene).unwrap();
    let s = sim.advance_to(t_end, |_| {}).unwrap();
    let (temp, _) = s.phase(&sim.materials, sim.features.dissipation_heating);
    let area = (4.0 * dx) * (4.0 * dx);
    let mut q = 0.0;
    for i in 0..s.len() {
        if s.pos[i][0] > 0.0 {
            q += s.mass[i] as f64 * CP * (temp[i] as f64 - t2);
        }
    }
    (q / area, s.step.time())
}

/// Each row (a^2 t, errors at dx and dx / 2) is within [`CROSSED_TOL`] at the finer spacing, and its error falls
/// when dx halves; prints the observed order.
fn assert_crossed_converges(rows: &[(String, Vec<f64>)]) {
    for (x, errs) in rows {
        assert!(
            errs[1].abs() < CROSSED_TOL,
            "a^2 t = {x}: heat crossed off by {:.2} % at the finer spacing",
            100.0 * errs[1]
        );
        assert!(
            errs[1].abs() < errs[0].abs(),
            "a^2 t = {x}: the error must fall when dx halves ({errs:?})"
        );
        println!(
            "a^2 t = {x}: observed order {:.2}",
            (errs[0].abs() / errs[1].abs()).log2()
        );
    }
}

#[test]
fn heat_crossed_through_a_contact_conductance_matches_the_exact_solution() {
    let e = (LAMBDA * RHO * CP).sqrt();
    let alpha = LAMBDA / (RHO * CP);
    // The run's end: diffusion length 2 sqrt(alpha t) = 8 um; each body 4 diffusion lengths deep.
    let dx0: f64 = 1e-6;
    let t_end = (4.0 * dx0).powi(2) / alpha;
    let half = 32.0 * dx0;
    // Conductances spanning the regimes: a^2 t = (2 h / e)^2 t from 0.1 (the resistance dominates) to 100
    // (near ideal).
    let a2t: [f64; 4] = [0.1, 1.0, 10.0, 100.0];
    let mut rows = Vec::new();
    for &x in &a2t {
        let h = (x / t_end).sqrt() * e / 2.0;
        let mut errs = Vec::new();
        for k in 0..2 {
            let dx = dx0 / 2f64.powi(k);
            let (q, t) = crossed(dx, half, Some(h), t_end);
            let exact = heat_crossed_exact(1000.0, 0.0, h, e, e, t);
            let err = q / exact - 1.0;
            println!(
                "h = {h:.3e} W/(m^2 K) (a^2 t = {x}): dx = {:.2} um, Q = {q:.5e} J/m^2, exact {exact:.5e}, \
                 error {:+.3} %",
                dx * 1e6,
                100.0 * err
            );
            errs.push(err);
        }
        rows.push((format!("{x}"), errs));
    }
    assert_crossed_converges(&rows);
    // The ideal limit: a huge conductance gives the exact ideal-contact heat 2 dT e1 e2 / (e1 + e2) sqrt(t / pi)
    // as closely as the finite ones give theirs, and the ideal-contact run (no entry) gives it within 1 %.
    let dx = dx0 / 2.0;
    let (q_inf, t) = crossed(dx, half, Some(1e13), t_end);
    let (q_ideal, _) = crossed(dx, half, None, t_end);
    let exact_ideal = 1000.0 * e * (t / std::f64::consts::PI).sqrt();
    println!(
        "ideal limit at dx = {:.2} um: h = 1e13 gives {q_inf:.5e} J/m^2 ({:+.3} %), ideal contact {q_ideal:.5e} \
         ({:+.3} %), exact {exact_ideal:.5e}",
        dx * 1e6,
        100.0 * (q_inf / exact_ideal - 1.0),
        100.0 * (q_ideal / exact_ideal - 1.0)
    );
    assert!((q_inf / exact_ideal - 1.0).abs() < CROSSED_TOL);
    assert!((q_ideal / exact_ideal - 1.0).abs() < IDEAL_TOL);
}

/// The contact heat pass against its f64 twin (src/reference/contact.rs): the area shares and the rate across a
/// separating contact, per element, on the column at its first evaluation (each body at one temperature, so the
/// bodies' own conduction adds nothing but rounding).
#[test]
fn contact_heat_matches_twin() {
    let dx = 1e-6;
    let text = column_text_with(dx, 8.0 * dx, 1000.0, 0.0, Some(1e7), Some("frictionless"));
    let scene = scene_from(&text);
    let sim = Simulation::new(gpu(), scene.clone()).unwrap();
    let s = sim.read_state().unwrap();
    let e = &sim.engine;
    let pos: Vec<[f64; 3]> = s
        .pos
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let n = pos.len();
    let body: Vec<u32> = s.pword.iter().map(|w| w >> pword::BODY_SHIFT).collect();
    let table = splat::contact::mechanics_table(&scene).unwrap();
    let zero = vec![[0.0; 3]; n];
    let mass: Vec<f64> = s.mass.iter().map(|m| *m as f64).collect();
    let inp = splat::reference::contact::ContactInputs {
        pos: &pos,
        vel: &zero,
        mass: &mass,
        rho0: &vec![RHO; n],
        body: &body,
        table: &table,
        n_bodies: 2,
        h: scene.smoothing_length(),
        kernel: scene.discretisation.kernel,
    };
    let phi = splat::reference::contact::contact_field(&inp);
    let kappa = splat::reference::contact::contact_kappa(&inp, &phi);
    let k_gpu = e.field::<1>("contact_kappa").unwrap();
    let k_scale = kappa.iter().fold(0.0f64, |m, k| m.max(*k));
    for i in 0..n {
        assert_close(
            "kappa",
            i,
            k_gpu[i][0] as f64,
            kappa[i],
            1e-4 * k_scale,
            1e-4,
        );
    }
    let temp: Vec<f64> = e
        .field::<1>("temp")
        .unwrap()
        .iter()
        .map(|t| t[0] as f64)
        .collect();
    let rate = splat::reference::contact::contact_heat(&inp, &phi, &kappa, &temp, &vec![LAMBDA; n]);
    let r_gpu = e.field::<1>("heat_rate").unwrap();
    let r_scale = rate.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let (mut total, mut across) = (0.0, 0);
    for i in 0..n {
        assert_close(
            "heat_rate",
            i,
            r_gpu[i][0] as f64,
            rate[i],
            1e-4 * r_scale,
            1e-4,
        );
        total += r_gpu[i][0] as f64;
        across += (rate[i] != 0.0) as usize;
    }
    println!("{across} particles exchange heat across the contact; net rate {total:.3e} W of {r_scale:.3e}");
    assert!(across > 0 && r_scale > 0.0);
    assert!(
        total.abs() < 1e-5 * r_scale * n as f64,
        "heat is moved, never made: {total}"
    );
}

/// Heat across a separating (frictionless) contact: the same column, the two bodies separate media for every
/// operator, heat crossing through the contact field's pair flux alone (src/contact.rs), against the exact
/// solution with a contact conductance and in the ideal limit (no `conductance`), at two spacings.
#[test]
fn heat_crossed_through_a_separating_contact_matches_the_exact_solution() {
    let e = (LAMBDA * RHO * CP).sqrt();
    let alpha = LAMBDA / (RHO * CP);
    let dx0: f64 = 1e-6;
    let t_end = (4.0 * dx0).powi(2) / alpha;
    let half = 32.0 * dx0;
    let exact_ideal = |t: f64| 1000.0 * e * (t / std::f64::consts::PI).sqrt();
    let mut rows = Vec::new();
    for x in [Some(0.1), Some(10.0), None] {
        let h = x.map(|x: f64| (x / t_end).sqrt() * e / 2.0);
        let mut errs = Vec::new();
        for k in 0..2 {
            let dx = dx0 / 2f64.powi(k);
            let (q, t) = crossed_with(dx, half, h, Some("frictionless"), t_end);
            let exact = h.map_or(exact_ideal(t), |h| {
                heat_crossed_exact(1000.0, 0.0, h, e, e, t)
            });
            let err = q / exact - 1.0;
            println!(
                "separating contact, h = {h:?} W/(m^2 K) (a^2 t = {x:?}): dx = {:.2} um, Q = {q:.5e} J/m^2, \
                 exact {exact:.5e}, error {:+.3} %",
                dx * 1e6,
                100.0 * err
            );
            errs.push(err);
        }
        rows.push((format!("{x:?}"), errs));
    }
    assert_crossed_converges(&rows);
}

// ---------------------------------------------------------------------------------------------------------------
// The schema: every bad entry is refused with its key named.

#[test]
fn bad_contact_entries_name_their_key() {
    let text = column_text(1e-6, 4e-6, 100.0, 0.0, None);
    let cases = [
        (
            "bodies = [\"a\", \"c\"]\nconductance = 1e6",
            "contacts[0].bodies",
            "no body named \"c\"",
        ),
        (
            "bodies = [\"a\", \"a\"]\nconductance = 1e6",
            "contacts[0].bodies",
            "two different bodies",
        ),
        (
            "bodies = [\"a\", \"b\"]\nconductance = -1.0",
            "contacts[0].conductance",
            ">= 0",
        ),
        (
            "bodies = [\"a\", \"b\"]\nmechanics = \"friction\"\nconductance = 0.0",
            "contacts[0].friction_coefficient",
            "needs its Coulomb coefficient",
        ),
        (
            "bodies = [\"a\", \"b\"]\nmechanics = \"friction\"\nfriction_coefficient = -0.1\nconductance = 0.0",
            "contacts[0].friction_coefficient",
            ">= 0",
        ),
        (
            "bodies = [\"a\", \"b\"]\nmechanics = \"frictionless\"\nfriction_coefficient = 0.2\nconductance = 0.0",
            "contacts[0].friction_coefficient",
            "no friction coefficient",
        ),
        (
            "bodies = [\"a\", \"b\"]\nmechanics = \"frictionless\"\nseparation = false\nconductance = 0.0",
            "contacts[0].separation",
            "not implemented yet",
        ),
        (
            "bodies = [\"a\", \"b\"]\nmechanics = \"frictionless\"\nstiffness = 0.0\nconductance = 0.0",
            "contacts[0].stiffness",
            "> 0",
        ),
        (
            "bodies = [\"a\", \"b\"]\nslip_speed = 1e-3",
            "contacts[0].slip_speed",
            "only a separating",
        ),
        (
            "bodies = [\"a\", \"b\"]\nfriction_coefficient = 0.3",
            "contacts[0].friction_coefficient",
            "friction",
        ),
        (
            "bodies = [\"a\", \"b\"]\nseparation = true",
            "contacts[0].separation",
            "cannot separate",
        ),
        (
            "bodies = [\"a\", \"b\"]\ncolour = 1",
            "contacts[0]",
            "colour",
        ),
    ];
    for (entry, key, what) in cases {
        let scene = format!("{text}\n[[contacts]]\n{entry}\n");
        let err = splat::scene::Scene::from_toml_str(&scene)
            .expect_err(entry)
            .to_string();
        assert!(err.contains(key) && err.contains(what), "{entry}: {err}");
    }
    let twice = format!(
        "{text}\n[[contacts]]\nbodies = [\"a\", \"b\"]\nconductance = 1e6\n[[contacts]]\nbodies = [\"b\", \"a\"]\n"
    );
    let err = splat::scene::Scene::from_toml_str(&twice)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("contacts[1].bodies") && err.contains("already has an entry"),
        "{err}"
    );
    // Heat off: a conductance has nothing to act on.
    let cold = text.replace("temperature = 100", "temperature = 0");
    let scene = format!("{cold}\n[[contacts]]\nbodies = [\"a\", \"b\"]\nconductance = 1e6\n");
    let err = splat::scene::Scene::from_toml_str(&scene)
        .unwrap_err()
        .to_string();
    assert!(err.contains("heat conduction"), "{err}");
}
