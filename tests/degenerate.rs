//! Degenerate neighbourhoods (docs/method.md section 1): a lone particle, a pair, a line, a flat sheet and a slightly
//! jittered sheet. No NaN/Inf, no weight larger than a few times the plain kernel's, and the ill-conditioned ones
//! counted on the fallback path.
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::reference::kernel::{kernel_w4, kernel_wf};
use splat::reference::{mat4_from_gpu, mat4_mul_vec};

/// "A few times the kernel's": the bound on |g_ij| / (V_j max|grad W|), and on |psi0_ij| (a kernel-normalised,
/// Shepard, interpolation weight is at most 1).
const WEIGHT_BOUND: f64 = 4.0;

struct Outcome {
    fallback: u32,
}

fn run_case(name: &str, pos: &[[f64; 3]], bound: f64) -> Outcome {
    let ctx = gpu();
    let dx = 1.0;
    let cfg = config(1.2 * dx);
    let pf = to_f32(pos);
    let p64 = as_f64(&pf);
    let vol = vec![1.0f32; pos.len()];
    let mut e = engine(&ctx, &cfg, &pf, &vol);
    let st = e.read_status().unwrap();
    st.check(cfg.max_neighbours)
        .unwrap_or_else(|err| panic!("{name}: {err}"));
    let b = e.bmat().unwrap();
    let cond = e.condition().unwrap();
    let nb = e.neighbour_lists().unwrap();
    let gmax = (0..2000)
        .map(|k| {
            let r = 2.0 * cfg.h * k as f64 / 2000.0;
            (kernel_wf(r, cfg.h, cfg.kernel).1 * r).abs()
        })
        .fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for i in 0..pos.len() {
        let bi = mat4_from_gpu(&b[i]);
        for &j in nb[i].iter().chain(std::iter::once(&(i as u32))) {
            let j = j as usize;
            let d = [
                p64[j][0] - p64[i][0],
                p64[j][1] - p64[i][1],
                p64[j][2] - p64[i][2],
            ];
            let psi = mat4_mul_vec(&bi, kernel_w4(d, cfg.h, cfg.kernel));
            assert!(
                psi.iter().all(|v| v.is_finite()),
                "{name}: non-finite weight at {i}"
            );
            let g = (psi[1] * psi[1] + psi[2] * psi[2] + psi[3] * psi[3]).sqrt();
            worst = worst.max(g / (vol[j] as f64 * gmax)).max(psi[0].abs());
        }
    }
    // The operators stay finite.
    let f: Vec<f32> = pf.iter().map(|p| p[0] + 2.0 * p[1] - p[2]).collect();
    let g = e.grad_scalar(&f).unwrap();
    assert!(
        g.iter().flatten().all(|v| v.is_finite()),
        "{name}: non-finite gradient"
    );
    let s = vec![[1.0f32, 0.5, 0.0, 0.5, 2.0, 0.0, 0.0, 0.0, 1.0]; pos.len()];
    let a = e.adjoint_tensor(&s).unwrap();
    assert!(
        a.iter().flatten().all(|v| v.is_finite()),
        "{name}: non-finite adjoint"
    );
    e.read_status().unwrap().check(cfg.max_neighbours).unwrap();
    let counted = cond
        .iter()
        .filter(|c| !(**c as f64 <= cfg.condition_threshold))
        .count() as u32;
    assert_eq!(
        st.fallback, counted,
        "{name}: status fallback count vs condition numbers"
    );
    println!(
        "{name}: {} particles, {} on the fallback path, largest weight / kernel's {:.2}",
        pos.len(),
        st.fallback,
        worst
    );
    assert!(
        worst <= bound,
        "{name}: weight {worst:.2} times the kernel's"
    );
    Outcome {
        fallback: st.fallback,
    }
}

#[test]
fn lone_particle() {
    let o = run_case("lone particle", &[[1.0, 2.0, 3.0]], WEIGHT_BOUND);
    assert_eq!(o.fallback, 1);
}

#[test]
fn pair() {
    let o = run_case("pair", &[[0.0, 0.0, 0.0], [0.9, 0.3, 0.0]], WEIGHT_BOUND);
    assert_eq!(o.fallback, 2);
}

#[test]
fn line() {
    let p: Vec<[f64; 3]> = (0..8).map(|k| [k as f64, 0.0, 0.0]).collect();
    let o = run_case("line", &p, WEIGHT_BOUND);
    assert_eq!(o.fallback, 8);
}

#[test]
fn flat_sheet() {
    let p = lattice([6, 6, 1], 1.0, [0.0; 3]);
    let o = run_case("flat sheet", &p, WEIGHT_BOUND);
    assert_eq!(
        o.fallback, 36,
        "a one-layer sheet has singular T everywhere"
    );
}

#[test]
fn jittered_sheet() {
    let mut p = lattice([6, 6, 1], 1.0, [0.0; 3]);
    jitter(&mut p, 0.02, 21);
    let o = run_case("jittered sheet", &p, WEIGHT_BOUND);
    // Finite garbage is the danger here (docs/method.md: |g| h of 16-49): every particle must be caught.
    assert_eq!(
        o.fallback, 36,
        "a 2 % jittered film is ill-conditioned everywhere"
    );
}

#[test]
fn two_layer_film() {
    // Two layers: rank-complete and below the threshold, so on the corrected path, whose weights may exceed the
    // kernel's by up to the conditioning the threshold admits (measured: 4.5x).
    let p = lattice([6, 6, 2], 1.0, [0.0; 3]);
    let o = run_case("two-layer film", &p, config(1.0).condition_threshold);
    assert_eq!(o.fallback, 0);
}
