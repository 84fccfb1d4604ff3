//! GPU passes against their f64 CPU twins, per element: T, condition number and path, B, G and A.
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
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
    let e = engine(&ctx, &cfg, &pf, &vol);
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
