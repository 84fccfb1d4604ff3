//! What the commands that run many scenes share, below them: the plan of a set of runs of one scene (the cases,
//! their overrides and folders, `sweep_plan.json`), used by `splat sweep` and `splat trade`, and the row of
//! figures each run gives back from its folder ([`StudyRow`]), used by `splat study` and `splat sweep`.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use serde::{Deserialize, Serialize};

use crate::scene::Scene;

/// Most cases one sweep may expand to: a guard against a range typed with one zero too many (each case is a
/// run with its own folder).
pub const MAX_CASES: usize = 10_000;

/// The plan's file name in the sweep's folder.
pub const PLAN_FILE: &str = "sweep_plan.json";

/// One swept scene key and its values (TOML text, as `--set` takes them).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Parameter {
    pub key: String,
    pub values: Vec<String>,
}

/// One case of a sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Case {
    pub index: usize,
    /// `case_NNN`: its run folder and scene file name.
    pub name: String,
    /// (key, value) of every parameter.
    pub values: Vec<(String, String)>,
    /// Every override of the case: the sweep's `set`, then its values.
    pub overrides: Vec<String>,
    /// The case's particle spacing, m.
    pub dx: f64,
}

/// What `sweep_plan.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    pub name: String,
    pub scene: PathBuf,
    pub parameters: Vec<Parameter>,
    pub cases: Vec<Case>,
}

/// The folder (and scene file) name of case `index`.
pub fn case_name(index: usize) -> String {
    format!("case_{index:03}")
}

/// The plan of any list of cases of one scene (a sweep's product, `sweep::prepare`, or `splat trade`'s named settings): fills
/// in each case's spacing from its validated scene, then writes `scenes/case_NNN.toml` and the plan.
pub fn prepare_cases(
    name: &str,
    scene: &Path,
    parameters: Vec<Parameter>,
    mut cases: Vec<Case>,
    out: &Path,
) -> Result<Plan> {
    let mut scenes = Vec::with_capacity(cases.len());
    for c in &mut cases {
        let scene = Scene::from_file_with_overrides(scene, &c.overrides).map_err(|e| {
            let vals: Vec<String> = c.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
            anyhow!("{} ({}): {e}", c.name, vals.join(", "))
        })?;
        c.dx = scene.discretisation.dx;
        scenes.push(scene);
    }
    std::fs::create_dir_all(out.join("scenes"))
        .with_context(|| format!("creating {}", out.join("scenes").display()))?;
    for (c, s) in cases.iter().zip(&scenes) {
        let path = out.join("scenes").join(format!("{}.toml", c.name));
        crate::io::output::write_atomic(&path, s.to_toml_string().as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let plan = Plan {
        name: name.to_string(),
        scene: scene.to_path_buf(),
        parameters,
        cases,
    };
    let path = out.join(PLAN_FILE);
    crate::io::output::write_json(&path, &plan)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(plan)
}

/// Reads the plan of the sweep in `out`.
pub fn read_plan(out: &Path) -> Result<Plan> {
    let path = out.join(PLAN_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        anyhow!(
            "{}: {e} (is {} a sweep's folder? `splat sweep FILE --local` or `--slurm` makes one)",
            path.display(),
            out.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{} is damaged", path.display()))
}

/// One resolution of a study.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct StudyRow {
    pub dx_m: f64,
    pub particles: usize,
    pub steps: u64,
    pub t_end_s: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub status: String,
    pub first_contact_s: Option<f64>,
    pub first_solidification_s: Option<f64>,
    pub solidification_onset_after_contact_s: Option<f64>,
    pub spread_factor: f64,
    pub max_spread_factor: f64,
    /// The splat at the run's end: diameter, disc-equivalent thickness, wetted area fraction and frozen layer
    /// thickness (`splat::SplatFigures`).
    pub spread_diameter_m: f64,
    pub thickness_m: f64,
    pub wetted_area_fraction: f64,
    pub frozen_layer_thickness_m: f64,
    pub solidified_fraction: f64,
    pub fragments: usize,
    pub max_fragments: usize,
    pub peak_substrate_temperature_c: Option<f64>,
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    pub energy_error_rel_kinetic: f64,
    pub energy_error_rel_total: f64,
    pub heat_error_rel: f64,
    /// Fractions of the initial kinetic energy.
    pub viscosity: f64,
    pub plasticity: f64,
    pub artificial_viscosity: f64,
    pub hourglass: f64,
    pub density_diffusion: f64,
    pub kinetic_remaining: f64,
    /// The run's folder, relative to the study's.
    pub dir: String,
    /// Figures at fixed times after the first contact (the scene's `output.after_contact` delays), interpolated
    /// from the run's `diagnostics.csv`: runs that stop at different times compare at the same physical time.
    pub after_contact: Vec<AfterContact>,
}

/// Splat figures at a fixed delay after the first contact.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct AfterContact {
    pub delay_s: f64,
    pub spread_factor: Option<f64>,
    pub solidified_fraction: Option<f64>,
    pub frozen_layer_thickness_m: Option<f64>,
    pub wetted_area_fraction: Option<f64>,
    pub fragments: Option<f64>,
}

/// Linear interpolation of column `col` of `diagnostics.csv` rows at time `t` (None outside the rows).
fn at_time(header: &[String], rows: &[Vec<f64>], col: &str, t: f64) -> Option<f64> {
    let ti = header.iter().position(|h| h == "time_s")?;
    let ci = header.iter().position(|h| h == col)?;
    rows.windows(2).find_map(|w| {
        let (t0, t1) = (w[0][ti], w[1][ti]);
        if t0 <= t && t <= t1 && t1 > t0 {
            let a = (t - t0) / (t1 - t0);
            Some(w[0][ci] + a * (w[1][ci] - w[0][ci]))
        } else {
            None
        }
    })
}

impl StudyRow {
    /// The row of the run in `out/dir` (its `run.json` and `diagnostics.csv`); `delays` are the scene's
    /// `output.after_contact`.
    pub fn from_dir(dx: f64, out: &Path, dir: &str, delays: &[f64]) -> anyhow::Result<Self> {
        let path = out.join(dir).join("run.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let v: serde_json::Value = serde_json::from_str(&text)?;
        let f = |p: &str| v.pointer(p).and_then(|x| x.as_f64());
        let nan = |p: &str| f(p).unwrap_or(f64::NAN);
        let u = |p: &str| v.pointer(p).and_then(|x| x.as_u64()).unwrap_or(0);
        let mut row = Self {
            dx_m: dx,
            particles: u("/particles") as usize,
            steps: u("/steps"),
            t_end_s: nan("/t_end_s"),
            wall_s: nan("/wall_s"),
            particle_steps_per_s: nan("/particle_steps_per_s"),
            status: v["status"].as_str().unwrap_or("unknown").to_string(),
            first_contact_s: f("/splat/first_contact_s"),
            first_solidification_s: f("/splat/first_solidification_s"),
            solidification_onset_after_contact_s: f("/splat/solidification_onset_after_contact_s"),
            spread_factor: nan("/splat/figures/spread_factor"),
            max_spread_factor: nan("/splat/max_spread_factor"),
            spread_diameter_m: nan("/splat/figures/spread_diameter_m"),
            thickness_m: nan("/splat/figures/thickness_m"),
            wetted_area_fraction: nan("/splat/figures/wetted_area_fraction"),
            frozen_layer_thickness_m: nan("/splat/figures/frozen_layer_thickness_m"),
            solidified_fraction: nan("/splat/figures/solidified_fraction"),
            fragments: u("/splat/figures/fragments") as usize,
            max_fragments: u("/splat/max_fragments") as usize,
            peak_substrate_temperature_c: f("/splat/peak_substrate_temperature_c"),
            momentum_drift_rel: nan("/conservation/momentum_drift_rel"),
            angular_momentum_drift_rel: nan("/conservation/angular_momentum_drift_rel"),
            energy_error_rel_kinetic: nan("/conservation/energy_error_rel_kinetic"),
            energy_error_rel_total: nan("/conservation/energy_error_rel_total"),
            heat_error_rel: nan("/conservation/heat_error_rel"),
            viscosity: nan("/dissipation/viscosity"),
            plasticity: nan("/dissipation/plasticity"),
            artificial_viscosity: nan("/dissipation/artificial_viscosity"),
            hourglass: nan("/dissipation/hourglass"),
            density_diffusion: nan("/dissipation/density_diffusion"),
            kinetic_remaining: nan("/dissipation/kinetic_energy_fraction_remaining"),
            dir: dir.to_string(),
            after_contact: Vec::new(),
        };
        if let Ok((header, rows)) =
            crate::io::snapshot::read_csv(&out.join(dir).join("diagnostics.csv"))
        {
            for d in delays {
                let t = row.first_contact_s.map(|tc| tc + d);
                let get = |col: &str| t.and_then(|t| at_time(&header, &rows, col, t));
                row.after_contact.push(AfterContact {
                    delay_s: *d,
                    spread_factor: get("splat_spread_factor"),
                    solidified_fraction: get("splat_solidified_fraction"),
                    frozen_layer_thickness_m: get("splat_frozen_layer_thickness_m"),
                    wetted_area_fraction: get("splat_wetted_area_fraction"),
                    fragments: get("splat_fragments"),
                });
            }
        }
        Ok(row)
    }
}

/// The scene a sweep or trade file at `path` names (relative to the file's folder, or absolute) and its folder
/// name: `name` as given, else the file's stem, else `fallback`.
pub fn file_scene_and_name(
    path: &Path,
    scene: &Path,
    name: Option<String>,
    fallback: &str,
) -> (PathBuf, String) {
    let scene = if scene.is_absolute() {
        scene.to_path_buf()
    } else {
        path.parent().unwrap_or(Path::new(".")).join(scene)
    };
    let name = name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| fallback.into())
    });
    (scene, name)
}
