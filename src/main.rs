//! The `splat` command line: run a scene, check a scene, benchmark the passes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use splat::gpu::engine::buffer_plan;
use splat::gpu::schedule::Schedule;
use splat::gpu::{AdapterRequest, Engine, GpuContext, OperatorConfig};
use splat::scene::{generate_particles, ParticleSet, Scene};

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

fn engine_for(ctx: &Arc<GpuContext>, scene: &Scene, parts: &ParticleSet) -> Result<Engine> {
    let cfg = OperatorConfig::from_scene(scene);
    let pos: Vec<[f32; 3]> = parts
        .pos
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    let vol: Vec<f32> = parts
        .mass
        .iter()
        .zip(&parts.density)
        .map(|(m, r)| (m / r) as f32)
        .collect();
    Ok(Engine::new(ctx.clone(), &cfg, &pos, &vol)?)
}

fn print_scene_summary(scene: &Scene, parts: &ParticleSet) {
    println!("scene `{}`", scene.name);
    println!(
        "  dx {:.3e} m, h {:.3e} m (h/dx {:.3}), kernel {:?}",
        scene.discretisation.dx,
        scene.smoothing_length(),
        scene.discretisation.resolved_h_over_dx(),
        scene.discretisation.kernel
    );
    for (b, body) in scene.bodies.iter().enumerate() {
        let n = parts.body.iter().filter(|x| **x as usize == b).count();
        let fixed = parts
            .body
            .iter()
            .zip(&parts.fixed)
            .filter(|(x, f)| **x as usize == b && **f)
            .count();
        println!("  body {b} `{}`: {n} particles ({fixed} fixed)", body.name);
    }
    println!("  particles {}", parts.len());
    if !scene.symmetry.is_empty() {
        let planes = splat::symmetry::Planes::new(&scene.symmetry);
        println!(
            "  symmetry planes: the particles are 1/{} of the mirrored whole",
            planes.multiplicity()
        );
        for note in splat::symmetry::cut_notes(scene) {
            println!("  {note}");
        }
    }
}

/// What `splat check` prints of the final splat (`resolution::scene_splat`): the estimate, and where the scene does
/// not resolve it the cost of the case that would, from the scene's `steps` at the initial dt and the `rate`
/// measured on it.
fn print_final_splat(
    scene: &Scene,
    final_splat: &Option<Result<splat::resolution::SceneSplat, String>>,
    particles: usize,
    steps: Option<f64>,
    rate: Option<&Result<splat::cost::Rate, splat::sim::SimError>>,
) {
    let sp = match final_splat {
        None => {
            println!(
                "final splat: no estimate (the scene has no droplet body on a substrate body)"
            );
            return;
        }
        Some(Err(why)) => {
            println!("final splat: no estimate: {why}");
            return;
        }
        Some(Ok(sp)) => sp,
    };
    let r = rate.and_then(|r| r.as_ref().ok());
    let own = match (steps, r) {
        (Some(n), Some(r)) => Some(n * particles as f64 / r.particle_steps_per_s),
        _ => None,
    };
    let cost = (!sp.resolved)
        .then(|| splat::resolution::scaled_cost(scene, sp.resolving_dx_m, particles, steps, r));
    print!("{}", splat::resolution::format(sp, cost.as_ref(), own));
    if let Some(Err(e)) = rate {
        println!("  rate not measured: {e}");
    }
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
    opts: &splat::run::RunOptions,
) -> Result<()> {
    let ctx = gpu(adapter)?;
    splat::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
    match splat::sweep::run_case(ctx, dir, k, opts)? {
        splat::sweep::CaseOutcome::Failed(why) => anyhow::bail!("case {k}: {why}"),
        o => {
            println!("case {k}: {o:?}");
            Ok(())
        }
    }
}

/// `--slurm` of `splat sweep` and `splat trade` (`command`): writes the batch script, submits it unless
/// `no_submit`, and says what happened.
fn submit(
    plan: &splat::sweep::Plan,
    out: &Path,
    command: &str,
    sbatch: &[String],
    no_submit: bool,
) -> Result<()> {
    let s = splat::sweep::submit_slurm(plan, out, command, sbatch, no_submit)?;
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

/// Prints what a finished run reports.
fn print_run_summary(summary: &splat::run::RunSummary, out: &Path) {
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
            // Sizes are refused from the counts, before a particle exists or the folder is taken.
            splat::sim::check_sizes(&scene, ctx.binding_limit())
                .map_err(|e| anyhow::anyhow!("refused: {e}"))?;
            let parts = generate_particles(&scene)?;
            print_scene_summary(&scene, &parts);
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&scene.name));
            if (!scene.mechanics.enabled && !scene.heat_enabled()) || scene.run.t_end <= 0.0 {
                // Nothing to advance: evaluate the operators once and report them.
                let mut eng = engine_for(&ctx, &scene, &parts)?;
                eng.search_and_correct()?;
                let diag = splat::diagnostics::evaluate(&mut eng)?;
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
            let opts = splat::run::RunOptions {
                progress: !quiet,
                force,
            };
            splat::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
            let summary = splat::run::run_scene(ctx, scene, &out, &opts)?;
            print_run_summary(&summary, &out);
        }
        Command::Resume { dir, t_end, quiet } => {
            let ctx = gpu(&cli.adapter)?;
            let opts = splat::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            splat::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
            println!("resuming the run in {}", dir.display());
            let summary = splat::run::resume_run(ctx, &dir, t_end, &opts)?;
            print_run_summary(&summary, &dir);
        }
        Command::Render {
            dir,
            field,
            camera,
            style,
            force,
        } => {
            let ctx = gpu(&cli.adapter)?;
            let n = splat::run::render_dir(
                &ctx,
                &dir,
                field.as_deref(),
                camera.as_deref(),
                style.as_deref(),
                force,
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
            println!("rendered {n} frames into {}", dir.join("frames").display());
        }
        Command::Check { scene, set, no_gpu } => {
            let scene = load_scene(Some(&scene), &set)?;
            // Sizes are refused from the counts, before a particle exists (run refuses the same).
            let ctx = if no_gpu {
                None
            } else {
                Some(gpu(&cli.adapter)?)
            };
            let limit = ctx
                .as_ref()
                .map_or(splat::gpu::context::ANY_ADAPTER_BINDING_LIMIT, |c| {
                    c.binding_limit()
                });
            splat::sim::check_sizes(&scene, limit).map_err(|e| {
                let whose = if no_gpu {
                    " (with --no-gpu the limit is the largest storage binding any adapter offers)"
                } else {
                    ""
                };
                anyhow::anyhow!("refused: {e}{whose}")
            })?;
            let parts = generate_particles(&scene)?;
            print_scene_summary(&scene, &parts);
            let cfg = OperatorConfig::from_scene(&scene);
            let dx = scene.discretisation.dx;
            let plan = buffer_plan(
                &cfg,
                &splat::sim::features(&scene),
                parts.len(),
                dx * dx * dx,
                scene.materials.len(),
                scene.bodies.len(),
            );
            print!("{}", splat::gpu::engine::format_plan(&plan, parts.len()));
            println!(
                "neighbour candidates: {} (neighbours.mode = \"{}\"; auto assumes a {} MiB storage binding here, \
                 the run uses the adapter's)",
                match cfg.nbr_layout(parts.len(), dx * dx * dx) {
                    splat::gpu::engine::NbrLayout::List { cap } => format!("lists of {cap}"),
                    splat::gpu::engine::NbrLayout::Mask { words } => format!("masks of {words} words"),
                },
                format!("{:?}", scene.neighbours.mode).to_lowercase(),
                cfg.binding_limit >> 20
            );
            println!("pass schedule:\n{}", Schedule::for_scene(&scene));
            let gpu_bytes = splat::gpu::engine::plan_bytes(&plan);
            let final_splat = splat::resolution::scene_splat(&scene);
            // The rate is measured (below) only where a resolving case's wall time needs it.
            let needs_rate = matches!(&final_splat, Some(Ok(sp)) if !sp.resolved);
            let report = |dt0: Option<f64>,
                          diag: Option<&splat::diagnostics::OperatorDiagnostics>,
                          rate: Option<&Result<splat::cost::Rate, splat::sim::SimError>>|
             -> Result<()> {
                let est = splat::cost::estimate(&scene, parts.len(), gpu_bytes, dt0);
                print!("{}", splat::cost::format(&est));
                print_final_splat(&scene, &final_splat, parts.len(), est.steps, rate);
                for w in splat::cost::warnings(&scene, &parts, &est, diag) {
                    println!("warning: {w}");
                }
                if let Some(w) = final_splat
                    .as_ref()
                    .and_then(|r| r.as_ref().ok())
                    .and_then(splat::resolution::unresolved_warning)
                {
                    println!("warning: {w}");
                }
                // What `splat run` refuses, check refuses too.
                match splat::cost::refusal(&scene, &est) {
                    Some(why) => Err(anyhow::anyhow!("refused: {why}")),
                    None => Ok(()),
                }
            };
            let Some(ctx) = ctx else {
                return report(None, None, None);
            };
            let diag = {
                let mut eng = engine_for(&ctx, &scene, &parts)?;
                eng.search_and_correct()?;
                splat::diagnostics::evaluate(&mut eng)?
            };
            println!("operators at t = 0:\n{diag}");
            diag.status.check(scene.neighbours.max_neighbours)?;
            // The initial step: the simulation's first stages (no output is written).
            let (dt0, rate) = if scene.mechanics.enabled || scene.heat_enabled() {
                let mut sim = splat::sim::Simulation::new(ctx.clone(), scene.clone())?;
                let dt0 = sim.engine.read_step()?.dt_cfl as f64;
                // The adapter's rate on this scene: a few timed steps.
                let rate = needs_rate.then(|| splat::cost::measure_rate(&mut sim));
                (Some(dt0), rate)
            } else {
                (None, None)
            };
            report(dt0, Some(&diag), rate.as_ref())?;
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
            let opts = splat::run::RunOptions {
                progress: !quiet,
                force,
            };
            let study = splat::study::run_study(ctx, &load, &set, &dx, &out, &opts)?;
            println!("{}", splat::study::markdown(&study));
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
            let opts = splat::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            if let Some(dir) = collect {
                let c = splat::sweep::collect(&dir)?;
                println!("{}", splat::sweep::markdown(&c));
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
            let sw = splat::sweep::Sweep::from_file(&file)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&sw.name));
            let plan = splat::sweep::prepare(&sw, &out)?;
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
                splat::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
                splat::sweep::run_local(ctx, &plan, &out, &opts, &mut |c, o| {
                    println!("{}: {o:?}", c.name)
                })?;
                let col = splat::sweep::collect(&out)?;
                println!("{}", splat::sweep::markdown(&col));
                // Every case as its folder says, not only those this call ran.
                println!("{}", splat::sweep::check_states(&plan, &out, "cases")?);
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
            let opts = splat::run::RunOptions {
                progress: !quiet,
                force: false,
            };
            if let Some(dir) = collect {
                let c = splat::trade::collect(&dir)?;
                println!("{}", splat::trade::markdown(&c));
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
            let tr = splat::trade::Trade::from_file(&file)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&tr.name));
            let p = splat::trade::prepare(&tr, &out)?;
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
                splat::run::install_interrupt_handler().map_err(anyhow::Error::msg)?;
                let labels: Vec<&str> = p.trade.settings.iter().map(|s| s.label.as_str()).collect();
                splat::sweep::run_local(ctx, &p.sweep, &out, &opts, &mut |c, o| {
                    println!("{} ({}): {o:?}", c.name, labels[c.index])
                })?;
                let col = splat::trade::collect(&out)?;
                println!("{}", splat::trade::markdown(&col));
                println!("{}", splat::sweep::check_states(&p.sweep, &out, "runs")?);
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
            let rows = splat::bench::run(&ctx, &sizes, repeats.max(1), &modes)?;
            println!("{}", splat::bench::format_table(&rows));
            let report = serde_json::json!({
                "adapter": ctx.summary,
                "timing": "wall time of each stage, submit + wait (no timestamp queries)",
                "rows": rows,
            });
            splat::output::write_json(&json, &report)
                .map_err(|e| anyhow::anyhow!("writing {}: {e}", json.display()))?;
            println!("wrote {}", json.display());
        }
    }
    Ok(())
}
