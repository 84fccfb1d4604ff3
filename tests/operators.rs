//! Analytic tests of the corrected operators on the GPU (docs/method.md section 1, validation.md "Operators").
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat::reference::{kernel::kernel_w4, mat4_from_gpu, mat4_mul_vec};

/// Relative error allowed for quantities that are exact in exact arithmetic, evaluated in f32: ~40 ulps of f32
/// (1.19e-7), to cover sums of ~60 terms at condition numbers up to 8 (validation.md: "~1e-5"; measured worst
/// ~1.1e-6 since the elimination works on the h-scaled matrix; the unscaled elimination gave 1.2e-5 at um scale).
const F32_EXACT_REL: f64 = 5e-6;

/// Particle class on a lattice box of n^3 points: number of coordinates on the outer layer (0 interior, 1 face,
/// 2 edge, 3 corner).
fn class(idx: [usize; 3], n: usize) -> usize {
    idx.iter().filter(|&&k| k == 0 || k == n - 1).count()
}

struct LinearReport {
    worst_value: [f64; 4],
    worst_grad: [f64; 4],
    fallback: usize,
}

/// f = a + b.x on the given points; worst relative errors by class (classes given per particle).
fn linear_field_errors(pos: &[[f64; 3]], classes: &[usize], h: f64, dx: f64) -> LinearReport {
    let ctx = gpu();
    let pf = to_f32(pos);
    let vol = vec![(dx * dx * dx) as f32; pos.len()];
    let mut e = engine(&ctx, &config(h), &pf, &vol);
    let st = e.read_status().unwrap();
    st.check(128).unwrap();
    let cond = e.condition().unwrap();
    let a = 0.7;
    let b = [1.3 / dx, -0.4 / dx, 2.1 / dx];
    let f: Vec<f32> = pf
        .iter()
        .map(|x| (a + b[0] * x[0] as f64 + b[1] * x[1] as f64 + b[2] * x[2] as f64) as f32)
        .collect();
    let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs() as f64));
    let bn = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    let g = e.grad_scalar(&f).unwrap();
    let mut rep = LinearReport {
        worst_value: [0.0; 4],
        worst_grad: [0.0; 4],
        fallback: 0,
    };
    for i in 0..pos.len() {
        if !(cond[i] as f64 <= 20.0) {
            rep.fallback += 1;
            continue;
        }
        let c = classes[i];
        let ev = (g[i][0] as f64 - f[i] as f64).abs() / fmax;
        let eg = ((0..3)
            .map(|k| (g[i][k + 1] as f64 - b[k]).powi(2))
            .sum::<f64>())
        .sqrt()
            / bn;
        rep.worst_value[c] = rep.worst_value[c].max(ev);
        rep.worst_grad[c] = rep.worst_grad[c].max(eg);
    }
    assert_eq!(
        rep.fallback as u32, st.fallback,
        "fallback count in the status word"
    );
    rep
}

fn lattice_case(dx: f64) {
    let n = 10;
    let pos = lattice([n, n, n], dx, [3.0 * dx, -2.0 * dx, 1.0 * dx]);
    let classes: Vec<usize> = (0..pos.len())
        .map(|i| class([i % n, (i / n) % n, i / (n * n)], n))
        .collect();
    let rep = linear_field_errors(&pos, &classes, 1.2 * dx, dx);
    println!(
        "lattice dx = {dx:e}: worst relative error of value / gradient: interior {:.2e}/{:.2e}, face {:.2e}/{:.2e}, \
         edge {:.2e}/{:.2e}, corner {:.2e}/{:.2e}; fallbacks {}",
        rep.worst_value[0], rep.worst_grad[0], rep.worst_value[1], rep.worst_grad[1], rep.worst_value[2],
        rep.worst_grad[2], rep.worst_value[3], rep.worst_grad[3], rep.fallback
    );
    assert_eq!(
        rep.fallback, 0,
        "a plain lattice's corners (cond 7-8) are below the threshold 20"
    );
    for c in 0..4 {
        assert!(
            rep.worst_value[c] <= F32_EXACT_REL,
            "class {c} value {:e}",
            rep.worst_value[c]
        );
        assert!(
            rep.worst_grad[c] <= F32_EXACT_REL,
            "class {c} gradient {:e}",
            rep.worst_grad[c]
        );
    }
}

#[test]
fn linear_field_exact_on_lattice_interior_face_edge_corner() {
    lattice_case(1.0);
    // The paper's scale: micrometre spacing, kernel values ~1e16 m^-3.
    lattice_case(2.0e-6);
}

#[test]
fn linear_field_exact_on_random_clouds() {
    for (seed, n) in [(1u64, 1500usize), (2, 800)] {
        let l = 10.0;
        let pos = random_cloud(n, l, seed);
        let dx = l / (n as f64).cbrt();
        let classes = vec![0; n];
        let rep = linear_field_errors(&pos, &classes, 1.3 * dx, dx);
        println!(
            "random cloud n = {n}: worst relative error value {:.2e}, gradient {:.2e}; {} of {n} on the fallback path",
            rep.worst_value[0], rep.worst_grad[0], rep.fallback
        );
        assert!(rep.worst_value[0] <= F32_EXACT_REL && rep.worst_grad[0] <= F32_EXACT_REL);
        assert!(
            rep.fallback < n / 4,
            "most of a random cloud is well conditioned"
        );
    }
}

/// sum_j psi_ij p_ij^T = I, hence sum_j psi_ij[0] = 1, sum_j g_ij = 0, sum_j g_ij (x_j - x_i)^T = I, evaluated in
/// f64 from the GPU's B and neighbour lists.
#[test]
fn weight_identities() {
    let ctx = gpu();
    let dx = 1.0;
    let mut pos = lattice([9, 9, 9], dx, [0.0; 3]);
    jitter(&mut pos, 0.15 * dx, 5);
    let pf = to_f32(&pos);
    let p64 = as_f64(&pf);
    let vol = vec![1.0f32; pos.len()];
    let cfg = config(1.2 * dx);
    let mut e = engine(&ctx, &cfg, &pf, &vol);
    let b = e.bmat().unwrap();
    let cond = e.condition().unwrap();
    let nb = e.neighbour_lists().unwrap();
    let (mut w_sum, mut g_sum, mut gx) = (0.0f64, 0.0f64, 0.0f64);
    let mut checked = 0;
    for i in 0..pos.len() {
        if !(cond[i] <= 20.0) {
            continue;
        }
        checked += 1;
        let bi = mat4_from_gpu(&b[i]);
        let mut s0 = 0.0;
        let mut sg = [0.0; 3];
        let mut sgx = [[0.0; 3]; 3];
        let mut add = |j: usize| {
            let d = [
                p64[j][0] - p64[i][0],
                p64[j][1] - p64[i][1],
                p64[j][2] - p64[i][2],
            ];
            let psi = mat4_mul_vec(&bi, kernel_w4(d, cfg.h, cfg.kernel));
            let v = vol[j] as f64;
            s0 += v * psi[0];
            for a in 0..3 {
                sg[a] += v * psi[a + 1];
                for c in 0..3 {
                    sgx[a][c] += v * psi[a + 1] * d[c];
                }
            }
        };
        add(i);
        for &j in &nb[i] {
            add(j as usize);
        }
        w_sum = w_sum.max((s0 - 1.0).abs());
        g_sum = g_sum.max(sg.iter().map(|v| v.abs() * cfg.h).fold(0.0, f64::max));
        for a in 0..3 {
            for c in 0..3 {
                gx = gx.max((sgx[a][c] - if a == c { 1.0 } else { 0.0 }).abs());
            }
        }
    }
    println!(
        "{checked} particles: max |sum psi0 - 1| {w_sum:.2e}, max |sum g| h {g_sum:.2e}, max |sum g dx^T - I| {gx:.2e}"
    );
    assert!(w_sum <= F32_EXACT_REL && g_sum <= F32_EXACT_REL && gx <= F32_EXACT_REL);
}

fn random_vec(rng: &mut ChaCha8Rng) -> [f32; 3] {
    [
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    ]
}

/// sum_i phi_i . (A F)_i = - sum_i V_i F_i : (G phi)_i (docs/method.md section 1), for vector and tensor F, and the
/// pair antisymmetry sum_i (A F)_i = 0.
#[test]
fn integration_by_parts_and_pair_antisymmetry() {
    let ctx = gpu();
    let dx = 1.0;
    let mut pos = lattice([9, 8, 7], dx, [0.0; 3]);
    jitter(&mut pos, 0.2 * dx, 8);
    let pf = to_f32(&pos);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let vol: Vec<f32> = (0..pos.len()).map(|_| rng.gen_range(0.8..1.2)).collect();
    let mut e = engine(&ctx, &config(1.2 * dx), &pf, &vol);
    let n = pos.len();

    // Tensor F (stress) against vector phi (velocity).
    let sigma: Vec<[f32; 9]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let phi: Vec<[f32; 3]> = (0..n).map(|_| random_vec(&mut rng)).collect();
    let a_sigma = e.adjoint_tensor(&sigma).unwrap();
    let l = e.grad_vector(&phi).unwrap();
    let (mut lhs, mut rhs, mut scale) = (0.0f64, 0.0f64, 0.0f64);
    let mut total = [0.0f64; 3];
    let mut total_abs = 0.0f64;
    for i in 0..n {
        for a in 0..3 {
            let t = phi[i][a] as f64 * a_sigma[i][a] as f64;
            lhs += t;
            scale += t.abs();
            total[a] += a_sigma[i][a] as f64;
            total_abs += (a_sigma[i][a] as f64).abs();
            for b in 0..3 {
                rhs -= vol[i] as f64 * sigma[i][3 * a + b] as f64 * l[i][3 * a + b] as f64;
            }
        }
    }
    let ibp_t = (lhs - rhs).abs() / scale;
    let anti_t = total.iter().map(|v| v.abs()).fold(0.0, f64::max) / total_abs;

    // Vector F (heat flux) against scalar phi (temperature).
    let q: Vec<[f32; 3]> = (0..n).map(|_| random_vec(&mut rng)).collect();
    let t: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let a_q = e.adjoint_vector(&q).unwrap();
    let gt = e.grad_scalar(&t).unwrap();
    let (mut lhs, mut rhs, mut scale, mut tot, mut tot_abs) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let term = t[i] as f64 * a_q[i] as f64;
        lhs += term;
        scale += term.abs();
        tot += a_q[i] as f64;
        tot_abs += (a_q[i] as f64).abs();
        for a in 0..3 {
            rhs -= vol[i] as f64 * q[i][a] as f64 * gt[i][a + 1] as f64;
        }
    }
    let ibp_v = (lhs - rhs).abs() / scale;
    let anti_v = tot.abs() / tot_abs;
    println!(
        "integration by parts, relative to sum |terms|: tensor {ibp_t:.2e}, vector {ibp_v:.2e}; \
         pair antisymmetry |sum (A F)| / sum |(A F)|: tensor {anti_t:.2e}, vector {anti_v:.2e}"
    );
    assert!(ibp_t <= F32_EXACT_REL && ibp_v <= F32_EXACT_REL);
    assert!(anti_t <= F32_EXACT_REL && anti_v <= F32_EXACT_REL);
}
