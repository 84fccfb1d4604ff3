//! The boundary measure of the corrected operators: a_i, whose component a is (A e_a)_i for the constant unit field
//! e_a (the adjoint of docs/method.md section 1). It is the discrete counterpart of -n dA, and zero on a lattice
//! deeper than 4 h inside (where the particle and its neighbours have full supports). It is the candidate surface
//! measure of docs/surface_tension_attempts.md.
//!
//! Two identities hold exactly for any arrangement of particles without fallbacks:
//! - sum_i a_i = 0 (the adjoint of a constant field: G of a constant is zero);
//! - sum_i x_i (x) a_i = -V I with V = sum_i V_i (G reproduces linear fields).
//!
//! From the second, by Cauchy-Schwarz, sum_i |a_i| >= 3 V / max_i |x_i| about any origin: no rearrangement of the
//! particles can lower the measured area below that of the sphere of the same volume and outer radius. The tests
//! hold the two identities and the bound, on a lattice sphere and on a disordered one, and measure how well the
//! measure gives a sphere's area at R = 8, 12 and 16 dx, as sum |a_i| and projected on a normal.

use splat::reference::correction::correction;
use splat::reference::grid::brute_force_neighbours;
use splat::reference::operators::{adjoint_vector, OperatorInputs};
use splat::scene::KernelKind;

/// Lattice spacing of the test spheres, m.
const DX: f64 = 1.0;
/// h / dx of the shipped default.
const H_OVER_DX: f64 = 1.2;
/// The shipped condition-number threshold of the correction (`correction.condition_threshold`).
const COND_MAX: f64 = 20.0;
/// Radii (in h) of the Wendland-weighted sums of the neighbours' measures that the smoothed normals are taken
/// from.
const SMOOTHING_SUPPORTS: [f64; 3] = [2.0, 3.0, 4.0];
/// The Laplace-pressure goal of a surface tension model (within 5 % at R = 16 dx), here held against the area
/// error.
const LAPLACE_GOAL: f64 = 0.05;
/// Relative tolerance of the identities: sums of ~1e4 f64 terms of order one.
const IDENTITY_RTOL: f64 = 1e-9;

/// Lattice points (spacing DX, cell-centred about the origin) within radius `r`, each displaced by up to `jitter`
/// dx along every axis (a fixed pseudo-random sequence).
fn sphere(r: f64, jitter: f64) -> Vec<[f64; 3]> {
    let n = (r / DX).ceil() as i64 + 1;
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut out = Vec::new();
    for i in -n..n {
        for j in -n..n {
            for k in -n..n {
                let p = [i, j, k].map(|c| (c as f64 + 0.5) * DX);
                if p.iter().map(|c| c * c).sum::<f64>() < r * r {
                    out.push(p.map(|c| c + 2.0 * jitter * DX * rand()));
                }
            }
        }
    }
    out
}

/// The boundary measure of every particle, and how many particles took the correction's fallback.
fn measure(pos: &[[f64; 3]]) -> (Vec<[f64; 3]>, usize) {
    let h = H_OVER_DX * DX;
    let kernel = KernelKind::WendlandC2;
    let vol = vec![DX * DX * DX; pos.len()];
    let pos32: Vec<[f32; 3]> = pos.iter().map(|p| p.map(|c| c as f32)).collect();
    let nbrs = brute_force_neighbours(&pos32, 2.0 * h);
    let corr = correction(pos, &vol, &nbrs, h, kernel, COND_MAX);
    let fallbacks = corr.iter().filter(|c| c.fallback).count();
    let b: Vec<_> = corr.iter().map(|c| c.b).collect();
    let inp = OperatorInputs {
        pos,
        vol: &vol,
        nbrs: &nbrs,
        b: &b,
        h,
        kernel,
    };
    let mut a = vec![[0.0; 3]; pos.len()];
    for axis in 0..3 {
        let mut e = [0.0; 3];
        e[axis] = 1.0;
        for (i, v) in adjoint_vector(&inp, &vec![e; pos.len()]).iter().enumerate() {
            a[i][axis] = *v;
        }
    }
    (a, fallbacks)
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// The identities and the area bound, on a lattice sphere and a disordered one.
#[test]
fn boundary_measure_identities_and_area_bound() {
    for (r, jitter) in [(6.0, 0.0), (6.0, 0.15)] {
        let pos = sphere(r * DX, jitter);
        let (a, fallbacks) = measure(&pos);
        assert_eq!(
            fallbacks, 0,
            "R = {r} dx, jitter {jitter}: fallbacks break the identities"
        );
        let v = pos.len() as f64 * DX.powi(3);
        let area: f64 = a.iter().map(|x| norm(*x)).sum();
        let mut sum = [0.0; 3];
        let mut moment = [[0.0; 3]; 3];
        for (x, ai) in pos.iter().zip(&a) {
            for p in 0..3 {
                sum[p] += ai[p];
                for q in 0..3 {
                    moment[p][q] += x[p] * ai[q];
                }
            }
        }
        assert!(
            sum.iter().all(|c| c.abs() <= IDENTITY_RTOL * area),
            "R = {r} dx, jitter {jitter}: sum a = {sum:?}"
        );
        for (p, row) in moment.iter().enumerate() {
            for (q, m) in row.iter().enumerate() {
                let want = if p == q { -v } else { 0.0 };
                assert!(
                    (m - want).abs() <= IDENTITY_RTOL * v,
                    "R = {r} dx, jitter {jitter}: sum x (x) a [{p}][{q}] = {m} against {want}"
                );
            }
        }
        let r_max = pos.iter().map(|x| norm(*x)).fold(0.0, f64::max);
        let bound = 3.0 * v / r_max;
        println!(
            "R = {r} dx, jitter {jitter} dx: {} particles, sum |a| = {area:.4}, 3 V / r_max = {bound:.4}",
            pos.len()
        );
        assert!(area >= bound * (1.0 - IDENTITY_RTOL), "the area bound");
    }
}

/// How well the measure gives a lattice sphere's area, and how close a_i / |a_i| is to the outward normal, at
/// R = 8, 12 and 16 dx. The reference is the sphere of the lattice's volume, 4 pi R_V^2 with R_V = (3 V / 4 pi)^(1/3).
/// A surface energy sigma A holds a resting drop at sigma dA / dV, 2 sigma / R for the exact area, so an area off by
/// a fraction that does not change with R puts the Laplace pressure off by about the same fraction.
#[test]
fn boundary_measure_of_a_sphere() {
    // Per radius: the area error projected on the exact normal, and on the normal smoothed within the widest
    // support.
    let mut errors = Vec::new();
    for r in [8.0, 12.0, 16.0] {
        let pos = sphere(r * DX, 0.0);
        let (a, fallbacks) = measure(&pos);
        let v = pos.len() as f64 * DX.powi(3);
        let r_v = (3.0 * v / (4.0 * std::f64::consts::PI)).cbrt();
        let area: f64 = a.iter().map(|x| norm(*x)).sum();
        let exact = 4.0 * std::f64::consts::PI * r_v * r_v;
        // The normal's error, weighted by each particle's share of the area.
        let mut angle = 0.0;
        let mut worst: f64 = 0.0;
        for (x, ai) in pos.iter().zip(&a) {
            let m = norm(*ai);
            if m <= 1e-12 * area {
                continue;
            }
            let c = -(0..3).map(|k| ai[k] * x[k]).sum::<f64>() / (m * norm(*x));
            let t = c.clamp(-1.0, 1.0).acos().to_degrees();
            angle += m * t;
            worst = worst.max(t);
        }
        let carriers = a
            .iter()
            .filter(|x| norm(**x) > 1e-6 * area / a.len() as f64)
            .count();
        // The measure projected on the exact outward normal, and on a smoothed normal: minus the kernel-weighted
        // sum of the neighbours' a_j within 2h (their alternating layers cancel there).
        let radial: f64 = pos
            .iter()
            .zip(&a)
            .map(|(x, ai)| -(0..3).map(|k| ai[k] * x[k]).sum::<f64>() / norm(*x))
            .sum();
        let h = H_OVER_DX * DX;
        let mut line = format!(
            "  projected on the exact normal: {:.4}; on a smoothed normal",
            radial / exact
        );
        let mut widest = f64::NAN;
        for support in SMOOTHING_SUPPORTS {
            let mut smoothed = 0.0;
            for (i, xi) in pos.iter().enumerate() {
                if norm(a[i]) <= 1e-12 * area {
                    continue;
                }
                let mut nb = [0.0; 3];
                for (xj, aj) in pos.iter().zip(&a) {
                    let d = norm([xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]]) / (support * h);
                    if d < 1.0 {
                        let w = (1.0 - d).powi(4) * (1.0 + 4.0 * d);
                        for k in 0..3 {
                            nb[k] -= w * aj[k];
                        }
                    }
                }
                smoothed -= (0..3).map(|k| a[i][k] * nb[k]).sum::<f64>() / norm(nb);
            }
            line += &format!(" (within {support} h) {:.4}", smoothed / exact);
            widest = smoothed / exact - 1.0;
        }
        errors.push((r, radial / exact - 1.0, widest));
        println!("{line}");
        println!(
            "R = {r} dx: {} particles ({fallbacks} fallbacks, {carriers} with a nonzero measure), sum |a| / 4 pi R_V^2 \
             = {:.4}, normal error {:.2} deg (area-weighted mean), {:.1} deg at worst",
            pos.len(),
            area / exact,
            angle / area,
            worst
        );
    }
    // Projected on a normal, the measure converges to the sphere's area, and it does with the widest smoothed
    // normal too: within LAPLACE_GOAL at R = 16 dx, falling with dx.
    for w in errors.windows(2) {
        let ((r0, exact0, smooth0), (r1, exact1, smooth1)) = (w[0], w[1]);
        assert!(
            exact1.abs() < exact0.abs(),
            "exact normal: {exact0} at R = {r0} dx, {exact1} at {r1} dx"
        );
        assert!(
            smooth1.abs() < smooth0.abs(),
            "smoothed normal: {smooth0} at R = {r0} dx, {smooth1} at {r1} dx"
        );
    }
    let (_, exact16, smooth16) = errors[2];
    assert!(
        exact16.abs() < LAPLACE_GOAL && smooth16.abs() < LAPLACE_GOAL,
        "{errors:?}"
    );
}
