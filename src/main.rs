//! The `splat` command line: run a scene, check a scene, benchmark the passes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use splat::gpu::{AdapterRequest, GpuContext};
use splat::scene::Scene;

/// The built-in default scene: the paper's case at a coarse resolution (dx = 6 um).
const DEFAULT_SCENE: &str = include_str!("../configs/paper_steel_coarse.toml");

#[derive(Parser)]
#[command(
    name = "splat",
    version,
    about = "GPU SPH simulator of molten metal droplets hitting a substrate (thermal-spray splats)",
    long_about = "splat simulates a molten droplet hitting a substrate with 3D SPH and corrected (first-order \
consistent) operators on the GPU (wgpu: Vulkan, Metal, DX12; lavapipe as the software fallback).\n\n\
Scenes are TOML files (see configs/ and README.md). Without a scene, `splat run` uses the built-in default scene, \
the paper's 38 um steel droplet at 200 m/s, coarse (dx = 6 um).\n\n\
Adapter choice: --adapter NAME (substring of the adapter name) or SPLAT_ADAPTER; backend with WGPU_BACKEND \
(vulkan, metal, dx12, gl). Log detail with RUST_LOG=info."
)]
struct Cli {
    /// Substring of the GPU adapter's name to use (default: best hardware adapter, else the software fallback).
    #[arg(long, global = true)]
    adapter: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (default: the built-in coarse paper case) to `run.t_end`, writing particles.pvd and
    /// particles/*.vtp, frames/*.png, diagnostics.csv and run.json into the output folder.
    Run {
        /// Scene file (TOML). Omit for the built-in default scene.
        scene: Option<PathBuf>,
        /// Output folder (default: runs/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene key, e.g. --set discretisation.dx=4e-6 --set bodies.0.velocity=[0,0,-100].
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Simulated end time, s (overrides run.t_end).
        #[arg(long)]
        t_end: Option<f64>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
        /// Remove another run's outputs from the output folder first (without it such a folder is refused).
        #[arg(long)]
        force: bool,
    },
    /// Continue a stopped, interrupted, killed or finished run from its checkpoint (DIR/checkpoint.bin); the
    /// continued run's states equal the uninterrupted run's bit for bit.
    Resume {
        /// The run's output folder.
        dir: PathBuf,
        /// New simulated end time, s (to continue a finished run, or to change where this one ends).
        #[arg(long)]
        t_end: Option<f64>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a scene at several particle spacings and tabulate the splat figures, conservation errors,
    /// dissipation budget and cost per resolution (study.csv, study.md, study.json, study.png).
    Study {
        /// Scene file (TOML). Omit for the built-in default scene.
        scene: Option<PathBuf>,
        /// Particle spacings, m, comma-separated, e.g. --dx 6e-6,4e-6,3e-6.
        #[arg(long, value_delimiter = ',', required = true)]
        dx: Vec<f64>,
        /// Output folder (default: runs/<scene name>_study).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene key in every run.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Simulated end time, s (overrides run.t_end).
        #[arg(long)]
        t_end: Option<f64>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
        /// Run nothing: rebuild the tables and the plot from the runs already in the output folder.
        #[arg(long)]
        tabulate: bool,
        /// Remove earlier runs' outputs from the resolutions' folders first (without it such a folder is refused).
        #[arg(long)]
        force: bool,
    },
    /// Run one scene over a grid of parameter values (SWEEP.toml; see configs/sweep_example.toml): one run per
    /// case, one after another here (--local, resumable) or as a Slurm job array (--slurm), then tabulate them
    /// (--collect). Without a mode: check every case and write the plan.
    Sweep {
        /// The sweep file (TOML). Not needed with --collect or --run-case.
        sweep: Option<PathBuf>,
        /// The sweep's folder (default: runs/<sweep name>); with --collect or --run-case, the folder to read.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the cases here, one after another; cases already complete are skipped, interrupted ones resumed.
        #[arg(long, conflicts_with_all = ["slurm", "collect", "run_case"])]
        local: bool,
        /// Write DIR/sweep.sbatch (one array task per case) and submit it with sbatch.
        #[arg(long, conflicts_with_all = ["collect", "run_case"])]
        slurm: bool,
        /// An sbatch option for --slurm, written as an #SBATCH line, e.g. --sbatch=--gres=gpu:1
        /// --sbatch=--time=02:00:00 --sbatch=--partition=gpu (repeatable).
        #[arg(
            long = "sbatch",
            value_name = "OPTION",
            allow_hyphen_values = true,
            requires = "slurm"
        )]
        sbatch: Vec<String>,
        /// With --slurm: write the script, do not submit it.
        #[arg(long, requires = "slurm")]
        no_submit: bool,
        /// Tabulate the cases of the sweep in DIR: sweep.csv, sweep.md, sweep.json, sweep.png.
        #[arg(long, value_name = "DIR", conflicts_with = "run_case")]
        collect: Option<PathBuf>,
        /// Run case K of the sweep in --out (what each Slurm array task runs), resumably.
        #[arg(long, value_name = "K")]
        run_case: Option<usize>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
    },
    /// Measure the speed/accuracy trade of named settings of one scene (TRADE.toml; see
    /// configs/trade_example.toml and docs/trade.md): a reference run and one run per setting, here (--local,
    /// resumable) or as a Slurm job array (--slurm), then each setting's cost and its error on the named figures,
    /// with the Pareto front (--collect). Without a mode: check every setting and write the plan.
    Trade {
        /// The trade file (TOML). Not needed with --collect or --run-case.
        trade: Option<PathBuf>,
        /// The trade's folder (default: runs/<trade name>); with --collect or --run-case, the folder to read.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the settings here, one after another; runs already complete are skipped, interrupted ones resumed.
        #[arg(long, conflicts_with_all = ["slurm", "collect", "run_case"])]
        local: bool,
        /// Write DIR/trade.sbatch (one array task per setting) and submit it with sbatch.
        #[arg(long, conflicts_with_all = ["collect", "run_case"])]
        slurm: bool,
        /// An sbatch option for --slurm, written as an #SBATCH line, e.g. --sbatch=--gres=gpu:1 (repeatable).
        #[arg(
            long = "sbatch",
            value_name = "OPTION",
            allow_hyphen_values = true,
            requires = "slurm"
        )]
        sbatch: Vec<String>,
        /// With --slurm: write the script, do not submit it.
        #[arg(long, requires = "slurm")]
        no_submit: bool,
        /// Measure the settings of the trade in DIR: trade.csv, trade.md, trade.json, trade.png.
        #[arg(long, value_name = "DIR", conflicts_with = "run_case")]
        collect: Option<PathBuf>,
        /// Run setting K (0: the reference) of the trade in --out (what each Slurm array task runs), resumably.
        #[arg(long, value_name = "K")]
        run_case: Option<usize>,
        /// No progress line.
        #[arg(long)]
        quiet: bool,
    },
    /// Re-render frames/ of a finished (or stopped) run from its snapshots.
    Render {
        /// The run's output folder (holds scene.toml and particles.pvd).
        dir: PathBuf,
        /// Field to colour by (speed, pressure, von_mises, plastic_strain, density, material, body, temperature,
        /// liquid_fraction, phase, solidification_time, thickness).
        #[arg(long)]
        field: Option<String>,
        /// Camera (oblique, side, top, cross_section).
        #[arg(long)]
        camera: Option<String>,
        /// Frame style (particles, or surface: each body's surface reconstructed from the snapshot).
        #[arg(long)]
        style: Option<String>,
        /// Replace the frames already in DIR/frames (without it such a folder is refused).
        #[arg(long)]
        force: bool,
    },
    /// Validate a scene and print particle counts, memory estimate, pass schedule, adapter and neighbour
    /// statistics.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Skip the GPU part (adapter and neighbour statistics).
        #[arg(long)]
        no_gpu: bool,
    },
    /// Benchmark the neighbour search and operator passes: particle-steps per second at a few sizes.
    Bench {
        /// Approximate particle counts (cubes), comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = vec![4096usize, 32768, 110592])]
        sizes: Vec<usize>,
        /// Timed repetitions per stage.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Where to write the figures as JSON (adapter, then one row per size).
        #[arg(long, default_value = "bench.json")]
        json: PathBuf,
        /// Candidate storage to time (`neighbours.mode`): auto, list or mask; comma-separated for several.
        #[arg(long, value_delimiter = ',', default_values_t = vec![String::from("auto")])]
        neighbours: Vec<String>,
    },
}

fn load_scene(path: Option<&Path>, set: &[String]) -> Result<Scene> {
    Ok(match path {
        Some(p) => Scene::from_file_with_overrides(p, set)?,
        None => Scene::from_toml_str_with_overrides(DEFAULT_SCENE, set)
            .context("built-in default scene")?,
    })
}

fn gpu(adapter: &Option<String>) -> Result<Arc<GpuContext>> {
    let ctx = GpuContext::new(&AdapterRequest {
        name_filter: adapter.clone(),
        ..Default::default()
    })?;
    eprintln!("adapter: {}", ctx.summary);
    Ok(Arc::new(ctx))
}

/// Exit status of a run stopped by SIGINT or SIGTERM (the shells' 128 + SIGINT); other failures exit with 1.
const EXIT_INTERRUPTED: i32 = 130;

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    if let Err(e) = run_cli(cli) {
        eprintln!("error: {}", error_text(&e));
        let interrupted = matches!(
            e.downcast_ref::<splat::sim::SimError>(),
            Some(splat::sim::SimError::Interrupted { .. })
        );
        std::process::exit(if interrupted { EXIT_INTERRUPTED } else { 1 });
    }
}

/// The error and its causes, each once: a cause whose text the message already holds is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

/// `--run-case K` of `splat sweep` and `splat trade`: case K of the plan in `dir`, resumably.
fn run_one_case(
    adapter: &Option<String>,
    dir: &Path,
    k: usize,
    opts: &splat::app::run::RunOptions,
) -> Result<()> {
    let ctx = gpu(adapter)?;
    splat::app::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
    match splat::app::sweep::run_case(ctx, dir, k, opts)? {
        splat::app::sweep::CaseOutcome::Failed(why) => anyhow::bail!("case {k}: {why}"),
        o => {
            println!("case {k}: {o:?}");
            Ok(())
        }
    }
}

/// `--slurm` of `splat sweep` and `splat trade` (`command`): writes the batch script, submits it unless
/// `no_submit`, and says what happened.
fn submit(
    plan: &splat::app::sweep::Plan,
    out: &Path,
    command: &str,
    sbatch: &[String],
    no_submit: bool,
) -> Result<()> {
    let s = splat::app::sweep::submit_slurm(plan, out, command, sbatch, no_submit)?;
    println!("wrote {}", s.script.display());
    if let Some(id) = s.job_id {
        println!(
            "submitted job array {id} ({} tasks); when it ends: splat {command} --collect {}",
            plan.cases.len(),
            out.display()
        );
    }
    Ok(())
}

fn run_cli(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            scene,
            out,
            mut set,
            t_end,
            quiet,
            force,
        } => {
            if let Some(t) = t_end {
                set.push(format!("run.t_end={t:e}"));
            }
            let scene = load_scene(scene.as_deref(), &set)?;
            let ctx = gpu(&cli.adapter)?;
            let opts = splat::app::run::RunOptions {
                progress: !quiet,
                force,
            };
            splat::app::run::run_command(ctx, scene, out, &opts)?;
        }
        Command::Resume { dir, t_end, quiet } => {
            let ctx = gpu(&cli.adapter)?;
            let opts = splat::app::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            splat::app::run::resume_command(ctx, &dir, t_end, &opts)?;
        }
        Command::Render {
            dir,
            field,
            camera,
            style,
            force,
        } => {
            let ctx = gpu(&cli.adapter)?;
            splat::app::render::render_command(
                &ctx,
                &dir,
                field.as_deref(),
                camera.as_deref(),
                style.as_deref(),
                force,
            )?;
        }
        Command::Check { scene, set, no_gpu } => {
            let scene = load_scene(Some(&scene), &set)?;
            // Sizes are refused from the counts, before a particle exists (run refuses the same).
            let ctx = if no_gpu {
                None
            } else {
                Some(gpu(&cli.adapter)?)
            };
            splat::app::check::check(ctx, &scene, no_gpu)?;
        }
        Command::Study {
            scene,
            dx,
            out,
            mut set,
            t_end,
            quiet,
            tabulate,
            force,
        } => {
            if let Some(t) = t_end {
                set.push(format!("run.t_end={t:e}"));
            }
            for d in &dx {
                if !(d.is_finite() && *d > 0.0) {
                    anyhow::bail!(
                        "--dx: every spacing must be a positive number of metres (got {d})"
                    );
                }
            }
            // Validate every resolution before running any.
            let load = |extra: &[String]| load_scene(scene.as_deref(), extra);
            for d in &dx {
                let mut s = set.clone();
                s.push(format!("discretisation.dx={d:e}"));
                load_scene(scene.as_deref(), &s).with_context(|| format!("at dx = {d:e} m"))?;
            }
            let name = load_scene(scene.as_deref(), &set)?.name;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{name}_study")));
            let ctx = if tabulate {
                None
            } else {
                Some(gpu(&cli.adapter)?)
            };
            let opts = splat::app::run::RunOptions {
                progress: !quiet,
                force,
            };
            let study = splat::app::study::run_study(ctx, &load, &set, &dx, &out, &opts)?;
            println!("{}", splat::app::study::markdown(&study));
            println!("study written to {}", out.display());
        }
        Command::Sweep {
            sweep,
            out,
            local,
            slurm,
            sbatch,
            no_submit,
            collect,
            run_case,
            quiet,
        } => {
            let opts = splat::app::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            if let Some(dir) = collect {
                let c = splat::app::sweep::collect(&dir)?;
                println!("{}", splat::app::sweep::markdown(&c));
                println!("wrote {}/sweep.{{csv,md,json,png}}", dir.display());
                return Ok(());
            }
            if let Some(k) = run_case {
                let dir = out.ok_or_else(|| {
                    anyhow::anyhow!("--run-case needs --out DIR (the sweep's folder)")
                })?;
                return run_one_case(&cli.adapter, &dir, k, &opts);
            }
            let file = sweep.ok_or_else(|| {
                anyhow::anyhow!("give the sweep file (SWEEP.toml), or --collect DIR")
            })?;
            let sw = splat::app::sweep::Sweep::from_file(&file)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&sw.name));
            let plan = splat::app::sweep::prepare(&sw, &out)?;
            println!(
                "sweep `{}`: {} cases of {} into {}",
                plan.name,
                plan.cases.len(),
                plan.scene.display(),
                out.display()
            );
            for c in &plan.cases {
                let vals: Vec<String> = c.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
                println!("  {}: {}", c.name, vals.join(", "));
            }
            if local {
                let ctx = gpu(&cli.adapter)?;
                splat::app::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
                splat::app::sweep::run_local(ctx, &plan, &out, &opts, &mut |c, o| {
                    println!("{}: {o:?}", c.name)
                })?;
                let col = splat::app::sweep::collect(&out)?;
                println!("{}", splat::app::sweep::markdown(&col));
                // Every case as its folder says, not only those this call ran.
                println!("{}", splat::app::sweep::check_states(&plan, &out, "cases")?);
            } else if slurm {
                submit(&plan, &out, "sweep", &sbatch, no_submit)?;
            }
        }
        Command::Trade {
            trade,
            out,
            local,
            slurm,
            sbatch,
            no_submit,
            collect,
            run_case,
            quiet,
        } => {
            let opts = splat::app::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            if let Some(dir) = collect {
                let c = splat::app::trade::collect(&dir)?;
                println!("{}", splat::app::trade::markdown(&c));
                println!("wrote {}/trade.{{csv,md,json,png}}", dir.display());
                return Ok(());
            }
            if let Some(k) = run_case {
                let dir = out.ok_or_else(|| {
                    anyhow::anyhow!("--run-case needs --out DIR (the trade's folder)")
                })?;
                return run_one_case(&cli.adapter, &dir, k, &opts);
            }
            let file = trade.ok_or_else(|| {
                anyhow::anyhow!("give the trade file (TRADE.toml), or --collect DIR")
            })?;
            let tr = splat::app::trade::Trade::from_file(&file)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&tr.name));
            let p = splat::app::trade::prepare(&tr, &out)?;
            println!(
                "trade `{}`: the reference and {} settings of {} into {}",
                p.trade.name,
                p.trade.settings.len() - 1,
                p.trade.scene.display(),
                out.display()
            );
            for (c, s) in p.sweep.cases.iter().zip(&p.trade.settings) {
                println!(
                    "  {}: {}{}: {}",
                    c.name,
                    s.label,
                    if s.reference { " (reference)" } else { "" },
                    if s.set.is_empty() {
                        "the trade's `set` alone".to_string()
                    } else {
                        s.set.join(", ")
                    }
                );
            }
            if local {
                let ctx = gpu(&cli.adapter)?;
                splat::app::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
                let labels: Vec<&str> = p.trade.settings.iter().map(|s| s.label.as_str()).collect();
                splat::app::sweep::run_local(ctx, &p.sweep, &out, &opts, &mut |c, o| {
                    println!("{} ({}): {o:?}", c.name, labels[c.index])
                })?;
                let col = splat::app::trade::collect(&out)?;
                println!("{}", splat::app::trade::markdown(&col));
                println!(
                    "{}",
                    splat::app::sweep::check_states(&p.sweep, &out, "runs")?
                );
            } else if slurm {
                submit(&p.sweep, &out, "trade", &sbatch, no_submit)?;
            }
        }
        Command::Bench {
            sizes,
            repeats,
            json,
            neighbours,
        } => {
            let modes = neighbours
                .iter()
                .map(|m| match m.as_str() {
                    "auto" => Ok(splat::scene::NeighbourMode::Auto),
                    "list" => Ok(splat::scene::NeighbourMode::List),
                    "mask" => Ok(splat::scene::NeighbourMode::Mask),
                    other => Err(anyhow::anyhow!(
                        "--neighbours: `{other}` is not a candidate storage (auto, list or mask)"
                    )),
                })
                .collect::<Result<Vec<_>>>()?;
            let ctx = gpu(&cli.adapter)?;
            let rows = splat::app::bench::run(&ctx, &sizes, repeats.max(1), &modes)?;
            println!("{}", splat::app::bench::format_table(&rows));
            let report = serde_json::json!({
                "adapter": ctx.summary,
                "timing": "wall time of each stage, submit + wait (no timestamp queries)",
                "rows": rows,
            });
            splat::io::output::write_json(&json, &report)
                .map_err(|e| anyhow::anyhow!("writing {}: {e}", json.display()))?;
            println!("wrote {}", json.display());
        }
    }
    Ok(())
}
