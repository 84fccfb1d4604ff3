//! `splat bench`: particle-steps per second of the neighbour search and each operator pass at a few sizes, on
//! whatever adapter is found. A benchmark, not a test: compare rows as ratios within one run.

use std::sync::Arc;
use std::time::Instant;

use crate::gpu::engine::{Features, ParticleState, PhysicsConfig};
use crate::gpu::layout::GpuMaterial;
use crate::gpu::{Engine, GpuContext, GpuError, OperatorConfig, Stage};
use crate::scene::{ConductionForm, KernelKind};

/// Lattice spacing of the benchmark cube (m; the result does not depend on it).
const BENCH_DX: f64 = 1.0;
/// h / dx of the benchmark (the project default, ~57 neighbours in the support).
const BENCH_H_OVER_DX: f64 = 1.2;

#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub particles: usize,
    pub bytes_per_particle: f64,
    /// (stage name, particle-steps per second).
    pub rates: Vec<(&'static str, f64)>,
}

const STAGES: &[(&str, Stage)] = &[
    ("search", Stage::Search),
    ("correction", Stage::Correction),
    ("grad_scalar", Stage::GradScalar),
    ("grad_vector", Stage::GradVector),
    ("adjoint_vector", Stage::AdjointVector),
    ("adjoint_tensor", Stage::AdjointTensor),
];

/// Runs the benchmark on cubes of about `sizes` particles, `repeats` timed runs per stage after one warm-up.
pub fn run(
    ctx: &Arc<GpuContext>,
    sizes: &[usize],
    repeats: usize,
) -> Result<Vec<BenchRow>, GpuError> {
    let mut rows = Vec::new();
    for &target in sizes {
        let side = (target as f64).cbrt().round().max(2.0) as usize;
        let mut pos = Vec::with_capacity(side * side * side);
        for k in 0..side {
            for j in 0..side {
                for i in 0..side {
                    let d = BENCH_DX as f32;
                    pos.push([i as f32 * d, j as f32 * d, k as f32 * d]);
                }
            }
        }
        let n = pos.len();
        let cfg = OperatorConfig {
            kernel: KernelKind::WendlandC2,
            h: BENCH_H_OVER_DX * BENCH_DX,
            condition_threshold: 20.0,
            max_neighbours: 64,
            hash_load: 2.0,
        };
        let vol = vec![(BENCH_DX * BENCH_DX * BENCH_DX) as f32; n];
        let mut eng = Engine::new(ctx.clone(), &cfg, &pos, &vol)?;
        eng.search_and_correct()?;
        eng.read_status()?
            .check(cfg.max_neighbours)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let mut rates = Vec::new();
        // A whole mechanics time step (all passes of crate::gpu::engine::STEP, neighbour search included).
        eng.run_repeated(crate::gpu::engine::STEP, 1)?;
        let t0 = Instant::now();
        eng.run_repeated(crate::gpu::engine::STEP, repeats)?;
        let step_rate = (n * repeats) as f64 / t0.elapsed().as_secs_f64();
        for (name, stage) in STAGES {
            eng.run(&[*stage])?;
            let t0 = Instant::now();
            for _ in 0..repeats {
                eng.run(&[*stage])?;
            }
            let dt = t0.elapsed().as_secs_f64();
            rates.push((*name, (n * repeats) as f64 / dt));
        }
        rates.push(("full_step", step_rate));
        for (name, form) in HEAT_FORMS {
            rates.push((*name, heat_stage_rate(ctx, &cfg, &pos, *form, repeats)?));
        }
        rows.push(BenchRow {
            particles: n,
            bytes_per_particle: eng.memory_bytes() as f64 / n as f64,
            rates,
        });
    }
    Ok(rows)
}

/// The conduction forms timed (the whole heat stage: T, G T, the conduction rate, the update and phase switch).
const HEAT_FORMS: &[(&str, ConductionForm)] = &[
    ("heat_adjoint", ConductionForm::Adjoint),
    ("heat_pairwise", ConductionForm::Pairwise),
    ("heat_adj_resid", ConductionForm::AdjointResidual),
];

/// Particle-steps per second of the heat stage with conduction `form` on the lattice `pos` (a temperature ramp
/// across the cube, a steel-like material in the benchmark's units).
fn heat_stage_rate(
    ctx: &Arc<GpuContext>,
    cfg: &OperatorConfig,
    pos: &[[f32; 3]],
    form: ConductionForm,
    repeats: usize,
) -> Result<f64, GpuError> {
    let n = pos.len();
    let material = GpuMaterial {
        conductivity: 1.0,
        ..GpuMaterial::unit()
    };
    let state = ParticleState {
        pos: pos.to_vec(),
        vel: vec![[0.0; 3]; n],
        mass: vec![1.0; n],
        rho: vec![1.0; n],
        pword: vec![0; n],
        heat: pos.iter().map(|p| p[0]).collect(),
    };
    let features = Features {
        heat: true,
        conduction: form,
        ..Default::default()
    };
    let mut eng = Engine::with_state(
        ctx.clone(),
        cfg,
        &PhysicsConfig::default(),
        features,
        &state,
        &[material],
    )?;
    eng.search_and_correct()?;
    eng.run(&[Stage::Heat])?;
    let t0 = Instant::now();
    for _ in 0..repeats {
        eng.run(&[Stage::Heat])?;
    }
    Ok((n * repeats) as f64 / t0.elapsed().as_secs_f64())
}

/// The table `splat bench` prints.
pub fn format_table(rows: &[BenchRow]) -> String {
    let mut s = String::from("particle-steps per second (each stage timed alone, submit + wait)\n");
    s.push_str(&format!("{:>10} {:>9}", "particles", "B/part"));
    for (name, _) in STAGES {
        s.push_str(&format!(" {name:>15}"));
    }
    s.push_str(&format!(" {:>15}", "full_step"));
    for (name, _) in HEAT_FORMS {
        s.push_str(&format!(" {name:>15}"));
    }
    s.push('\n');
    for r in rows {
        s.push_str(&format!(
            "{:>10} {:>9.0}",
            r.particles, r.bytes_per_particle
        ));
        for (_, v) in &r.rates {
            s.push_str(&format!(" {v:>15.3e}"));
        }
        s.push('\n');
    }
    s
}
