//! `splat bench`: particle-steps per second of the neighbour search and each operator pass at a few sizes, on
//! whatever adapter is found. A benchmark, not a test: compare rows as ratios within one run.

use std::sync::Arc;
use std::time::Instant;

use crate::gpu::engine::{Features, ParticleState, PhysicsConfig};
use crate::gpu::layout::GpuMaterial;
use crate::gpu::{Engine, GpuContext, GpuError, OperatorConfig, Stage};
use crate::scene::{ConductionForm, KernelKind, NeighbourMode};

/// Lattice spacing of the benchmark cube (m; the result does not depend on it).
const BENCH_DX: f64 = 1.0;
/// h / dx of the benchmark (the project default, ~57 neighbours in the support).
const BENCH_H_OVER_DX: f64 = 1.2;

#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub particles: usize,
    /// Candidate storage between sorts (`list` or `mask`, the resolved `neighbours.mode`).
    pub neighbours: &'static str,
    /// GPU memory of the engine, bytes per particle.
    pub bytes_per_particle: f64,
    /// Bytes bound by the dispatches of one full step, per particle (each binding counted once per dispatch:
    /// the traffic if every bound buffer were read once).
    pub bytes_moved_per_step: f64,
    /// Re-sorts per full step (the skin's effect).
    pub sorts_per_step: f64,
    /// (stage name, particle-steps per second).
    pub rates: Vec<(&'static str, f64)>,
    /// Each stage of the full step timed alone: (stage, seconds per step, share of their sum). The search is
    /// timed as an unconditional sort; the step pays it `sorts_per_step` times.
    pub step_stages: Vec<(String, f64, f64)>,
    /// How `step_stages` were timed: "gpu timestamps" (the adapter's timestamp queries, one compute pass per
    /// stage) or "wall" (submit + wait per stage, where the adapter has no timestamps).
    pub stage_clock: &'static str,
}

const STAGES: &[(&str, Stage)] = &[
    ("sort+masks", Stage::Search),
    ("correction", Stage::Correction),
    ("grad_scalar", Stage::GradScalar),
    ("grad_vector", Stage::GradVector),
    ("adjoint_vector", Stage::AdjointVector),
    ("adjoint_tensor", Stage::AdjointTensor),
];

/// The material of the benchmark's full step: steel-like in the benchmark's units (a hot droplet's half above
/// T_m, so viscosity, elasticity, plasticity and conduction all run).
fn bench_material() -> GpuMaterial {
    GpuMaterial {
        rho0: 1.0,
        bulk: 1.0,
        shear: 0.4,
        yield_stress: 1e-3,
        viscosity: 1e-3,
        sound_speed: (1.0f32 + 4.0 * 0.4 / 3.0).sqrt(),
        conductivity: 1e-2,
        heat_capacity: 1.0,
        melting_temperature: 1.0,
        latent_heat: 0.1,
        ..GpuMaterial::unit()
    }
}

/// Runs the benchmark on cubes of about `sizes` particles, `repeats` timed runs per stage after one warm-up.
pub fn run(
    ctx: &Arc<GpuContext>,
    sizes: &[usize],
    repeats: usize,
    modes: &[NeighbourMode],
) -> Result<Vec<BenchRow>, GpuError> {
    let mut rows = Vec::new();
    for (&target, &mode) in sizes.iter().flat_map(|s| modes.iter().map(move |m| (s, m))) {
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
            max_neighbours: 128,
            hash_load: 2.0,
            skin: BENCH_SKIN * BENCH_H_OVER_DX * BENCH_DX,
            mode,
            binding_limit: ctx.binding_limit(),
            symmetry: Default::default(),
        };
        // The paper's physics: mechanics and heat, a hot half (liquid) moving into a cold half (solid).
        let mat = bench_material();
        let half = (side / 2) as f32 * BENCH_DX as f32;
        let hot = |p: &[f32; 3]| p[2] >= half;
        let state = ParticleState {
            pos: pos.clone(),
            vel: pos
                .iter()
                .map(|p| {
                    if hot(p) {
                        [0.0, 0.0, -BENCH_SPEED]
                    } else {
                        [0.0; 3]
                    }
                })
                .collect(),
            mass: vec![1.0; n],
            rho: vec![1.0; n],
            pword: pos
                .iter()
                .map(|p| crate::gpu::layout::pword::pack(0, false, hot(p), u32::from(hot(p))))
                .collect(),
            heat: pos
                .iter()
                .map(|p| if hot(p) { 1.5 + mat.latent_heat } else { 0.5 })
                .collect(),
        };
        let features = Features {
            heat: true,
            clamped: false,
            ..Default::default()
        };
        let mut eng = Engine::with_state(
            ctx.clone(),
            &cfg,
            &PhysicsConfig::default(),
            features,
            &state,
            &[mat],
        )?;
        eng.run_repeated(crate::gpu::engine::mechanics_initial(&features), 1)?;
        eng.read_status()?
            .check(cfg.max_neighbours)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let mut rates = Vec::new();
        // A whole time step (mechanics, heat, the conditional re-sort), as a run schedules it.
        let step = crate::gpu::engine::mechanics_step(&features);
        eng.run_repeated(step, 1)?;
        let sorts0 = eng.sorts()?;
        let t0 = Instant::now();
        eng.run_repeated(step, repeats)?;
        let step_rate = (n * repeats) as f64 / t0.elapsed().as_secs_f64();
        let sorts = eng.sorts()? - sorts0;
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
        // Each distinct stage of the step once, the conditional search timed as an unconditional sort.
        let mut seen: Vec<Stage> = Vec::new();
        for stage in step {
            if !seen.contains(stage) {
                seen.push(*stage);
            }
        }
        let timed: Vec<Stage> = seen
            .iter()
            .map(|s| {
                if *s == Stage::Neighbours {
                    Stage::Search
                } else {
                    *s
                }
            })
            .collect();
        // GPU timestamps where the adapter has them, else wall time per stage.
        let (per_stage, stage_clock) = match eng.time_stages(&timed, repeats)? {
            Some(gpu) => (gpu, "gpu timestamps"),
            None => {
                let mut wall = Vec::with_capacity(timed.len());
                for s in &timed {
                    eng.run(&[*s])?;
                    let t0 = Instant::now();
                    for _ in 0..repeats {
                        eng.run(&[*s])?;
                    }
                    wall.push(t0.elapsed().as_secs_f64() / repeats as f64);
                }
                (wall, "wall")
            }
        };
        // A stage that runs twice per step costs twice.
        let mut step_stages: Vec<(String, f64, f64)> = seen
            .iter()
            .zip(&timed)
            .zip(per_stage)
            .map(|((stage, s), per)| {
                let times = step.iter().filter(|x| *x == stage).count() as f64;
                (format!("{s:?}"), per * times, 0.0)
            })
            .collect();
        let total: f64 = step_stages.iter().map(|s| s.1).sum();
        for s in &mut step_stages {
            s.2 = s.1 / total;
        }
        for (name, form) in HEAT_FORMS {
            rates.push((*name, heat_stage_rate(ctx, &cfg, &pos, *form, repeats)?));
        }
        rows.push(BenchRow {
            particles: n,
            neighbours: if eng.nbr_layout().is_list() {
                "list"
            } else {
                "mask"
            },
            bytes_per_particle: eng.memory_bytes() as f64 / n as f64,
            bytes_moved_per_step: eng.bound_bytes(step) as f64 / n as f64,
            sorts_per_step: sorts as f64 / repeats as f64,
            rates,
            step_stages,
            stage_clock,
        });
    }
    Ok(rows)
}

/// Skin of the benchmark, in h (the scene default).
const BENCH_SKIN: f64 = 0.25;
/// Speed of the hot half, in units of dx per unit time (the sound speed is ~1.5): enough motion to re-sort.
const BENCH_SPEED: f32 = 0.05;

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
    s.push_str(&format!(
        "{:>10} {:>5} {:>9} {:>10} {:>11}",
        "particles", "nbrs", "B/part", "B/step", "sorts/step"
    ));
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
            "{:>10} {:>5} {:>9.0} {:>10.0} {:>11.2}",
            r.particles,
            r.neighbours,
            r.bytes_per_particle,
            r.bytes_moved_per_step,
            r.sorts_per_step
        ));
        for (_, v) in &r.rates {
            s.push_str(&format!(" {v:>15.3e}"));
        }
        s.push('\n');
    }
    for r in rows {
        s.push_str(&format!(
            "stages of the full step, {} particles, {} (each alone, {}): ",
            r.particles, r.neighbours, r.stage_clock
        ));
        let parts: Vec<String> = r
            .step_stages
            .iter()
            .map(|(name, t, share)| format!("{name} {:.2} ms ({:.0} %)", t * 1e3, share * 100.0))
            .collect();
        s.push_str(&parts.join(", "));
        s.push('\n');
    }
    s
}
