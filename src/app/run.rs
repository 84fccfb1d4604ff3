//! `splat run`: the main job. Advances a scene to `run.t_end`, writing at every output time a ParaView snapshot,
//! a rendered frame, a row of `diagnostics.csv` and `run.json`; all files are written whole (temporary + rename).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crate::gpu::layout::pword;
use crate::gpu::GpuContext;
use crate::io::frames::surfaces_of;
use crate::io::output::Claim;
use crate::io::snapshot::{
    frame_name, snapshot_name, CsvLog, Field, FieldData, PvdWriter, Snapshot,
};
use crate::io::surface::Surfaces;
use crate::render::Renderer;
use crate::scene::Scene;
use crate::sim::{HostState, SimError, Simulation, Totals};

pub use crate::analysis::tracker::{
    FragmentRecord, Geometry, SplatSummary, SplatTracker, SPREAD_HOLD_ANALYSES,
};
pub use crate::io::frames::{
    bbox, camera, frame_colouring, frame_spec, frame_values, render_dir, render_frame,
    surface_name, FrameColouring, FrameInput, PHASE_COLOURS,
};

/// Options of a run beyond the scene.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print a progress line on stderr.
    pub progress: bool,
    /// Remove another run's outputs from the output folder instead of refusing it.
    pub force: bool,
}

/// What a run produced; also the body of `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub adapter: AdapterInfo,
    /// The headline error: |E - E0| / KE0 at the last readback (as `conservation.energy_error_rel_kinetic`; the
    /// energy goal is 1e-3 of it).
    pub energy_error_rel_kinetic: f64,
    /// Particle spacing dx and smoothing length h, m.
    pub dx_m: f64,
    pub h_m: f64,
    pub particles: usize,
    /// Particles per body, in the scene's order.
    pub bodies: Vec<BodyCount>,
    pub steps: u64,
    /// Time steps the GPU ran: `steps` plus the no-op steps that batches ran past their stop times.
    pub steps_encoded: u64,
    pub t_end_s: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub conservation: Conservation,
    /// Fractions of the initial kinetic energy taken by each dissipation mechanism.
    pub dissipation: Dissipation,
    pub schedule: crate::gpu::engine::Features,
    /// Splat analytics (scenes with a droplet and a substrate; definitions in `crate::analysis::splat` and docs/outputs.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub splat: Option<SplatSummary>,
    pub final_totals: Totals,
    pub outputs: usize,
    /// Operator diagnostics at t = 0 (neighbours, conditioning, fallbacks, linear reproduction).
    pub operators: Option<crate::analysis::diagnostics::OperatorDiagnostics>,
    /// Warnings raised on the way (tolerances exceeded, particles outside the region of interest).
    pub warnings: Vec<String>,
    pub status: String,
    /// Why a completed run ended: "t_end", or what stopped it first (`run.stop_when_solidified`,
    /// `run.stop_after_solidification`).
    pub stop_reason: String,
    /// The surface reconstructions (`output.surface.meshes` or `output.frame_style = "surface"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<SurfaceStats>,
    /// Symmetry planes (`[[symmetry]]`): what the figures speak of.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub symmetry: Option<SymmetrySummary>,
    /// Bytes of the GPU buffers the run's engine holds (`Engine::memory_bytes`).
    pub gpu_bytes: u64,
}

/// run.json `symmetry`: the planes, and which figures are of the mirrored whole.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SymmetrySummary {
    pub planes: Vec<crate::symmetry::SymmetryPlane>,
    /// Copies of the computed part in the whole (2^planes).
    pub multiplicity: usize,
    /// What is of the whole and what of the computed part.
    pub note: &'static str,
}

/// run.json `symmetry.note`.
pub const SYMMETRY_NOTE: &str = "splat figures, momentum and angular momentum are of the mirrored whole; \
    particles, energies, dissipation and snapshots are of the computed part (the whole holds `multiplicity` \
    times its energies; relative energy errors are the same)";

/// What the surface reconstructions cost and gave (run.json `surface`).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SurfaceStats {
    /// Outputs whose surfaces were reconstructed.
    pub reconstructions: usize,
    /// Wall-clock time of all of them, s (splashsurf on the CPU, all cores), and per reconstruction.
    pub seconds: f64,
    pub seconds_per_reconstruction: f64,
    /// Vertices and triangles of the last one, all bodies.
    pub vertices: usize,
    pub triangles: usize,
}

impl SurfaceStats {
    fn add(&mut self, sf: &Surfaces) {
        self.reconstructions += 1;
        self.seconds += sf.seconds;
        self.seconds_per_reconstruction = self.seconds / self.reconstructions as f64;
        (self.vertices, self.triangles) = sf.counts();
    }
}

/// One body's particles in `run.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BodyCount {
    pub name: String,
    pub particles: usize,
    /// Of them, clamped (fixed) particles.
    pub fixed: usize,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub backend: String,
}

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Conservation {
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    /// |E - E0| / |E0|.
    pub energy_error_rel_total: f64,
    /// |E - E0| / KE0.
    pub energy_error_rel_kinetic: f64,
    /// Shadow energy error / KE0 (docs/method.md section 5).
    pub shadow_error_rel_kinetic: f64,
    /// (integrated stored - closed-form stored) / KE0.
    pub stored_energy_gap_rel_kinetic: f64,
    /// Error of the conducted heat (sum m H_c + heat absorbed by held particles) relative to sum m |H_c| at
    /// t = 0: conduction moves heat and makes none.
    pub heat_error_rel: f64,
}

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Dissipation {
    pub viscosity: f64,
    pub plasticity: f64,
    pub artificial_viscosity: f64,
    pub hourglass: f64,
    pub density_diffusion: f64,
    /// Work of the separating contacts' forces (stored in the contact potential plus friction work).
    pub contact_work: f64,
    /// The contact potential at this state: contact_work - contact_potential is the friction work plus the
    /// integrator's error.
    pub contact_potential: f64,
    /// The friction's dissipated heat (a part of contact_work, which heats both sides of the contact).
    pub friction_heat: f64,
    pub kinetic_energy_fraction_remaining: f64,
    /// Spread factor of body 0 (the droplet): lateral extent over its initial value (see `sim::Totals`).
    pub spread_factor: f64,
}

/// Relative tolerance within which the GPU's f32 time counts as having reached a stop time: the GPU lands on the
/// f32 stop time (6e-8 of it from the f64 one) or within its own [`crate::gpu::engine::STOP_REACHED_REL`] of it,
/// both inside this.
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
    "heat_J",
    "heat_absorbed_J",
    "heat_error_rel",
    "splat_gap_m",
    "splat_in_contact",
    "splat_spread_factor",
    "splat_height_m",
    "splat_thickness_m",
    "splat_solidified_fraction",
    "splat_solidified_particles",
    "splat_fragments",
    "splat_fragment_mass_fraction",
    "substrate_max_temperature_C",
    "splat_fragment_largest_diameter_m",
    "splat_fragment_max_speed_m_s",
    "splat_wetted_area_fraction",
    "splat_frozen_layer_thickness_m",
    "contact_work_frac",
    "contact_potential_frac",
    "splat_contact_radius_m",
    "splat_thickness_particles",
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
        heat_error_rel: d.heat_error_rel.abs(),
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
        contact_work: t.contact_work / ke0,
        contact_potential: t.contact_potential / ke0,
        friction_heat: t.friction_heat / ke0,
        kinetic_energy_fraction_remaining: t.kinetic / ke0,
        spread_factor: t.spread_radius / sim.initial.spread_radius.max(f64::MIN_POSITIVE),
    }
}

fn csv_row(sim: &Simulation, t: &Totals, splat: Option<&SplatSummary>) -> Vec<f64> {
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
        t.heat,
        t.heat_absorbed,
        c.heat_error_rel,
    ]
    .into_iter()
    .chain(match splat {
        Some(sp) => {
            let f = &sp.figures;
            vec![
                f.gap_m,
                f.in_contact as u8 as f64,
                f.spread_factor,
                f.height_m,
                f.thickness_m,
                f.solidified_fraction,
                sp.solidified_particles as f64,
                f.fragments as f64,
                f.fragment_mass_fraction,
                f.max_substrate_temperature_c,
                f.fragment_largest_diameter_m,
                f.fragment_max_speed_m_s,
                f.wetted_area_fraction,
                f.frozen_layer_thickness_m,
            ]
        }
        None => vec![f64::NAN; 14],
    })
    .chain([
        d.contact_work,
        d.contact_potential,
        splat.map_or(f64::NAN, |sp| sp.figures.contact_radius_m),
        splat.map_or(f64::NAN, |sp| sp.figures.thickness_particles),
    ])
    .collect()
}

/// Thermal fields of a state, derived on the host from the enthalpy (see [`HostState::phase`]).
#[derive(Debug, Clone, Default)]
pub struct ThermalFields {
    /// deg C.
    pub temperature: Vec<f32>,
    pub liquid_fraction: Vec<f32>,
}

impl ThermalFields {
    pub fn of(sim: &Simulation, s: &HostState) -> Self {
        let (temperature, liquid_fraction) =
            s.phase(&sim.materials, sim.features.dissipation_heating);
        Self {
            temperature,
            liquid_fraction,
        }
    }
}

/// Writes one ParaView snapshot of a state.
pub fn write_snapshot(
    path: &Path,
    s: &HostState,
    th: &ThermalFields,
) -> Result<(), crate::io::snapshot::SnapshotError> {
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
    let phase: Vec<u32> = s.pword.iter().map(|w| crate::sim::phase_code(*w)).collect();
    let t_solid: Vec<f32> = s.heat.iter().map(|h| h[3]).collect();
    let absorbed: Vec<f32> = s.heat.iter().map(|h| h[2]).collect();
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
        .with_field("av_heat", FieldData::F32(&qa))
        .with_field("temperature", FieldData::F32(&th.temperature))
        .with_field("liquid_fraction", FieldData::F32(&th.liquid_fraction))
        .with_field("phase", FieldData::U32(&phase))
        .with_field("solidification_time", FieldData::F32(&t_solid))
        .with_field("heat_absorbed", FieldData::F32(&absorbed));
    let _: &[Field] = &snap.fields;
    crate::io::snapshot::write_vtp(path, &snap)
}

/// Writes the surfaces of all bodies as one triangle mesh (`surface/surface_NNNNNN.vtp`): point fields `body`,
/// `normal`, and the particles' `velocity`, `pressure`, `temperature` and `liquid_fraction` interpolated to the
/// vertices.
pub fn write_surface(
    path: &Path,
    sf: &Surfaces,
    s: &HostState,
    th: &ThermalFields,
) -> Result<(), crate::io::snapshot::SnapshotError> {
    let mut vertices = Vec::new();
    let mut normals = Vec::new();
    let mut triangles = Vec::new();
    let mut body = Vec::new();
    let pressure = s.pressure();
    let vel: [Vec<f32>; 3] = [0, 1, 2].map(|k| s.vel.iter().map(|v| v[k]).collect());
    let thermal = th.temperature.len() == s.len();
    let (mut v_out, mut p_out, mut t_out, mut l_out) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for b in &sf.bodies {
        let base = vertices.len() as u32;
        vertices.extend_from_slice(&b.vertices);
        normals.extend_from_slice(&b.normals);
        triangles.extend(b.triangles.iter().map(|t| t.map(|i| base + i)));
        body.extend(std::iter::repeat_n(b.body, b.vertices.len()));
        let [vx, vy, vz] = [0, 1, 2].map(|k| b.interpolate(&vel[k]));
        v_out.extend((0..vx.len()).map(|i| [vx[i], vy[i], vz[i]]));
        p_out.extend(b.interpolate(&pressure));
        if thermal {
            t_out.extend(b.interpolate(&th.temperature));
            l_out.extend(b.interpolate(&th.liquid_fraction));
        }
    }
    let mut snap = Snapshot::new(s.step.time(), s.step.steps as u64, &vertices)
        .with_triangles(&triangles)
        .with_field("body", FieldData::U32(&body))
        .with_field("normal", FieldData::Vec3(&normals))
        .with_field("velocity", FieldData::Vec3(&v_out))
        .with_field("pressure", FieldData::F32(&p_out));
    if thermal {
        snap = snap
            .with_field("temperature", FieldData::F32(&t_out))
            .with_field("liquid_fraction", FieldData::F32(&l_out));
    }
    crate::io::snapshot::write_vtp(path, &snap)
}

struct Outputs {
    dir: PathBuf,
    pvd: PvdWriter,
    /// `surface.pvd`, when the surfaces are written.
    surface_pvd: Option<PvdWriter>,
    csv: CsvLog,
    renderer: Option<Renderer>,
    index: usize,
}

/// The series of the surface meshes, beside `particles.pvd`.
pub const SURFACE_PVD: &str = "surface.pvd";

/// Seconds between the plain progress lines when stderr is not a terminal (logs, Slurm task output).
const PLAIN_PROGRESS_INTERVAL_S: f64 = 10.0;
/// Resolution of the progress bar (positions per run).
const PROGRESS_BAR_LEN: u64 = 1000;

/// The progress of a run on stderr: an indicatif bar on a terminal, plain lines every
/// [`PLAIN_PROGRESS_INTERVAL_S`] otherwise, or nothing (`--quiet`).
enum ProgressLine {
    Off,
    Bar(indicatif::ProgressBar),
    Plain { last: Option<Instant> },
}

impl ProgressLine {
    fn new(on: bool) -> Self {
        use std::io::IsTerminal;
        if !on {
            return Self::Off;
        }
        if !std::io::stderr().is_terminal() {
            return Self::Plain { last: None };
        }
        let bar = indicatif::ProgressBar::new(PROGRESS_BAR_LEN);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} {percent:>3}%  {msg}")
        {
            bar.set_style(style);
        }
        Self::Bar(bar)
    }

    /// `frac`: the run's simulated-time fraction done.
    fn update(&mut self, frac: f64, msg: String) {
        match self {
            Self::Off => {}
            Self::Bar(b) => {
                b.set_position((frac * PROGRESS_BAR_LEN as f64) as u64);
                b.set_message(msg);
            }
            Self::Plain { last } => {
                if last.is_none_or(|l| l.elapsed().as_secs_f64() >= PLAIN_PROGRESS_INTERVAL_S) {
                    eprintln!("  {msg}");
                    *last = Some(Instant::now());
                }
            }
        }
    }

    /// A line above the bar (warnings).
    fn println(&self, line: &str) {
        match self {
            Self::Bar(b) => b.println(line),
            _ => eprintln!("{line}"),
        }
    }

    fn finish(&self) {
        if let Self::Bar(b) = self {
            b.finish_and_clear();
        }
    }
}

/// Set by the SIGINT/SIGTERM handler ([`install_interrupt_handler`]): the run loop then stops at the end of its
/// batch, writes a checkpoint and the outputs, and returns [`SimError::Interrupted`].
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Routes SIGINT and SIGTERM to the run loop (see [`INTERRUPTED`]) instead of killing the process at once. Call
/// once, before [`run_scene`] or [`resume_run`].
pub fn install_interrupt_handler() -> Result<(), String> {
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst))
        .map_err(|e| format!("installing the SIGINT/SIGTERM handler: {e}"))
}

/// Stops the running loop as SIGINT would (tests and embedders).
pub fn request_interrupt() {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Whether an interrupt was asked for; a new run clears it.
fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// An I/O error that names the file.
fn io_at(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |e| SimError::Output(format!("{}: {e}", path.display()))
}

/// `splat run` of `scene` into `out` (default `runs/NAME`): sizes are refused from the counts, before a particle
/// exists or the folder is taken; a scene with nothing to advance has its operators evaluated once and reported.
pub fn run_command(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: Option<PathBuf>,
    opts: &RunOptions,
) -> anyhow::Result<()> {
    crate::sim::check_sizes(&scene, ctx.binding_limit())
        .map_err(|e| anyhow::anyhow!("refused: {e}"))?;
    let parts = crate::scene::generate_particles(&scene)?;
    crate::app::check::print_scene_summary(&scene, &parts);
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&scene.name));
    if (!scene.mechanics.enabled && !scene.heat_enabled()) || scene.run.t_end <= 0.0 {
        // Nothing to advance: evaluate the operators once and report them.
        let mut eng = crate::app::check::engine_for(&ctx, &scene, &parts)?;
        eng.search_and_correct()?;
        let diag = crate::analysis::diagnostics::evaluate(&mut eng)?;
        println!("operators at t = 0:\n{diag}");
        diag.status.check(scene.neighbours.max_neighbours)?;
        return Ok(());
    }
    println!(
        "running to t = {:.3e} s, output every {:.3e} s, into {}",
        scene.run.t_end,
        scene.run.output_interval,
        out.display()
    );
    install_interrupt_handler().map_err(anyhow::Error::msg)?;
    let summary = run_scene(ctx, scene, &out, opts)?;
    print_run_summary(&summary, &out);
    Ok(())
}

/// `splat resume` of the run in `dir`, to `t_end` if given.
pub fn resume_command(
    ctx: Arc<GpuContext>,
    dir: &Path,
    t_end: Option<f64>,
    opts: &RunOptions,
) -> anyhow::Result<()> {
    install_interrupt_handler().map_err(anyhow::Error::msg)?;
    println!("resuming the run in {}", dir.display());
    let summary = resume_run(ctx, dir, t_end, opts)?;
    print_run_summary(&summary, dir);
    Ok(())
}

/// Prints what a finished run reports.
pub fn print_run_summary(summary: &RunSummary, out: &Path) {
    println!(
        "{}: {} steps to t = {:.3e} s in {:.1} s ({:.3e} particle-steps/s)",
        summary.status,
        summary.steps,
        summary.t_end_s,
        summary.wall_s,
        summary.particle_steps_per_s
    );
    let c = &summary.conservation;
    println!(
        "  momentum drift {:.2e}, angular {:.2e}, energy error {:.2e} of KE0 ({:.2e} of E0)",
        c.momentum_drift_rel,
        c.angular_momentum_drift_rel,
        c.energy_error_rel_kinetic,
        c.energy_error_rel_total
    );
    let d = &summary.dissipation;
    println!(
        "  dissipated (fraction of KE0): viscosity {:.3}, plasticity {:.3}, artificial viscosity {:.3}; \
         kinetic remaining {:.3}",
        d.viscosity, d.plasticity, d.artificial_viscosity, d.kinetic_energy_fraction_remaining
    );
    println!("wrote {}", out.display());
}

/// Runs a scene to its end time, writing everything under `out`, which must not hold another run's outputs
/// (unless `opts.force`, which removes them; see [`crate::io::output::claim_output_dir`]).
pub fn run_scene(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, SimError> {
    let lock = crate::io::output::claim_output_dir(out, Claim::Fresh { force: opts.force })
        .map_err(SimError::Folder)?;
    run_segment(ctx, scene, out, opts, None, lock)
}

/// `splat resume DIR`: continues the run in `dir` from its checkpoint, to `t_end` (s) if given, else to the
/// end time in force when the checkpoint was written. The resumed run's states equal those of the run that was
/// never stopped, bit for bit.
pub fn resume_run(
    ctx: Arc<GpuContext>,
    dir: &Path,
    t_end: Option<f64>,
    opts: &RunOptions,
) -> Result<RunSummary, SimError> {
    if !dir.is_dir() {
        return Err(SimError::Folder(format!(
            "{}: no such run folder to resume",
            dir.display()
        )));
    }
    // A folder that holds no run is refused before its lock is taken: nothing is left in it.
    let path = dir.join(crate::io::checkpoint::FILE);
    if !path.exists() {
        return Err(SimError::Checkpoint(format!(
            "{} has no checkpoint ({} is missing): it is not a run folder, or its run wrote none \
             (run.checkpoint_interval = 0 and it was killed)",
            dir.display(),
            path.display()
        )));
    }
    let lock = crate::io::output::claim_output_dir(dir, Claim::Resume).map_err(SimError::Folder)?;
    let mut cp = crate::io::checkpoint::read(&path).map_err(SimError::Checkpoint)?;
    check_identity(dir, &cp)?;
    let mut overrides = Vec::new();
    if let Some(t) = t_end {
        if !(t.is_finite() && t > cp.progress.t_end_s * (1.0 + TIME_MATCH_REL)) {
            return Err(SimError::Checkpoint(format!(
                "--t-end {t:e} s: the run in {} is at t = {:.6e} s; give a later end time",
                dir.display(),
                cp.progress.t_end_s
            )));
        }
        overrides.push(format!("run.t_end={t:e}"));
        cp.progress.t_end = t;
    } else if cp.progress.t_end_s >= cp.progress.t_end * (1.0 - TIME_MATCH_REL)
        && recorded_status(dir).as_deref() == Some("completed")
    {
        return Err(SimError::Checkpoint(format!(
            "the run in {} is complete at t = {:.6e} s (its end time); give --t-end S beyond it to continue",
            dir.display(),
            cp.progress.t_end_s
        )));
    }
    // A checkpoint at its end time whose run.json is not `completed` (killed between the two): the segment
    // below takes no step and writes the run's final records from the checkpoint.
    let scene = Scene::from_toml_str_with_overrides(&cp.scene_toml, &overrides)
        .map_err(|e| SimError::Checkpoint(format!("the scene in {}: {e}", path.display())))?;
    // What the interrupted segment wrote for itself alone.
    if let Ok(rd) = std::fs::read_dir(dir.join("particles")) {
        for e in rd.filter_map(|e| e.ok()) {
            if e.file_name()
                .to_string_lossy()
                .starts_with(INTERRUPTED_PREFIX)
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    run_segment(ctx, scene, dir, opts, Some(cp), lock)
}

/// The `status` of the run.json in `dir`, if it has a readable one.
fn recorded_status(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["status"].as_str().map(str::to_string)
}

/// Refuses a checkpoint whose scene is not the run folder's (`scene.toml`): the error names both scenes and
/// their identities ([`crate::io::checkpoint::scene_identity`]).
fn check_identity(dir: &Path, cp: &crate::io::checkpoint::Checkpoint) -> Result<(), SimError> {
    let cp_path = dir.join(crate::io::checkpoint::FILE);
    let scene_path = dir.join("scene.toml");
    let folder = std::fs::read_to_string(&scene_path)
        .map_err(|e| e.to_string())
        .and_then(|t| Scene::from_toml_str(&t).map_err(|e| e.to_string()))
        .map_err(|e| {
            SimError::Checkpoint(format!(
                "{}: {e}: the checkpoint cannot be checked against the run's scene",
                scene_path.display()
            ))
        })?;
    let id = crate::io::checkpoint::scene_identity(&folder);
    if id != cp.scene_id {
        let cp_name = Scene::from_toml_str(&cp.scene_toml)
            .map(|s| s.name)
            .unwrap_or_else(|_| "?".into());
        return Err(SimError::Checkpoint(format!(
            "{} is a checkpoint of scene `{cp_name}` (identity {}), but {} is scene `{}` (identity {id}): \
             the checkpoint belongs to another run; nothing in {} was changed",
            cp_path.display(),
            cp.scene_id,
            scene_path.display(),
            folder.name,
            dir.display()
        )));
    }
    Ok(())
}

/// Name prefix of the snapshot an interrupted run writes of its last state (outside the .pvd series).
const INTERRUPTED_PREFIX: &str = "interrupted_";

/// Writes `run.json` for a run that failed before its first step (the scene, the adapter and the reason).
fn write_failed_start(out: &Path, scene: &Scene, ctx: &GpuContext, e: &SimError) {
    let report = serde_json::json!({
        "scene": scene.name,
        "adapter": { "name": ctx.summary.name, "backend": ctx.summary.backend },
        "steps": 0,
        "t_end_s": 0.0,
        "outputs": 0,
        "status": format!("stopped: {e}"),
        "stop_reason": "error before the first step (see status)",
    });
    let _ = crate::io::output::write_json(&out.join("run.json"), &report);
}

/// One segment of a run ([`segment`]), with the folder's lock held throughout. Whatever error ends it (an
/// interrupt aside, which records itself as `interrupted`), run.json says why: an error that [`segment`] did not
/// record itself is recorded here as `stopped: <the error>`, keeping the record's figures.
fn run_segment(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
    resume: Option<crate::io::checkpoint::Checkpoint>,
    lock: crate::io::output::OutputLock,
) -> Result<RunSummary, SimError> {
    let result = segment(ctx.clone(), scene.clone(), out, opts, resume, &lock);
    if let Err(e) = &result {
        if !matches!(e, SimError::Interrupted { .. }) {
            record_unrecorded_error(out, &scene, &ctx, e);
        }
    }
    drop(lock);
    result
}

/// Writes the error `e` into the run.json of `out` unless it says so already (see [`run_segment`]): a missing
/// record becomes a failed start's, any other keeps its figures with `status = "stopped: <e>"`.
fn record_unrecorded_error(out: &Path, scene: &Scene, ctx: &GpuContext, e: &SimError) {
    let path = out.join("run.json");
    let record: Option<serde_json::Value> = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let status = format!("stopped: {e}");
    match record {
        None => write_failed_start(out, scene, ctx, e),
        Some(mut v) if v["status"] != status.as_str() => {
            v["status"] = status.into();
            v["stop_reason"] = "error (see status)".into();
            let _ = crate::io::output::write_json(&path, &v);
        }
        Some(_) => {}
    }
}

/// One segment of a run: from t = 0 (`resume` None) or from a checkpoint, to the end time, an error or an
/// interrupt.
fn segment(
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

/// The summary's figures of the totals `t`: steps, time, conservation, dissipation.
fn record_totals(summary: &mut RunSummary, sim: &Simulation, t: &Totals) {
    summary.steps = t.step;
    summary.steps_encoded = sim.encoded_steps;
    summary.t_end_s = t.time;
    summary.conservation = conservation(sim, t);
    summary.energy_error_rel_kinetic = summary.conservation.energy_error_rel_kinetic;
    summary.dissipation = dissipation(sim, t);
    summary.final_totals = t.clone();
}

fn interrupt_error(t: &Totals, out: &Path) -> SimError {
    SimError::Interrupted {
        step: t.step,
        time: t.time,
        dir: out.display().to_string(),
    }
}
