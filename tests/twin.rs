//! GPU passes against their f64 CPU twins, per element: T, condition number and path, B, G and A.
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat::physics::{artificial_viscosity, Switches};
use splat::reference::correction::correction;
use splat::reference::operators::{
    adjoint_tensor, adjoint_vector, grad_scalar, grad_vector, OperatorInputs,
};
use splat::reference::{mat4_from_gpu, Mat4};

/// Relative tolerance on T (a sum of ~60 f32 products): 1e-5.
const T_RTOL: f64 = 1e-5;
/// B, G and A inherit the f32 rounding of T amplified by the condition number (<= 20): 1e-4 of the particle's
/// largest entry.
const DERIVED_TOL: f64 = 1e-4;
/// Relative tolerance on the condition number (Jacobi in f32).
const COND_RTOL: f64 = 1e-3;
/// Particles whose twin condition number is this close (relative) to the threshold may take either path.
const PATH_AMBIGUITY_REL: f64 = 1e-2;

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn gpu_matches_f64_twin_per_element() {
    let ctx = gpu();
    let dx = 1.0;
    let mut pos = lattice([8, 8, 8], dx, [0.0; 3]);
    jitter(&mut pos, 0.25 * dx, 17);
    // A few degenerate neighbourhoods so the fallback path is compared too: a lone particle, a pair, a line.
    pos.push([40.0, 0.0, 0.0]);
    pos.push([0.0, 40.0, 0.0]);
    pos.push([0.0, 40.7, 0.0]);
    for k in 0..4 {
        pos.push([-30.0 + k as f64 * 0.8, -30.0, 0.0]);
    }
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let vol: Vec<f32> = (0..pos.len()).map(|_| rng.gen_range(0.7..1.3)).collect();
    let v64: Vec<f64> = vol.iter().map(|v| *v as f64).collect();
    let cfg = config(1.2 * dx);
    let mut e = engine(&ctx, &cfg, &pf, &vol);
    let nb = e.neighbour_lists().unwrap();
    let twin = correction(&p64, &v64, &nb, cfg.h, cfg.kernel, cfg.condition_threshold);
    let t_gpu = e.tmat().unwrap();
    let b_gpu = e.bmat().unwrap();
    let c_gpu = e.condition().unwrap();
    let st = e.read_status().unwrap();
    let n = pos.len();
    let mut fallback_twin = 0;
    let mut compared_paths = 0;
    for i in 0..n {
        let tg = mat4_from_gpu(&t_gpu[i]);
        let tw = &twin[i].t;
        let scale = max_abs(tw.iter().flatten().cloned());
        for r in 0..4 {
            for c in 0..4 {
                assert_close(
                    &format!("T[{r}][{c}]"),
                    i,
                    tg[r][c],
                    tw[r][c],
                    T_RTOL * scale,
                    T_RTOL,
                );
            }
        }
        fallback_twin += twin[i].fallback as u32;
        let near = (twin[i].cond - cfg.condition_threshold).abs()
            < PATH_AMBIGUITY_REL * cfg.condition_threshold;
        let gpu_fallback = !(c_gpu[i] as f64 <= cfg.condition_threshold);
        if near {
            continue;
        }
        compared_paths += 1;
        assert_eq!(
            gpu_fallback, twin[i].fallback,
            "path of particle {i} (twin cond {})",
            twin[i].cond
        );
        if !twin[i].fallback {
            assert_close("cond", i, c_gpu[i] as f64, twin[i].cond, 0.0, COND_RTOL);
        }
        let bg = mat4_from_gpu(&b_gpu[i]);
        let bw: &Mat4 = &twin[i].b;
        let bscale = max_abs(bw.iter().flatten().cloned());
        for r in 0..4 {
            for c in 0..4 {
                assert_close(
                    &format!("B[{r}][{c}]"),
                    i,
                    bg[r][c],
                    bw[r][c],
                    DERIVED_TOL * bscale,
                    DERIVED_TOL,
                );
            }
        }
    }
    assert_eq!(
        st.fallback, fallback_twin,
        "fallback count of the status word vs the twin"
    );
    assert!(
        fallback_twin >= 7,
        "the degenerate particles are on the fallback path"
    );
    println!(
        "{n} particles, {compared_paths} paths compared, {fallback_twin} on the fallback path"
    );

    // Operators on random fields, the twin fed with its own B.
    let b_twin: Vec<Mat4> = twin.iter().map(|c| c.b).collect();
    let inp = OperatorInputs {
        pos: &p64,
        vol: &v64,
        nbrs: &nb,
        b: &b_twin,
        h: cfg.h,
        kernel: cfg.kernel,
    };
    let f: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let v: Vec<[f32; 3]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let s: Vec<[f32; 9]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let f64_ = |x: &[f32]| x.iter().map(|a| *a as f64).collect::<Vec<f64>>();
    let gs = e.grad_scalar(&f).unwrap();
    let gs_t = grad_scalar(&inp, &f64_(&f));
    let gv = e.grad_vector(&v).unwrap();
    let gv_t = grad_vector(
        &inp,
        &v.iter().map(|a| a.map(|x| x as f64)).collect::<Vec<_>>(),
    );
    let av = e.adjoint_vector(&v).unwrap();
    let av_t = adjoint_vector(
        &inp,
        &v.iter().map(|a| a.map(|x| x as f64)).collect::<Vec<_>>(),
    );
    let at = e.adjoint_tensor(&s).unwrap();
    let at_t = adjoint_tensor(
        &inp,
        &s.iter().map(|a| a.map(|x| x as f64)).collect::<Vec<_>>(),
    );
    let sc = |x: f64| DERIVED_TOL * x;
    let s_gs = max_abs(gs_t.iter().flatten().cloned());
    let s_gv = max_abs(gv_t.iter().flatten().cloned());
    let s_av = max_abs(av_t.iter().cloned());
    let s_at = max_abs(at_t.iter().flatten().cloned());
    for i in 0..n {
        for k in 0..4 {
            assert_close(
                &format!("grad_scalar[{k}]"),
                i,
                gs[i][k] as f64,
                gs_t[i][k],
                sc(s_gs),
                DERIVED_TOL,
            );
        }
        for k in 0..9 {
            assert_close(
                &format!("grad_vector[{k}]"),
                i,
                gv[i][k] as f64,
                gv_t[i][k],
                sc(s_gv),
                DERIVED_TOL,
            );
        }
        assert_close(
            "adjoint_vector",
            i,
            av[i] as f64,
            av_t[i],
            sc(s_av),
            DERIVED_TOL,
        );
        for k in 0..3 {
            assert_close(
                &format!("adjoint_tensor[{k}]"),
                i,
                at[i][k] as f64,
                at_t[i][k],
                sc(s_at),
                DERIVED_TOL,
            );
        }
    }
}

/// The fused correction against its twin: B, and in the same loop L = G v and (T, G T), for a mechanics step
/// with heat (the temperature pass runs first; its output is the twin's input).
#[test]
fn correction_grad_matches_twin() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::GpuMaterial;
    use splat::reference::correction::correction_grad;
    let ctx = gpu();
    let dx = 1.0;
    let mut pos = lattice([8, 8, 8], dx, [0.0; 3]);
    jitter(&mut pos, 0.25 * dx, 29);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let n = pos.len();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    // A solid that never melts: T = H / c_p, a smooth field plus noise.
    let mat = GpuMaterial {
        heat_capacity: 2.0,
        melting_temperature: 1e6,
        conductivity: 1.0,
        ..GpuMaterial::unit()
    };
    let state = ParticleState {
        pos: pf.clone(),
        vel: (0..n)
            .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
            .collect(),
        mass: (0..n).map(|_| rng.gen_range(0.7..1.3)).collect(),
        rho: vec![1.0; n],
        pword: vec![0; n],
        heat: (0..n)
            .map(|i| 10.0 * pf[i][0] + 3.0 * pf[i][2] + rng.gen_range(-1.0..1.0))
            .collect(),
    };
    let features = Features {
        heat: true,
        clamped: false,
        ..Default::default()
    };
    assert!(features.fused_heat());
    let cfg = config(1.2 * dx);
    let mut e = splat::gpu::Engine::with_state(
        ctx,
        &cfg,
        &PhysicsConfig::default(),
        features,
        &state,
        &[mat],
    )
    .unwrap();
    e.run(&[Stage::Search, Stage::CorrectionGradients]).unwrap();
    let nb = e.neighbour_lists().unwrap();
    let v64: Vec<f64> = e
        .field::<1>("vol")
        .unwrap()
        .iter()
        .map(|v| v[0] as f64)
        .collect();
    let vel: Vec<[f64; 3]> = state.vel.iter().map(|v| v.map(|x| x as f64)).collect();
    let temp: Vec<f64> = e
        .field::<1>("temp")
        .unwrap()
        .iter()
        .map(|t| t[0] as f64)
        .collect();
    let twin = correction_grad(
        &p64,
        &v64,
        &nb,
        cfg.h,
        cfg.kernel,
        cfg.condition_threshold,
        &vel,
        Some((&temp, &vec![mat.conductivity as f64; n])),
    );
    let b_gpu = e.bmat().unwrap();
    let l_gpu = e.field::<12>("velgrad").unwrap();
    let g_gpu = e.field::<4>("tgrad").unwrap();
    let s_l = max_abs(twin.iter().flat_map(|t| t.velgrad));
    let s_g = max_abs(twin.iter().flat_map(|t| t.scalar.unwrap()[1..].to_vec()));
    for i in 0..n {
        let tw = &twin[i];
        assert!(
            !tw.correction.fallback,
            "a lattice particle on the fallback path"
        );
        let bg = mat4_from_gpu(&b_gpu[i]);
        let bscale = max_abs(tw.correction.b.iter().flatten().cloned());
        for r in 0..4 {
            for c in 0..4 {
                assert_close(
                    &format!("B[{r}][{c}]"),
                    i,
                    bg[r][c],
                    tw.correction.b[r][c],
                    DERIVED_TOL * bscale,
                    DERIVED_TOL,
                );
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                assert_close(
                    &format!("velgrad[{a}][{b}]"),
                    i,
                    l_gpu[i][4 * a + b] as f64,
                    tw.velgrad[3 * a + b],
                    DERIVED_TOL * s_l,
                    DERIVED_TOL,
                );
            }
        }
        let g = tw.scalar.unwrap();
        // T itself beside its gradient (for the force's conduction sum), exactly; (G T) against the largest.
        assert_eq!(
            g_gpu[i][0] as f64, temp[i],
            "tgrad.x of particle {i} is its temperature"
        );
        for k in 1..4 {
            assert_close(
                &format!("(G T)[{}]", k - 1),
                i,
                g_gpu[i][k] as f64,
                g[k],
                DERIVED_TOL * s_g,
                DERIVED_TOL,
            );
        }
    }
    println!("correction_grad twin: {n} particles, |L| scale {s_l:.2e}, |G T| scale {s_g:.2e}");
    assert!(s_l > 0.1 && s_g > 1.0, "the fields have gradients");
}

#[test]
fn cubic_spline_kernel_matches_twin() {
    let ctx = gpu();
    let mut pos = lattice([7, 7, 7], 1.0, [0.0; 3]);
    jitter(&mut pos, 0.2, 4);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let vol = vec![1.0f32; pos.len()];
    let mut cfg = config(1.3);
    cfg.kernel = splat::scene::KernelKind::CubicSpline;
    let mut e = engine(&ctx, &cfg, &pf, &vol);
    let nb = e.neighbour_lists().unwrap();
    let twin = correction(
        &p64,
        &vec![1.0; pos.len()],
        &nb,
        cfg.h,
        cfg.kernel,
        cfg.condition_threshold,
    );
    let t_gpu = e.tmat().unwrap();
    for i in 0..pos.len() {
        let tg = mat4_from_gpu(&t_gpu[i]);
        let scale = max_abs(twin[i].t.iter().flatten().cloned());
        for r in 0..4 {
            for c in 0..4 {
                assert_close(
                    &format!("T[{r}][{c}]"),
                    i,
                    tg[r][c],
                    twin[i].t[r][c],
                    T_RTOL * scale,
                    T_RTOL,
                );
            }
        }
    }
}

/// The material pass against its twin: half steps of solid (Jaumann, radial return with hardening) and liquid
/// (viscous) particles with random velocity gradients and initial deviators.
#[test]
fn material_pass_matches_twin() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    use splat::reference::mechanics::{
        material_book, material_half1, material_half2, MaterialState,
    };
    let n = 64;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let solid = GpuMaterial {
        rho0: 1000.0,
        bulk: 1e6,
        shear: 5e5,
        yield_stress: 2e4,
        hardening: 1e5,
        sound_speed: 41.0,
        melting_temperature: 0.0,
        ..GpuMaterial::unit()
    };
    let liquid = GpuMaterial {
        shear: 0.0,
        yield_stress: f32::MAX,
        hardening: 0.0,
        viscosity: 2.0,
        eos: 1,
        p_floor: -5e3,
        ..solid
    };
    let pos: Vec<[f32; 3]> = (0..n).map(|i| [10.0 * i as f32, 0.0, 0.0]).collect();
    let state = ParticleState {
        pos,
        vel: vec![[0.0; 3]; n],
        mass: vec![1e-3; n],
        rho: (0..n).map(|_| rng.gen_range(990.0..1010.0)).collect(),
        pword: (0..n)
            .map(|i| pword::pack((i % 2) as u32, false, i % 2 == 1, 0))
            .collect(),
        heat: Vec::new(),
    };
    let cfg = config(1.2);
    let features = Features {
        elasticity: true,
        plasticity: true,
        viscosity: true,
        ..Default::default()
    };
    let e = splat::gpu::Engine::with_state(
        gpu(),
        &cfg,
        &PhysicsConfig::default(),
        features,
        &state,
        &[solid, liquid],
    )
    .unwrap();
    let mut e = e;
    let dt = 2e-5;
    let mut l = vec![0.0f32; 12 * n];
    let mut dev = vec![0.0f32; 8 * n];
    let mut twins = Vec::new();
    for i in 0..n {
        let mut li = [[0.0f64; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                let v: f32 = rng.gen_range(-100.0..100.0);
                l[12 * i + 4 * a + b] = v;
                li[a][b] = v as f64;
            }
        }
        let liq = i % 2 == 1;
        let mut s = [[0.0f64; 3]; 3];
        if !liq {
            let d: [f32; 6] = std::array::from_fn(|_| rng.gen_range(-5e3..5e3));
            let tr = (d[0] + d[1] + d[2]) / 3.0;
            let d = [d[0] - tr, d[1] - tr, d[2] - tr, d[3], d[4], d[5]];
            dev[8 * i..8 * i + 6].copy_from_slice(&d);
            let d = d.map(|x| x as f64);
            s = [[d[0], d[3], d[4]], [d[3], d[1], d[5]], [d[4], d[5], d[2]]];
        }
        twins.push((
            MaterialState {
                rho: state.rho[i] as f64,
                mass: 1e-3,
                s,
                eps_p: 0.0,
                energy: [0.0; 4],
                // The GPU assembles sigma from the stored state (s, and the pressure buffer, zero before the
                // first half step): sigma = s - 0 I.
                sigma: s,
                liquid: liq,
            },
            li,
        ));
    }
    e.write_f32("velgrad", &l);
    e.write_f32("dev", &dev);
    e.write_step(&GpuStep {
        dt: dt as f32,
        ..Default::default()
    });
    let steps = 20;
    e.run_repeated(
        &[
            Stage::MaterialHalf1,
            Stage::MaterialHalf2,
            Stage::MaterialBook,
        ],
        steps,
    )
    .unwrap();
    for (st, li) in twins.iter_mut() {
        let m = if st.liquid { &liquid } else { &solid };
        for _ in 0..steps {
            material_half1(st, m, dt, li);
            material_half2(st, m, dt, li);
            material_book(st, m, dt, li);
        }
    }
    let rho = e.field::<1>("rho").unwrap();
    let g_dev = e.field::<8>("dev").unwrap();
    let g_p = e.field::<1>("pressure").unwrap();
    // sigma = s - p I, assembled as the force pass does (WGSL `sigma_rows`).
    let g_sig: Vec<[f32; 12]> = (0..n)
        .map(|i| {
            let (d, p) = (g_dev[i], g_p[i][0]);
            [
                d[0] - p,
                d[3],
                d[4],
                0.0,
                d[3],
                d[1] - p,
                d[5],
                0.0,
                d[4],
                d[5],
                d[2] - p,
                0.0,
            ]
        })
        .collect();
    let g_en = e.field::<4>("energy").unwrap();
    let mut plastic = 0;
    for (i, (st, li)) in twins.iter().enumerate() {
        assert_close("rho", i, rho[i][0] as f64, st.rho, 0.0, 1e-5);
        // The pressure is K (rho/rho0 - 1)-like: an f32 rounding of rho/rho0 (~1e-7) becomes K 1e-7 in sigma,
        // which is large next to the small stresses of this test; allow a few of those roundings.
        let sscale = st
            .sigma
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1.0);
        let p_round = 2e-6 * solid.bulk as f64;
        for a in 0..3 {
            for b in 0..3 {
                let atol = 1e-4 * sscale + p_round;
                assert_close(
                    &format!("sigma[{a}][{b}]"),
                    i,
                    g_sig[i][4 * a + b] as f64,
                    st.sigma[a][b],
                    atol,
                    1e-4,
                );
            }
        }
        assert_close("eps_p", i, g_dev[i][6] as f64, st.eps_p, 1e-7, 1e-3);
        // The booked power inherits that rounding of sigma: p_round |L| dt / rho per step.
        let escale = st
            .energy
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-12);
        let lnorm: f64 = li.iter().flatten().map(|v| v.abs()).sum();
        let e_round = p_round * lnorm * dt * steps as f64 / st.rho;
        for k in 0..3 {
            let atol = 1e-4 * escale + e_round;
            assert_close(
                &format!("energy[{k}]"),
                i,
                g_en[i][k] as f64,
                st.energy[k],
                atol,
                1e-4,
            );
        }
        plastic += (st.eps_p > 0.0) as usize;
    }
    println!("material twin: {n} particles, {plastic} yielded, {steps} steps compared");
    assert!(plastic > 0, "the test must exercise the radial return");
}

/// The force pass against its twin: A sigma with artificial viscosity (Balsara-switched) and the hourglass
/// restraint between never-melted solids of one body.
#[test]
fn force_pass_matches_twin() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    use splat::reference::force::{force, ForceInputs, ForceParams};
    let ctx = gpu();
    let dx = 1e-3;
    let mut pos = lattice([7, 7, 7], dx, [0.0; 3]);
    jitter(&mut pos, 0.2 * dx, 21);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let n = pos.len();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let solid = GpuMaterial {
        rho0: 1000.0,
        bulk: 1e6,
        shear: 5e5,
        yield_stress: 2e4,
        sound_speed: 41.0,
        melting_temperature: 0.0,
        ..GpuMaterial::unit()
    };
    let liquid = GpuMaterial {
        shear: 0.0,
        viscosity: 2.0,
        sound_speed: 33.0,
        ..solid
    };
    let mats = [solid, liquid];
    // Material 1 (liquid) in a third of the particles; solids in two bodies split at x = 3 dx; every fifth
    // solid has melted once and has no reference yet (no hourglass restraint).
    let liq: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
    let melted: Vec<bool> = (0..n).map(|i| liq[i] || i % 5 == 0).collect();
    let body: Vec<u32> = (0..n).map(|i| (pos[i][0] > 3.0 * dx) as u32).collect();
    let mass: Vec<f32> = (0..n).map(|_| rng.gen_range(0.9e-6..1.1e-6)).collect();
    let rho: Vec<f32> = (0..n).map(|_| rng.gen_range(990.0..1010.0)).collect();
    let state = ParticleState {
        pos: pf.clone(),
        vel: vec![[0.0; 3]; n],
        mass: mass.clone(),
        rho: rho.clone(),
        pword: (0..n)
            .map(|i| {
                (pword::pack(liq[i] as u32, false, liq[i], body[i])
                    | if melted[i] { pword::MELTED } else { 0 })
                    & if melted[i] { !pword::REFERENCED } else { !0 }
            })
            .collect(),
        heat: Vec::new(),
    };
    let hourglass = 0.5;
    let features = Features {
        elasticity: true,
        plasticity: true,
        viscosity: true,
        models: Switches::default()
            .with(&artificial_viscosity::MODEL, artificial_viscosity::on(true)),
        hourglass,
        ..Default::default()
    };
    let physics = PhysicsConfig {
        mechanics: {
            let m = splat::scene::Mechanics::default();
            let models = artificial_viscosity::with_coefficients(m.models.clone(), 1.0, 2.0);
            splat::scene::Mechanics { models, ..m }
        },
        gravity: [0.0, 0.0, -9.81],
        ..PhysicsConfig::default()
    };
    let cfg = config(1.2 * dx);
    let mut e =
        splat::gpu::Engine::with_state(ctx, &cfg, &physics, features, &state, &mats).unwrap();
    e.run(&[Stage::Search, Stage::Correction]).unwrap();
    // Random fields, in caller order, then written in slot order.
    let sym = |rng: &mut ChaCha8Rng, amp: f64| {
        let v: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-amp..amp));
        [[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]]
    };
    let f32r = |x: f64| x as f32 as f64;
    // The force pass assembles sigma = s - p I from the deviator and the pressure (WGSL `sigma_rows`, in f32).
    let pressure: Vec<f32> = (0..n).map(|_| rng.gen_range(-1e4..1e4) as f32).collect();
    let dev: Vec<[[f64; 3]; 3]> = (0..n)
        .map(|_| {
            let mut s = sym(&mut rng, 1e3);
            let tr = (s[0][0] + s[1][1] + s[2][2]) / 3.0;
            for k in 0..3 {
                s[k][k] -= tr;
            }
            s.map(|r| r.map(f32r))
        })
        .collect();
    let sigma: Vec<[[f64; 3]; 3]> = (0..n)
        .map(|i| {
            let mut m = dev[i];
            for k in 0..3 {
                m[k][k] = (dev[i][k][k] as f32 - pressure[i]) as f64;
            }
            m
        })
        .collect();
    let vel: Vec<[f64; 3]> = (0..n)
        .map(|_| std::array::from_fn(|_| f32r(rng.gen_range(-1.0..1.0))))
        .collect();
    let refpos: Vec<[f64; 3]> = (0..n)
        .map(|i| std::array::from_fn(|k| f32r(p64[i][k] + rng.gen_range(-0.05..0.05) * dx)))
        .collect();
    let defgrad: Vec<[[f64; 3]; 3]> = (0..n)
        .map(|_| {
            let mut f = [[0.0; 3]; 3];
            for r in 0..3 {
                for c in 0..3 {
                    f[r][c] = f32r(if r == c { 1.0 } else { 0.0 } + rng.gen_range(-0.02..0.02));
                }
            }
            f
        })
        .collect();
    let order = e.order().to_vec();
    let rows12 = |m: &[[f64; 3]; 3]| -> [f32; 12] {
        std::array::from_fn(|k| {
            if k % 4 == 3 {
                0.0
            } else {
                m[k / 4][k % 4] as f32
            }
        })
    };
    let mut b_pressure = vec![0.0f32; n];
    let mut b_vel = vec![0.0f32; 4 * n];
    let mut b_dev = vec![0.0f32; 8 * n];
    let mut b_ref = vec![0.0f32; 4 * n];
    let mut b_def = vec![0.0f32; 12 * n];
    for (slot, id) in order.iter().enumerate() {
        let i = *id as usize;
        b_pressure[slot] = pressure[i];
        b_def[12 * slot..12 * slot + 12].copy_from_slice(&rows12(&defgrad[i]));
        for k in 0..3 {
            b_vel[4 * slot + k] = vel[i][k] as f32;
            b_ref[4 * slot + k] = refpos[i][k] as f32;
        }
        let s = &dev[i];
        let d = [
            s[0][0], s[1][1], s[2][2], s[0][1], s[0][2], s[1][2], 0.0, 0.0,
        ];
        for k in 0..8 {
            b_dev[8 * slot + k] = d[k] as f32;
        }
    }
    e.write_f32("pressure", &b_pressure);
    e.write_f32("vel", &b_vel);
    e.write_f32("dev", &b_dev);
    e.write_f32("refpos", &b_ref);
    e.write_f32("defgrad", &b_def);
    e.write_f32("energy", &vec![0.0f32; 4 * n]);
    let dt = 1e-5;
    e.write_step(&GpuStep {
        dt: dt as f32,
        ..Default::default()
    });
    e.run(&[Stage::Force]).unwrap();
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
    let m64: Vec<f64> = mass.iter().map(|m| *m as f64).collect();
    let r64: Vec<f64> = rho.iter().map(|r| *r as f64).collect();
    let cs: Vec<f64> = liq
        .iter()
        .map(|l| mats[*l as usize].sound_speed as f64)
        .collect();
    let gs: Vec<f64> = liq.iter().map(|l| mats[*l as usize].shear as f64).collect();
    let fi = ForceInputs {
        sigma: &sigma,
        vel: &vel,
        mass: &m64,
        rho: &r64,
        liquid: &liq,
        unreferenced: &melted,
        body: &body,
        dev: &dev,
        refpos: &refpos,
        defgrad: &defgrad,
        sound_speed: &cs,
        shear: &gs,
    };
    let fp = ForceParams {
        gravity: [0.0, 0.0, -9.81],
        av: true,
        av_switch: true,
        av_alpha: 1.0,
        av_beta: 2.0,
        av_eta2: artificial_viscosity::eta2(&physics.mechanics.models),
        av_compression_only: artificial_viscosity::compression_only(&physics.mechanics.models),
        hourglass: hourglass as f64,
    };
    let twin = force(&inp, &fi, &fp);
    let acc = e.field::<4>("acc").unwrap();
    let fav = e.field::<4>("f_av").unwrap();
    let fhg = e.field::<4>("f_hg").unwrap();
    let l_gpu = e.field::<12>("velgrad").unwrap();
    let scale = |v: &dyn Fn(usize) -> [f64; 3]| {
        (0..n).fold(0.0f64, |m, i| v(i).iter().fold(m, |m, x| m.max(x.abs())))
    };
    let s_acc = scale(&|i| twin[i].acc);
    let s_av = scale(&|i| twin[i].f_av);
    let s_hg = scale(&|i| twin[i].f_hg);
    let s_l = (0..n).fold(0.0f64, |m, i| {
        twin[i]
            .velgrad
            .iter()
            .flatten()
            .fold(m, |m, x| m.max(x.abs()))
    });
    let mut hg_pairs = 0;
    for i in 0..n {
        for k in 0..3 {
            assert_close(
                "acc",
                i,
                acc[i][k] as f64,
                twin[i].acc[k],
                1e-4 * s_acc,
                1e-4,
            );
            assert_close(
                "f_av",
                i,
                fav[i][k] as f64,
                twin[i].f_av[k],
                1e-4 * s_av,
                1e-4,
            );
            assert_close(
                "f_hg",
                i,
                fhg[i][k] as f64,
                twin[i].f_hg[k],
                1e-4 * s_hg,
                1e-4,
            );
        }
        for r in 0..3 {
            for c in 0..3 {
                assert_close(
                    &format!("velgrad[{r}][{c}]"),
                    i,
                    l_gpu[i][4 * r + c] as f64,
                    twin[i].velgrad[r][c],
                    1e-4 * s_l,
                    1e-4,
                );
            }
        }
        if twin[i].f_hg != [0.0; 3] {
            hg_pairs += 1;
        }
    }
    println!(
        "force twin: {n} particles; scales acc {s_acc:.2e}, f_av {s_av:.2e}, f_hg {s_hg:.2e} ({hg_pairs} restrained)"
    );
    assert!(
        s_av > 0.0 && s_hg > 0.0 && s_l > 0.0,
        "every term exercised"
    );
}

/// The integrator against its twin: kick, drift (with a shift), kick and the time-step control, for free and
/// clamped, solid and liquid particles.
#[test]
fn integrate_pass_matches_twin() {
    use splat::gpu::engine::{ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    use splat::reference::integrate::{
        drift, kick1, kick2, step_advance, Cfl, Particle, StepRecord,
    };
    let n = 200;
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let base = GpuMaterial {
        rho0: 1000.0,
        bulk: 1e6,
        shear: 5e5,
        sound_speed: 41.0,
        melting_temperature: 0.0,
        ..GpuMaterial::unit()
    };
    let mats = [
        base,
        GpuMaterial {
            shear: 0.0,
            viscosity: 50.0,
            sound_speed: 30.0,
            ..base
        },
    ];
    let r3 = |rng: &mut ChaCha8Rng, a: f64| -> [f64; 3] {
        std::array::from_fn(|_| rng.gen_range(-a..a) as f32 as f64)
    };
    let mut parts: Vec<Particle> = (0..n)
        .map(|i| {
            let liquid = i % 3 == 0;
            let m = &mats[liquid as usize];
            Particle {
                pos: r3(&mut rng, 0.05),
                vel: r3(&mut rng, 2.0),
                acc: r3(&mut rng, 5e3),
                f_av: r3(&mut rng, 1e-3),
                f_hg: r3(&mut rng, 1e-3),
                shift: r3(&mut rng, 1e-5),
                mass: rng.gen_range(0.9e-3..1.1e-3) as f32 as f64,
                rho: rng.gen_range(990.0..1010.0) as f32 as f64,
                fixed: i % 7 == 0,
                liquid,
                sound_speed: m.sound_speed as f64,
                viscosity: m.viscosity as f64,
                ..Default::default()
            }
        })
        .collect();
    let f3 = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
    let state = ParticleState {
        pos: parts.iter().map(|p| f3(p.pos)).collect(),
        vel: parts.iter().map(|p| f3(p.vel)).collect(),
        mass: parts.iter().map(|p| p.mass as f32).collect(),
        rho: parts.iter().map(|p| p.rho as f32).collect(),
        pword: parts
            .iter()
            .map(|p| pword::pack(p.liquid as u32, p.fixed, p.liquid, 0))
            .collect(),
        heat: Vec::new(),
    };
    let physics = PhysicsConfig::default();
    let cfg = config(0.01);
    let mut e = splat::gpu::Engine::with_state(
        gpu(),
        &cfg,
        &physics,
        // Every optional record on: the kicks book AV and restraint work, the drift adds the shift.
        splat::gpu::engine::Features {
            models: Switches::default().with(
                &artificial_viscosity::MODEL,
                artificial_viscosity::on(false),
            ),
            hourglass: 1.0,
            shifting: 1.0,
            ..Default::default()
        },
        &state,
        &mats,
    )
    .unwrap();
    let v4 = |f: &dyn Fn(&Particle) -> [f64; 3]| -> Vec<f32> {
        parts
            .iter()
            .flat_map(|p| {
                let v = f(p);
                [v[0] as f32, v[1] as f32, v[2] as f32, 0.0]
            })
            .collect()
    };
    e.write_f32("acc", &v4(&|p| p.acc));
    e.write_f32("f_av", &v4(&|p| p.f_av));
    e.write_f32("f_hg", &v4(&|p| p.f_hg));
    e.write_f32("shift", &v4(&|p| p.shift));
    let dt = 1e-6;
    let t_stop = 1.0;
    e.write_step(&GpuStep {
        dt: dt as f32,
        t_stop: t_stop as f32,
        ..Default::default()
    });
    e.reset_status();
    e.run(&[Stage::Kick1, Stage::Drift, Stage::Kick2, Stage::StepAdvance])
        .unwrap();
    let c = Cfl {
        h: cfg.h,
        acoustic: physics.cfl_acoustic,
        force: physics.cfl_force,
        viscous: physics.cfl_viscous,
    };
    let mut cand = f64::MAX;
    for p in parts.iter_mut() {
        kick1(p, dt);
        drift(p, dt);
        cand = cand.min(kick2(p, dt, &c));
    }
    let mut st = StepRecord {
        dt,
        t_stop,
        ..Default::default()
    };
    step_advance(&mut st, cand, physics.dt_growth, 0.0);
    let pos = e.field::<4>("pos").unwrap();
    let vel = e.field::<4>("vel").unwrap();
    let en = e.field::<4>("energy").unwrap();
    let en2 = e.field::<4>("energy2").unwrap();
    let imp = e.field::<4>("impulse").unwrap();
    let aimp = e.field::<4>("ang_impulse").unwrap();
    for (i, p) in parts.iter().enumerate() {
        for k in 0..3 {
            assert_close("pos", i, pos[i][k] as f64, p.pos[k], 1e-9, 1e-6);
            assert_close("vel", i, vel[i][k] as f64, p.vel[k], 1e-6, 1e-6);
            assert_close("impulse", i, imp[i][k] as f64, p.impulse[k], 1e-12, 1e-5);
            assert_close(
                "ang_impulse",
                i,
                aimp[i][k] as f64,
                p.ang_impulse[k],
                1e-13,
                1e-5,
            );
        }
        assert_close("energy.w", i, en[i][3] as f64, p.q_av, 1e-12, 1e-5);
        assert_close("energy2.x", i, en2[i][0] as f64, p.q_hg, 1e-12, 1e-5);
    }
    let g = e.read_step().unwrap();
    assert_close("step.time", 0, g.time(), st.time, 0.0, 1e-6);
    assert_close("step.dt_cfl", 0, g.dt_cfl as f64, st.dt_cfl, 0.0, 1e-5);
    assert_close("step.dt", 0, g.dt as f64, st.dt, 0.0, 1e-5);
    assert_eq!(g.steps, st.steps);
    println!(
        "integrate twin: {n} particles; dt candidate {:.4e} s (twin {:.4e})",
        g.dt_cfl, st.dt_cfl
    );
}

/// The melt's density diffusion and particle shifting against their twins.
#[test]
fn density_diffusion_and_shifting_match_twins() {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::{pword, GpuMaterial, GpuStep};
    use splat::reference::density_diffusion::{density_apply, density_rate};
    use splat::reference::mechanics::eos_pressure;
    use splat::reference::shifting::shift_rate;
    let dx = 1e-3;
    // Big enough for an interior (kernel sum >= 0.9: shifting acts there; at free surfaces only tangentially).
    let mut pos = lattice([9, 9, 9], dx, [0.0; 3]);
    jitter(&mut pos, 0.2 * dx, 41);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let n = pos.len();
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let liquid_m = GpuMaterial {
        rho0: 1000.0,
        bulk: 1e6,
        viscosity: 1.0,
        eos: 1,
        sound_speed: 31.6,
        melting_temperature: 0.0,
        ..GpuMaterial::unit()
    };
    let solid_m = GpuMaterial {
        shear: 5e5,
        sound_speed: 41.0,
        eos: 0,
        ..liquid_m
    };
    let mats = [solid_m, liquid_m];
    let liq: Vec<bool> = (0..n).map(|i| i % 29 != 0).collect();
    let fixed: Vec<bool> = (0..n).map(|i| i % 11 == 0).collect();
    let rho: Vec<f32> = (0..n).map(|_| rng.gen_range(980.0..1020.0)).collect();
    let mass: Vec<f32> = rho.iter().map(|r| r * 1e-9).collect();
    let vel: Vec<[f32; 3]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-3.0..3.0)))
        .collect();
    let state = ParticleState {
        pos: pf.clone(),
        vel: vel.clone(),
        mass: mass.clone(),
        rho: rho.clone(),
        pword: (0..n)
            .map(|i| pword::pack(liq[i] as u32, fixed[i], liq[i], 0))
            .collect(),
        heat: Vec::new(),
    };
    let (delta, coeff) = (0.1, 2.0);
    let features = Features {
        viscosity: true,
        density_diffusion: delta,
        shifting: coeff,
        ..Default::default()
    };
    let cfg = config(1.2 * dx);
    let mut e = splat::gpu::Engine::with_state(
        gpu(),
        &cfg,
        &PhysicsConfig::default(),
        features,
        &state,
        &mats,
    )
    .unwrap();
    e.run(&[Stage::Search, Stage::Correction]).unwrap();
    let dt = 2e-5;
    e.write_step(&GpuStep {
        dt: dt as f32,
        ..Default::default()
    });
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
    // Shifting (before the diffusion changes the volumes).
    e.run(&[Stage::Shift]).unwrap();
    let v64: Vec<[f64; 3]> = vel.iter().map(|v| v.map(|x| x as f64)).collect();
    let shift_twin = shift_rate(&inp, coeff as f64, dt, &v64, &liq, &fixed);
    let shift_gpu = e.field::<4>("shift").unwrap();
    let s_scale = shift_twin
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..n {
        for k in 0..3 {
            assert_close(
                "shift",
                i,
                shift_gpu[i][k] as f64,
                shift_twin[i][k],
                1e-4 * s_scale,
                1e-4,
            );
        }
    }
    // Density diffusion.
    e.run(&[Stage::DensityDiffusion]).unwrap();
    let r64: Vec<f64> = rho.iter().map(|r| *r as f64).collect();
    let grad: Vec<[f64; 3]> = grad_scalar(&inp, &r64)
        .iter()
        .map(|g| [g[1], g[2], g[3]])
        .collect();
    let cs: Vec<f64> = liq
        .iter()
        .map(|l| mats[*l as usize].sound_speed as f64)
        .collect();
    let rate = density_rate(&inp, delta as f64, &r64, &grad, &liq, &cs);
    let g_grad = e.field::<4>("rho_grad").unwrap();
    let g_rate = e.field::<1>("rho_rate").unwrap();
    let g_rho = e.field::<1>("rho").unwrap();
    let g_vol = e.field::<1>("vol").unwrap();
    let g_e2 = e.field::<4>("energy2").unwrap();
    let gscale = grad.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let rscale = rate.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut heat_scale: f64 = 0.0;
    let mut applied = Vec::new();
    for i in 0..n {
        let m = &mats[liq[i] as usize];
        let a = density_apply(
            r64[i],
            mass[i] as f64,
            g_rate[i][0] as f64,
            dt,
            m.rho0 as f64,
            |r| eos_pressure(m, r),
        );
        heat_scale = heat_scale.max(a.2.abs());
        applied.push(a);
    }
    for i in 0..n {
        for k in 0..3 {
            assert_close(
                "rho_grad",
                i,
                g_grad[i][k + 1] as f64,
                grad[i][k],
                1e-4 * gscale,
                1e-4,
            );
        }
        assert_close(
            "rho_rate",
            i,
            g_rate[i][0] as f64,
            rate[i],
            1e-4 * rscale,
            1e-4,
        );
        let (r1, v1, q) = applied[i];
        assert_close("rho", i, g_rho[i][0] as f64, r1, 0.0, 1e-6);
        assert_close("vol", i, g_vol[i][0] as f64, v1, 0.0, 1e-6);
        assert_close(
            "energy2.y",
            i,
            g_e2[i][1] as f64,
            q,
            1e-3 * heat_scale,
            1e-3,
        );
    }
    println!(
        "density diffusion / shifting twins: {n} particles; largest rate {rscale:.3e} kg/m3/s, shift {s_scale:.3e} m, heat {heat_scale:.3e} J/kg"
    );
    assert!(
        rscale > 0.0 && s_scale > 0.0 && heat_scale > 0.0,
        "every term exercised"
    );
}
