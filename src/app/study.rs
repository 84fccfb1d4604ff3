//! `splat study`: one scene at several particle spacings, and the table of what each costs and gives: the splat
//! figures, the conservation errors, the dissipation budget and the cost per resolution (the user's
//! speed-for-accuracy trade, measured). Writes `study.csv`, `study.md`, `study.json` and `study.png` next to the
//! runs' own folders `dx_<um>um/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::app::plan::{AfterContact, StudyRow};
use crate::app::runner::{run_scene, RunOptions};
use crate::gpu::GpuContext;
use crate::io::plot::{Axis, Panel, Series, Style};
use crate::scene::Scene;

/// The whole study: rows and the fitted scaling of the solidification onset.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Study {
    pub scene: String,
    pub rows: Vec<StudyRow>,
    /// Exponent p of a least-squares fit onset ~ dx^p over the rows with an onset (docs/method.md section 7
    /// expects ~2); None with fewer than two.
    pub onset_exponent: Option<f64>,
    /// Observed orders of convergence of the figures over the three finest spacings.
    pub orders: Vec<Order>,
    /// The 1D three-region estimate of the frozen layer, where the scene is a molten droplet on a colder substrate
    /// of the same thermal properties.
    pub neumann: Option<Neumann>,
}

/// The observed order of convergence of one figure (`analytic::observed_order`) over the three finest spacings.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Order {
    pub figure: String,
    /// dx of the three rows, m, coarsest first, and the figure's values there.
    pub dx_m: Vec<f64>,
    pub values: Vec<f64>,
    /// None: the differences change sign or vanish (no monotone convergence to measure).
    pub order: Option<f64>,
}

/// The 1D three-region freezing front s = 2 lambda sqrt(alpha t) (`analytic::three_region_lambda`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Neumann {
    pub lambda: f64,
    /// Thermal diffusivity lambda_th / (rho c_p), m^2/s.
    pub alpha_m2_s: f64,
    /// Interface temperature, deg C.
    pub interface_c: f64,
    /// (delay after contact, s; front, m) at the study's delays.
    pub front_m: Vec<(f64, f64)>,
}

/// The three-region estimate of a scene: the first molten body on the first body below its melting point, when
/// both materials have the same density, heat capacity, conductivity, melting point and latent heat.
pub fn neumann_of(scene: &Scene) -> Option<Neumann> {
    let mat = |b: &crate::scene::Body| scene.materials.get(&b.material);
    let hot = scene.molten_bodies().next()?;
    let cold = scene
        .bodies
        .iter()
        .find(|b| mat(b).is_some() && !scene.is_molten(b))?;
    let (mh, mc) = (mat(hot)?, mat(cold)?);
    let same = mh.density == mc.density
        && mh.heat_capacity == mc.heat_capacity
        && mh.conductivity == mc.conductivity
        && mh.melting_temperature == mc.melting_temperature
        && mh.latent_heat == mc.latent_heat;
    if !same {
        return None;
    }
    let lambda = crate::analysis::analytic::three_region_lambda(
        cold.temperature,
        hot.temperature,
        mh.melting_temperature,
        mh.heat_capacity,
        mh.latent_heat,
    )?;
    let alpha = mh.conductivity / (mh.density * mh.heat_capacity);
    Some(Neumann {
        lambda,
        alpha_m2_s: alpha,
        interface_c: crate::analysis::analytic::three_region_interface(
            cold.temperature,
            mh.melting_temperature,
            lambda,
        ),
        front_m: scene
            .output
            .after_contact
            .iter()
            .map(|d| (*d, 2.0 * lambda * (alpha * d).sqrt()))
            .collect(),
    })
}

/// The orders of the final splat figures and of the figures at each delay after contact, over the three finest
/// rows that have them.
fn orders(rows: &[StudyRow]) -> Vec<Order> {
    let mut figures: Vec<(String, Vec<(f64, f64)>)> = vec![
        (
            "final spread diameter".into(),
            rows.iter().map(|r| (r.dx_m, r.spread_diameter_m)).collect(),
        ),
        (
            "final thickness".into(),
            rows.iter().map(|r| (r.dx_m, r.thickness_m)).collect(),
        ),
        (
            "final wetted area fraction".into(),
            rows.iter()
                .map(|r| (r.dx_m, r.wetted_area_fraction))
                .collect(),
        ),
        (
            "final solidified fraction".into(),
            rows.iter()
                .map(|r| (r.dx_m, r.solidified_fraction))
                .collect(),
        ),
    ];
    let delays: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.after_contact.iter().map(|a| a.delay_s))
        .fold(Vec::new(), |mut v, d| {
            if !v.contains(&d) {
                v.push(d);
            }
            v
        });
    for d in delays {
        let pick = |f: fn(&AfterContact) -> Option<f64>| -> Vec<(f64, f64)> {
            rows.iter()
                .filter_map(|r| {
                    let a = r.after_contact.iter().find(|a| a.delay_s == d)?;
                    Some((r.dx_m, f(a)?))
                })
                .collect()
        };
        let ns = d * 1e9;
        figures.push((
            format!("solidified fraction +{ns:.0} ns"),
            pick(|a| a.solidified_fraction),
        ));
        figures.push((
            format!("frozen layer thickness +{ns:.0} ns"),
            pick(|a| a.frozen_layer_thickness_m),
        ));
        figures.push((
            format!("spread factor +{ns:.0} ns"),
            pick(|a| a.spread_factor),
        ));
    }
    figures
        .into_iter()
        .filter_map(|(figure, mut pts)| {
            pts.retain(|(h, v)| h.is_finite() && v.is_finite());
            pts.sort_by(|a, b| b.0.total_cmp(&a.0));
            if pts.len() < 3 {
                return None;
            }
            let p = &pts[pts.len() - 3..];
            Some(Order {
                figure,
                dx_m: p.iter().map(|x| x.0).collect(),
                values: p.iter().map(|x| x.1).collect(),
                order: crate::analysis::analytic::observed_order(
                    [p[0].0, p[1].0, p[2].0],
                    [p[0].1, p[1].1, p[2].1],
                ),
            })
        })
        .collect()
}

/// Folder name of one resolution: `dx_<um>um`.
pub fn run_dir_name(dx: f64) -> String {
    format!("dx_{}um", fmt_num(dx * 1e6))
}

fn fmt_num(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Least-squares slope of log y against log x.
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    if sxx > 0.0 {
        Some(sxy / sxx)
    } else {
        None
    }
}

/// Runs the scene (`load` applies overrides) at every spacing of `dx` into `out/dx_<um>um/`, then writes the
/// tables and the plot after each run. A run that stops (runaway, NaN...) still writes its `run.json` with the
/// reason, and the study goes on. With `ctx = None` nothing runs: the tables are rebuilt from the runs already in
/// `out` (`splat study --tabulate`).
pub fn run_study(
    ctx: Option<Arc<GpuContext>>,
    load: &dyn Fn(&[String]) -> anyhow::Result<Scene>,
    overrides: &[String],
    dx: &[f64],
    out: &Path,
    opts: &RunOptions,
) -> anyhow::Result<Study> {
    if ctx.is_some() {
        std::fs::create_dir_all(out)?;
    } else if !out.is_dir() {
        anyhow::bail!("{}: no such study folder to tabulate", out.display());
    }
    let mut rows = Vec::new();
    let mut name = String::new();
    let mut neumann = None;
    for &d in dx {
        let mut set = overrides.to_vec();
        set.push(format!("discretisation.dx={d:e}"));
        let scene = load(&set)?;
        name = scene.name.clone();
        neumann = neumann_of(&scene);
        let delays = scene.output.after_contact.clone();
        let dir_name = run_dir_name(d);
        let dir: PathBuf = out.join(&dir_name);
        if let Some(ctx) = &ctx {
            eprintln!("study: dx = {} um into {}", fmt_num(d * 1e6), dir.display());
            if let Err(e) = run_scene(ctx.clone(), scene, &dir, opts) {
                eprintln!("study: dx = {} um stopped: {e}", fmt_num(d * 1e6));
            }
        }
        match StudyRow::from_dir(d, out, &dir_name, &delays) {
            Ok(row) => rows.push(row),
            Err(e) => rows.push(StudyRow {
                dx_m: d,
                status: format!("no run: {e}"),
                dir: dir_name.clone(),
                ..Default::default()
            }),
        }
        if ctx.is_some() {
            let study = finish(&name, &rows, neumann.clone());
            write_outputs(out, &study)?;
        }
    }
    if ctx.is_none() {
        // --tabulate: a table of no run would replace one with content by empty rows.
        if rows.iter().all(|r| r.status.starts_with("no run")) {
            anyhow::bail!(
                "{}: no run of this study found (none of {} has a run.json); nothing tabulated, the tables are \
                 left as they were",
                out.display(),
                rows.iter()
                    .map(|r| r.dir.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        write_outputs(out, &finish(&name, &rows, neumann.clone()))?;
    }
    Ok(finish(&name, &rows, neumann))
}

fn finish(scene: &str, rows: &[StudyRow], neumann: Option<Neumann>) -> Study {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.solidification_onset_after_contact_s.map(|t| (r.dx_m, t)))
        .collect();
    Study {
        scene: scene.to_string(),
        rows: rows.to_vec(),
        onset_exponent: loglog_slope(&pts),
        orders: orders(rows),
        neumann,
    }
}

fn opt_ns(v: Option<f64>) -> String {
    v.map_or("-".into(), |t| format!("{:.1}", t * 1e9))
}

/// The study as a Markdown table (also printed by the command).
pub fn markdown(study: &Study) -> String {
    let mut s = format!("# Resolution study of `{}`\n\n", study.scene);
    s.push_str(
        "| dx (um) | particles | steps | wall (s) | particle-steps/s | contact (ns) | onset after contact (ns) | \
         max spread factor | spread factor | thickness (um) | solidified | fragments (max) | peak substrate T (C) | \
         momentum drift | energy error / KE0 | energy error / E0 | heat error | viscous | plastic | AV | \
         hourglass | density diff. | KE left | status |\n",
    );
    s.push_str(&format!("|{}\n", "---|".repeat(24)));
    for r in &study.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.3e} | {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {} ({}) | {} | {:.1e} | \
             {:.1e} | {:.1e} | {:.1e} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} |\n",
            fmt_num(r.dx_m * 1e6),
            r.particles,
            r.steps,
            r.wall_s,
            r.particle_steps_per_s,
            opt_ns(r.first_contact_s),
            opt_ns(r.solidification_onset_after_contact_s),
            r.max_spread_factor,
            r.spread_factor,
            r.thickness_m * 1e6,
            r.solidified_fraction,
            r.fragments,
            r.max_fragments,
            r.peak_substrate_temperature_c
                .map_or("-".into(), |t| format!("{t:.0}")),
            r.momentum_drift_rel,
            r.energy_error_rel_kinetic,
            r.energy_error_rel_total,
            r.heat_error_rel,
            r.viscosity,
            r.plasticity,
            r.artificial_viscosity,
            r.hourglass,
            r.density_diffusion,
            r.kinetic_remaining,
            r.status
        ));
    }
    // Figures at fixed times after contact.
    let delays = delays_of(study);
    if !delays.is_empty() {
        s.push_str("\nAt fixed times after the first contact (interpolated from diagnostics.csv):\n\n| dx (um) |");
        for d in &delays {
            let ns = d * 1e9;
            s.push_str(&format!(
                " spread factor +{ns:.0} ns | solidified +{ns:.0} ns | frozen layer (um) +{ns:.0} ns | \
                 fragments +{ns:.0} ns |"
            ));
        }
        s.push_str(&format!(
            "\n|---|{}\n",
            "---|---|---|---|".repeat(delays.len())
        ));
        let o = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
        for r in &study.rows {
            s.push_str(&format!("| {} |", fmt_num(r.dx_m * 1e6)));
            for d in &delays {
                match r.after_contact.iter().find(|a| a.delay_s == *d) {
                    Some(a) => s.push_str(&format!(
                        " {} | {} | {} | {} |",
                        o(a.spread_factor, 3),
                        o(a.solidified_fraction, 4),
                        o(a.frozen_layer_thickness_m.map(|t| t * 1e6), 2),
                        o(a.fragments, 0)
                    )),
                    None => s.push_str(" - | - | - | - |"),
                }
            }
            s.push('\n');
        }
        if let Some(n) = &study.neumann {
            s.push_str(&format!(
                "| 1D three-region estimate 2 lambda sqrt(alpha t) (lambda {:.4}, alpha {:.3e} m^2/s, interface \
                 {:.0} C) |",
                n.lambda, n.alpha_m2_s, n.interface_c
            ));
            for d in &delays {
                let front = n.front_m.iter().find(|(t, _)| t == d).map(|x| x.1 * 1e6);
                s.push_str(&format!(" | | {} | |", o(front, 2)));
            }
            s.push('\n');
        }
    }
    s.push_str(
        "\nThe splat at the end of each run:\n\n| dx (um) | t end (ns) | diameter (um) | thickness (um) | \
         wetted area fraction | frozen layer (um) | solidified | fragments |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in &study.rows {
        s.push_str(&format!(
            "| {} | {:.1} | {:.1} | {:.2} | {:.3} | {:.2} | {:.4} | {} |\n",
            fmt_num(r.dx_m * 1e6),
            r.t_end_s * 1e9,
            r.spread_diameter_m * 1e6,
            r.thickness_m * 1e6,
            r.wetted_area_fraction,
            r.frozen_layer_thickness_m * 1e6,
            r.solidified_fraction,
            r.fragments
        ));
    }
    if !study.orders.is_empty() {
        s.push_str(
            "\nObserved order of convergence over the three finest spacings (f = f* + C dx^p; - where the \
             differences change sign):\n\n| figure | dx (um) | values | order p |\n|---|---|---|---|\n",
        );
        for o in &study.orders {
            s.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                o.figure,
                o.dx_m
                    .iter()
                    .map(|h| fmt_num(h * 1e6))
                    .collect::<Vec<_>>()
                    .join(" / "),
                o.values
                    .iter()
                    .map(|v| format!("{v:.4e}"))
                    .collect::<Vec<_>>()
                    .join(" / "),
                o.order.map_or("-".into(), |p| format!("{p:.2}"))
            ));
        }
    }
    if let Some(p) = study.onset_exponent {
        s.push_str(&format!(
            "\nSolidification onset after contact scales as dx^{p:.2} (least squares; docs/method.md section 7 \
             expects ~dx^2).\n"
        ));
    }
    s
}

/// Colours of the study plot's series.
const PLOT_COLOURS: [[u8; 3]; 4] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [120, 120, 120],
];
/// Plot panel size, pixels.
const PANEL_W: u32 = 480;
const PANEL_H: u32 = 360;

fn series(label: &str, points: Vec<(f64, f64)>, colour: usize, style: Style) -> Series {
    Series {
        label: label.into(),
        points,
        colour: PLOT_COLOURS[colour],
        style,
    }
}

/// The study plot: onset against dx (log-log, with the dx^2 reference through the finest point), spread factor,
/// energy error and cost.
pub fn plot(study: &Study) -> Vec<Panel> {
    let um = |r: &StudyRow| r.dx_m * 1e6;
    let onset: Vec<(f64, f64)> = study
        .rows
        .iter()
        .filter_map(|r| {
            r.solidification_onset_after_contact_s
                .map(|t| (um(r), t * 1e9))
        })
        .collect();
    let mut reference = Vec::new();
    if let Some(&(x0, y0)) = onset.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
        let xs: Vec<f64> = study.rows.iter().map(um).collect();
        for x in xs {
            reference.push((x, y0 * (x / x0).powi(2)));
        }
        reference.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let by = |f: &dyn Fn(&StudyRow) -> f64| -> Vec<(f64, f64)> {
        study.rows.iter().map(|r| (um(r), f(r))).collect()
    };
    vec![
        Panel {
            title: "solidification onset after contact".into(),
            x: Axis {
                label: "dx um".into(),
                log: true,
            },
            y: Axis {
                label: "onset ns".into(),
                log: true,
            },
            series: vec![
                series("measured", onset, 0, Style::LineMarkers),
                series("dx^2", reference, 3, Style::Dashed),
            ],
        },
        Panel {
            title: "spread factor after contact".into(),
            x: Axis {
                label: "dx um".into(),
                log: false,
            },
            y: Axis {
                label: "D / D0".into(),
                log: false,
            },
            series: spread_series(study),
        },
        Panel {
            title: "conservation".into(),
            x: Axis {
                label: "dx um".into(),
                log: true,
            },
            y: Axis {
                label: "relative error".into(),
                log: true,
            },
            series: vec![
                series(
                    "energy / KE0",
                    by(&|r| r.energy_error_rel_kinetic),
                    0,
                    Style::LineMarkers,
                ),
                series(
                    "momentum",
                    by(&|r| r.momentum_drift_rel),
                    1,
                    Style::LineMarkers,
                ),
                series("heat", by(&|r| r.heat_error_rel), 2, Style::LineMarkers),
            ],
        },
        Panel {
            title: "cost".into(),
            x: Axis {
                label: "dx um".into(),
                log: true,
            },
            y: Axis {
                label: "wall s".into(),
                log: true,
            },
            series: vec![series(
                "wall time",
                by(&|r| r.wall_s),
                0,
                Style::LineMarkers,
            )],
        },
    ]
}

/// The after-contact delays present in a study's rows, in order of appearance.
fn delays_of(study: &Study) -> Vec<f64> {
    let mut delays: Vec<f64> = Vec::new();
    for r in &study.rows {
        for a in &r.after_contact {
            if !delays.contains(&a.delay_s) {
                delays.push(a.delay_s);
            }
        }
    }
    delays
}

/// Spread factor at each fixed delay after contact (or at the end of each run when there are none).
fn spread_series(study: &Study) -> Vec<Series> {
    let delays = delays_of(study);
    if delays.is_empty() {
        let pts = study
            .rows
            .iter()
            .map(|r| (r.dx_m * 1e6, r.spread_factor))
            .collect();
        return vec![series("at end", pts, 0, Style::LineMarkers)];
    }
    delays
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let pts = study
                .rows
                .iter()
                .filter_map(|r| {
                    r.after_contact
                        .iter()
                        .find(|a| a.delay_s == *d)
                        .and_then(|a| a.spread_factor)
                        .map(|v| (r.dx_m * 1e6, v))
                })
                .collect();
            series(
                &format!("+{:.0} ns", d * 1e9),
                pts,
                k % PLOT_COLOURS.len(),
                Style::LineMarkers,
            )
        })
        .collect()
}

fn write_outputs(out: &Path, study: &Study) -> anyhow::Result<()> {
    crate::io::output::write_json(&out.join("study.json"), study)?;
    crate::io::output::write_atomic(&out.join("study.md"), markdown(study).as_bytes())?;
    let header = [
        "dx_m",
        "particles",
        "steps",
        "t_end_s",
        "wall_s",
        "particle_steps_per_s",
        "first_contact_s",
        "first_solidification_s",
        "solidification_onset_after_contact_s",
        "max_spread_factor",
        "spread_factor",
        "thickness_m",
        "solidified_fraction",
        "fragments",
        "max_fragments",
        "peak_substrate_temperature_C",
        "momentum_drift_rel",
        "angular_momentum_drift_rel",
        "energy_error_rel_kinetic",
        "energy_error_rel_total",
        "heat_error_rel",
        "dissipation_viscous",
        "dissipation_plastic",
        "dissipation_av",
        "dissipation_hourglass",
        "dissipation_density_diffusion",
        "kinetic_remaining",
        "status",
        "spread_diameter_m",
        "wetted_area_fraction",
        "frozen_layer_thickness_m",
    ];
    let mut csv = header.join(",");
    csv.push('\n');
    let o = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
    for r in &study.rows {
        let cells = [
            format!("{:e}", r.dx_m),
            r.particles.to_string(),
            r.steps.to_string(),
            format!("{:e}", r.t_end_s),
            format!("{:.3}", r.wall_s),
            format!("{:e}", r.particle_steps_per_s),
            o(r.first_contact_s),
            o(r.first_solidification_s),
            o(r.solidification_onset_after_contact_s),
            format!("{:e}", r.max_spread_factor),
            format!("{:e}", r.spread_factor),
            format!("{:e}", r.thickness_m),
            format!("{:e}", r.solidified_fraction),
            r.fragments.to_string(),
            r.max_fragments.to_string(),
            o(r.peak_substrate_temperature_c),
            format!("{:e}", r.momentum_drift_rel),
            format!("{:e}", r.angular_momentum_drift_rel),
            format!("{:e}", r.energy_error_rel_kinetic),
            format!("{:e}", r.energy_error_rel_total),
            format!("{:e}", r.heat_error_rel),
            format!("{:e}", r.viscosity),
            format!("{:e}", r.plasticity),
            format!("{:e}", r.artificial_viscosity),
            format!("{:e}", r.hourglass),
            format!("{:e}", r.density_diffusion),
            format!("{:e}", r.kinetic_remaining),
            format!("\"{}\"", r.status.replace('"', "'")),
            format!("{:e}", r.spread_diameter_m),
            format!("{:e}", r.wetted_area_fraction),
            format!("{:e}", r.frozen_layer_thickness_m),
        ];
        csv.push_str(&cells.join(","));
        csv.push('\n');
    }
    crate::io::output::write_atomic(&out.join("study.csv"), csv.as_bytes())?;
    let img = crate::io::plot::render_panels(&plot(study), 2, PANEL_W, PANEL_H);
    crate::io::plot::save_plot(&img, &out.join("study.png"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loglog_slope_of_a_power_law() {
        let p: Vec<(f64, f64)> = [3.0, 4.0, 6.0].iter().map(|x| (*x, 16.0 * x * x)).collect();
        assert!((loglog_slope(&p).unwrap() - 2.0).abs() < 1e-12);
        assert!(loglog_slope(&p[..1]).is_none());
    }

    #[test]
    fn dir_names_are_readable() {
        assert_eq!(run_dir_name(6e-6), "dx_6um");
        assert_eq!(run_dir_name(4.5e-6), "dx_4.5um");
    }

    #[test]
    fn markdown_and_plot_of_rows() {
        let rows: Vec<StudyRow> = [6e-6, 4e-6]
            .iter()
            .map(|d| StudyRow {
                dx_m: *d,
                solidification_onset_after_contact_s: Some(16e-9 * (d * 1e6f64).powi(2)),
                status: "completed".into(),
                ..Default::default()
            })
            .collect();
        let st = finish("x", &rows, None);
        assert!((st.onset_exponent.unwrap() - 2.0).abs() < 1e-9);
        let md = markdown(&st);
        assert_eq!(
            md.lines()
                .filter(|l| l.starts_with("| 6 ") || l.starts_with("| 4 "))
                .count(),
            4,
            "a row per spacing in the main table and in the final splat's"
        );
        assert_eq!(plot(&st).len(), 4);
    }
}
