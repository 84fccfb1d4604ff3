//! One segment of a run: the loop that steps a scene from t = 0 or a checkpoint to its end time, writing the
//! outputs, checkpoints and records on the way.

use super::progress::{interrupt_error, interrupted, ProgressLine, INTERRUPTED};
use super::*;

pub(super) struct Outputs {
    dir: PathBuf,
    pvd: PvdWriter,
    /// `surface.pvd`, when the surfaces are written.
    surface_pvd: Option<PvdWriter>,
    csv: CsvLog,
    renderer: Option<Renderer>,
    index: usize,
}

/// One segment of a run: from t = 0 (`resume` None) or from a checkpoint, to the end time, an error or an
/// interrupt.
pub(super) fn segment(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
    resume: Option<crate::io::checkpoint::Checkpoint>,
    _lock: &crate::io::output::OutputLock,
) -> Result<RunSummary, SimError> {
    INTERRUPTED.store(false, Ordering::SeqCst);
    let t0 = Instant::now();
    let scene_path = out.join("scene.toml");
    // The identity of the scene as scene.toml holds it, carried by every checkpoint.
    let scene_id = crate::io::checkpoint::scene_identity(&scene);
    crate::io::output::write_atomic(&scene_path, scene.to_toml_string().as_bytes())
        .map_err(io_at(&scene_path))?;
    let mut sim = match Simulation::new(ctx.clone(), scene.clone()) {
        Ok(s) => s,
        Err(e) => {
            write_failed_start(out, &scene, &ctx, &e);
            return Err(e);
        }
    };
    let scene = sim.scene.clone();
    // Refuse what would not end well before the first step (runaway outputs, a step count past
    // time.max_steps).
    let dt0 = sim.engine.read_step()?.dt_cfl as f64;
    let est = crate::analysis::cost::estimate(
        &scene,
        sim.particles.len(),
        sim.engine.memory_bytes(),
        Some(dt0),
    );
    if let Some(why) = crate::analysis::cost::refusal(&scene, &est) {
        let e = SimError::Refused(why);
        write_failed_start(out, &scene, &ctx, &e);
        return Err(e);
    }
    let adapter = AdapterInfo {
        name: ctx.summary.name.clone(),
        backend: ctx.summary.backend.clone(),
    };
    let box0 = crate::io::frames::frame_box(&scene, &sim.particles.pos);
    let speed_max = sim
        .particles
        .vel
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max) as f32;
    let header: Vec<String> = CSV_HEADER.iter().map(|s| s.to_string()).collect();
    let pvd_path = out.join("particles.pvd");
    let surface_pvd_path = out.join(SURFACE_PVD);
    // Surfaces are reconstructed at outputs for their files or for surface frames.
    let surfaces_wanted = scene.output.surface.meshes
        || (scene.output.frames && scene.output.frame_style == "surface");
    let csv_path = out.join("diagnostics.csv");
    let mut outs = Outputs {
        dir: out.to_path_buf(),
        pvd: match &resume {
            None => PvdWriter::new(pvd_path.clone()),
            Some(cp) => PvdWriter::resume(pvd_path.clone(), cp.progress.pvd.clone())
                .map_err(io_at(&pvd_path))?,
        },
        surface_pvd: scene
            .output
            .surface
            .meshes
            .then(|| match &resume {
                None => Ok(PvdWriter::new(surface_pvd_path.clone())),
                Some(cp) => {
                    PvdWriter::resume(surface_pvd_path.clone(), cp.progress.surface_pvd.clone())
                }
            })
            .transpose()
            .map_err(io_at(&surface_pvd_path))?,
        csv: match &resume {
            None => CsvLog::new(csv_path.clone(), header),
            Some(cp) => CsvLog::resume(csv_path.clone(), header, cp.progress.csv_rows.clone())
                .map_err(|e| SimError::Output(e.to_string()))?,
        },
        renderer: if scene.output.frames {
            Some(Renderer::new(&ctx.device).map_err(|e| SimError::Output(e.to_string()))?)
        } else {
            None
        },
        index: 0,
    };
    let n = sim.particles.len();
    let operators = match crate::analysis::diagnostics::evaluate(&mut sim.engine) {
        Ok(d) => d,
        Err(e) => {
            let e = SimError::from(e);
            write_failed_start(out, &scene, &ctx, &e);
            return Err(e);
        }
    };
    // The diagnostics' scratch is not needed for the rest of the run.
    sim.engine.release_scratch();
    let bodies = scene
        .bodies
        .iter()
        .enumerate()
        .map(|(b, body)| {
            let mine = sim.particles.body.iter().zip(&sim.particles.fixed);
            let mine: Vec<bool> = mine
                .filter(|(x, _)| **x as usize == b)
                .map(|(_, f)| *f)
                .collect();
            BodyCount {
                name: body.name.clone(),
                particles: mine.len(),
                fixed: mine.iter().filter(|f| **f).count(),
            }
        })
        .collect();
    let mut summary = RunSummary {
        scene: scene.name.clone(),
        adapter,
        energy_error_rel_kinetic: 0.0,
        dx_m: scene.discretisation.dx,
        h_m: scene.smoothing_length(),
        particles: n,
        symmetry: (!scene.symmetry.is_empty()).then(|| SymmetrySummary {
            planes: scene.symmetry.clone(),
            multiplicity: crate::symmetry::Planes::new(&scene.symmetry).multiplicity(),
            note: SYMMETRY_NOTE,
        }),
        bodies,
        steps: 0,
        steps_encoded: 0,
        t_end_s: 0.0,
        wall_s: 0.0,
        particle_steps_per_s: 0.0,
        conservation: Conservation::default(),
        dissipation: Dissipation::default(),
        schedule: sim.features,
        splat: None,
        final_totals: sim.initial.clone(),
        outputs: 0,
        operators: Some(operators),
        warnings: Vec::new(),
        status: "running".into(),
        stop_reason: "t_end".into(),
        surface: surfaces_wanted.then(SurfaceStats::default),
        gpu_bytes: sim.engine.memory_bytes(),
    };
    let state0 = sim.read_state()?;
    let emit = |sim: &Simulation,
                outs: &mut Outputs,
                s: &HostState,
                th: &ThermalFields,
                t: &Totals,
                summary: &mut RunSummary|
     -> Result<(), SimError> {
        let snap_err = |e: crate::io::snapshot::SnapshotError| SimError::Output(e.to_string());
        if scene.output.snapshots {
            let name = snapshot_name(outs.index);
            write_snapshot(&outs.dir.join("particles").join(&name), s, th).map_err(snap_err)?;
            outs.pvd
                .add(t.time, &format!("particles/{name}"))
                .map_err(io_at(&pvd_path))?;
        }
        let mut reconstruct = |cut: bool| -> Result<Surfaces, SimError> {
            let sf = surfaces_of(&scene, box0, s, cut).map_err(SimError::Output)?;
            if let Some(st) = summary.surface.as_mut() {
                st.add(&sf);
            }
            Ok(sf)
        };
        let surface_frames = outs.renderer.is_some() && scene.output.frame_style == "surface";
        let cut = scene.output.camera == "cross_section";
        let surfaces = if scene.output.surface.meshes || (surface_frames && !cut) {
            Some(reconstruct(false)?)
        } else {
            None
        };
        let cut_surfaces = if surface_frames && cut {
            Some(reconstruct(true)?)
        } else {
            None
        };
        let frame_surfaces = if cut {
            cut_surfaces.as_ref()
        } else {
            surfaces.as_ref().filter(|_| surface_frames)
        };
        if let (Some(sf), Some(pvd)) = (&surfaces, outs.surface_pvd.as_mut()) {
            let name = surface_name(outs.index);
            write_surface(&outs.dir.join("surface").join(&name), sf, s, th).map_err(snap_err)?;
            pvd.add(t.time, &format!("surface/{name}"))
                .map_err(io_at(&surface_pvd_path))?;
        }
        if let Some(r) = &outs.renderer {
            let fields = std::iter::once(&scene.output.frame_field)
                .chain(&scene.output.extra_frame_fields)
                .enumerate();
            for (k, field) in fields {
                let dir = if k == 0 {
                    outs.dir.join("frames")
                } else {
                    outs.dir.join(format!("frames_{field}"))
                };
                let frame = FrameInput {
                    scene: &scene,
                    box0,
                    state: s,
                    thermal: th,
                    field,
                    speed_max,
                    time: t.time,
                    contact: summary.splat.as_ref().and_then(|sp| sp.first_contact_s),
                    surfaces: frame_surfaces,
                };
                render_frame(r, &ctx, &frame, &dir.join(frame_name(outs.index)))
                    .map_err(SimError::Output)?;
            }
        }
        outs.index += 1;
        summary.outputs = outs.index;
        record_totals(summary, sim, t);
        let path = outs.dir.join("run.json");
        crate::io::output::write_json(&path, &summary).map_err(io_at(&path))?;
        Ok(())
    };
    let th0 = ThermalFields::of(&sim, &state0);
    let mut tracker = SplatTracker::new(&sim, &state0);
    let tol = &scene.conservation;
    let checkpoint_every = scene.run.checkpoint_interval;
    let fresh = resume.is_none();
    let mut resumed_buffers = None;
    let mut p = match resume {
        None => {
            let t_init = sim.initial.clone();
            if let Some(tr) = tracker.as_mut() {
                tr.update(&t_init, Some(Geometry::of(&state0)));
                summary.splat = Some(tr.summary.clone());
            }
            outs.csv
                .push(&csv_row(&sim, &t_init, summary.splat.as_ref()))
                .map_err(|e| SimError::Output(e.to_string()))?;
            emit(&sim, &mut outs, &state0, &th0, &t_init, &mut summary)?;
            crate::io::checkpoint::RunProgress {
                k: 1,
                after_contact: Vec::new(),
                contact_scheduled: false,
                t_end: scene.run.t_end,
                next_analysis: scene.run.analysis_interval,
                // The spread radius of the last analysis (the totals of batches between analyses repeat it).
                spread_radius: t_init.spread_radius,
                pending_stop: None,
                next_checkpoint: checkpoint_every.unwrap_or(0.0),
                warnings: Vec::new(),
                stop_reason: "t_end".into(),
                outputs: 0,
                steps: 0,
                steps_encoded: 0,
                t_end_s: 0.0,
                conservation: Conservation::default(),
                dissipation: Dissipation::default(),
                final_totals: t_init,
                tracker: None,
                pvd: Vec::new(),
                surface_pvd: Vec::new(),
                surface: None,
                csv_rows: Vec::new(),
                wall_s: 0.0,
                sim_wall_s: 0.0,
            }
        }
        Some(cp) => {
            if cp.particles != n {
                return Err(SimError::Checkpoint(format!(
                    "the checkpoint holds {} particles, its scene gives {n}",
                    cp.particles
                )));
            }
            sim.restore(cp.sim, &cp.buffers)
                .map_err(|e| SimError::Checkpoint(format!("it does not fit its scene: {e}")))?;
            resumed_buffers = Some(cp.buffers);
            let p = cp.progress;
            if let (Some(tr), Some(st)) = (tracker.as_mut(), p.tracker.clone()) {
                tr.restore(st);
            }
            summary.splat = tracker.as_ref().map(|tr| tr.summary.clone());
            summary.steps = p.steps;
            summary.steps_encoded = p.steps_encoded;
            summary.t_end_s = p.t_end_s;
            summary.outputs = p.outputs;
            summary.conservation = p.conservation.clone();
            summary.energy_error_rel_kinetic = p.conservation.energy_error_rel_kinetic;
            summary.dissipation = p.dissipation.clone();
            summary.final_totals = p.final_totals.clone();
            summary.stop_reason = p.stop_reason.clone();
            if summary.surface.is_some() {
                summary.surface = Some(p.surface.clone().unwrap_or_default());
            }
            outs.index = p.outputs;
            p
        }
    };
    // Body 0's particles: the spread radius of the totals.
    let body0: Vec<bool> = state0
        .pword
        .iter()
        .map(|w| w >> pword::BODY_SHIFT == 0)
        .collect();
    drop(state0);
    let interval = if scene.run.output_interval > 0.0 {
        scene.run.output_interval
    } else {
        scene.run.t_end.max(f64::MIN_POSITIVE)
    };
    // Where a failure replays from to its last good step: the state of the last output (or of the resumed
    // checkpoint).
    let mut replay = ReplayPoint {
        sim: sim.bookkeeping(),
        buffers: match resumed_buffers {
            Some(b) => b,
            None => sim.engine.dump_buffers()?,
        },
        batches: Vec::new(),
    };
    let wall0 = Instant::now();
    // The step and time this segment started from (the progress line's rate and ETA).
    let steps0 = summary.steps;
    let time0 = summary.t_end_s;
    let mut progress = ProgressLine::new(opts.progress);
    // Everything a checkpoint needs besides the simulation: the progress with the summary's, the tracker's and
    // the outputs' state folded in.
    let fold = |p: &mut crate::io::checkpoint::RunProgress,
                summary: &RunSummary,
                tracker: &Option<SplatTracker>,
                outs: &Outputs| {
        p.outputs = outs.index;
        p.steps = summary.steps;
        p.steps_encoded = summary.steps_encoded;
        p.t_end_s = summary.t_end_s;
        p.conservation = summary.conservation.clone();
        p.dissipation = summary.dissipation.clone();
        p.final_totals = summary.final_totals.clone();
        p.stop_reason = summary.stop_reason.clone();
        p.tracker = tracker.as_ref().map(|tr| tr.state());
        p.pvd = outs.pvd.entries().to_vec();
        p.surface_pvd = outs
            .surface_pvd
            .as_ref()
            .map_or_else(Vec::new, |w| w.entries().to_vec());
        p.surface = summary.surface.clone();
        p.csv_rows = outs.csv.lines().to_vec();
    };
    let cp_path = out.join(crate::io::checkpoint::FILE);
    // Writes a checkpoint of `buffers` (the GPU state now) and gives them back.
    let write_checkpoint = |sim: &Simulation,
                            p: &crate::io::checkpoint::RunProgress,
                            buffers: Vec<(String, Vec<u8>)>|
     -> Result<Vec<(String, Vec<u8>)>, SimError> {
        let mut p = p.clone();
        p.wall_s += t0.elapsed().as_secs_f64();
        p.sim_wall_s += wall0.elapsed().as_secs_f64();
        let cp = crate::io::checkpoint::Checkpoint {
            scene_toml: scene.to_toml_string(),
            scene_id: scene_id.clone(),
            particles: n,
            sim: sim.bookkeeping(),
            progress: p,
            buffers,
        };
        crate::io::checkpoint::write(&cp_path, &cp).map_err(SimError::Checkpoint)?;
        Ok(cp.buffers)
    };
    if fresh && checkpoint_every.is_none() {
        // Output 0 is an output: a run killed before its next one resumes from t = 0.
        fold(&mut p, &summary, &tracker, &outs);
        replay.buffers = write_checkpoint(&sim, &p, std::mem::take(&mut replay.buffers))?;
    }
    let result: Result<(), SimError> = loop {
        // The GPU keeps time in f32 (Kahan pair): "reached" means within TIME_MATCH_REL of the stop.
        if p.pending_stop.is_none()
            && (summary.t_end_s >= p.t_end * (1.0 - TIME_MATCH_REL) || p.t_end <= 0.0)
        {
            break Ok(());
        }
        let steps_before = summary.steps;
        let t_stop = match p.pending_stop.take() {
            Some(t) => t,
            None => {
                let regular = (p.k as f64 * interval).min(p.t_end);
                let extra = p.after_contact.first().copied().filter(|t| *t < regular);
                match extra {
                    Some(t) => {
                        p.after_contact.remove(0);
                        t
                    }
                    None => {
                        p.k += 1;
                        regular
                    }
                }
            }
        };
        // Batches of readback_interval steps up to the next output: the totals (reduced on the GPU where it can)
        // for a diagnostics row and the conservation checks after every batch, the splat geometry at the analysis
        // readbacks, and the full state for the snapshot and frame at the output time.
        let batch_result: Result<(), SimError> = loop {
            let batch_stop = t_stop.min(p.t_end);
            let (step, reached) = match sim.step_batch(batch_stop) {
                Ok(x) => x,
                Err(e) => break Err(e),
            };
            // Without GPU totals (no f64) the host reduces a full readback of every batch.
            let (mut t, mut full) = match sim.gpu_totals_at(&step, p.spread_radius) {
                Ok(Some(t)) => (t, None),
                Ok(None) => match sim.read_state() {
                    Ok(s) => (sim.totals(&s), Some(s)),
                    Err(e) => break Err(e.into()),
                },
                Err(e) => break Err(e),
            };
            if let Some(tr) = tracker.as_mut() {
                tr.update_probes(&t);
                if !p.contact_scheduled {
                    if let Some(tc) = tr.summary.first_contact_s {
                        p.contact_scheduled = true;
                        let t_end = p.t_end;
                        p.after_contact = scene
                            .output
                            .after_contact
                            .iter()
                            .map(|d| tc + d)
                            .filter(|t| *t > step.time() && *t < t_end)
                            .collect();
                        p.after_contact.sort_by(|a, b| a.total_cmp(b));
                    }
                }
                if let (Some(d), Some(ts)) = (
                    scene.run.stop_after_solidification,
                    tr.summary.first_solidification_s,
                ) {
                    // Stop a set time after the first solidification (not before the current time).
                    let stop = (ts + d).max(step.time());
                    if stop < p.t_end {
                        p.t_end = stop;
                        summary.stop_reason = format!(
                            "{d:e} s after the first solidification (run.stop_after_solidification)"
                        );
                    }
                }
                if let Some(f) = scene.run.stop_when_solidified {
                    let solid = tr.summary.figures.solidified_fraction;
                    if solid >= f && step.time() < p.t_end {
                        p.t_end = step.time();
                        summary.stop_reason = format!(
                            "solidified: {solid:.4} of the droplet's mass at t = {:.6e} s \
                             (run.stop_when_solidified = {f})",
                            step.time()
                        );
                    }
                }
            }
            let reached = reached || step.time() >= p.t_end * (1.0 - TIME_MATCH_REL);
            if reached && full.is_none() {
                match sim.read_state() {
                    Ok(s) => full = Some(s),
                    Err(e) => break Err(e.into()),
                }
            }
            // The geometry: from the full state where it was read, else at the analysis times.
            let analyse = full.is_some() || step.time() >= p.next_analysis * (1.0 - TIME_MATCH_REL);
            if analyse {
                let lean;
                let g = match &full {
                    Some(s) => Geometry::of(s),
                    None => {
                        lean = match sim.read_geometry() {
                            Ok(g) => g,
                            Err(e) => break Err(e.into()),
                        };
                        Geometry {
                            pos: &lean.0,
                            vol: &lean.1,
                            vel: &lean.2,
                        }
                    }
                };
                p.spread_radius = crate::sim::spread_radius_of(g.pos, &body0);
                t.spread_radius = p.spread_radius;
                if let Some(tr) = tracker.as_mut() {
                    tr.update_geometry(step.time(), g);
                    for w in tr.take_warnings() {
                        progress.println(&format!("warning: {w}"));
                        p.warnings.push(w);
                    }
                }
                while p.next_analysis <= step.time() * (1.0 + TIME_MATCH_REL) {
                    if scene.run.analysis_interval <= 0.0 {
                        p.next_analysis = step.time();
                        break;
                    }
                    p.next_analysis += scene.run.analysis_interval;
                }
            }
            if let Some(tr) = tracker.as_ref() {
                summary.splat = Some(tr.summary.clone());
            }
            let c = conservation(&sim, &t);
            {
                let el = wall0.elapsed().as_secs_f64();
                let frac = ((step.time() - time0) / (p.t_end - time0)).clamp(1e-12, 1.0);
                progress.update(
                    (step.time() / p.t_end).clamp(0.0, 1.0),
                    format!(
                        "t = {:.3} ns / {:.1} ns  step {}  {:.1} steps/s  ETA {:.0} s  energy error {:.2e} KE0  \
                         momentum drift {:.2e}",
                        step.time() * 1e9,
                        p.t_end * 1e9,
                        step.steps,
                        (step.steps as u64).saturating_sub(steps0) as f64 / el.max(1e-9),
                        el * (1.0 - frac) / frac,
                        c.energy_error_rel_kinetic,
                        c.momentum_drift_rel
                    ),
                );
            }
            if c.energy_error_rel_kinetic > tol.energy_runaway {
                // The fastest particle names the runaway: its velocities are read only now.
                let vel = match &full {
                    Some(s) => s.vel.clone(),
                    None => sim.engine.field::<4>("vel").unwrap_or_default(),
                };
                let (particle, speed) = vel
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
            // Each exceeded tolerance on its own: an energy alarm does not hide a momentum alarm of the same
            // readback.
            let mut violations = Vec::new();
            if c.momentum_drift_rel > tol.momentum_tolerance {
                violations.push((
                    "momentum drift",
                    c.momentum_drift_rel,
                    tol.momentum_tolerance,
                ));
            }
            if c.energy_error_rel_kinetic > tol.energy_tolerance {
                violations.push((
                    "energy error / KE0",
                    c.energy_error_rel_kinetic,
                    tol.energy_tolerance,
                ));
            }
            if scene.conservation.stop_on_violation {
                if let Some(&(what, value, tol_v)) = violations.first() {
                    break Err(SimError::Conservation {
                        step: t.step,
                        time: t.time,
                        what,
                        value,
                        tol: tol_v,
                    });
                }
            }
            for (what, value, tol_v) in violations {
                if !p.warnings.iter().any(|w| w.starts_with(what)) {
                    let msg = format!(
                        "{what} {value:.3e} exceeds {tol_v:.3e} at t = {:.3e} s",
                        t.time
                    );
                    progress.println(&format!("warning: {msg}"));
                    p.warnings.push(msg);
                }
            }
            if t.outside > 0 && !p.warnings.iter().any(|w| w.contains("outside the region")) {
                p.warnings.push(format!(
                    "{} particles outside the region of interest at t = {:.3e} s",
                    t.outside, t.time
                ));
            }
            if let Err(e) = outs.csv.push(&csv_row(&sim, &t, summary.splat.as_ref())) {
                break Err(SimError::Output(e.to_string()));
            }
            // A good batch: a failure replays it.
            replay.batches.push(batch_stop);
            // `full` holds the state whenever `reached` (read above).
            if let (true, Some(s)) = (reached, full) {
                let th = ThermalFields::of(&sim, &s);
                summary.warnings = p.warnings.clone();
                if let Err(e) = emit(&sim, &mut outs, &s, &th, &t, &mut summary) {
                    break Err(e);
                }
                let buffers = match sim.engine.dump_buffers() {
                    Ok(b) => b,
                    Err(e) => break Err(e.into()),
                };
                replay = ReplayPoint {
                    sim: sim.bookkeeping(),
                    buffers,
                    batches: Vec::new(),
                };
                let due = match checkpoint_every {
                    None => true,
                    Some(c) if c > 0.0 => t.time >= p.next_checkpoint * (1.0 - TIME_MATCH_REL),
                    Some(_) => false,
                };
                let done = t.time >= p.t_end * (1.0 - TIME_MATCH_REL);
                if due || done || interrupted() {
                    if let Some(c) = checkpoint_every.filter(|c| *c > 0.0) {
                        while p.next_checkpoint <= t.time * (1.0 + TIME_MATCH_REL) {
                            p.next_checkpoint += c;
                        }
                    }
                    fold(&mut p, &summary, &tracker, &outs);
                    match write_checkpoint(&sim, &p, std::mem::take(&mut replay.buffers)) {
                        Ok(b) => replay.buffers = b,
                        Err(e) => break Err(e),
                    }
                }
                if interrupted() {
                    break Err(interrupt_error(&t, out));
                }
                break Ok(());
            }
            if interrupted() {
                // Between outputs: the checkpoint resumes this output interval.
                record_totals(&mut summary, &sim, &t);
                p.pending_stop = Some(t_stop);
                break Err(interrupt_error(&t, out));
            }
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
    progress.finish();
    summary.wall_s = p.wall_s + t0.elapsed().as_secs_f64();
    summary.steps_encoded = sim.encoded_steps;
    let sim_wall = (p.sim_wall_s + wall0.elapsed().as_secs_f64()).max(1e-9);
    summary.particle_steps_per_s = summary.steps as f64 * n as f64 / sim_wall;
    summary.warnings = p.warnings.clone();
    let run_json = out.join("run.json");
    // The animation of the frames so far, at the end of every segment that wrote frames.
    if scene.output.frames {
        let frames = out.join("frames");
        let gif = frames.join("splat.gif");
        if let Err(e) = crate::render::assemble_gif(&frames, &gif) {
            p.warnings
                .push(format!("{}: not written: {e}", gif.display()));
            summary.warnings = p.warnings.clone();
        }
    }
    match result {
        Ok(()) => {
            summary.status = "completed".into();
            crate::io::output::write_json(&run_json, &summary).map_err(io_at(&run_json))?;
            Ok(summary)
        }
        Err(e @ SimError::Interrupted { .. }) => {
            if p.pending_stop.is_some() {
                // Between outputs: the state now, as its own snapshot, and a checkpoint of it.
                let s = sim.read_state()?;
                let th = ThermalFields::of(&sim, &s);
                let name = format!("{INTERRUPTED_PREFIX}{}", snapshot_name(outs.index));
                let path = out.join("particles").join(&name);
                write_snapshot(&path, &s, &th).map_err(|e| SimError::Output(e.to_string()))?;
                fold(&mut p, &summary, &tracker, &outs);
                write_checkpoint(&sim, &p, sim.engine.dump_buffers()?)?;
            }
            summary.status = "interrupted".into();
            summary.stop_reason = format!("{e}");
            crate::io::output::write_json(&run_json, &summary).map_err(io_at(&run_json))?;
            Err(e)
        }
        Err(e) => {
            // The run stopped at the step of the last batch the GPU ran.
            if let Some(st) = sim.last_step() {
                summary.steps = st.steps as u64;
                summary.t_end_s = st.time();
            }
            // The state after the last good batch, replayed from the last output, is written as its own
            // snapshot, then the run stops with the reason.
            let name = format!("last_good_{}", snapshot_name(outs.index));
            match replay.run(&mut sim) {
                Ok(good) => {
                    let th = ThermalFields::of(&sim, &good);
                    write_snapshot(&out.join("particles").join(&name), &good, &th)
                        .map_err(|e| SimError::Output(e.to_string()))?;
                }
                Err(why) => summary.warnings.push(format!(
                    "particles/{name}: not written: the replay to the last good step failed: {why}"
                )),
            }
            summary.status = format!("stopped: {e}");
            summary.stop_reason = "error (see status)".into();
            crate::io::output::write_json(&run_json, &summary).map_err(io_at(&run_json))?;
            Err(e)
        }
    }
}

/// Where a failed run replays from to the step of its last good batch: the GPU state and the simulation's
/// bookkeeping at the last output (or at the resumed checkpoint), and the stop times of the good batches since.
/// Stepping is deterministic, so the same batches from the same state give the last good state bit for bit
/// (the full state is read back only at outputs). It costs one checkpoint's worth of host memory.
struct ReplayPoint {
    sim: crate::sim::SimBookkeeping,
    buffers: Vec<(String, Vec<u8>)>,
    batches: Vec<f64>,
}

impl ReplayPoint {
    /// Restores the state and reruns the good batches; the state after them.
    fn run(&self, sim: &mut Simulation) -> Result<HostState, SimError> {
        sim.restore(self.sim.clone(), &self.buffers)
            .map_err(SimError::Checkpoint)?;
        for &t_stop in &self.batches {
            sim.step_batch(t_stop)?;
        }
        Ok(sim.read_state()?)
    }
}
