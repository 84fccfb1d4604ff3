//! `splat trade`: the speed/accuracy map of one scene. A reference run (the most accurate setting) and one run
//! per named setting, each measured for its cost (wall time, particle-steps, GPU memory) and its error on named
//! figures of its `run.json`, with the Pareto front of error against cost.
//!
//! A trade file (TOML):
//!
//! ```toml
//! name = "trade_example"
//! scene = "paper_steel_coarse.toml"    # relative to the trade file
//! set = ["discretisation.dx=1e-5"]     # every run
//! cost = "wall_s"                      # the front's cost: "wall_s" (default) or "particle_steps"
//! [reference]
//! label = "dx 8 um"
//! set = ["discretisation.dx=8e-6"]
//! [[settings]]
//! label = "CFL 0.45"
//! set = ["time.cfl_acoustic=0.45"]
//! [[figures]]
//! name = "max spread"
//! key = "splat.max_spread_factor"     # dotted path into run.json
//! error = "relative"                  # relative | absolute | value
//! # exact = 1.5                       # error against this instead of the reference run
//! ```
//!
//! A trade is a sweep ([`crate::app::sweep`]) whose cases are the settings, the reference first: preparing it
//! validates every setting's scene, then writes the sweep engine's `sweep_plan.json` and `scenes/case_NNN.toml`
//! and the trade's own `trade_plan.json` (settings, figures, cost); the runs, their resume rules and the Slurm
//! array are the sweep's. `--collect` writes `trade.csv`, `trade.md`, `trade.json` and `trade.png`.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::app::plan::{Case, Parameter, Plan};
use crate::io::plot::{Axis, Panel, Series, Style};

/// The trade's plan file in its folder (beside the sweep engine's `sweep_plan.json`).
pub const PLAN_FILE: &str = "trade_plan.json";

/// The parameter name of a trade's cases in `sweep_plan.json` (its values are the settings' labels).
pub const SETTING_PARAMETER: &str = "setting";

/// Bytes per MiB, for the GPU memory column.
const BYTES_PER_MIB: f64 = 1048576.0;

/// What the Pareto front weighs the error against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostMeasure {
    /// The run's wall-clock time, s (`run.json` `wall_s`): what a user waits for, on the machine that ran it.
    #[default]
    WallS,
    /// Particles times time steps: independent of the machine and its load, blind to the cost per particle-step
    /// (neighbour storage, heat conduction form).
    ParticleSteps,
}

impl CostMeasure {
    /// The axis and column label.
    pub fn label(self) -> &'static str {
        match self {
            CostMeasure::WallS => "wall time (s)",
            CostMeasure::ParticleSteps => "particle-steps",
        }
    }
}

/// How a figure's error is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// |x - x_ref| / |x_ref|.
    Relative,
    /// |x - x_ref|.
    Absolute,
    /// The figure is itself an error (e.g. `conservation.energy_error_rel_kinetic`): reported as it is.
    Value,
}

impl ErrorKind {
    fn word(self) -> &'static str {
        match self {
            ErrorKind::Relative => "relative error",
            ErrorKind::Absolute => "absolute error",
            ErrorKind::Value => "value",
        }
    }
}

/// One figure of merit: a number of `run.json` and how its error is measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure {
    /// Its label in the tables and the plot.
    pub name: String,
    /// Dotted path into `run.json`, e.g. `splat.max_spread_factor` (array elements by index: `bodies.0.particles`).
    pub key: String,
    pub error: ErrorKind,
    /// The exact value: errors are taken against it instead of the reference run (scenes with an exact solution).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exact: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrade {
    name: Option<String>,
    scene: PathBuf,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    cost: CostMeasure,
    reference: Option<RawSetting>,
    #[serde(default)]
    settings: Vec<RawSetting>,
    #[serde(default)]
    figures: Vec<Figure>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSetting {
    label: String,
    #[serde(default)]
    set: Vec<String>,
}

/// One named setting: its label and its overrides (on top of the trade's `set`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    pub label: String,
    pub set: Vec<String>,
    /// The reference run, against which the other settings' errors are measured.
    pub reference: bool,
}

/// A parsed trade file.
#[derive(Debug, Clone)]
pub struct Trade {
    pub name: String,
    /// The scene file, resolved against the trade file's folder.
    pub scene: PathBuf,
    pub set: Vec<String>,
    pub cost: CostMeasure,
    /// The reference first, then the settings in the file's order.
    pub settings: Vec<Setting>,
    pub figures: Vec<Figure>,
}

/// What `trade_plan.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TradePlan {
    pub name: String,
    pub scene: PathBuf,
    pub set: Vec<String>,
    pub cost: CostMeasure,
    /// The reference first; setting K runs as the sweep case K (`case_NNN/`).
    pub settings: Vec<Setting>,
    pub figures: Vec<Figure>,
}

/// A label or figure name: not empty, on one line (it is a table cell).
fn check_label(what: &str, text: &str) -> Result<(), String> {
    if text.trim().is_empty() {
        return Err(format!("{what} is empty"));
    }
    if text.chars().any(char::is_control) {
        return Err(format!(
            "{what} `{}` holds a control character (a newline or tab): it must fit one table cell",
            text.escape_default()
        ));
    }
    Ok(())
}

/// A figure's key: dotted segments, none empty, no spaces.
fn check_key(key: &str) -> Result<(), String> {
    if key.is_empty() || key.split('.').any(str::is_empty) || key.contains(char::is_whitespace) {
        return Err(format!(
            "key `{key}` is not a dotted path into run.json (e.g. `splat.max_spread_factor`)"
        ));
    }
    Ok(())
}

impl Trade {
    /// Reads and checks a trade file; errors name the file and the setting or figure.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the trade file {}", path.display()))?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks the text of the trade file `path` (which resolves `scene` and names the errors).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let file = path.display();
        let raw: RawTrade =
            toml::from_str(text).map_err(|e| anyhow!("trade file {file}: {}", e.message()))?;
        let (scene, name) =
            crate::app::plan::file_scene_and_name(path, &raw.scene, raw.name, "trade");
        if let Some(why) = crate::io::output::folder_name_error(&name) {
            bail!("trade file {file}: name: {why}");
        }
        let reference = raw.reference.ok_or_else(|| {
            anyhow!(
                "trade file {file}: no [reference]: the trade measures every setting against a reference run \
                 (`[reference]` with a `label` and the overrides `set` of the most accurate run, possibly none)"
            )
        })?;
        if raw.settings.is_empty() {
            bail!("trade file {file}: no [[settings]]: a trade compares at least one setting with the reference");
        }
        if raw.figures.is_empty() {
            bail!("trade file {file}: no [[figures]]: name at least one run.json figure to measure the error on");
        }
        let count = raw.settings.len() + 1;
        if count > crate::app::plan::MAX_CASES {
            bail!(
                "trade file {file}: {count} runs, more than sweep::MAX_CASES = {}",
                crate::app::plan::MAX_CASES
            );
        }
        let mut settings = vec![Setting {
            label: reference.label,
            set: reference.set,
            reference: true,
        }];
        settings.extend(raw.settings.into_iter().map(|s| Setting {
            label: s.label,
            set: s.set,
            reference: false,
        }));
        for (k, s) in settings.iter().enumerate() {
            let what = if s.reference {
                "the reference's label".to_string()
            } else {
                format!("setting {k}'s label")
            };
            check_label(&what, &s.label).map_err(|e| anyhow!("trade file {file}: {e}"))?;
            if let Some(first) = settings[..k].iter().find(|o| o.label == s.label) {
                bail!(
                    "trade file {file}: the label `{}` is used twice ({} and setting {k}): labels name the rows",
                    s.label,
                    if first.reference { "the reference" } else { "an earlier setting" }
                );
            }
        }
        for (k, f) in raw.figures.iter().enumerate() {
            let at = |e: String| anyhow!("trade file {file}: figure `{}`: {e}", f.name);
            check_label(&format!("figure {k}'s name"), &f.name)
                .map_err(|e| anyhow!("trade file {file}: {e}"))?;
            if raw.figures[..k].iter().any(|o| o.name == f.name) {
                bail!(
                    "trade file {file}: the figure name `{}` is used twice: names label the columns",
                    f.name
                );
            }
            check_key(&f.key).map_err(at)?;
            if let Some(x) = f.exact {
                if !x.is_finite() {
                    return Err(at(format!("exact = {x} is not a finite number")));
                }
                match f.error {
                    ErrorKind::Value => {
                        return Err(at(
                            "`exact` with error = \"value\": a value figure is an error itself, there is \
                             nothing to compare it with"
                                .into(),
                        ))
                    }
                    ErrorKind::Relative if x == 0.0 => {
                        return Err(at(
                            "exact = 0 with error = \"relative\": the relative error to 0 is undefined (use \
                             \"absolute\")"
                                .into(),
                        ))
                    }
                    _ => {}
                }
            }
        }
        Ok(Self {
            name,
            scene,
            set: raw.set,
            cost: raw.cost,
            settings,
            figures: raw.figures,
        })
    }

    /// The sweep cases of the settings: case K is setting K (the reference is case 0), its overrides the
    /// trade's `set` then the setting's.
    pub fn cases(&self) -> Vec<Case> {
        self.settings
            .iter()
            .enumerate()
            .map(|(index, s)| {
                let mut overrides = self.set.clone();
                overrides.extend(s.set.iter().cloned());
                Case {
                    index,
                    name: crate::app::plan::case_name(index),
                    values: vec![(SETTING_PARAMETER.to_string(), s.label.clone())],
                    overrides,
                    dx: 0.0,
                }
            })
            .collect()
    }
}

/// A prepared trade: its own plan and the sweep engine's.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub trade: TradePlan,
    pub sweep: Plan,
}

/// Validates every setting's scene, then writes the plans and the settings' scenes into `out`. Nothing is
/// written when a setting is invalid (the error names it). A folder that holds the runs of other cases (another
/// trade, a sweep, a changed setting) is refused; the same settings with other figures or another cost
/// re-plan it (the runs stay, `--collect` measures the new figures).
pub fn prepare(trade: &Trade, out: &Path) -> Result<Prepared> {
    let cases = trade.cases();
    if out.join(crate::app::plan::PLAN_FILE).exists() {
        let old = crate::app::plan::read_plan(out)?;
        let same = old.cases.len() == cases.len()
            && old
                .cases
                .iter()
                .zip(&cases)
                .all(|(a, b)| a.overrides == b.overrides && a.values == b.values);
        if !same {
            bail!(
                "{} holds the plan of other runs ({} `{}`, {} cases) than this trade's {} settings: give another \
                 --out, or remove the folder",
                out.display(),
                crate::app::plan::PLAN_FILE,
                old.name,
                old.cases.len(),
                cases.len()
            );
        }
    }
    let labels = trade.settings.iter().map(|s| s.label.clone()).collect();
    let sweep = crate::app::plan::prepare_cases(
        &trade.name,
        &trade.scene,
        vec![Parameter {
            key: SETTING_PARAMETER.into(),
            values: labels,
        }],
        cases,
        out,
    )?;
    let plan = TradePlan {
        name: trade.name.clone(),
        scene: trade.scene.clone(),
        set: trade.set.clone(),
        cost: trade.cost,
        settings: trade.settings.clone(),
        figures: trade.figures.clone(),
    };
    let path = out.join(PLAN_FILE);
    crate::io::output::write_json(&path, &plan)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(Prepared { trade: plan, sweep })
}

/// Reads the plan of the trade in `out`.
pub fn read_plan(out: &Path) -> Result<TradePlan> {
    let path = out.join(PLAN_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        anyhow!(
            "{}: {e} (is {} a trade's folder? `splat trade FILE --local` or `--slurm` makes one)",
            path.display(),
            out.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{} is damaged", path.display()))
}

/// The value at a dotted path of a JSON document (object keys; array elements by index).
pub fn lookup<'a>(doc: &'a serde_json::Value, key: &str) -> Option<&'a serde_json::Value> {
    key.split('.').try_fold(doc, |v, seg| match v {
        serde_json::Value::Object(m) => m.get(seg),
        serde_json::Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

/// The number at `key` of a run.json, or why there is none.
fn number_at(doc: &serde_json::Value, key: &str) -> Result<f64, String> {
    match lookup(doc, key) {
        None => Err(format!("run.json has no `{key}`")),
        Some(serde_json::Value::Number(n)) => n
            .as_f64()
            .ok_or_else(|| format!("`{key}` = {n} is not a number")),
        Some(serde_json::Value::Null) => Err(format!("`{key}` is null (the run has none)")),
        Some(serde_json::Value::Object(_)) | Some(serde_json::Value::Array(_)) => Err(format!(
            "`{key}` holds several values, not a number: name one of its keys"
        )),
        Some(other) => Err(format!("`{key}` = {other} is not a number")),
    }
}

/// Leaf numbers of a run.json whose path ends like `key` or starts with its first segment: what a mistyped key
/// most likely meant.
fn suggestions(doc: &serde_json::Value, key: &str) -> Vec<String> {
    fn leaves(v: &serde_json::Value, path: String, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    leaves(x, p, out);
                }
            }
            serde_json::Value::Number(_) => out.push(path),
            _ => {}
        }
    }
    let mut all = Vec::new();
    leaves(doc, String::new(), &mut all);
    let last = key.rsplit('.').next().unwrap_or(key);
    let first = key.split('.').next().unwrap_or(key);
    let mut hits: Vec<String> = all
        .iter()
        .filter(|p| p.rsplit('.').next() == Some(last))
        .cloned()
        .collect();
    if hits.is_empty() {
        hits = all
            .iter()
            .filter(|p| p.split('.').next() == Some(first))
            .cloned()
            .collect();
    }
    hits.truncate(SUGGESTIONS_MAX);
    hits
}

/// Most keys a note on a missing figure suggests.
const SUGGESTIONS_MAX: usize = 8;

/// One figure of one setting.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Cell {
    /// The figure in the setting's run.json.
    pub value: Option<f64>,
    /// What it is compared with: the reference's value or the exact one (None for `value` figures).
    pub target: Option<f64>,
    pub error: Option<f64>,
    /// On the Pareto front of this figure: no other setting both costs no more and errs no more, and is
    /// better in one of the two.
    pub pareto: bool,
    /// Why there is no error (the run has not completed, the key is missing, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<String>,
}

/// One setting of the collected trade: its cost and its figures.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub label: String,
    pub case: String,
    pub reference: bool,
    /// The run's status (`completed`, `stopped: ...`, `interrupted`), or `not run`.
    pub status: String,
    pub wall_s: Option<f64>,
    pub steps: Option<u64>,
    pub particles: Option<u64>,
    /// steps x particles.
    pub particle_steps: Option<f64>,
    /// The GPU buffers of the run (run.json `gpu_bytes`; None for runs from before it was recorded).
    pub gpu_bytes: Option<u64>,
    /// One per figure, in the plan's order.
    pub figures: Vec<Cell>,
}

impl Row {
    /// The cost the front weighs.
    pub fn cost(&self, m: CostMeasure) -> Option<f64> {
        match m {
            CostMeasure::WallS => self.wall_s,
            CostMeasure::ParticleSteps => self.particle_steps,
        }
    }
}

/// The collected trade.
#[derive(Debug, Clone, Serialize)]
pub struct Collected {
    pub name: String,
    pub scene: PathBuf,
    pub cost: CostMeasure,
    pub figures: Vec<Figure>,
    /// The reference first.
    pub rows: Vec<Row>,
    /// Why cells are empty, one line each.
    pub notes: Vec<String>,
}

/// Which of `points` (cost, error) are on the Pareto front: no other point has cost <= and error <= with one
/// of them strictly less. Points that are None are never on it and dominate nothing; equal points are all on
/// it.
pub fn pareto(points: &[Option<(f64, f64)>]) -> Vec<bool> {
    points
        .iter()
        .map(|p| match p {
            None => false,
            Some((c, e)) => !points
                .iter()
                .flatten()
                .any(|(oc, oe)| oc <= c && oe <= e && (oc < c || oe < e)),
        })
        .collect()
}

/// The error of `value` against `target` by `kind`.
fn error_of(kind: ErrorKind, value: f64, target: Option<f64>) -> Result<f64, String> {
    match (kind, target) {
        (ErrorKind::Value, _) => Ok(value),
        (ErrorKind::Absolute, Some(t)) => Ok((value - t).abs()),
        (ErrorKind::Relative, Some(0.0)) => {
            Err("the reference value is 0: no relative error (use \"absolute\")".into())
        }
        (ErrorKind::Relative, Some(t)) => Ok((value - t).abs() / t.abs()),
        (_, None) => Err("no reference value".into()),
    }
}

/// The run.json of a case, None without one.
fn read_run(dir: &Path) -> Result<Option<serde_json::Value>> {
    let path = dir.join("run.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .with_context(|| format!("{} is damaged", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow!("{}: {e}", path.display())),
    }
}

/// `splat trade --collect DIR`: every setting's cost and errors, and the Pareto fronts, written as `trade.csv`,
/// `trade.md`, `trade.json` and `trade.png`. Fails, writing nothing, when no setting has run. A setting that has
/// not completed, a figure its run.json lacks, a reference that has not completed: empty cells, each explained
/// in the notes.
pub fn collect(out: &Path) -> Result<Collected> {
    let c = tabulate(out)?;
    write_collected(out, &c)?;
    Ok(c)
}

/// [`collect`] without writing.
pub fn tabulate(out: &Path) -> Result<Collected> {
    let plan = read_plan(out)?;
    let mut notes = Vec::new();
    let mut docs = Vec::new();
    for k in 0..plan.settings.len() {
        docs.push(read_run(&out.join(crate::app::plan::case_name(k)))?);
    }
    if docs.iter().all(Option::is_none) {
        bail!(
            "{}: none of the {} settings has run yet (no case_NNN/run.json); nothing collected, no table written",
            out.display(),
            plan.settings.len()
        );
    }
    let status = |d: &Option<serde_json::Value>| match d {
        None => "not run".to_string(),
        Some(v) => v["status"].as_str().unwrap_or("unknown").to_string(),
    };
    let completed: Vec<bool> = docs.iter().map(|d| status(d) == "completed").collect();
    let r = plan
        .settings
        .iter()
        .position(|s| s.reference)
        .ok_or_else(|| {
            anyhow!(
                "{}: no setting is the reference",
                out.join(PLAN_FILE).display()
            )
        })?;
    let mut rows: Vec<Row> = plan
        .settings
        .iter()
        .zip(&docs)
        .enumerate()
        .map(|(k, (s, d))| {
            let f = |key: &str| d.as_ref().and_then(|v| v[key].as_f64());
            let u = |key: &str| d.as_ref().and_then(|v| v[key].as_u64());
            let (steps, particles) = (u("steps"), u("particles"));
            Row {
                label: s.label.clone(),
                case: crate::app::plan::case_name(k),
                reference: s.reference,
                status: status(d),
                wall_s: f("wall_s"),
                steps,
                particles,
                particle_steps: steps.zip(particles).map(|(s, n)| s as f64 * n as f64),
                gpu_bytes: u("gpu_bytes"),
                figures: Vec::new(),
            }
        })
        .collect();
    for row in rows.iter().filter(|r| r.status != "completed") {
        notes.push(format!(
            "{} ({}): {}: no figures",
            row.label, row.case, row.status
        ));
    }
    for fig in &plan.figures {
        let reference = match (fig.error, fig.exact) {
            (ErrorKind::Value, _) => Ok(None),
            (_, Some(x)) => Ok(Some(x)),
            (_, None) if !completed[r] => Err(format!(
                "the reference `{}` has not completed",
                plan.settings[r].label
            )),
            (_, None) => number_at(docs[r].as_ref().expect("completed"), &fig.key)
                .map(Some)
                .map_err(|e| format!("the reference `{}`: {e}", plan.settings[r].label)),
        };
        if let Err(why) = &reference {
            notes.push(format!("{}: no errors: {why}", fig.name));
        }
        let mut lacking = 0;
        for (k, row) in rows.iter_mut().enumerate() {
            let mut cell = Cell::default();
            if !completed[k] {
                cell.missing = Some(row.status.clone());
            } else {
                match number_at(docs[k].as_ref().expect("completed"), &fig.key) {
                    Err(why) => {
                        lacking += 1;
                        notes.push(format!("{} ({}): {}: {why}", row.label, row.case, fig.name));
                        cell.missing = Some(why);
                    }
                    Ok(x) => {
                        cell.value = Some(x);
                        match &reference {
                            Err(why) => cell.missing = Some(why.clone()),
                            Ok(t) => {
                                cell.target = *t;
                                match error_of(fig.error, x, *t) {
                                    Ok(e) => cell.error = Some(e),
                                    Err(why) => {
                                        notes.push(format!(
                                            "{} ({}): {}: {why}",
                                            row.label, row.case, fig.name
                                        ));
                                        cell.missing = Some(why);
                                    }
                                }
                            }
                        }
                    }
                }
            }
            row.figures.push(cell);
        }
        let done = completed.iter().filter(|c| **c).count();
        if lacking > 0 && lacking == done {
            let first = docs
                .iter()
                .zip(&completed)
                .find(|(_, c)| **c)
                .and_then(|(d, _)| d.as_ref())
                .expect("a completed run");
            let near = suggestions(first, &fig.key);
            notes.push(format!(
                "{}: no completed run has `{}`{}",
                fig.name,
                fig.key,
                if near.is_empty() {
                    String::new()
                } else {
                    format!(" (run.json has {})", near.join(", "))
                }
            ));
        }
    }
    for j in 0..plan.figures.len() {
        let points: Vec<Option<(f64, f64)>> = rows
            .iter()
            .map(|row| {
                let c = row.cost(plan.cost)?;
                let e = row.figures[j].error?;
                (c.is_finite() && e.is_finite()).then_some((c, e))
            })
            .collect();
        for (row, on) in rows.iter_mut().zip(pareto(&points)) {
            row.figures[j].pareto = on;
        }
    }
    Ok(Collected {
        name: plan.name,
        scene: plan.scene,
        cost: plan.cost,
        figures: plan.figures,
        rows,
        notes,
    })
}

/// Marks a table cell of a point on the Pareto front.
const FRONT_MARK: &str = "*";

/// A number in a Markdown cell: three significant figures.
fn sig(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// A Markdown table cell: `|` escaped.
fn md_cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// The trade table as Markdown: the cost of each setting, its error on every figure (`*` on the front), then its
/// figures' values.
pub fn markdown(c: &Collected) -> String {
    let opt = |v: Option<f64>| v.map_or("-".to_string(), sig);
    let mut s = format!(
        "# Trade `{}`\n\nErrors against the reference (or the exact value); {FRONT_MARK} marks the Pareto front of \
         each figure against {}: no other setting both costs no more and errs no more.\n\n\
         | setting | status | wall (s) | particle-steps | steps | particles | GPU (MiB) |",
        md_cell(&c.name),
        c.cost.label()
    );
    for f in &c.figures {
        s.push_str(&format!(" {} ({}) |", md_cell(&f.name), f.error.word()));
    }
    s.push_str("\n|");
    s.push_str(&"---|".repeat(7 + c.figures.len()));
    s.push('\n');
    for r in &c.rows {
        let label = if r.reference {
            format!("{} (reference)", md_cell(&r.label))
        } else {
            md_cell(&r.label)
        };
        s.push_str(&format!(
            "| {label} | {} | {} | {} | {} | {} | {} |",
            md_cell(&r.status),
            r.wall_s.map_or("-".into(), |w| format!("{w:.1}")),
            opt(r.particle_steps),
            r.steps.map_or("-".into(), |x| x.to_string()),
            r.particles.map_or("-".into(), |x| x.to_string()),
            r.gpu_bytes
                .map_or("-".into(), |b| format!("{:.1}", b as f64 / BYTES_PER_MIB)),
        ));
        for cell in &r.figures {
            let mark = if cell.pareto { FRONT_MARK } else { "" };
            s.push_str(&format!(" {}{mark} |", opt(cell.error)));
        }
        s.push('\n');
    }
    s.push_str("\nValues:\n\n| setting |");
    for f in &c.figures {
        s.push_str(&format!(" {} (`{}`) |", md_cell(&f.name), md_cell(&f.key)));
    }
    s.push_str("\n|");
    s.push_str(&"---|".repeat(1 + c.figures.len()));
    s.push('\n');
    for r in &c.rows {
        s.push_str(&format!("| {} |", md_cell(&r.label)));
        for cell in &r.figures {
            s.push_str(&format!(" {} |", opt(cell.value)));
        }
        s.push('\n');
    }
    let exact: Vec<String> = c
        .figures
        .iter()
        .filter_map(|f| f.exact.map(|x| format!("{} = {x:e}", md_cell(&f.name))))
        .collect();
    if !exact.is_empty() {
        s.push_str(&format!("\nExact values: {}.\n", exact.join(", ")));
    }
    if !c.notes.is_empty() {
        s.push_str("\nEmpty cells:\n\n");
        for n in &c.notes {
            s.push_str(&format!("- {}\n", md_cell(n)));
        }
    }
    s
}

/// The CSV: one row per setting, the cost columns, then `<figure> value`, `<figure> error` and
/// `<figure> pareto` per figure; empty cells where there is no number.
pub fn csv(c: &Collected) -> String {
    let q = |s: &str| crate::io::snapshot::csv::quote(s);
    let mut head: Vec<String> = [
        "setting",
        "case",
        "reference",
        "status",
        "wall_s",
        "particle_steps",
        "steps",
        "particles",
        "gpu_bytes",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for f in &c.figures {
        for col in ["value", "error", "pareto"] {
            head.push(format!("{} {col}", f.name));
        }
    }
    let o = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
    let mut s = head.iter().map(|h| q(h)).collect::<Vec<_>>().join(",");
    s.push('\n');
    for r in &c.rows {
        let mut cells = vec![
            r.label.clone(),
            r.case.clone(),
            r.reference.to_string(),
            r.status.clone(),
            o(r.wall_s),
            o(r.particle_steps),
            r.steps.map_or(String::new(), |x| x.to_string()),
            r.particles.map_or(String::new(), |x| x.to_string()),
            r.gpu_bytes.map_or(String::new(), |x| x.to_string()),
        ];
        for cell in &r.figures {
            cells.push(o(cell.value));
            cells.push(o(cell.error));
            cells.push(cell.pareto.to_string());
        }
        s.push_str(&cells.iter().map(|x| q(x)).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s
}

/// Colours of the settings' markers, in the table's order (matplotlib's tab10, told apart in print); repeated
/// past ten settings.
const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// Colour of the line through the Pareto front.
const FRONT_COLOUR: [u8; 3] = [40, 40, 40];

/// Least ratio of the largest to the smallest value for a log axis: over a narrower span plotters' log ticks
/// (powers of ten) leave the axis without labels, and a linear axis reads better.
const LOG_AXIS_MIN_RATIO: f64 = 10.0;

/// Whether positive `values` span enough for a log axis ([`LOG_AXIS_MIN_RATIO`]).
fn wide(values: &[f64]) -> bool {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    lo > 0.0 && hi.is_finite() && hi >= LOG_AXIS_MIN_RATIO * lo
}

/// The Pareto plot: one panel per figure, error against cost, a marker per setting, a dashed line through the
/// front. An axis is logarithmic where its values are positive and span a decade or more ([`wide`]); on a log
/// error axis an error of exactly 0 (the reference against itself) has no place and is drawn as a vertical
/// dashed line at that setting's cost.
pub fn plot(c: &Collected) -> Vec<Panel> {
    c.figures
        .iter()
        .enumerate()
        .map(|(j, f)| {
            let pts: Vec<Option<(f64, f64)>> = c
                .rows
                .iter()
                .map(|r| Some((r.cost(c.cost)?, r.figures[j].error?)))
                .collect();
            let errors: Vec<f64> = pts.iter().flatten().map(|p| p.1).collect();
            let costs: Vec<f64> = pts.iter().flatten().map(|p| p.0).collect();
            let positive: Vec<f64> = errors.iter().copied().filter(|e| *e > 0.0).collect();
            let (lo, hi) = (
                positive.iter().copied().fold(f64::INFINITY, f64::min),
                positive.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            );
            let ylog = errors.iter().all(|e| *e >= 0.0) && wide(&positive);
            let xlog = costs.iter().all(|c| *c > 0.0) && wide(&costs);
            let mut series = Vec::new();
            for (k, (r, p)) in c.rows.iter().zip(&pts).enumerate() {
                let Some((x, y)) = *p else { continue };
                let colour = PALETTE[k % PALETTE.len()];
                if ylog && y == 0.0 {
                    series.push(Series {
                        label: format!("{} (error 0)", r.label),
                        points: vec![(x, lo), (x, hi)],
                        colour,
                        style: Style::Dashed,
                    });
                } else {
                    series.push(Series {
                        label: r.label.clone(),
                        points: vec![(x, y)],
                        colour,
                        style: Style::Markers,
                    });
                }
            }
            let mut front: Vec<(f64, f64)> = c
                .rows
                .iter()
                .zip(&pts)
                .filter(|(r, _)| r.figures[j].pareto)
                .filter_map(|(_, p)| *p)
                .filter(|(_, y)| !ylog || *y > 0.0)
                .collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            if front.len() > 1 {
                series.push(Series {
                    label: "Pareto front".into(),
                    points: front,
                    colour: FRONT_COLOUR,
                    style: Style::Dashed,
                });
            }
            Panel {
                title: f.name.clone(),
                x: Axis {
                    label: c.cost.label().into(),
                    log: xlog,
                },
                y: Axis {
                    label: f.error.word().into(),
                    log: ylog,
                },
                series,
            }
        })
        .collect()
}

/// Plot panel size, pixels: room for a legend of a handful of settings beside the points.
const PANEL_W: u32 = 560;
const PANEL_H: u32 = 420;
/// Panels per row of the plot.
const PANEL_COLUMNS: usize = 2;

fn write_collected(out: &Path, c: &Collected) -> Result<()> {
    let write = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = out.join(name);
        crate::io::output::write_atomic(&p, bytes)
            .with_context(|| format!("writing {}", p.display()))
    };
    let json = serde_json::to_string_pretty(c)?;
    let img = crate::io::plot::render_panels(
        &plot(c),
        PANEL_COLUMNS.min(c.figures.len()),
        PANEL_W,
        PANEL_H,
    );
    write("trade.csv", csv(c).as_bytes())?;
    write("trade.md", markdown(c).as_bytes())?;
    write("trade.json", json.as_bytes())?;
    let p = out.join("trade.png");
    crate::io::plot::save_plot(&img, &p).with_context(|| format!("writing {}", p.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests;
