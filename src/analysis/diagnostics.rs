//! Diagnostics of the corrected operators on a scene's particles: neighbour statistics, conditioning and fallback
//! counts, linear-field reproduction and the pair sum of the adjoint. Printed by `splat run` and written to
//! `run.json` (`operators`).

use crate::gpu::{Engine, GpuError, Status};

/// Condition number above which a corrected particle is counted as "poorly conditioned" in the report (below the
/// fallback threshold; docs/method.md section 1: faces 4-7, edges and corners 6-8 on a lattice).
pub const POOR_CONDITION_REPORT: f64 = 10.0;

#[derive(Debug, Clone, serde::Serialize)]
pub struct NeighbourStats {
    pub min: u32,
    pub mean: f64,
    pub max: u32,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct OperatorDiagnostics {
    pub particles: usize,
    pub neighbours: NeighbourStats,
    /// Particles on the corrected path with condition number above [`POOR_CONDITION_REPORT`].
    pub poorly_conditioned: usize,
    /// Particles on the plain-kernel fallback path.
    pub fallback: u32,
    /// Largest condition number among corrected particles.
    pub max_condition_corrected: f64,
    /// Worst relative error of the corrected value of f = (x + y + z - c) / L over corrected particles
    /// (c: centroid, L: extent of the particles).
    pub linear_value_error_rel: f64,
    /// Worst relative error of the corrected gradient of that field over corrected particles.
    pub linear_gradient_error_rel: f64,
    /// |sum_i (A sigma)_i| / sum_i |(A sigma)_i| for sigma = unit isotropic stress: zero but for rounding.
    pub adjoint_pair_sum_rel: f64,
    pub status: Status,
}

/// Evaluates the diagnostics. `engine` must have run search and correction; uses the scene's condition threshold
/// to classify the corrected path.
pub fn evaluate(engine: &mut Engine) -> Result<OperatorDiagnostics, GpuError> {
    let n = engine.len();
    let status = engine.read_status()?;
    let lists = engine.neighbour_lists()?;
    let counts: Vec<u32> = lists.iter().map(|l| l.len() as u32).collect();
    let cond = engine.condition()?;
    let threshold = engine.cfg.condition_threshold;
    let corrected: Vec<bool> = cond.iter().map(|c| (*c as f64) <= threshold).collect();
    let h = engine.cfg.h;
    let pos = engine.positions()?;
    // With symmetry planes the field varies along the planes only (a linear field across a plane is not its own
    // mirror image, so the mirrored whole does not hold it), and the pair sum is taken along them (the planes'
    // reaction is the sum across them).
    let mask = engine.cfg.symmetry.mask;
    let along: Vec<usize> = (0..3).filter(|a| mask & (1 << a) == 0).collect();
    let sum_along = |p: &[f32; 4]| along.iter().map(|&a| p[a] as f64).sum::<f64>();
    // f = (sum of the coordinates - c) / L, centred on the particles' centroid and scaled by their extent, so that
    // the f32 rounding of the field values themselves stays far below the operator's error.
    let mut c = 0.0f64;
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for p in &pos {
        let s = sum_along(p);
        c += s / n.max(1) as f64;
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let l = (hi - lo).max(h);
    let f: Vec<f32> = pos
        .iter()
        .map(|p| ((sum_along(p) - c) / l) as f32)
        .collect();
    let fmax = f
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs() as f64))
        .max(f64::MIN_POSITIVE);
    let g = engine.grad_scalar(&f)?;
    let grad_norm = (along.len().max(1) as f64).sqrt() / l;
    let grad_want = |k: usize| {
        if mask & (1 << (k - 1)) == 0 {
            1.0 / l
        } else {
            0.0
        }
    };
    let (mut ev, mut eg) = (0.0f64, 0.0f64);
    for i in 0..n {
        if !corrected[i] {
            continue;
        }
        ev = ev.max((g[i][0] as f64 - f[i] as f64).abs() / fmax);
        let e2: f64 = (1..4)
            .map(|k| (g[i][k] as f64 - grad_want(k)).powi(2))
            .sum();
        eg = eg.max(e2.sqrt() / grad_norm);
    }
    let unit: Vec<[f32; 9]> = vec![[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]; n];
    let a = engine.adjoint_tensor(&unit)?;
    let mut tot = [0.0f64; 3];
    let mut tot_abs = 0.0f64;
    for v in &a {
        for &k in &along {
            tot[k] += v[k] as f64;
            tot_abs += (v[k] as f64).abs();
        }
    }
    let pair = tot.iter().map(|v| v.abs()).fold(0.0, f64::max) / tot_abs.max(f64::MIN_POSITIVE);
    Ok(OperatorDiagnostics {
        particles: n,
        neighbours: NeighbourStats {
            min: counts.iter().copied().min().unwrap_or(0),
            mean: counts.iter().map(|c| *c as f64).sum::<f64>() / n.max(1) as f64,
            max: counts.iter().copied().max().unwrap_or(0),
        },
        poorly_conditioned: cond
            .iter()
            .zip(&corrected)
            .filter(|(c, ok)| **ok && (**c as f64) > POOR_CONDITION_REPORT)
            .count(),
        fallback: status.fallback,
        max_condition_corrected: cond
            .iter()
            .zip(&corrected)
            .filter(|(_, ok)| **ok)
            .map(|(c, _)| *c as f64)
            .fold(0.0, f64::max),
        linear_value_error_rel: ev,
        linear_gradient_error_rel: eg,
        adjoint_pair_sum_rel: pair,
        status,
    })
}

impl std::fmt::Display for OperatorDiagnostics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "  particles            {}", self.particles)?;
        writeln!(
            f,
            "  neighbours           min {} / mean {:.1} / max {}",
            self.neighbours.min, self.neighbours.mean, self.neighbours.max
        )?;
        writeln!(
            f,
            "  correction           {} fallback, {} corrected with condition > {}, max corrected condition {:.2}",
            self.fallback, self.poorly_conditioned, POOR_CONDITION_REPORT, self.max_condition_corrected
        )?;
        if self.fallback as usize >= self.particles {
            // No corrected particle: a worst error over none would read 0.
            writeln!(
                f,
                "  linear field         not measured: every particle is on the fallback path"
            )?;
        } else {
            writeln!(
                f,
                "  linear field         worst relative error over the {} corrected particles: value {:.2e}, \
                 gradient {:.2e}",
                self.particles - self.fallback as usize,
                self.linear_value_error_rel,
                self.linear_gradient_error_rel
            )?;
        }
        write!(
            f,
            "  adjoint pair sum     |sum (A I)| / sum |A I| = {:.2e}",
            self.adjoint_pair_sum_rel
        )
    }
}
