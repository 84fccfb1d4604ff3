//! `splat sweep`: one scene over a grid of parameter values, one run per case, locally or as a Slurm job array,
//! and the table of all cases.
//!
//! A sweep file (TOML) names a scene, overrides for every case, and the parameters:
//!
//! ```toml
//! name = "velocity"
//! scene = "paper_steel_coarse.toml"   # relative to the sweep file
//! set = ["discretisation.dx=1e-5"]    # every case
//! [[parameters]]
//! key = "bodies.0.velocity"
//! values = [[0.0, 0.0, -150.0], [0.0, 0.0, -200.0]]
//! [[parameters]]
//! key = "bodies.0.temperature"
//! range = { start = 1380, stop = 1580, count = 3 }   # linear; `log = true` for geometric
//! ```
//!
//! The cases are the Cartesian product of the parameters (the first varies slowest), each a scene key set as
//! `--set` would. Preparing a sweep validates every case's scene before anything runs, then writes
//! `sweep_plan.json` (the cases and their values) and `scenes/case_NNN.toml` (each case's resolved scene) into
//! the sweep's folder; case K runs into `case_NNN/`. `--collect` tabulates the cases' `run.json` into
//! `sweep.csv`, `sweep.md`, `sweep.json` and `sweep.png`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::app::plan::StudyRow;
pub use crate::app::plan::{
    case_name, prepare_cases, read_plan, Case, Parameter, Plan, MAX_CASES, PLAN_FILE,
};
use crate::app::runner::RunOptions;
use crate::gpu::GpuContext;
use crate::io::plot::{Axis, Panel, Series, Style};
use crate::scene::Scene;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Option<String>,
    scene: PathBuf,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    parameters: Vec<RawParameter>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameter {
    key: String,
    values: Option<Vec<toml::Value>>,
    range: Option<RawRange>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRange {
    start: f64,
    stop: f64,
    count: usize,
    #[serde(default)]
    log: bool,
}

/// A parsed sweep file.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    /// The scene file, resolved against the sweep file's folder.
    pub scene: PathBuf,
    pub set: Vec<String>,
    pub parameters: Vec<Parameter>,
}

/// The values of a range: `count` points from `start` to `stop`, both included, equally spaced (or in equal
/// ratios with `log`).
fn range_values(key: &str, r: &RawRange) -> Result<Vec<String>> {
    if !(r.start.is_finite() && r.stop.is_finite()) {
        bail!("parameter `{key}`: range start and stop must be finite numbers");
    }
    if r.count == 0 {
        bail!("parameter `{key}`: range count must be at least 1");
    }
    if r.log && !(r.start > 0.0 && r.stop > 0.0) {
        bail!("parameter `{key}`: a log range needs start and stop > 0");
    }
    Ok((0..r.count)
        .map(|i| {
            let a = if r.count == 1 {
                0.0
            } else {
                i as f64 / (r.count - 1) as f64
            };
            let v = if r.log {
                (r.start.ln() + a * (r.stop.ln() - r.start.ln())).exp()
            } else {
                r.start + a * (r.stop - r.start)
            };
            format!("{v:e}")
        })
        .collect())
}

impl Sweep {
    /// Reads and checks a sweep file; errors name the file and the parameter.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the sweep file {}", path.display()))?;
        let raw: RawSweep = toml::from_str(&text)
            .map_err(|e| anyhow!("sweep file {}: {}", path.display(), e.message()))?;
        let (scene, name) =
            crate::app::plan::file_scene_and_name(path, &raw.scene, raw.name, "sweep");
        if let Some(why) = crate::io::output::folder_name_error(&name) {
            bail!("sweep file {}: name: {why}", path.display());
        }
        if raw.parameters.is_empty() {
            bail!(
                "sweep file {}: no [[parameters]]: a sweep varies at least one scene key",
                path.display()
            );
        }
        // The case count from the parameters' counts, before any list of values is built (one parameter's
        // count alone too: another's empty list, refused below, would make the product 0).
        let counts: Vec<usize> = raw
            .parameters
            .iter()
            .map(|p| match (&p.values, &p.range) {
                (Some(v), None) => v.len(),
                (None, Some(r)) => r.count,
                _ => 1,
            })
            .collect();
        let count = counts
            .iter()
            .map(|n| (*n).max(1))
            .try_fold(1usize, |a, n| a.checked_mul(n));
        if count.is_none_or(|c| c > MAX_CASES) {
            bail!(
                "sweep file {}: {} cases, more than sweep::MAX_CASES = {MAX_CASES}",
                path.display(),
                count.map_or_else(|| "over 2^64".to_string(), |c| c.to_string())
            );
        }
        let mut parameters: Vec<Parameter> = Vec::new();
        for p in &raw.parameters {
            // The same key twice would repeat every case under another name.
            if parameters.iter().any(|q| q.key.trim() == p.key.trim()) {
                bail!(
                    "sweep file {}: parameter `{}` is given twice: give all its values in one [[parameters]]",
                    path.display(),
                    p.key.trim()
                );
            }
            let values = match (&p.values, &p.range) {
                (Some(v), None) => {
                    if v.is_empty() {
                        bail!(
                            "sweep file {}: parameter `{}` has no values",
                            path.display(),
                            p.key
                        );
                    }
                    v.iter().map(|x| x.to_string()).collect()
                }
                (None, Some(r)) => range_values(&p.key, r)
                    .map_err(|e| anyhow!("sweep file {}: {e}", path.display()))?,
                _ => bail!(
                    "sweep file {}: parameter `{}` needs either `values` or `range`",
                    path.display(),
                    p.key
                ),
            };
            parameters.push(Parameter {
                key: p.key.clone(),
                values,
            });
        }
        let count: usize = parameters
            .iter()
            .try_fold(1usize, |a, p| a.checked_mul(p.values.len()))
            .unwrap_or(usize::MAX);
        if count > MAX_CASES {
            bail!(
                "sweep file {}: {count} cases, more than sweep::MAX_CASES = {MAX_CASES}",
                path.display()
            );
        }
        Ok(Self {
            name,
            scene,
            set: raw.set,
            parameters,
        })
    }

    /// The cases without their spacing (filled in by [`prepare`]): the Cartesian product, first parameter
    /// slowest.
    pub fn cases(&self) -> Vec<Case> {
        let count: usize = self.parameters.iter().map(|p| p.values.len()).product();
        (0..count)
            .map(|index| {
                let mut rest = index;
                let mut values = vec![(String::new(), String::new()); self.parameters.len()];
                for (k, p) in self.parameters.iter().enumerate().rev() {
                    let n = p.values.len();
                    values[k] = (p.key.clone(), p.values[rest % n].clone());
                    rest /= n;
                }
                let mut overrides = self.set.clone();
                overrides.extend(values.iter().map(|(k, v)| format!("{k}={v}")));
                Case {
                    index,
                    name: case_name(index),
                    values,
                    overrides,
                    dx: 0.0,
                }
            })
            .collect()
    }
}

/// Validates every case's scene, then writes the plan and the cases' scenes into `out`. Nothing is written
/// when a case is invalid (the error names it and its values).
pub fn prepare(sweep: &Sweep, out: &Path) -> Result<Plan> {
    prepare_cases(
        &sweep.name,
        &sweep.scene,
        sweep.parameters.clone(),
        sweep.cases(),
        out,
    )
}

/// The status word of a run folder's `run.json` (None without one).
fn run_status(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["status"].as_str().map(str::to_string)
}

/// What [`run_case`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CaseOutcome {
    /// It was already complete (or stopped by an error, which would stop it again the same way).
    Skipped(String),
    Completed,
    Failed(String),
}

/// Runs case `index` of the sweep in `out`, resumably: a completed case (or one stopped by an error) is left as
/// it is, one with a checkpoint (interrupted or killed) is resumed, any other is run afresh.
pub fn run_case(
    ctx: Arc<GpuContext>,
    out: &Path,
    index: usize,
    opts: &RunOptions,
) -> Result<CaseOutcome> {
    let plan = read_plan(out)?;
    let case = plan.cases.get(index).ok_or_else(|| {
        anyhow!(
            "case {index}: the sweep in {} has {} cases (0 to {})",
            out.display(),
            plan.cases.len(),
            plan.cases.len().saturating_sub(1)
        )
    })?;
    let dir = out.join(&case.name);
    let status = run_status(&dir);
    if let Some(s) = &status {
        if s == "completed" || s.starts_with("stopped") {
            return Ok(CaseOutcome::Skipped(s.clone()));
        }
    }
    let result = if dir.join(crate::io::checkpoint::FILE).exists() && status.is_some() {
        crate::app::runner::resume_run(ctx, &dir, None, opts)
    } else {
        let path = out.join("scenes").join(format!("{}.toml", case.name));
        let scene = Scene::from_file(&path)?;
        // No checkpoint: whatever is in the folder is a start that did not get far; it is redone.
        let opts = RunOptions {
            force: true,
            ..opts.clone()
        };
        crate::app::runner::run_scene(ctx, scene, &dir, &opts)
    };
    Ok(match result {
        Ok(s) => {
            if s.status == "completed" {
                CaseOutcome::Completed
            } else {
                CaseOutcome::Failed(s.status)
            }
        }
        Err(e @ crate::sim::SimError::Interrupted { .. }) => return Err(e.into()),
        Err(e) => CaseOutcome::Failed(e.to_string()),
    })
}

/// Runs every case of the plan in `out` here, one after another, with [`run_case`]'s resume rules; `report`
/// hears each case's outcome. Returns how many cases failed; an interrupt stops at once with its error.
pub fn run_local(
    ctx: Arc<GpuContext>,
    plan: &Plan,
    out: &Path,
    opts: &RunOptions,
    report: &mut dyn FnMut(&Case, &CaseOutcome),
) -> Result<usize> {
    let mut failed = 0;
    for c in &plan.cases {
        let o = run_case(ctx.clone(), out, c.index, opts)?;
        report(c, &o);
        if matches!(o, CaseOutcome::Failed(_)) {
            failed += 1;
        }
    }
    Ok(failed)
}

/// Where a case stands, read from its folder's `run.json` (whatever ran it: this call, an earlier one, a Slurm
/// task).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CaseState {
    Completed,
    /// Stopped by an error (`stopped: <reason>`).
    Stopped,
    /// Interrupted (SIGINT/SIGTERM): resumable.
    Interrupted,
    /// `running`: running now, or killed (resumable from its checkpoint).
    Running,
    /// No `run.json`: the case has not started (or failed before its run could say so).
    NotStarted,
    /// A `run.json` that cannot be read, or a status no run writes.
    Failed,
}

impl CaseState {
    /// The word of the summary.
    pub fn word(&self) -> &'static str {
        match self {
            CaseState::Completed => "completed",
            CaseState::Stopped => "stopped",
            CaseState::Interrupted => "interrupted",
            CaseState::Running => "running",
            CaseState::NotStarted => "not started",
            CaseState::Failed => "failed",
        }
    }
}

/// The state of the case whose run folder is `dir`.
pub fn case_state(dir: &Path) -> CaseState {
    let path = dir.join("run.json");
    if !path.exists() {
        return CaseState::NotStarted;
    }
    match run_status(dir).as_deref() {
        Some("completed") => CaseState::Completed,
        Some("interrupted") => CaseState::Interrupted,
        Some("running") => CaseState::Running,
        Some(s) if s.starts_with("stopped") => CaseState::Stopped,
        _ => CaseState::Failed,
    }
}

/// Every case's state in the sweep folder `out`, and a summary of them (`4 cases: 1 completed, 3 stopped`);
/// `Err` with the summary unless every case completed. `what` names the cases (`cases`, `runs`).
pub fn check_states(plan: &Plan, out: &Path, what: &str) -> Result<String> {
    let states: Vec<CaseState> = plan
        .cases
        .iter()
        .map(|c| case_state(&out.join(&c.name)))
        .collect();
    let order = [
        CaseState::Completed,
        CaseState::Stopped,
        CaseState::Failed,
        CaseState::Interrupted,
        CaseState::Running,
        CaseState::NotStarted,
    ];
    let counts: Vec<String> = order
        .iter()
        .filter_map(|st| {
            let n = states.iter().filter(|s| *s == st).count();
            (n > 0).then(|| format!("{n} {}", st.word()))
        })
        .collect();
    let summary = format!("{} {what}: {}", states.len(), counts.join(", "));
    let done = states
        .iter()
        .filter(|s| **s == CaseState::Completed)
        .count();
    if done < states.len() {
        let open: Vec<String> = plan
            .cases
            .iter()
            .zip(&states)
            .filter(|(_, s)| **s != CaseState::Completed)
            .map(|(c, s)| format!("{} {}", c.name, s.word()))
            .collect();
        bail!(
            "{} of {} {what} did not complete ({summary}; {}); see the table",
            states.len() - done,
            states.len(),
            open.join(", ")
        );
    }
    Ok(summary)
}

/// What [`submit_slurm`] did.
#[derive(Debug, Clone)]
pub struct Submission {
    /// The batch script written.
    pub script: PathBuf,
    /// The job id sbatch gave (None with `no_submit`).
    pub job_id: Option<String>,
}

/// Writes `out/<command>.sbatch` ([`slurm_script`]) and, unless `no_submit`, submits it with `sbatch`,
/// recording the job id in `out/slurm_job_id`. `command` is the subcommand the tasks run (`sweep`, `trade`).
pub fn submit_slurm(
    plan: &Plan,
    out: &Path,
    command: &str,
    sbatch_options: &[String],
    no_submit: bool,
) -> Result<Submission> {
    let exe = std::env::current_exe().context("locating the splat executable")?;
    let out_abs =
        std::fs::canonicalize(out).with_context(|| format!("resolving {}", out.display()))?;
    let logs = out_abs.join("slurm");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let script = slurm_script(plan, &out_abs, &exe, command, sbatch_options);
    let path = out_abs.join(format!("{command}.sbatch"));
    crate::io::output::write_atomic(&path, script.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    if no_submit {
        return Ok(Submission {
            script: path,
            job_id: None,
        });
    }
    let res = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .map_err(|e| {
            anyhow!(
                "running sbatch: {e} (is Slurm installed here? submit {} yourself)",
                path.display()
            )
        })?;
    if !res.status.success() {
        bail!(
            "sbatch refused {}: {}",
            path.display(),
            String::from_utf8_lossy(&res.stderr).trim()
        );
    }
    let id = String::from_utf8_lossy(&res.stdout).trim().to_string();
    let id_path = out_abs.join("slurm_job_id");
    crate::io::output::write_atomic(&id_path, id.as_bytes())
        .with_context(|| format!("writing {}", id_path.display()))?;
    Ok(Submission {
        script: path,
        job_id: Some(id),
    })
}

/// The Slurm batch script of a sweep: one array task per case, each running [`run_case`] through this
/// executable (`splat <command> --run-case K`); `sbatch_options` become `#SBATCH` lines (GPU requests, time
/// limits, partitions).
pub fn slurm_script(
    plan: &Plan,
    out: &Path,
    exe: &Path,
    command: &str,
    sbatch_options: &[String],
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name=splat_{}\n", plan.name));
    s.push_str(&format!(
        "#SBATCH --array=0-{}\n",
        plan.cases.len().saturating_sub(1)
    ));
    s.push_str(&format!(
        "#SBATCH --output={}/slurm/%x_%A_%a.out\n",
        out.display()
    ));
    for o in sbatch_options {
        s.push_str(&format!("#SBATCH {o}\n"));
    }
    s.push_str("set -eu\n");
    s.push_str(&format!(
        "exec '{}' {command} --run-case \"$SLURM_ARRAY_TASK_ID\" --out '{}' --quiet\n",
        exe.display(),
        out.display()
    ));
    s
}

/// One row of the sweep table: the case and its run's figures.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub case: String,
    pub values: Vec<(String, String)>,
    pub run: StudyRow,
}

/// The collected sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Collected {
    pub name: String,
    pub parameters: Vec<String>,
    pub rows: Vec<SweepRow>,
}

/// `splat sweep --collect DIR`: the table of every case that has a `run.json`, written as `sweep.csv`,
/// `sweep.md`, `sweep.json` and `sweep.png`. Fails, writing nothing, when no case has run.
pub fn collect(out: &Path) -> Result<Collected> {
    let plan = read_plan(out)?;
    let mut rows = Vec::new();
    for c in &plan.cases {
        let run = match StudyRow::from_dir(c.dx, out, &c.name, &[]) {
            Ok(r) => r,
            Err(_) => StudyRow {
                dx_m: c.dx,
                status: "not run".into(),
                dir: c.name.clone(),
                ..Default::default()
            },
        };
        rows.push(SweepRow {
            case: c.name.clone(),
            values: c.values.clone(),
            run,
        });
    }
    if rows.iter().all(|r| r.run.status == "not run") {
        bail!(
            "{}: none of the {} cases has run yet (no case_NNN/run.json); nothing collected, no table written",
            out.display(),
            plan.cases.len()
        );
    }
    let collected = Collected {
        name: plan.name.clone(),
        parameters: plan.parameters.iter().map(|p| p.key.clone()).collect(),
        rows,
    };
    write_collected(out, &collected)?;
    Ok(collected)
}

/// Columns of `sweep.csv` after the case and the parameters.
const FIGURES: &[&str] = &[
    "status",
    "particles",
    "steps",
    "t_end_s",
    "wall_s",
    "particle_steps_per_s",
    "energy_error_rel_kinetic",
    "momentum_drift_rel",
    "first_contact_s",
    "max_spread_factor",
    "spread_factor",
    "solidified_fraction",
    "fragments",
    "kinetic_remaining",
];

fn figure_cells(r: &StudyRow) -> Vec<String> {
    let o = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
    vec![
        r.status.clone(),
        r.particles.to_string(),
        r.steps.to_string(),
        format!("{:e}", r.t_end_s),
        format!("{:.3}", r.wall_s),
        format!("{:e}", r.particle_steps_per_s),
        format!("{:e}", r.energy_error_rel_kinetic),
        format!("{:e}", r.momentum_drift_rel),
        o(r.first_contact_s),
        format!("{:e}", r.max_spread_factor),
        format!("{:e}", r.spread_factor),
        format!("{:e}", r.solidified_fraction),
        r.fragments.to_string(),
        format!("{:e}", r.kinetic_remaining),
    ]
}

/// The sweep table as Markdown.
pub fn markdown(c: &Collected) -> String {
    let mut s = format!("# Sweep `{}`\n\n| case |", c.name);
    for p in &c.parameters {
        s.push_str(&format!(" {p} |"));
    }
    s.push_str(
        " status | particles | steps | wall (s) | energy error / KE0 | momentum drift | max spread factor | \
         solidified | fragments |\n|",
    );
    s.push_str(&"---|".repeat(c.parameters.len() + 10));
    s.push('\n');
    for r in &c.rows {
        s.push_str(&format!("| {} |", r.case));
        for (_, v) in &r.values {
            s.push_str(&format!(" {v} |"));
        }
        let x = &r.run;
        s.push_str(&format!(
            " {} | {} | {} | {:.1} | {:.2e} | {:.2e} | {:.3} | {:.3} | {} |\n",
            x.status.replace('|', "/"),
            x.particles,
            x.steps,
            x.wall_s,
            x.energy_error_rel_kinetic,
            x.momentum_drift_rel,
            x.max_spread_factor,
            x.solidified_fraction,
            x.fragments
        ));
    }
    s
}

/// The sweep plot: the figures against the first parameter where its values are numbers, else against the
/// case index.
pub fn plot(c: &Collected) -> Vec<Panel> {
    let numeric: Option<Vec<f64>> = c
        .rows
        .iter()
        .map(|r| r.values.first().and_then(|(_, v)| v.parse::<f64>().ok()))
        .collect();
    let (xs, x_label) = match numeric {
        Some(v) => (v, c.parameters[0].clone()),
        None => (
            (0..c.rows.len()).map(|i| i as f64).collect(),
            "case".to_string(),
        ),
    };
    let panel = |title: &str, y: &str, log: bool, get: &dyn Fn(&StudyRow) -> f64| Panel {
        title: title.into(),
        x: Axis {
            label: x_label.clone(),
            log: false,
        },
        y: Axis {
            label: y.into(),
            log,
        },
        series: vec![Series {
            label: "cases".into(),
            points: xs
                .iter()
                .zip(&c.rows)
                .map(|(x, r)| (*x, get(&r.run)))
                .filter(|(_, y)| y.is_finite())
                .collect(),
            colour: [31, 119, 180],
            style: Style::LineMarkers,
        }],
    };
    vec![
        panel("Max spread factor", "spread factor", false, &|r| {
            r.max_spread_factor
        }),
        panel("Energy error", "|E - E0| / KE0", true, &|r| {
            r.energy_error_rel_kinetic
        }),
        panel("Solidified fraction", "fraction", false, &|r| {
            r.solidified_fraction
        }),
        panel("Wall time", "s", false, &|r| r.wall_s),
    ]
}

/// Plot panel size, pixels.
const PANEL_W: u32 = 480;
const PANEL_H: u32 = 360;

fn write_collected(out: &Path, c: &Collected) -> Result<()> {
    let mut csv = String::from("case");
    for p in &c.parameters {
        csv.push(',');
        csv.push_str(&crate::io::snapshot::csv::quote(p));
    }
    for f in FIGURES {
        csv.push(',');
        csv.push_str(f);
    }
    csv.push('\n');
    for r in &c.rows {
        let mut cells = vec![r.case.clone()];
        cells.extend(r.values.iter().map(|(_, v)| v.clone()));
        cells.extend(figure_cells(&r.run));
        let cells: Vec<String> = cells
            .iter()
            .map(|x| crate::io::snapshot::csv::quote(x))
            .collect();
        csv.push_str(&cells.join(","));
        csv.push('\n');
    }
    let write = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = out.join(name);
        crate::io::output::write_atomic(&p, bytes)
            .with_context(|| format!("writing {}", p.display()))
    };
    write("sweep.csv", csv.as_bytes())?;
    write("sweep.md", markdown(c).as_bytes())?;
    let json = serde_json::to_string_pretty(c)?;
    write("sweep.json", json.as_bytes())?;
    let img = crate::io::plot::render_panels(&plot(c), 2, PANEL_W, PANEL_H);
    let p = out.join("sweep.png");
    crate::io::plot::save_plot(&img, &p).with_context(|| format!("writing {}", p.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(params: Vec<Parameter>) -> Sweep {
        Sweep {
            name: "t".into(),
            scene: PathBuf::from("x.toml"),
            set: vec!["a=1".into()],
            parameters: params,
        }
    }

    #[test]
    fn cases_are_the_product_first_parameter_slowest() {
        let s = sweep(vec![
            Parameter {
                key: "p".into(),
                values: vec!["1".into(), "2".into()],
            },
            Parameter {
                key: "q".into(),
                values: vec!["a".into(), "b".into(), "c".into()],
            },
        ]);
        let c = s.cases();
        assert_eq!(c.len(), 6);
        let pairs: Vec<(String, String)> = c
            .iter()
            .map(|c| (c.values[0].1.clone(), c.values[1].1.clone()))
            .collect();
        let want: Vec<(String, String)> = [
            ("1", "a"),
            ("1", "b"),
            ("1", "c"),
            ("2", "a"),
            ("2", "b"),
            ("2", "c"),
        ]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
        assert_eq!(pairs, want);
        assert_eq!(c[4].overrides, vec!["a=1", "p=2", "q=b"]);
        assert_eq!(c[4].name, "case_004");
    }

    #[test]
    fn ranges_include_both_ends() {
        let lin = range_values(
            "k",
            &RawRange {
                start: 1.0,
                stop: 3.0,
                count: 3,
                log: false,
            },
        )
        .unwrap();
        let v: Vec<f64> = lin.iter().map(|s| s.parse().unwrap()).collect();
        assert_eq!(v, vec![1.0, 2.0, 3.0]);
        let geo = range_values(
            "k",
            &RawRange {
                start: 1e-6,
                stop: 1e-4,
                count: 3,
                log: true,
            },
        )
        .unwrap();
        let v: Vec<f64> = geo.iter().map(|s| s.parse().unwrap()).collect();
        assert!((v[1] / 1e-5 - 1.0).abs() < 1e-12 && (v[2] / 1e-4 - 1.0).abs() < 1e-12);
        assert!(range_values(
            "k",
            &RawRange {
                start: 0.0,
                stop: 1.0,
                count: 2,
                log: true
            }
        )
        .is_err());
    }
}
