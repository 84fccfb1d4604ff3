//! One segment of a run: the loop that steps a scene from t = 0 or a checkpoint to its end time, writing the
//! outputs, checkpoints and records on the way.
//!
//! [`segment`] reads as its steps: [`Segment::start`] (the scene's record, the simulation, the outputs, output 0 or
//! the resumed checkpoint), [`Segment::run`] (output interval after output interval, each a loop of batches: step,
//! totals, stop conditions, analysis, conservation checks, diagnostics row, and at the interval's end the outputs
//! and the checkpoint), and [`Segment::finish`] (the record of how the segment ended).

use super::progress::{interrupt_error, interrupted, ProgressLine, INTERRUPTED};
use super::*;
use crate::gpu::layout::GpuStep;
use crate::io::checkpoint::{Checkpoint, RunProgress};

/// GPU buffers by name, as a checkpoint holds them.
type Buffers = Vec<(String, Vec<u8>)>;

/// One segment of a run: from t = 0 (`resume` None) or from a checkpoint, to the end time, an error or an
/// interrupt.
pub(super) fn segment(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
    resume: Option<Checkpoint>,
    _lock: &crate::io::output::OutputLock,
) -> Result<RunSummary, SimError> {
    INTERRUPTED.store(false, Ordering::SeqCst);
    let t0 = Instant::now();
    let mut seg = Segment::start(ctx, scene, out, opts, resume, t0)?;
    let result = seg.run();
    seg.finish(result)
}

/// The files a run writes at its outputs (snapshots, surfaces, frames, `run.json`) and the diagnostics rows.
pub(super) struct Outputs {
    ctx: Arc<GpuContext>,
    scene: Scene,
    dir: PathBuf,
    pvd_path: PathBuf,
    pvd: PvdWriter,
    surface_pvd_path: PathBuf,
    /// `surface.pvd`, when the surfaces are written.
    surface_pvd: Option<PvdWriter>,
    csv: CsvLog,
    renderer: Option<Renderer>,
    /// The frames' box and top speed, from the initial state.
    box0: ([f64; 3], [f64; 3]),
    speed_max: f32,
    index: usize,
}

impl Outputs {
    /// The writers of the run folder `out`: new ones, or those of the checkpoint `resume` continues.
    fn open(
        ctx: Arc<GpuContext>,
        scene: &Scene,
        out: &Path,
        resume: Option<&Checkpoint>,
        box0: ([f64; 3], [f64; 3]),
        speed_max: f32,
    ) -> Result<Self, SimError> {
        let header: Vec<String> = CSV_HEADER.iter().map(|s| s.to_string()).collect();
        let pvd_path = out.join("particles.pvd");
        let surface_pvd_path = out.join(SURFACE_PVD);
        let csv_path = out.join("diagnostics.csv");
        Ok(Outputs {
            dir: out.to_path_buf(),
            pvd: match resume {
                None => PvdWriter::new(pvd_path.clone()),
                Some(cp) => PvdWriter::resume(pvd_path.clone(), cp.progress.pvd.clone())
                    .map_err(io_at(&pvd_path))?,
            },
            surface_pvd: scene
                .output
                .surface
                .meshes
                .then(|| match resume {
                    None => Ok(PvdWriter::new(surface_pvd_path.clone())),
                    Some(cp) => {
                        PvdWriter::resume(surface_pvd_path.clone(), cp.progress.surface_pvd.clone())
                    }
                })
                .transpose()
                .map_err(io_at(&surface_pvd_path))?,
            csv: match resume {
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
            ctx,
            scene: scene.clone(),
            pvd_path,
            surface_pvd_path,
            box0,
            speed_max,
        })
    }

    /// Output `index` of state `s`: its snapshot, surfaces and frames as the scene asks, then the record with
    /// the totals `t`.
    fn emit(
        &mut self,
        sim: &Simulation,
        s: &HostState,
        th: &ThermalFields,
        t: &Totals,
        summary: &mut RunSummary,
    ) -> Result<(), SimError> {
        let scene = &self.scene;
        let snap_err = |e: crate::io::snapshot::SnapshotError| SimError::Output(e.to_string());
        if scene.output.snapshots {
            let name = snapshot_name(self.index);
            write_snapshot(&self.dir.join("particles").join(&name), s, th).map_err(snap_err)?;
            self.pvd
                .add(t.time, &format!("particles/{name}"))
                .map_err(io_at(&self.pvd_path))?;
        }
        let box0 = self.box0;
        let mut reconstruct = |cut: bool| -> Result<Surfaces, SimError> {
            let sf = surfaces_of(scene, box0, s, cut).map_err(SimError::Output)?;
            if let Some(st) = summary.surface.as_mut() {
                st.add(&sf);
            }
            Ok(sf)
        };
        let surface_frames = self.renderer.is_some() && scene.output.frame_style == "surface";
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
        if let (Some(sf), Some(pvd)) = (&surfaces, self.surface_pvd.as_mut()) {
            let name = surface_name(self.index);
            write_surface(&self.dir.join("surface").join(&name), sf, s, th).map_err(snap_err)?;
            pvd.add(t.time, &format!("surface/{name}"))
                .map_err(io_at(&self.surface_pvd_path))?;
        }
        if let Some(r) = &self.renderer {
            let fields = std::iter::once(&scene.output.frame_field)
                .chain(&scene.output.extra_frame_fields)
                .enumerate();
            for (k, field) in fields {
                let dir = if k == 0 {
                    self.dir.join("frames")
                } else {
                    self.dir.join(format!("frames_{field}"))
                };
                let frame = FrameInput {
                    scene,
                    box0,
                    state: s,
                    thermal: th,
                    field,
                    speed_max: self.speed_max,
                    time: t.time,
                    contact: summary.splat.as_ref().and_then(|sp| sp.first_contact_s),
                    surfaces: frame_surfaces,
                };
                render_frame(r, &self.ctx, &frame, &dir.join(frame_name(self.index)))
                    .map_err(SimError::Output)?;
            }
        }
        self.index += 1;
        summary.outputs = self.index;
        record_totals(summary, sim, t);
        summary.history = history(self.csv.lines());
        let path = self.dir.join("run.json");
        crate::io::output::write_json(&path, &summary).map_err(io_at(&path))?;
        Ok(())
    }

    /// A diagnostics row of the totals `t`.
    fn push_row(
        &mut self,
        sim: &Simulation,
        t: &Totals,
        splat: Option<&SplatSummary>,
    ) -> Result<(), SimError> {
        self.csv
            .push(&csv_row(sim, t, splat))
            .map_err(|e| SimError::Output(e.to_string()))
    }
}

/// A segment under way: the simulation, its outputs and record, and the progress a checkpoint carries.
struct Segment {
    scene: Scene,
    out: PathBuf,
    sim: Simulation,
    outs: Outputs,
    summary: RunSummary,
    tracker: Option<SplatTracker>,
    /// Everything a checkpoint needs besides the simulation (the summary's, tracker's and outputs' state folded
    /// in by [`Segment::fold_progress`]).
    p: RunProgress,
    /// Where a failure replays from to its last good step: the state of the last output (or of the resumed
    /// checkpoint).
    replay: ReplayPoint,
    progress: ProgressLine,
    /// The identity of the scene as scene.toml holds it, carried by every checkpoint.
    scene_id: String,
    n: usize,
    /// Body 0's particles: the spread radius of the totals.
    body0: Vec<bool>,
    /// The output interval, s.
    interval: f64,
    checkpoint_every: Option<f64>,
    cp_path: PathBuf,
    /// The segment's start, and its simulation's.
    t0: Instant,
    wall0: Instant,
    /// The step and time this segment started from (the progress line's rate and ETA).
    steps0: u64,
    time0: f64,
}

impl Segment {
    /// Writes the scene's record, builds the simulation (refusing what would not end well before the first
    /// step) and the outputs, then writes output 0 (with a checkpoint of it unless checkpoints are timed) or
    /// restores the checkpoint `resume`.
    fn start(
        ctx: Arc<GpuContext>,
        scene: Scene,
        out: &Path,
        opts: &RunOptions,
        resume: Option<Checkpoint>,
        t0: Instant,
    ) -> Result<Self, SimError> {
        let scene_path = out.join("scene.toml");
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
        refuse_before_the_first_step(&mut sim, &scene, out, &ctx)?;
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
        let mut outs = Outputs::open(ctx.clone(), &scene, out, resume.as_ref(), box0, speed_max)?;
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
        let mut summary = initial_summary(&scene, &sim, adapter, operators);
        let state0 = sim.read_state()?;
        let th0 = ThermalFields::of(&sim, &state0);
        let mut tracker = SplatTracker::new(&sim, &state0);
        let checkpoint_every = scene.run.checkpoint_interval;
        let fresh = resume.is_none();
        let mut resumed_buffers = None;
        let p = match resume {
            None => {
                let t_init = sim.initial.clone();
                if let Some(tr) = tracker.as_mut() {
                    tr.update(&t_init, Some(Geometry::of(&state0)));
                    summary.splat = Some(tr.summary.clone());
                }
                outs.push_row(&sim, &t_init, summary.splat.as_ref())?;
                outs.emit(&sim, &state0, &th0, &t_init, &mut summary)?;
                fresh_progress(&scene, t_init)
            }
            Some(cp) => {
                let n = sim.particles.len();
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
                resume_summary(&mut summary, &p);
                outs.index = p.outputs;
                p
            }
        };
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
        let replay = ReplayPoint {
            sim: sim.bookkeeping(),
            buffers: match resumed_buffers {
                Some(b) => b,
                None => sim.engine.dump_buffers()?,
            },
            batches: Vec::new(),
        };
        let wall0 = Instant::now();
        let mut seg = Segment {
            n: sim.particles.len(),
            cp_path: out.join(crate::io::checkpoint::FILE),
            out: out.to_path_buf(),
            steps0: summary.steps,
            time0: summary.t_end_s,
            progress: ProgressLine::new(opts.progress),
            scene,
            sim,
            outs,
            summary,
            tracker,
            p,
            replay,
            scene_id,
            body0,
            interval,
            checkpoint_every,
            t0,
            wall0,
        };
        if fresh && checkpoint_every.is_none() {
            // Output 0 is an output: a run killed before its next one resumes from t = 0.
            seg.checkpoint()?;
        }
        Ok(seg)
    }

    /// Output interval after output interval, to the end time, an error or an interrupt.
    fn run(&mut self) -> Result<(), SimError> {
        while let Some(t_stop) = self.next_stop() {
            let steps_before = self.summary.steps;
            self.run_interval(t_stop)?;
            if self.summary.steps == steps_before
                && self.summary.t_end_s < t_stop * (1.0 - TIME_MATCH_REL)
            {
                return Err(SimError::Output(format!(
                    "no progress at t = {:.6e} s (stop {t_stop:.6e} s)",
                    self.summary.t_end_s
                )));
            }
        }
        Ok(())
    }

    /// The time of the next output (a regular one, or one at a delay after the first contact), or None once the
    /// end time is reached.
    fn next_stop(&mut self) -> Option<f64> {
        let p = &mut self.p;
        // The GPU keeps time in f32 (Kahan pair): "reached" means within TIME_MATCH_REL of the stop.
        if p.pending_stop.is_none()
            && (self.summary.t_end_s >= p.t_end * (1.0 - TIME_MATCH_REL) || p.t_end <= 0.0)
        {
            return None;
        }
        Some(match p.pending_stop.take() {
            Some(t) => t,
            None => {
                let regular = (p.k as f64 * self.interval).min(p.t_end);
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
        })
    }

    /// Batches of readback_interval steps up to the output at `t_stop`: the totals (reduced on the GPU where it
    /// can) for a diagnostics row and the conservation checks after every batch, the splat geometry at the
    /// analysis readbacks, and the full state for the snapshot and frame at the output time.
    fn run_interval(&mut self, t_stop: f64) -> Result<(), SimError> {
        loop {
            let batch_stop = t_stop.min(self.p.t_end);
            let (step, reached) = self.sim.step_batch(batch_stop)?;
            let (mut t, mut full) = self.read_totals(&step)?;
            self.track(&step, &t);
            let reached = reached || step.time() >= self.p.t_end * (1.0 - TIME_MATCH_REL);
            if reached && full.is_none() {
                full = Some(self.sim.read_state()?);
            }
            // The geometry: from the full state where it was read, else at the analysis times.
            if full.is_some() || step.time() >= self.p.next_analysis * (1.0 - TIME_MATCH_REL) {
                self.analyse(&step, full.as_ref(), &mut t)?;
            }
            if let Some(tr) = self.tracker.as_ref() {
                self.summary.splat = Some(tr.summary.clone());
            }
            let c = conservation(&self.sim, &t);
            self.show_progress(&step, &c);
            self.check_conservation(&t, &c, full.as_ref())?;
            self.outs
                .push_row(&self.sim, &t, self.summary.splat.as_ref())?;
            // A good batch: a failure replays it.
            self.replay.batches.push(batch_stop);
            // `full` holds the state whenever `reached` (read above).
            if let (true, Some(s)) = (reached, full) {
                return self.output(&t, s);
            }
            if interrupted() {
                // Between outputs: the checkpoint resumes this output interval.
                record_totals(&mut self.summary, &self.sim, &t);
                self.p.pending_stop = Some(t_stop);
                return Err(interrupt_error(&t, &self.out));
            }
        }
    }

    /// The totals after the batch `step`, and the full state where the host reduced them from it (without GPU
    /// totals, no f64, every batch is read back).
    fn read_totals(&self, step: &GpuStep) -> Result<(Totals, Option<HostState>), SimError> {
        Ok(match self.sim.gpu_totals_at(step, self.p.spread_radius)? {
            Some(t) => (t, None),
            None => {
                let s = self.sim.read_state()?;
                (self.sim.totals(&s), Some(s))
            }
        })
    }

    /// The splat tracker's probes from the totals `t`, the outputs after the first contact, and the stop
    /// conditions of `[run]` that the splat decides.
    fn track(&mut self, step: &GpuStep, t: &Totals) {
        let Some(tr) = self.tracker.as_mut() else {
            return;
        };
        let (scene, p) = (&self.scene, &mut self.p);
        tr.update_probes(t);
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
                self.summary.stop_reason = format!(
                    "{d:e} s after the first solidification (run.stop_after_solidification)"
                );
            }
        }
        if let Some(f) = scene.run.stop_when_solidified {
            let solid = tr.summary.figures.solidified_fraction;
            if solid >= f && step.time() < p.t_end {
                p.t_end = step.time();
                self.summary.stop_reason = format!(
                    "solidified: {solid:.4} of the droplet's mass at t = {:.6e} s \
                     (run.stop_when_solidified = {f})",
                    step.time()
                );
            }
        }
    }

    /// The splat geometry after the batch `step` (from the full state where it was read, else a lean readback):
    /// the spread radius of the totals `t` and the tracker's figures; then the next analysis time.
    fn analyse(
        &mut self,
        step: &GpuStep,
        full: Option<&HostState>,
        t: &mut Totals,
    ) -> Result<(), SimError> {
        let lean;
        let g = match full {
            Some(s) => Geometry::of(s),
            None => {
                lean = self.sim.read_geometry()?;
                Geometry {
                    pos: &lean.0,
                    vol: &lean.1,
                    vel: &lean.2,
                }
            }
        };
        let p = &mut self.p;
        p.spread_radius = crate::sim::spread_radius_of(g.pos, &self.body0);
        t.spread_radius = p.spread_radius;
        if let Some(tr) = self.tracker.as_mut() {
            tr.update_geometry(step.time(), g);
            for w in tr.take_warnings() {
                self.progress.println(&format!("warning: {w}"));
                p.warnings.push(w);
            }
        }
        let every = self.scene.run.analysis_interval;
        while p.next_analysis <= step.time() * (1.0 + TIME_MATCH_REL) {
            if every <= 0.0 {
                p.next_analysis = step.time();
                break;
            }
            p.next_analysis += every;
        }
        Ok(())
    }

    /// The progress line after the batch `step`, with its conservation figures `c`.
    fn show_progress(&mut self, step: &GpuStep, c: &Conservation) {
        let (p, time0) = (&self.p, self.time0);
        let el = self.wall0.elapsed().as_secs_f64();
        let frac = ((step.time() - time0) / (p.t_end - time0)).clamp(1e-12, 1.0);
        self.progress.update(
            (step.time() / p.t_end).clamp(0.0, 1.0),
            format!(
                "t = {:.3} ns / {:.1} ns  step {}  {:.1} steps/s  ETA {:.0} s  energy error {:.2e} KE0  \
                 momentum drift {:.2e}",
                step.time() * 1e9,
                p.t_end * 1e9,
                step.steps,
                (step.steps as u64).saturating_sub(self.steps0) as f64 / el.max(1e-9),
                el * (1.0 - frac) / frac,
                c.energy_error_rel_kinetic,
                c.momentum_drift_rel
            ),
        );
    }

    /// The conservation checks of the totals `t` (figures `c`): a runaway stops the run (naming its fastest
    /// particle, from `full` or a readback of the velocities), an exceeded tolerance stops it
    /// (`conservation.stop_on_violation`) or warns once; particles outside the region of interest warn once.
    fn check_conservation(
        &mut self,
        t: &Totals,
        c: &Conservation,
        full: Option<&HostState>,
    ) -> Result<(), SimError> {
        let tol = &self.scene.conservation;
        if c.energy_error_rel_kinetic > tol.energy_runaway {
            // The fastest particle names the runaway: its velocities are read only now.
            let vel = match full {
                Some(s) => s.vel.clone(),
                None => self.sim.engine.field::<4>("vel").unwrap_or_default(),
            };
            let (particle, speed) = vel
                .iter()
                .map(|v| ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) as f64).sqrt())
                .enumerate()
                .fold(
                    (0, 0.0),
                    |best, (i, v)| if v > best.1 { (i, v) } else { best },
                );
            return Err(SimError::Runaway {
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
        if tol.stop_on_violation {
            if let Some(&(what, value, tol_v)) = violations.first() {
                return Err(SimError::Conservation {
                    step: t.step,
                    time: t.time,
                    what,
                    value,
                    tol: tol_v,
                });
            }
        }
        let warnings = &mut self.p.warnings;
        for (what, value, tol_v) in violations {
            if !warnings.iter().any(|w| w.starts_with(what)) {
                let msg = format!(
                    "{what} {value:.3e} exceeds {tol_v:.3e} at t = {:.3e} s",
                    t.time
                );
                self.progress.println(&format!("warning: {msg}"));
                warnings.push(msg);
            }
        }
        if t.outside > 0 && !warnings.iter().any(|w| w.contains("outside the region")) {
            warnings.push(format!(
                "{} particles outside the region of interest at t = {:.3e} s",
                t.outside, t.time
            ));
        }
        Ok(())
    }

    /// The output of the state `s` (totals `t`) at the end of an interval: its files and record, the new replay
    /// point, and a checkpoint when one is due (or the run ends, or is interrupted).
    fn output(&mut self, t: &Totals, s: HostState) -> Result<(), SimError> {
        let th = ThermalFields::of(&self.sim, &s);
        self.summary.warnings = self.p.warnings.clone();
        self.outs.emit(&self.sim, &s, &th, t, &mut self.summary)?;
        let buffers = self.sim.engine.dump_buffers()?;
        self.replay = ReplayPoint {
            sim: self.sim.bookkeeping(),
            buffers,
            batches: Vec::new(),
        };
        let p = &mut self.p;
        let due = match self.checkpoint_every {
            None => true,
            Some(c) if c > 0.0 => t.time >= p.next_checkpoint * (1.0 - TIME_MATCH_REL),
            Some(_) => false,
        };
        let done = t.time >= p.t_end * (1.0 - TIME_MATCH_REL);
        if due || done || interrupted() {
            if let Some(c) = self.checkpoint_every.filter(|c| *c > 0.0) {
                while p.next_checkpoint <= t.time * (1.0 + TIME_MATCH_REL) {
                    p.next_checkpoint += c;
                }
            }
            self.checkpoint()?;
        }
        if interrupted() {
            return Err(interrupt_error(t, &self.out));
        }
        Ok(())
    }

    /// Folds the summary's, the tracker's and the outputs' state into the progress a checkpoint carries.
    fn fold_progress(&mut self) {
        let (p, summary, outs) = (&mut self.p, &self.summary, &self.outs);
        p.outputs = outs.index;
        p.steps = summary.steps;
        p.steps_encoded = summary.steps_encoded;
        p.t_end_s = summary.t_end_s;
        p.conservation = summary.conservation.clone();
        p.dissipation = summary.dissipation.clone();
        p.final_totals = summary.final_totals.clone();
        p.stop_reason = summary.stop_reason.clone();
        p.tracker = self.tracker.as_ref().map(|tr| tr.state());
        p.pvd = outs.pvd.entries().to_vec();
        p.surface_pvd = outs
            .surface_pvd
            .as_ref()
            .map_or_else(Vec::new, |w| w.entries().to_vec());
        p.surface = summary.surface.clone();
        p.csv_rows = outs.csv.lines().to_vec();
    }

    /// A checkpoint of the replay point's buffers (the GPU state now), which it keeps.
    fn checkpoint(&mut self) -> Result<(), SimError> {
        self.fold_progress();
        let buffers = std::mem::take(&mut self.replay.buffers);
        self.replay.buffers = self.write_checkpoint(buffers)?;
        Ok(())
    }

    /// Writes a checkpoint of `buffers` (the GPU state now) and gives them back.
    fn write_checkpoint(&self, buffers: Buffers) -> Result<Buffers, SimError> {
        let mut p = self.p.clone();
        p.wall_s += self.t0.elapsed().as_secs_f64();
        p.sim_wall_s += self.wall0.elapsed().as_secs_f64();
        let cp = Checkpoint {
            scene_toml: self.scene.to_toml_string(),
            scene_id: self.scene_id.clone(),
            particles: self.n,
            sim: self.sim.bookkeeping(),
            progress: p,
            buffers,
        };
        crate::io::checkpoint::write(&self.cp_path, &cp).map_err(SimError::Checkpoint)?;
        Ok(cp.buffers)
    }

    /// The record of how the segment ended (`result`): completed; interrupted (between outputs with a snapshot
    /// and a checkpoint of the state now); or stopped by an error, with the last good state replayed and written.
    fn finish(mut self, result: Result<(), SimError>) -> Result<RunSummary, SimError> {
        let out = self.out.clone();
        self.progress.finish();
        let summary = &mut self.summary;
        summary.wall_s = self.p.wall_s + self.t0.elapsed().as_secs_f64();
        summary.steps_encoded = self.sim.encoded_steps;
        let sim_wall = (self.p.sim_wall_s + self.wall0.elapsed().as_secs_f64()).max(1e-9);
        summary.particle_steps_per_s = summary.steps as f64 * self.n as f64 / sim_wall;
        summary.warnings = self.p.warnings.clone();
        summary.history = history(self.outs.csv.lines());
        let run_json = out.join("run.json");
        // The animation of the frames so far, at the end of every segment that wrote frames.
        if self.scene.output.frames {
            let frames = out.join("frames");
            let gif = frames.join("splat.gif");
            if let Err(e) = crate::io::frames::assemble_gif(&frames, &gif) {
                self.p
                    .warnings
                    .push(format!("{}: not written: {e}", gif.display()));
                summary.warnings = self.p.warnings.clone();
            }
        }
        match result {
            Ok(()) => {
                self.summary.status = "completed".into();
                crate::io::output::write_json(&run_json, &self.summary)
                    .map_err(io_at(&run_json))?;
                Ok(self.summary)
            }
            Err(e @ SimError::Interrupted { .. }) => {
                if self.p.pending_stop.is_some() {
                    // Between outputs: the state now, as its own snapshot, and a checkpoint of it.
                    let s = self.sim.read_state()?;
                    let th = ThermalFields::of(&self.sim, &s);
                    let name = format!("{INTERRUPTED_PREFIX}{}", snapshot_name(self.outs.index));
                    let path = out.join("particles").join(&name);
                    write_snapshot(&path, &s, &th).map_err(|e| SimError::Output(e.to_string()))?;
                    self.fold_progress();
                    self.write_checkpoint(self.sim.engine.dump_buffers()?)?;
                }
                self.summary.status = "interrupted".into();
                self.summary.stop_reason = format!("{e}");
                crate::io::output::write_json(&run_json, &self.summary)
                    .map_err(io_at(&run_json))?;
                Err(e)
            }
            Err(e) => {
                let summary = &mut self.summary;
                // The run stopped at the step of the last batch the GPU ran.
                if let Some(st) = self.sim.last_step() {
                    summary.steps = st.steps as u64;
                    summary.t_end_s = st.time();
                }
                // The state after the last good batch, replayed from the last output, is written as its own
                // snapshot, then the run stops with the reason.
                let name = format!("last_good_{}", snapshot_name(self.outs.index));
                match self.replay.run(&mut self.sim) {
                    Ok(good) => {
                        let th = ThermalFields::of(&self.sim, &good);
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
}

/// Refuses what would not end well before the first step (runaway outputs, a step count past
/// time.max_steps), from the cost estimate at the initial step.
fn refuse_before_the_first_step(
    sim: &mut Simulation,
    scene: &Scene,
    out: &Path,
    ctx: &GpuContext,
) -> Result<(), SimError> {
    let dt0 = sim.engine.read_step()?.dt_cfl as f64;
    let est = crate::analysis::cost::estimate(
        scene,
        sim.particles.len(),
        sim.engine.memory_bytes(),
        Some(dt0),
    );
    if let Some(why) = crate::analysis::cost::refusal(scene, &est) {
        let e = SimError::Refused(why);
        write_failed_start(out, scene, ctx, &e);
        return Err(e);
    }
    Ok(())
}

/// The record of a segment before its first step: the scene's counts, the operators at t = 0, status
/// `running`.
fn initial_summary(
    scene: &Scene,
    sim: &Simulation,
    adapter: AdapterInfo,
    operators: crate::analysis::diagnostics::OperatorDiagnostics,
) -> RunSummary {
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
    let surfaces_wanted = scene.output.surface.meshes
        || (scene.output.frames && scene.output.frame_style == "surface");
    RunSummary {
        scene: scene.name.clone(),
        adapter,
        energy_error_rel_kinetic: 0.0,
        dx_m: scene.discretisation.dx,
        h_m: scene.smoothing_length(),
        particles: sim.particles.len(),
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
        // Surfaces are reconstructed at outputs for their files or for surface frames.
        surface: surfaces_wanted.then(SurfaceStats::default),
        gpu_bytes: sim.engine.memory_bytes(),
        history: History::default(),
    }
}

/// The progress of a segment from t = 0, after output 0 (totals `t_init`).
fn fresh_progress(scene: &Scene, t_init: Totals) -> RunProgress {
    RunProgress {
        k: 1,
        after_contact: Vec::new(),
        contact_scheduled: false,
        t_end: scene.run.t_end,
        next_analysis: scene.run.analysis_interval,
        // The spread radius of the last analysis (the totals of batches between analyses repeat it).
        spread_radius: t_init.spread_radius,
        pending_stop: None,
        next_checkpoint: scene.run.checkpoint_interval.unwrap_or(0.0),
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

/// The record of a resumed segment: the figures of the checkpoint's progress `p`.
fn resume_summary(summary: &mut RunSummary, p: &RunProgress) {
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
