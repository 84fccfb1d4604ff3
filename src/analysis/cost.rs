//! What a run will cost before it starts (`splat check`), and the scenes a run refuses up front: outputs
//! beyond `output.max_outputs`, and more steps at the initial time step than `time.max_steps` allows.

use crate::analysis::diagnostics::OperatorDiagnostics;
use crate::scene::{ParticleSet, Scene};
use crate::sim::{SimError, Simulation};

/// Bytes per particle of one `particles_NNNNNN.vtp` snapshot (base64 binary arrays of every field): measured,
/// 33 716 B for the 216 particles of configs/tiny_box.toml (156 B), rounded up for the thermal fields.
pub const SNAPSHOT_BYTES_PER_PARTICLE: f64 = 160.0;
/// Bytes per pixel of a rendered PNG frame: measured, about 450 kB for a 960 x 720 frame of the coarse paper case
/// (0.65 B/pixel), rounded up.
pub const FRAME_BYTES_PER_PIXEL: f64 = 0.7;
/// Bytes of one `diagnostics.csv` row (about 60 columns of up to 24 characters): an upper bound.
pub const CSV_ROW_BYTES: f64 = 1500.0;
/// Host memory per particle of a run besides its copy of the GPU state: the full-state readback at outputs
/// (~100 B), the snapshot being encoded (~160 B) and the splat analysis (~100 B); a round upper bound.
pub const HOST_BYTES_PER_PARTICLE: f64 = 500.0;

/// Warn below this mean neighbour count: the corrected operators need about 30 neighbours in 3D (h = 1.2 dx on a
/// cubic lattice gives 32 within 2h); below 20 the 4x4 moment matrices are poorly conditioned near surfaces.
pub const MIN_MEAN_NEIGHBOURS: f64 = 20.0;
/// Warn when a droplet is fewer particles than this across its diameter: below it the splat figures (spread,
/// fragments) have no resolved interior.
pub const MIN_DROPLET_PARTICLES_ACROSS: f64 = 8.0;
/// Warn when more than this fraction of the particles is on the plain-kernel fallback path at t = 0.
pub const MAX_FALLBACK_FRACTION: f64 = 0.10;
/// Warn when the outputs need more disk than this, B.
pub const DISK_WARNING_BYTES: f64 = 10.0 * 1024.0 * 1024.0 * 1024.0;

/// A run's cost, estimated.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Estimate {
    /// Outputs (snapshot + frames + run.json), the first at t = 0 included.
    pub outputs: f64,
    /// The initial time step, s (None without the GPU's first step).
    pub dt0_s: Option<f64>,
    /// run.t_end / dt0: the step count if dt stayed at its initial value.
    pub steps: Option<f64>,
    pub snapshot_bytes: f64,
    pub frame_bytes: f64,
    pub csv_bytes: f64,
    /// The checkpoint: the GPU buffers and the diagnostics rows, one file rewritten in place.
    pub checkpoint_bytes: f64,
    pub disk_bytes: f64,
    pub host_bytes: f64,
}

/// Outputs a scene writes: one every `run.output_interval` up to `run.t_end`, the first at t = 0, and the
/// `output.after_contact` ones.
pub fn output_count(scene: &Scene) -> f64 {
    let r = &scene.run;
    if r.t_end <= 0.0 {
        return 1.0;
    }
    let interval = if r.output_interval > 0.0 {
        r.output_interval
    } else {
        r.t_end
    };
    1.0 + (r.t_end / interval).ceil() + scene.output.after_contact.len() as f64
}

/// The cost of `scene` with `n` particles, `gpu_bytes` of GPU buffers and initial step `dt0` (s).
pub fn estimate(scene: &Scene, n: usize, gpu_bytes: u64, dt0: Option<f64>) -> Estimate {
    let outputs = output_count(scene);
    let steps = dt0.filter(|d| *d > 0.0).map(|d| scene.run.t_end / d);
    let o = &scene.output;
    let snapshot_bytes = if o.snapshots {
        outputs * n as f64 * SNAPSHOT_BYTES_PER_PARTICLE
    } else {
        0.0
    };
    let frame_bytes = if o.frames {
        let per = o.width as f64 * o.height as f64 * FRAME_BYTES_PER_PIXEL;
        outputs * per * (1 + o.extra_frame_fields.len()) as f64
    } else {
        0.0
    };
    let csv_bytes = steps
        .map(|s| s / scene.run.readback_interval.max(1) as f64 + outputs)
        .unwrap_or(outputs)
        * CSV_ROW_BYTES;
    // The GPU state, and the rows of diagnostics.csv (kept to rewrite it on resume).
    let checkpoint_bytes = gpu_bytes as f64 + csv_bytes;
    Estimate {
        outputs,
        dt0_s: dt0,
        steps,
        snapshot_bytes,
        frame_bytes,
        csv_bytes,
        checkpoint_bytes,
        disk_bytes: snapshot_bytes + frame_bytes + csv_bytes + checkpoint_bytes,
        // The state of the last output is kept on the host (a failure replays from it to the last good step).
        host_bytes: n as f64 * HOST_BYTES_PER_PARTICLE + gpu_bytes as f64,
    }
}

/// Why a run of `scene` would not end well, before it starts: more outputs than `output.max_outputs`, or more
/// steps at the initial dt than `time.max_steps`. The message names the keys to change. `splat check` fails on
/// it as `splat run` does; a stop closer than a fraction of the first step is refused by the scene's own
/// validation (`run.t_end`, `run.output_interval`), which every command shares.
pub fn refusal(scene: &Scene, est: &Estimate) -> Option<String> {
    let g = crate::scene::g;
    let max = scene.output.max_outputs;
    if output_count(scene) > max as f64 {
        return Some(format!(
            "the scene writes {} outputs (run.t_end = {} s every run.output_interval = {} s), more than \
             output.max_outputs = {max}: raise run.output_interval, or output.max_outputs if you mean it",
            g(output_count(scene)),
            g(scene.run.t_end),
            g(scene.run.output_interval)
        ));
    }
    if let Some(steps) = est.steps {
        if steps > scene.time.max_steps as f64 {
            return Some(format!(
                "run.t_end = {} s needs about {} steps at the initial dt of {} s, more than time.max_steps = {}: \
                 lower run.t_end, or raise time.max_steps if you mean it",
                g(scene.run.t_end),
                g(steps),
                g(est.dt0_s.unwrap_or(0.0)),
                scene.time.max_steps
            ));
        }
    }
    None
}

/// Warnings for a scene that will run but give figures nobody should quote: too few neighbours, an unresolved
/// droplet, many particles on the fallback path (with the GPU's diagnostics), runaway outputs.
pub fn warnings(
    scene: &Scene,
    parts: &ParticleSet,
    est: &Estimate,
    diag: Option<&OperatorDiagnostics>,
) -> Vec<String> {
    let g = crate::scene::g;
    let mut w = Vec::new();
    let dx = scene.discretisation.dx;
    for (b, body) in scene.bodies.iter().enumerate() {
        if !scene.is_droplet(b) {
            continue;
        }
        let v: f64 = parts
            .body
            .iter()
            .zip(parts.mass.iter().zip(&parts.density))
            .filter(|(x, _)| **x as usize == b)
            .map(|(_, (m, r))| m / r)
            .sum();
        let across = (6.0 * v / std::f64::consts::PI).cbrt() / dx;
        if across < MIN_DROPLET_PARTICLES_ACROSS {
            w.push(format!(
                "droplet `{}` is {} particles across (its diameter over dx), fewer than {}: lower \
                 discretisation.dx",
                body.name,
                g(across),
                MIN_DROPLET_PARTICLES_ACROSS
            ));
        }
    }
    for body in &scene.bodies {
        let Some(m) = scene.materials.get(&body.material) else {
            continue;
        };
        let speed = body.velocity.iter().map(|c| c * c).sum::<f64>().sqrt();
        let mach = speed / m.sound_speed();
        if m.sound_speed_scale < 1.0 && mach > crate::scene::MACH_LIMIT {
            w.push(format!(
                "body `{}` moves at Mach {} in material `{}` at sound_speed_scale {}, past the weakly \
                 compressible limit {}: raise materials.{}.sound_speed_scale",
                body.name,
                g(mach),
                body.material,
                g(m.sound_speed_scale),
                crate::scene::MACH_LIMIT,
                body.material
            ));
        }
    }
    if let Some(d) = diag {
        if d.neighbours.mean < MIN_MEAN_NEIGHBOURS {
            w.push(format!(
                "{} neighbours per particle on average, fewer than {MIN_MEAN_NEIGHBOURS}: raise \
                 discretisation.h_over_dx",
                g(d.neighbours.mean)
            ));
        }
        let share = d.fallback as f64 / d.particles.max(1) as f64;
        if share > MAX_FALLBACK_FRACTION {
            w.push(format!(
                "{} % of the particles are on the plain-kernel fallback path at t = 0 (more than {} %): the \
                 corrected operators' figures (linear reproduction) cover only the rest",
                g(100.0 * share),
                g(100.0 * MAX_FALLBACK_FRACTION)
            ));
        }
    }
    if est.disk_bytes > DISK_WARNING_BYTES {
        w.push(format!(
            "the outputs need about {} GiB of disk: raise run.output_interval or turn off output.frames",
            g(est.disk_bytes / (1024.0 * 1024.0 * 1024.0))
        ));
    }
    w
}

/// The estimate as `splat check` prints it.
pub fn format(est: &Estimate) -> String {
    let g = crate::scene::g;
    let mib = |b: f64| g(b / (1024.0 * 1024.0));
    let mut s = String::from("cost estimate:\n");
    s.push_str(&format!("  outputs {}\n", g(est.outputs)));
    match (est.dt0_s, est.steps) {
        (Some(dt), Some(n)) => s.push_str(&format!(
            "  initial dt {} s: about {} steps if dt stayed there\n",
            g(dt),
            g(n.ceil())
        )),
        _ => s.push_str("  steps: need the GPU's first step (run check without --no-gpu)\n"),
    }
    s.push_str(&format!(
        "  disk about {} MiB (snapshots {}, frames {}, diagnostics {}, checkpoint {})\n",
        mib(est.disk_bytes),
        mib(est.snapshot_bytes),
        mib(est.frame_bytes),
        mib(est.csv_bytes),
        mib(est.checkpoint_bytes)
    ));
    s.push_str(&format!(
        "  host memory about {} MiB\n",
        mib(est.host_bytes)
    ));
    s
}

/// Steps `splat check` runs untimed before it times the rate: the first dispatches of the pipelines carry one-off
/// costs (driver-side shader compilation on some adapters) that a run spreads over thousands of steps.
pub const RATE_WARMUP_STEPS: u64 = 2;
/// Steps `splat check` times to measure the adapter's rate on the scene: enough batches' submit and readback to
/// average over, few enough that a check of the coarse paper case stays within seconds on a software adapter.
pub const RATE_TIMED_STEPS: u64 = 10;

/// A rate measured by stepping a scene.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Rate {
    /// Completed steps timed.
    pub steps: u64,
    /// Their wall-clock time, s (submit to readback, no outputs).
    pub seconds: f64,
    pub particle_steps_per_s: f64,
}

/// Advances `sim` by at least `steps` completed steps in batches ([`Simulation::step_batch`]); the steps done.
fn advance_steps(sim: &mut Simulation, steps: u64) -> Result<u64, SimError> {
    let first = match sim.last_step() {
        Some(s) => s,
        None => sim.engine.read_step()?,
    };
    let target = first.steps as u64 + steps;
    let mut now = first;
    while (now.steps as u64) < target {
        let dt = now.dt_cfl as f64;
        if !(dt.is_finite() && dt > 0.0) {
            break;
        }
        // A stop one step beyond the target: the batch runs whole steps up to the target (batch_steps).
        let left = (target - now.steps as u64) as f64;
        let (step, _) = sim.step_batch(now.time() + dt * (left + 1.0))?;
        if step.steps == now.steps {
            break;
        }
        now = step;
    }
    Ok(now.steps as u64 - first.steps as u64)
}

/// The adapter's rate on `sim`'s scene, particle-steps per second: [`RATE_WARMUP_STEPS`] untimed, then
/// [`RATE_TIMED_STEPS`] timed steps (as a run steps, without its outputs and analyses).
pub fn measure_rate(sim: &mut Simulation) -> Result<Rate, SimError> {
    advance_steps(sim, RATE_WARMUP_STEPS)?;
    let t0 = std::time::Instant::now();
    let steps = advance_steps(sim, RATE_TIMED_STEPS)?;
    let seconds = t0.elapsed().as_secs_f64();
    Ok(Rate {
        steps,
        seconds,
        particle_steps_per_s: steps as f64 * sim.particles.len() as f64 / seconds.max(1e-9),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate_particles;

    /// The Mach warnings of the coarse paper case (200 m/s; steel's longitudinal speed 8.4 km/s) with both
    /// materials at sound-speed scale `s`.
    fn mach_warnings(s: f64) -> Vec<String> {
        let set = [
            format!("materials.droplet_steel.sound_speed_scale={s}"),
            format!("materials.substrate_steel.sound_speed_scale={s}"),
        ];
        let scene = Scene::from_toml_str_with_overrides(
            include_str!("../../configs/paper_steel_coarse.toml"),
            &set,
        )
        .unwrap();
        let parts = generate_particles(&scene).unwrap();
        let est = estimate(&scene, parts.len(), 0, None);
        warnings(&scene, &parts, &est, None)
            .into_iter()
            .filter(|w| w.contains("Mach"))
            .collect()
    }

    #[test]
    fn a_reduced_sound_speed_warns_past_mach_0_1_only() {
        // Mach = 200 / (8.4e3 s): 0.095 at s = 1/4, 0.19 at s = 1/8.
        assert!(mach_warnings(1.0).is_empty());
        assert!(mach_warnings(0.25).is_empty());
        let w = mach_warnings(0.125);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("`droplet`") && w[0].contains("sound_speed_scale"),
            "{w:?}"
        );
    }
}
