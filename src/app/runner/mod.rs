//! Running a scene into a folder, shared by every command that runs one (`run`, `resume`, `study`, `sweep`,
//! `trade`): advances a scene to `run.t_end`, writing at every output time a ParaView snapshot, a rendered frame, a
//! row of `diagnostics.csv` and `run.json`; all files are written whole (temporary + rename).

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use crate::analysis::surface::Surfaces;
use crate::gpu::layout::pword;
use crate::gpu::GpuContext;
use crate::io::frames::surfaces_of;
use crate::io::output::Claim;
use crate::io::snapshot::{frame_name, snapshot_name, CsvLog, PvdWriter};
use crate::render::Renderer;
use crate::scene::Scene;
use crate::sim::{HostState, SimError, Simulation, Totals};

mod progress;
mod segment;
mod summary;

pub use progress::{install_interrupt_handler, request_interrupt};
pub use summary::{engine_for, print_scene_summary};

pub use crate::analysis::records::*;
pub use crate::analysis::tracker::{
    FragmentRecord, Geometry, SplatSummary, SplatTracker, SPREAD_HOLD_ANALYSES,
};
pub use crate::io::fields::{write_snapshot, write_surface, ThermalFields, SURFACE_PVD};
pub use crate::io::frames::{
    bbox, camera, frame_colouring, frame_spec, frame_values, render_dir, render_frame,
    surface_name, FrameColouring, FrameInput, PHASE_COLOURS,
};
pub use crate::sim::TIME_MATCH_REL;

/// Options of a run beyond the scene.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print a progress line on stderr.
    pub progress: bool,
    /// Remove another run's outputs from the output folder instead of refusing it.
    pub force: bool,
}

/// An I/O error that names the file.
pub(crate) fn io_at(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |e| SimError::Output(format!("{}: {e}", path.display()))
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

/// One segment of a run ([`segment::segment`]), with the folder's lock held throughout. Whatever error ends it (an
/// interrupt aside, which records itself as `interrupted`), run.json says why: an error that [`segment::segment`] did not
/// record itself is recorded here as `stopped: <the error>`, keeping the record's figures.
fn run_segment(
    ctx: Arc<GpuContext>,
    scene: Scene,
    out: &Path,
    opts: &RunOptions,
    resume: Option<crate::io::checkpoint::Checkpoint>,
    lock: crate::io::output::OutputLock,
) -> Result<RunSummary, SimError> {
    let result = segment::segment(ctx.clone(), scene.clone(), out, opts, resume, &lock);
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
