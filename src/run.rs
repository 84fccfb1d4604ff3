//! `splat run`: the main job. Advances a scene to `run.t_end`, writing at every output time a ParaView snapshot,
//! a rendered frame, a row of `diagnostics.csv` and `run.json`; all files are written whole (temporary + rename).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::gpu::layout::pword;
use crate::gpu::GpuContext;
use crate::render::{CameraPreset, ColourMap, FrameSpec, ParticleColours, Renderer};
use crate::scene::Scene;
use crate::sim::{HostState, SimError, Simulation, Totals};
use crate::snapshot::{frame_name, snapshot_name, CsvLog, Field, FieldData, PvdWriter, Snapshot};

/// Options of a run beyond the scene.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print a progress line on stderr.
    pub progress: bool,
}

/// What a run produced; also the body of `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub adapter: AdapterInfo,
    pub particles: usize,
    pub steps: u64,
    pub t_end_s: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub conservation: Conservation,
    /// Fractions of the initial kinetic energy taken by each dissipation mechanism.
    pub dissipation: Dissipation,
    pub schedule: crate::gpu::engine::Features,
    pub final_totals: Totals,
    pub outputs: usize,
    /// Operator diagnostics at t = 0 (neighbours, conditioning, fallbacks, linear reproduction).
    pub operators: Option<crate::diagnostics::OperatorDiagnostics>,
    /// Warnings raised on the way (tolerances exceeded, particles outside the region of interest).
    pub warnings: Vec<String>,
    pub status: String,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub backend: String,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Conservation {
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    /// |E - E0| / |E0|.
    pub energy_error_rel_total: f64,
    /// |E - E0| / KE0.
    pub energy_error_rel_kinetic: f64,
    /// Shadow energy error / KE0 (numerics.md section 5).
    pub shadow_error_rel_kinetic: f64,
    /// (integrated stored - closed-form stored) / KE0.
    pub stored_energy_gap_rel_kinetic: f64,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Dissipation {
    pub viscosity: f64,
    pub plasticity: f64,
    pub artificial_viscosity: f64,
    pub hourglass: f64,
    pub density_diffusion: f64,
    pub kinetic_energy_fraction_remaining: f64,
    /// Spread factor of body 0 (the droplet): lateral extent over its initial value (see `sim::Totals`).
    pub spread_factor: f64,
}

/// Relative tolerance within which the GPU's f32 time counts as having reached a stop time (f32 resolves ~6e-8).
pub const TIME_MATCH_REL: f64 = 1e-6;

/// Header of `diagnostics.csv`.
pub const CSV_HEADER: &[&str] = &[
    "step",
    "time_s",
    "dt_s",
    "kinetic_J",
    "internal_J",
    "stored_integrated_J",
    "stored_closed_form_J",
    "viscous_J",
    "plastic_J",
    "artificial_viscosity_J",
    "body_force_potential_J",
    "total_J",
    "shadow_J",
    "momentum_x",
    "momentum_y",
    "momentum_z",
    "angular_momentum_x",
    "angular_momentum_y",
    "angular_momentum_z",
    "momentum_drift_rel",
    "angular_momentum_drift_rel",
    "energy_error_rel_kinetic",
    "energy_error_rel_total",
    "dissipation_viscous_frac",
    "dissipation_plastic_frac",
    "dissipation_av_frac",
    "dissipation_hourglass_frac",
    "dissipation_density_diffusion_frac",
    "spread_factor",
    "fallback",
    "outside",
];

fn conservation(sim: &Simulation, t: &Totals) -> Conservation {
    let d = sim.drifts(t);
    Conservation {
        momentum_drift_rel: d.momentum_drift_rel,
        angular_momentum_drift_rel: d.angular_momentum_drift_rel,
        energy_error_rel_total: (t.total - sim.initial.total).abs()
            / sim.initial.total.abs().max(f64::MIN_POSITIVE),
        energy_error_rel_kinetic: d.energy_error_rel_kinetic.abs(),
        shadow_error_rel_kinetic: d.shadow_error_rel_kinetic.abs(),
        stored_energy_gap_rel_kinetic: d.stored_gap_rel_kinetic,
    }
}

fn dissipation(sim: &Simulation, t: &Totals) -> Dissipation {
    let ke0 = sim.initial.kinetic.max(f64::MIN_POSITIVE);
    Dissipation {
        viscosity: t.viscous / ke0,
        plasticity: t.plastic / ke0,
        artificial_viscosity: t.artificial_viscosity / ke0,
        hourglass: t.hourglass / ke0,
        density_diffusion: t.density_diffusion / ke0,
        kinetic_energy_fraction_remaining: t.kinetic / ke0,
        spread_factor: t.spread_radius / sim.initial.spread_radius.max(f64::MIN_POSITIVE),
    }
}

fn csv_row(sim: &Simulation, t: &Totals) -> Vec<f64> {
    let c = conservation(sim, t);
    let d = dissipation(sim, t);
    vec![
        t.step as f64,
        t.time,
        t.dt,
        t.kinetic,
        t.internal,
        t.stored_integrated,
        t.stored_closed_form,
        t.viscous,
        t.plastic,
        t.artificial_viscosity,
        t.body_force_potential,
        t.total,
        t.shadow,
        t.momentum[0],
        t.momentum[1],
        t.momentum[2],
        t.angular_momentum[0],
        t.angular_momentum[1],
        t.angular_momentum[2],
        c.momentum_drift_rel,
        c.angular_momentum_drift_rel,
        c.energy_error_rel_kinetic,
        c.energy_error_rel_total,
        d.viscosity,
        d.plasticity,
        d.artificial_viscosity,
        d.hourglass,
        d.density_diffusion,
        d.spread_factor,
        t.fallback as f64,
        t.outside as f64,
    ]
}

/// Writes one ParaView snapshot of a state.
pub fn write_snapshot(path: &Path, s: &HostState) -> Result<(), crate::snapshot::SnapshotError> {
    let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let vel: Vec<[f32; 3]> = s.vel.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let pressure = s.pressure();
    let vm = s.von_mises();
    let eps: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
    let material: Vec<u32> = s.pword.iter().map(|w| w & pword::MATERIAL_MASK).collect();
    let body: Vec<u32> = s.pword.iter().map(|w| w >> pword::BODY_SHIFT).collect();
    let liquid: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::LIQUID != 0) as u32)
        .collect();
    let fixed: Vec<u32> = s
        .pword
        .iter()
        .map(|w| (w & pword::FIXED != 0) as u32)
        .collect();
    let e: Vec<f32> = s.energy.iter().map(|e| e[0]).collect();
    let qv: Vec<f32> = s.energy.iter().map(|e| e[1]).collect();
    let qp: Vec<f32> = s.energy.iter().map(|e| e[2]).collect();
    let qa: Vec<f32> = s.energy.iter().map(|e| e[3]).collect();
    let snap = Snapshot::new(s.step.time(), s.step.steps as u64, &pos)
        .with_field("velocity", FieldData::Vec3(&vel))
        .with_field("density", FieldData::F32(&s.rho))
        .with_field("pressure", FieldData::F32(&pressure))
        .with_field("von_mises", FieldData::F32(&vm))
        .with_field("plastic_strain", FieldData::F32(&eps))
        .with_field("material", FieldData::U32(&material))
        .with_field("body", FieldData::U32(&body))
        .with_field("liquid", FieldData::U32(&liquid))
        .with_field("fixed", FieldData::U32(&fixed))
        .with_field("internal_energy", FieldData::F32(&e))
        .with_field("viscous_heat", FieldData::F32(&qv))
        .with_field("plastic_heat", FieldData::F32(&qp))
        .with_field("av_heat", FieldData::F32(&qa));
    let _: &[Field] = &snap.fields;
    crate::snapshot::write_vtp(path, &snap)
}

/// The camera of a scene's `output.camera`.
pub fn camera(name: &str) -> CameraPreset {
    match name {
        "side" => CameraPreset::Side,
        "top" => CameraPreset::Top,
        "cross_section" => CameraPreset::CrossSection,
        _ => CameraPreset::Oblique,
    }
}

/// Values and range of a frame field (scene `output.frame_field`); `speed_max` fixes the speed range.
pub fn frame_values(field: &str, s: &HostState, speed_max: f32) -> (Vec<f32>, (f32, f32), String) {
    let range_of = |v: &[f32]| {
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for x in v.iter().filter(|x| x.is_finite()) {
            lo = lo.min(*x);
            hi = hi.max(*x);
        }
        if lo > hi {
            (0.0, 1.0)
        } else if lo == hi {
            (lo, lo + 1.0)
        } else {
            (lo, hi)
        }
    };
    match field {
        "pressure" => {
            let v = s.pressure();
            let r = range_of(&v);
            (v, r, "pressure Pa".into())
        }
        "von_mises" => {
            let v = s.von_mises();
            let r = range_of(&v);
            (v, r, "von Mises Pa".into())
        }
        "plastic_strain" => {
            let v: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
            let r = range_of(&v);
            (v, r, "plastic strain".into())
        }
        "density" => {
            let r = range_of(&s.rho);
            (s.rho.clone(), r, "density kg/m3".into())
        }
        "material" | "body" => {
            let shift = if field == "body" {
                pword::BODY_SHIFT
            } else {
                0
            };
            let v: Vec<f32> = s
                .pword
                .iter()
                .map(|w| ((w >> shift) & pword::MATERIAL_MASK) as f32)
                .collect();
            let r = range_of(&v);
            (v, r, field.to_string())
        }
        _ => {
            let v: Vec<f32> = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .collect();
            (
                v,
                (0.0, speed_max.max(f32::MIN_POSITIVE)),
                "speed |v| m/s".into(),
            )
        }
    }
}

/// Frame geometry from the initial particles: centre and half-extent of their bounding box.
pub fn frame_spec(
    scene: &Scene,
    bbox: ([f64; 3], [f64; 3]),
    field_title: String,
    range: (f32, f32),
    time: f64,
) -> FrameSpec {
    let (lo, hi) = bbox;
    let center = [
        (0.5 * (lo[0] + hi[0])) as f32,
        (0.5 * (lo[1] + hi[1])) as f32,
        (0.5 * (lo[2] + hi[2])) as f32,
    ];
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max) as f32 * 0.6;
    let dx = scene.discretisation.dx as f32;
    FrameSpec {
        width: scene.output.width,
        height: scene.output.height,
        camera: camera(&scene.output.camera),
        center,
        extent: extent.max(dx),
        slab_half_width: dx,
        radius: 0.5 * dx,
        colour_map: if scene.output.frame_field == "pressure" {
            ColourMap::CoolWarm
        } else {
            ColourMap::Viridis
        },
        range,
        title: field_title,
        time_label: format!("t = {:.1} ns", time * 1e9),
        background: [255, 255, 255],
    }
}

/// The bounding box of a set of positions.
pub fn bbox(pos: impl Iterator<Item = [f64; 3]>) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in pos {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

struct Outputs {
    dir: PathBuf,
    pvd: PvdWriter,
    csv: CsvLog,
    renderer: Option<Renderer>,
    index: usize,
}

/// Runs a scene to its end time, writing everything under `out`.
pub fn run_scene(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, SimError> {
    let t0 = Instant::now();
    let io = |e: std::io::Error| SimError::Output(e.to_string());
    std::fs::create_dir_all(out).map_err(io)?;
    crate::output::write_atomic(&out.join("scene.toml"), scene.to_toml_string().as_bytes())
        .map_err(io)?;
    let mut sim = Simulation::new(ctx.clone(), scene)?;
    let scene = sim.scene.clone();
    let adapter = AdapterInfo {
        name: ctx.summary.name.clone(),
        backend: ctx.summary.backend.clone(),
    };
    let box0 = bbox(sim.particles.pos.iter().copied());
    let speed_max = sim
        .particles
        .vel
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max) as f32;
    let mut outs = Outputs {
        dir: out.to_path_buf(),
        pvd: PvdWriter::new(out.join("particles.pvd")),
        csv: CsvLog::new(
            out.join("diagnostics.csv"),
            CSV_HEADER.iter().map(|s| s.to_string()).collect(),
        ),
        renderer: if scene.output.frames {
            Some(Renderer::new(&ctx.device).map_err(|e| SimError::Output(e.to_string()))?)
        } else {
            None
        },
        index: 0,
    };
    let n = sim.particles.len();
    let mut warnings: Vec<String> = Vec::new();
    let mut summary = RunSummary {
        scene: scene.name.clone(),
        adapter,
        particles: n,
        steps: 0,
        t_end_s: 0.0,
        wall_s: 0.0,
        particle_steps_per_s: 0.0,
        conservation: Conservation::default(),
        dissipation: Dissipation::default(),
        schedule: sim.features,
        final_totals: sim.initial.clone(),
        outputs: 0,
        operators: Some(crate::diagnostics::evaluate(&mut sim.engine)?),
        warnings: Vec::new(),
        status: "running".into(),
    };
    let state0 = sim.read_state()?;
    let emit = |sim: &Simulation,
                outs: &mut Outputs,
                s: &HostState,
                t: &Totals,
                summary: &mut RunSummary|
     -> Result<(), SimError> {
        let io = |e: std::io::Error| SimError::Output(e.to_string());
        let snap_err = |e: crate::snapshot::SnapshotError| SimError::Output(e.to_string());
        if scene.output.snapshots {
            let name = snapshot_name(outs.index);
            write_snapshot(&outs.dir.join("particles").join(&name), s).map_err(snap_err)?;
            outs.pvd
                .add(t.time, &format!("particles/{name}"))
                .map_err(io)?;
        }
        if let Some(r) = &outs.renderer {
            let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
            let (values, range, title) = frame_values(&scene.output.frame_field, s, speed_max);
            let spec = frame_spec(&scene, box0, title, range, t.time);
            let colours = ParticleColours {
                values: &values,
                explicit: None,
            };
            let img = r
                .render(&ctx.device, &ctx.queue, &pos, &colours, &spec)
                .map_err(|e| SimError::Output(e.to_string()))?;
            crate::render::save_png(&img, &outs.dir.join("frames").join(frame_name(outs.index)))
                .map_err(|e| SimError::Output(e.to_string()))?;
        }
        outs.index += 1;
        summary.outputs = outs.index;
        summary.steps = t.step;
        summary.t_end_s = t.time;
        summary.conservation = conservation(sim, t);
        summary.dissipation = dissipation(sim, t);
        summary.final_totals = t.clone();
        crate::output::write_json(&outs.dir.join("run.json"), &summary).map_err(io)?;
        Ok(())
    };
    let t_init = sim.initial.clone();
    outs.csv
        .push(&csv_row(&sim, &t_init))
        .map_err(|e| SimError::Output(e.to_string()))?;
    emit(&sim, &mut outs, &state0, &t_init, &mut summary)?;
    let t_end = scene.run.t_end;
    let interval = if scene.run.output_interval > 0.0 {
        scene.run.output_interval
    } else {
        t_end.max(f64::MIN_POSITIVE)
    };
    let mut k = 1u64;
    let mut last_good = state0;
    let wall0 = Instant::now();
    let result: Result<(), SimError> = loop {
        // The GPU keeps time in f32 (Kahan pair): "reached" means within TIME_MATCH_REL of the stop.
        if summary.t_end_s >= t_end * (1.0 - TIME_MATCH_REL) || t_end <= 0.0 {
            break Ok(());
        }
        let steps_before = summary.steps;
        let t_stop = (k as f64 * interval).min(t_end);
        k += 1;
        // Batches of readback_interval steps up to the next output: a diagnostics row and the conservation
        // checks after every batch, the snapshot and frame at the output time.
        let batch_result: Result<(), SimError> = loop {
            let (step, reached) = match sim.step_batch(t_stop) {
                Ok(x) => x,
                Err(e) => break Err(e),
            };
            let s = match sim.read_state() {
                Ok(s) => s,
                Err(e) => break Err(e.into()),
            };
            let t = sim.totals(&s);
            let c = conservation(&sim, &t);
            let tol = &scene.conservation;
            if opts.progress {
                let el = wall0.elapsed().as_secs_f64();
                let frac = (step.time() / t_end).clamp(1e-12, 1.0);
                eprint!(
                    "\r  t = {:8.3} ns / {:.1} ns  step {:7}  {:6.1} steps/s  ETA {:6.0} s  energy error {:.2e} KE0   ",
                    step.time() * 1e9,
                    t_end * 1e9,
                    step.steps,
                    step.steps as f64 / el.max(1e-9),
                    el * (1.0 - frac) / frac,
                    c.energy_error_rel_kinetic
                );
                let _ = std::io::stderr().flush();
            }
            if c.energy_error_rel_kinetic > tol.energy_runaway {
                let (particle, speed) = s
                    .vel
                    .iter()
                    .map(|v| ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) as f64).sqrt())
                    .enumerate()
                    .fold(
                        (0, 0.0),
                        |best, (i, v)| if v > best.1 { (i, v) } else { best },
                    );
                break Err(SimError::Runaway {
                    step: t.step,
                    time: t.time,
                    error: c.energy_error_rel_kinetic,
                    limit: tol.energy_runaway,
                    particle,
                    speed,
                });
            }
            let mut violation = None;
            if c.momentum_drift_rel > tol.momentum_tolerance {
                violation = Some((
                    "momentum drift",
                    c.momentum_drift_rel,
                    tol.momentum_tolerance,
                ));
            }
            if c.energy_error_rel_kinetic > tol.energy_tolerance {
                violation = Some((
                    "energy error / KE0",
                    c.energy_error_rel_kinetic,
                    tol.energy_tolerance,
                ));
            }
            if let Some((what, value, tol_v)) = violation {
                if scene.conservation.stop_on_violation {
                    break Err(SimError::Conservation {
                        step: t.step,
                        time: t.time,
                        what,
                        value,
                        tol: tol_v,
                    });
                }
                let msg = format!("{what} {value:.3e} exceeds {tol_v:.3e}");
                if !warnings
                    .iter()
                    .any(|w| w.starts_with(&msg[..msg.find(' ').unwrap_or(0)]))
                {
                    eprintln!("\nwarning: {msg} at t = {:.3e} s", t.time);
                    warnings.push(format!("{msg} at t = {:.3e} s", t.time));
                }
            }
            if t.outside > 0 && !warnings.iter().any(|w| w.contains("outside the region")) {
                warnings.push(format!(
                    "{} particles outside the region of interest at t = {:.3e} s",
                    t.outside, t.time
                ));
            }
            if let Err(e) = outs.csv.push(&csv_row(&sim, &t)) {
                break Err(SimError::Output(e.to_string()));
            }
            if reached {
                if let Err(e) = emit(&sim, &mut outs, &s, &t, &mut summary) {
                    break Err(e);
                }
                last_good = s;
                break Ok(());
            }
            last_good = s;
        };
        if let Err(e) = batch_result {
            break Err(e);
        }
        if summary.steps == steps_before && summary.t_end_s < t_stop * (1.0 - TIME_MATCH_REL) {
            break Err(SimError::Output(format!(
                "no progress at t = {:.6e} s (stop {t_stop:.6e} s)",
                summary.t_end_s
            )));
        }
    };
    if opts.progress {
        eprintln!();
    }
    summary.wall_s = t0.elapsed().as_secs_f64();
    let sim_wall = wall0.elapsed().as_secs_f64().max(1e-9);
    summary.particle_steps_per_s = summary.steps as f64 * n as f64 / sim_wall;
    summary.warnings = warnings;
    match result {
        Ok(()) => {
            summary.status = "completed".into();
            crate::output::write_json(&out.join("run.json"), &summary).map_err(io)?;
            Ok(summary)
        }
        Err(e) => {
            // The last good state is written as its own snapshot, then the run stops with the reason.
            let name = format!("last_good_{}", snapshot_name(outs.index));
            write_snapshot(&out.join("particles").join(&name), &last_good)
                .map_err(|e| SimError::Output(e.to_string()))?;
            summary.status = format!("stopped: {e}");
            crate::output::write_json(&out.join("run.json"), &summary).map_err(io)?;
            Err(e)
        }
    }
}

/// `splat render DIR`: re-renders `frames/` from the snapshots listed in `DIR/particles.pvd`, using the scene
/// copy `DIR/scene.toml` for the frame geometry; `field` and `camera` override the scene's `[output]`.
pub fn render_dir(
    ctx: &GpuContext,
    dir: &Path,
    field: Option<&str>,
    camera_name: Option<&str>,
) -> Result<usize, String> {
    let mut scene = Scene::from_file(&dir.join("scene.toml")).map_err(|e| e.to_string())?;
    if let Some(f) = field {
        if !crate::scene::FRAME_FIELDS.contains(&f) {
            return Err(format!(
                "unknown field `{f}`; one of {}",
                crate::scene::FRAME_FIELDS.join(", ")
            ));
        }
        scene.output.frame_field = f.to_string();
    }
    if let Some(c) = camera_name {
        if !crate::scene::CAMERAS.contains(&c) {
            return Err(format!(
                "unknown camera `{c}`; one of {}",
                crate::scene::CAMERAS.join(", ")
            ));
        }
        scene.output.camera = c.to_string();
    }
    let entries =
        crate::snapshot::read_pvd(&dir.join("particles.pvd")).map_err(|e| e.to_string())?;
    if entries.is_empty() {
        return Err(format!(
            "{} lists no snapshots",
            dir.join("particles.pvd").display()
        ));
    }
    let renderer = Renderer::new(&ctx.device).map_err(|e| e.to_string())?;
    let mut box0 = None;
    let mut speed_max = 0.0f32;
    for (k, (time, file)) in entries.iter().enumerate() {
        let data =
            crate::snapshot::read_vtp(&dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
        let s = host_state_from_vtp(&data).map_err(|e| format!("{file}: {e}"))?;
        if box0.is_none() {
            box0 = Some(bbox(
                s.pos
                    .iter()
                    .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]),
            ));
            speed_max = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .fold(0.0, f32::max);
        }
        let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
        let (values, range, title) = frame_values(&scene.output.frame_field, &s, speed_max);
        let spec = frame_spec(&scene, box0.unwrap_or_default(), title, range, *time);
        let colours = ParticleColours {
            values: &values,
            explicit: None,
        };
        let img = renderer
            .render(&ctx.device, &ctx.queue, &pos, &colours, &spec)
            .map_err(|e| e.to_string())?;
        crate::render::save_png(&img, &dir.join("frames").join(frame_name(k)))
            .map_err(|e| e.to_string())?;
    }
    Ok(entries.len())
}

fn host_state_from_vtp(d: &crate::snapshot::VtpData) -> Result<HostState, String> {
    use crate::snapshot::ArrayData;
    let n = d.points.len();
    let f32s = |name: &str, comps: usize| -> Result<Vec<f32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::F32 { components, values }) if *components == comps => {
                Ok(values.clone())
            }
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let u32s = |name: &str| -> Result<Vec<u32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::U32(v)) => Ok(v.clone()),
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let vel = f32s("velocity", 3)?;
    let rho = f32s("density", 1)?;
    let pressure = f32s("pressure", 1)?;
    let vm = f32s("von_mises", 1)?;
    let eps = f32s("plastic_strain", 1)?;
    let material = u32s("material")?;
    let body = u32s("body")?;
    Ok(HostState {
        step: Default::default(),
        pos: d.points.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect(),
        vel: vel.chunks(3).map(|v| [v[0], v[1], v[2], 0.0]).collect(),
        acc: vec![[0.0; 4]; n],
        rho,
        vol: vec![0.0; n],
        mass: vec![0.0; n],
        energy: vec![[0.0; 4]; n],
        // A deviator with the snapshot's von Mises stress (uniaxial form) and plastic strain.
        dev: vm
            .iter()
            .zip(&eps)
            .map(|(v, e)| [2.0 * v / 3.0, -v / 3.0, -v / 3.0, 0.0, 0.0, 0.0, *e, 0.0])
            .collect(),
        pword: material
            .iter()
            .zip(&body)
            .map(|(m, b)| (m & pword::MATERIAL_MASK) | (b << pword::BODY_SHIFT))
            .collect(),
        impulse: vec![[0.0; 4]; n],
        ang_impulse: vec![[0.0; 4]; n],
        energy2: vec![[0.0; 4]; n],
        stress: pressure
            .iter()
            .map(|p| [-p, 0.0, 0.0, 0.0, 0.0, -p, 0.0, 0.0, 0.0, 0.0, -p, 0.0])
            .collect(),
    })
}
