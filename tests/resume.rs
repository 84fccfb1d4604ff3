//! The run as users drive it, through the `splat` binary: checkpoint and resume bit for bit after SIGKILL and
//! after SIGINT, output folders that cannot mix, stopped runs that record where they stopped.

mod cli;
use cli::{bin, config, fresh_dir, ok, run_json};

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The scene of the resume tests: the shipped coarse paper case made small (dx = 10 um: 208 droplet and 1152
/// substrate particles, heat and contact) and short (120 ns, past the first contact at ~57 ns), an output every
/// 30 ns (5 outputs, a checkpoint at each) and a readback every 5 steps (some 15 batches between outputs, so
/// that a signal lands between outputs).
const PAPER_SMALL: &[&str] = &[
    "--set",
    "discretisation.dx=1e-5",
    "--set",
    "run.output_interval=3e-8",
    "--set",
    "run.readback_interval=5",
    "--set",
    "output.frames=false",
    "--t-end",
    "1.2e-7",
    "--quiet",
];

/// The longest a test waits for a run to reach a point, s (lavapipe takes ~10 s for the whole run).
const WAIT_S: u64 = 600;

fn run_paper(out: &Path) -> Command {
    let mut c = bin();
    c.arg("run")
        .arg(config("paper_steel_coarse.toml"))
        .arg("--out")
        .arg(out)
        .args(PAPER_SMALL);
    c
}

/// Waits until `ready` holds for the run in `dir`, while the child still runs; panics when the child ends first.
fn wait_for(child: &mut Child, dir: &Path, ready: impl Fn(&Path) -> bool) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before the point the test stops it at");
        }
        if ready(dir) {
            return;
        }
        assert!(start.elapsed() < Duration::from_secs(WAIT_S), "timed out");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Outputs written so far, from run.json (0 while it is missing or being replaced).
fn outputs(dir: &Path) -> u64 {
    std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["outputs"].as_u64())
        .unwrap_or(0)
}

/// Rows of diagnostics.csv so far (header excluded).
fn csv_rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("diagnostics.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// run.json without what depends on the wall clock.
fn comparable(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    for key in ["wall_s", "particle_steps_per_s"] {
        o.remove(key);
    }
    v
}

/// The files of a finished run that must be bit-identical to the uninterrupted run's: diagnostics.csv,
/// particles.pvd and every snapshot it lists.
fn assert_same_run(reference: &Path, resumed: &Path) {
    for f in ["diagnostics.csv", "particles.pvd"] {
        assert!(
            std::fs::read(reference.join(f)).unwrap() == std::fs::read(resumed.join(f)).unwrap(),
            "{f} differs between the uninterrupted and the resumed run"
        );
    }
    let mut snapshots = 0;
    for e in std::fs::read_dir(reference.join("particles")).unwrap() {
        let name = e.unwrap().file_name();
        let a = std::fs::read(reference.join("particles").join(&name)).unwrap();
        let b = std::fs::read(resumed.join("particles").join(&name))
            .unwrap_or_else(|_| panic!("the resumed run lacks {name:?}"));
        assert!(a == b, "snapshot {name:?} differs");
        snapshots += 1;
    }
    assert!(snapshots >= 5, "{snapshots} snapshots");
    assert_eq!(
        comparable(run_json(reference)),
        comparable(run_json(resumed)),
        "run.json differs beyond the wall-clock figures"
    );
}

#[test]
fn killed_and_interrupted_runs_resume_bit_for_bit() {
    let reference = fresh_dir("reference");
    ok(
        run_paper(&reference).output().unwrap(),
        "the uninterrupted run",
    );
    let r = run_json(&reference);
    assert_eq!(r["status"], "completed");
    assert!(
        r["splat"]["first_contact_s"].as_f64().is_some(),
        "the test's run must reach the contact"
    );

    // SIGKILL after the third output: nothing of the process survives but its files.
    let killed = fresh_dir("killed");
    let mut child = run_paper(&killed)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&mut child, &killed, |d| outputs(d) >= 3);
    child.kill().unwrap();
    child.wait().unwrap();
    let k = run_json(&killed);
    assert_eq!(k["status"], "running", "a killed run cannot say more");
    let steps_at_kill = k["steps"].as_u64().unwrap();
    assert!(steps_at_kill > 0 && steps_at_kill < r["steps"].as_u64().unwrap());
    let out = ok(
        bin()
            .arg("resume")
            .arg(&killed)
            .arg("--quiet")
            .output()
            .unwrap(),
        "resume after SIGKILL",
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("completed"));
    assert_same_run(&reference, &killed);

    // SIGINT between outputs: the run finishes its batch, writes a checkpoint and its outputs, says
    // `interrupted` and exits non-zero.
    let stopped = fresh_dir("sigint");
    let mut child = run_paper(&stopped)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A batch row past the second output's: the batch under way is between outputs (unless this process was
    // held up for a whole output interval; the resume must be exact either way).
    wait_for(&mut child, &stopped, |d| outputs(d) >= 2);
    let rows = csv_rows(&stopped);
    wait_for(&mut child, &stopped, |d| csv_rows(d) > rows);
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "an interrupted run exits with 130"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("splat resume"), "{stderr}");
    let s = run_json(&stopped);
    assert_eq!(s["status"], "interrupted");
    assert!(
        s["steps"].as_u64().unwrap() > 0,
        "run.json records the step it stopped at"
    );
    assert!(stopped.join("checkpoint.bin").exists());
    let between = std::fs::read_dir(stopped.join("particles"))
        .unwrap()
        .any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("interrupted_")
        });
    eprintln!(
        "SIGINT landed {} (step {})",
        if between {
            "between outputs"
        } else {
            "at an output"
        },
        s["steps"]
    );
    ok(
        bin()
            .arg("resume")
            .arg(&stopped)
            .arg("--quiet")
            .output()
            .unwrap(),
        "resume after SIGINT",
    );
    assert_same_run(&reference, &stopped);
    let leftovers: Vec<_> = std::fs::read_dir(stopped.join("particles"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("interrupted_"))
        .collect();
    assert!(
        leftovers.is_empty(),
        "the resume removes the interrupt's own snapshot: {leftovers:?}"
    );

    // A finished run is extended by --t-end (its checkpoint is at its end), and refused without it.
    let out = bin()
        .arg("resume")
        .arg(&reference)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--t-end"));
    ok(
        bin()
            .arg("resume")
            .arg(&reference)
            .args(["--t-end", "1.4e-7", "--quiet"])
            .output()
            .unwrap(),
        "extending a finished run",
    );
    let e = run_json(&reference);
    assert_eq!(e["status"], "completed");
    assert!((e["t_end_s"].as_f64().unwrap() - 1.4e-7).abs() < 1e-12);
    for d in [&reference, &killed, &stopped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn tiny(out: &Path, extra: &[&str]) -> Output {
    tiny_to(out, "2e-9", extra)
}

/// tiny_box run to `t_end` (s) with extra arguments.
fn tiny_to(out: &Path, t_end: &str, extra: &[&str]) -> Output {
    bin()
        .arg("run")
        .arg(config("tiny_box.toml"))
        .arg("--out")
        .arg(out)
        .args(["--t-end", t_end, "--quiet"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn output_folders_cannot_mix() {
    let dir = fresh_dir("mix");
    ok(tiny(&dir, &[]), "the first run");
    // A second run into the same folder is refused and changes nothing.
    let before = std::fs::read(dir.join("run.json")).unwrap();
    let out = tiny(&dir, &[]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("holds the outputs of another run") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(dir.join("run.json")).unwrap(), before);

    // While another process holds the folder's lock, even --force is refused.
    let lock = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join("run.lock"))
        .unwrap();
    lock.try_lock().unwrap();
    let out = tiny(&dir, &["--force"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("another splat process"), "{stderr}");
    drop(lock);

    // --force clears the earlier run's outputs (stale later snapshots and frames included) and nothing else.
    std::fs::write(dir.join("particles").join("particles_000099.vtp"), b"stale").unwrap();
    std::fs::create_dir_all(dir.join("frames_pressure")).unwrap();
    std::fs::write(
        dir.join("frames_pressure").join("frame_000099.png"),
        b"stale",
    )
    .unwrap();
    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    ok(tiny(&dir, &["--force"]), "the run with --force");
    assert!(!dir.join("particles").join("particles_000099.vtp").exists());
    assert!(!dir.join("frames_pressure").exists());
    assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"mine");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stopped_runs_record_where_they_stopped() {
    // A failure at step 0 still writes run.json, with the reason.
    let dir = fresh_dir("step0");
    let out = tiny(&dir, &["--set", "neighbours.max_neighbours=8"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The reason once, not repeated by the error chain.
    assert_eq!(
        stderr.matches("neighbour list overflow").count(),
        1,
        "{stderr}"
    );
    let j = run_json(&dir);
    assert!(j["status"].as_str().unwrap().starts_with("stopped: "));
    assert!(j["status"]
        .as_str()
        .unwrap()
        .contains("neighbour list overflow"));
    assert_eq!(j["steps"], 0);
    let _ = std::fs::remove_dir_all(&dir);

    // A run stopped mid-way (here by a conservation tolerance no run meets, with stop_on_violation) records the
    // step the GPU reached and its time, not the last output's (t = 0).
    let dir = fresh_dir("stopped");
    let mut c = run_paper(&dir);
    c.args([
        "--set",
        "conservation.stop_on_violation=true",
        "--set",
        "conservation.energy_tolerance=1e-300",
    ]);
    let out = c.output().unwrap();
    assert!(!out.status.success());
    let j = run_json(&dir);
    assert!(
        j["status"]
            .as_str()
            .unwrap()
            .contains("exceeded its tolerance"),
        "{}",
        j["status"]
    );
    let steps = j["steps"].as_u64().unwrap();
    assert!(steps > 0, "run.json says step {steps}");
    assert!(j["t_end_s"].as_f64().unwrap() > 0.0);
    assert_eq!(j["outputs"], 1, "stopped before the second output");
    let _ = std::fs::remove_dir_all(&dir);

    // --set errors are named as such, not as the file's.
    let out = bin()
        .arg("check")
        .arg(config("tiny_box.toml"))
        .args(["--set", "discretisation.dx=-1", "--no-gpu"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--set `discretisation.dx=-1`"), "{stderr}");
    assert!(!stderr.contains("tiny_box.toml"), "{stderr}");
}

#[test]
fn errors_inside_a_structured_override_name_the_override() {
    // The error is at `contacts[0].conductance`, inside the value of `--set contacts=[...]`: the override's.
    let set = r#"contacts=[{bodies=["droplet","substrate"], mechanics="bonded", conductance=-1}]"#;
    let out = bin()
        .arg("check")
        .arg(config("paper_steel_coarse.toml"))
        .args(["--set", set, "--no-gpu"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains(&format!("--set `{set}`")), "{stderr}");
    assert!(stderr.contains("contacts[0].conductance"), "{stderr}");
    assert!(!stderr.contains("paper_steel_coarse.toml"), "{stderr}");
}

/// Column `name` of diagnostics.csv in `dir`, one value per row.
fn csv_column(dir: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    let mut lines = text.lines();
    let col = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

/// run.json `history` holds the extremes over every diagnostics row, read here from the CSV itself.
#[test]
fn run_json_history_is_the_extremes_of_the_diagnostics_rows() {
    let dir = fresh_dir("history");
    ok(
        tiny_to(&dir, "1e-8", &["--set", "run.readback_interval=5"]),
        "the tiny run",
    );
    let energy = csv_column(&dir, "energy_error_rel_kinetic");
    let fallback = csv_column(&dir, "fallback");
    assert!(energy.len() > 3, "{} rows", energy.len());
    let h = &run_json(&dir)["history"];
    assert_eq!(h["rows"].as_u64().unwrap() as usize, energy.len());
    let max = energy.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert_eq!(h["energy_error_max_rel_kinetic"].as_f64().unwrap(), max);
    let end = run_json(&dir)["conservation"]["energy_error_rel_kinetic"]
        .as_f64()
        .unwrap();
    assert!(max >= end, "max {max} below the end's {end}");
    let fmax = fallback.iter().fold(0.0f64, |m, f| m.max(*f));
    assert_eq!(h["fallback_max"].as_f64().unwrap(), fmax);
}

#[test]
fn a_stopped_run_writes_the_state_of_its_last_good_step() {
    // The energy error of the uninterrupted run, row by row (one row per batch of 5 steps).
    let reference = fresh_dir("lastgood_ref");
    ok(run_paper(&reference).output().unwrap(), "the reference run");
    let err = csv_column(&reference, "energy_error_rel_kinetic");
    let time = csv_column(&reference, "time_s");
    let step = csv_column(&reference, "step");
    // A tolerance the run first exceeds after its second output (30 ns) and some batches past it: the largest
    // error up to 40 ns.
    let before = time.iter().take_while(|t| **t < 4e-8).count();
    let tol = err[..before].iter().copied().fold(0.0, f64::max);
    let fail = (before..err.len())
        .find(|&r| err[r] > tol)
        .expect("the error grows past its early maximum");
    let good = fail - 1;
    assert!(time[good] > 3e-8, "the last good batch is past output 1");

    let dir = fresh_dir("lastgood");
    let mut c = run_paper(&dir);
    c.args([
        "--set",
        "conservation.stop_on_violation=true",
        "--set",
        &format!("conservation.energy_tolerance={tol:e}"),
    ]);
    let out = c.output().unwrap();
    assert!(!out.status.success());
    let j = run_json(&dir);
    assert!(j["status"]
        .as_str()
        .unwrap()
        .contains("exceeded its tolerance"));
    // The stopped run logged the same batches up to the last good one.
    let rows = csv_column(&dir, "step");
    assert_eq!(rows.last().copied(), Some(step[good]));
    // Its last good snapshot holds that batch's step and time, not the last output's (30 ns).
    let name = format!(
        "last_good_particles_{:06}.vtp",
        j["outputs"].as_u64().unwrap()
    );
    let snap = splat::io::snapshot::read_vtp(&dir.join("particles").join(&name)).unwrap();
    assert_eq!(snap.cycle, Some(step[good] as i64), "{name}");
    let t = snap.time.unwrap();
    assert!(
        (t - time[good]).abs() <= 1e-12 * time[good],
        "{name}: t = {t:e}, want {:e}",
        time[good]
    );
    assert!(snap.points.iter().flatten().all(|x| x.is_finite()));
    for d in [&reference, &dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn output_errors_name_the_path() {
    // An output folder below a regular file cannot be made: the error names the path.
    let dir = fresh_dir("iopath");
    std::fs::create_dir_all(&dir).unwrap();
    let blocker = dir.join("a_file");
    std::fs::write(&blocker, b"not a folder").unwrap();
    let out = tiny(&blocker.join("run"), &[]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&*blocker.to_string_lossy()), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn study_tabulate_without_runs_fails_and_keeps_the_tables() {
    let dir = fresh_dir("tabulate");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("study.md"), b"an earlier table").unwrap();
    let out = bin()
        .arg("study")
        .arg(config("tiny_box.toml"))
        .args(["--dx", "1e-6", "--tabulate", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success(), "a table of no run is an error");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no run of this study found"), "{stderr}");
    assert_eq!(
        std::fs::read(dir.join("study.md")).unwrap(),
        b"an earlier table"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runaway_and_degenerate_scenes_are_named_before_they_run() {
    // t_end = 1e300: refused before the first step, the number in %g form, nothing but run.json written.
    let dir = fresh_dir("runaway");
    let out = tiny_to(&dir, "1e300", &[]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("output.max_outputs") && stderr.contains("1e300"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("000000000000"),
        "numbers in %g form: {stderr}"
    );
    assert!(!dir.join("particles").exists());
    assert!(run_json(&dir)["status"]
        .as_str()
        .unwrap()
        .contains("refused"));
    let _ = std::fs::remove_dir_all(&dir);
    // More steps at the initial dt than time.max_steps: refused up front too (tiny_box at rest keeps its dt:
    // 2 ns is 47 steps).
    let dir = fresh_dir("maxsteps_refused");
    let out = tiny(&dir, &["--set", "time.max_steps=30"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("time.max_steps = 30"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);

    // check: the cost, and warnings for a droplet under 8 particles across and for too few neighbours.
    let out = ok(
        bin()
            .arg("check")
            .arg(config("paper_steel_coarse.toml"))
            .args(["--set", "discretisation.dx=1.2e-5", "--no-gpu"])
            .output()
            .unwrap(),
        "check of a coarse droplet",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("outputs 23"), "{stdout}");
    assert!(stdout.contains("disk about"), "{stdout}");
    assert!(
        stdout.contains("warning: droplet `droplet` is 6.3"),
        "{stdout}"
    );
    let out = ok(
        bin()
            .arg("check")
            .arg(config("tiny_box.toml"))
            .args(["--set", "discretisation.h_over_dx=0.8"])
            .output()
            .unwrap(),
        "check of a sparse lattice",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("neighbours per particle on average, fewer than 20"),
        "{stdout}"
    );
    assert!(stdout.contains("initial dt"), "{stdout}");

    // Every particle on the fallback path: a warning, and no linear-field error of 0 (nothing was measured).
    let out = ok(
        bin()
            .arg("check")
            .arg(config("tiny_box.toml"))
            .args(["--set", "correction.condition_threshold=1.000001"])
            .output()
            .unwrap(),
        "check with every particle on the fallback path",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("warning: 100 % of the particles are on the plain-kernel fallback path"),
        "{stdout}"
    );
    assert!(
        stdout.contains("linear field         not measured"),
        "{stdout}"
    );

    // A box exactly 2 dx wide in decimal (2.2 um to 4.2 um at dx = 1 um: 1.9999999999999995e-6 m in f64) is
    // accepted.
    let out = ok(
        bin()
            .arg("check")
            .arg(config("tiny_box.toml"))
            .args([
                "--set",
                "bodies.0.min=[2.2e-6, 0.0, 0.0]",
                "--set",
                "bodies.0.max=[4.2e-6, 6e-6, 6e-6]",
                "--no-gpu",
            ])
            .output()
            .unwrap(),
        "check of a box 2 dx wide",
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("particles"));
}

#[test]
fn render_replaces_frames_only_when_told() {
    let dir = fresh_dir("render");
    ok(tiny(&dir, &[]), "the run");
    assert!(
        dir.join("frames").join("splat.gif").exists(),
        "the run's animation"
    );
    let out = bin().arg("render").arg(&dir).output().unwrap();
    assert!(!out.status.success(), "frames are not replaced silently");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    // An earlier rendering's extra frame does not survive a new one.
    std::fs::write(dir.join("frames").join("frame_000099.png"), b"stale").unwrap();
    ok(
        bin()
            .arg("render")
            .arg(&dir)
            .args(["--field", "pressure", "--force"])
            .output()
            .unwrap(),
        "render --force",
    );
    assert!(!dir.join("frames").join("frame_000099.png").exists());
    assert!(dir.join("frames").join("frame_000000.png").exists());
    assert!(dir.join("frames").join("splat.gif").exists());
    for verb in ["render", "resume"] {
        let out = bin().arg(verb).arg(dir.join("nothing")).output().unwrap();
        assert!(!out.status.success());
        assert!(
            !dir.join("nothing").exists(),
            "{verb}: no folder is made for a wrong path"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The times of the particles.pvd series in `dir`.
fn pvd_times(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
    text.split("timestep=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn runs_land_exactly_on_their_stop_times() {
    // Whatever the last full step leaves before a stop (the tiny impact at 200 m/s: a full step of its stable dt
    // ends 3.5e-14 s short of 3 ns, less than 1e-3 of a step), the run ends at its end time: no "no progress"
    // stop, no repeated row or snapshot, no last_good state.
    let dir = fresh_dir("stop_times");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("tiny.toml");
    std::fs::write(&scene, cli::tiny_impact(10e-9)).unwrap();
    for (t_end, outputs) in [("3e-9", 4), ("4e-9", 5)] {
        let out_dir = dir.join(format!("run_{t_end}"));
        let out = bin()
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(&out_dir)
            .args(["--quiet", "--set", &format!("run.t_end={t_end}")])
            .args(["--set", "run.output_interval=1e-9"])
            .args(["--set", "bodies.0.velocity=[0.0,0.0,-200.0]"])
            .output()
            .unwrap();
        ok(out, &format!("the tiny impact to {t_end} s"));
        let t_end: f64 = t_end.parse().unwrap();
        let v = run_json(&out_dir);
        assert_eq!(v["status"], "completed");
        let t = v["t_end_s"].as_f64().unwrap();
        assert!((t - t_end).abs() <= 1e-6 * t_end, "ended at {t:e} s");
        let steps = csv_column(&out_dir, "step");
        assert!(
            steps.windows(2).all(|w| w[1] > w[0]),
            "every row a new step: {steps:?}"
        );
        let times = pvd_times(&out_dir);
        assert_eq!(times.len(), outputs, "{times:?}");
        for (k, t) in times.iter().enumerate() {
            let want = k as f64 * 1e-9;
            assert!((t - want).abs() <= 1e-6 * want, "output {k} at {t:e} s");
        }
        let last_good = std::fs::read_dir(out_dir.join("particles"))
            .unwrap()
            .filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().starts_with("last_good"));
        assert!(!last_good, "a completed run writes no last_good state");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_refuses_what_run_refuses() {
    // A stop sooner than a thousandth of the first step, and more outputs than output.max_outputs: `check`
    // (with and without the GPU) fails as `run` does, with the same reason.
    for (t_end, reason) in [("1e-20", "run.t_end"), ("1e300", "output.max_outputs")] {
        let dir = fresh_dir(&format!("refused_{t_end}"));
        let run = tiny_to(&dir, t_end, &[]);
        assert!(!run.status.success(), "run to {t_end} s");
        let run_err = String::from_utf8_lossy(&run.stderr);
        assert!(run_err.contains(reason), "run to {t_end} s: {run_err}");
        for gpu in [false, true] {
            let out = bin()
                .arg("check")
                .arg(config("tiny_box.toml"))
                .args(["--set", &format!("run.t_end={t_end}")])
                .args(if gpu { &[][..] } else { &["--no-gpu"][..] })
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                !out.status.success(),
                "check to {t_end} s (gpu {gpu}) passed:\n{}",
                String::from_utf8_lossy(&out.stdout)
            );
            assert!(stderr.contains(reason), "check to {t_end} s: {stderr}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn resume_leaves_no_lock_in_a_folder_without_a_run_and_clears_dead_temporaries() {
    // A folder that is not a run: refused, and left as it was (no run.lock).
    let dir = fresh_dir("not_a_run");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let out = bin().arg("resume").arg(&dir).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no checkpoint"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["notes.txt"]);
    let _ = std::fs::remove_dir_all(&dir);

    // The temporaries a killed writer left (its atomic writes' `.NAME.tmpPID`, a frame's `.NAME.PID.N.tmp`)
    // are removed when resume takes the folder; other files stay.
    let dir = fresh_dir("dead_temporaries");
    ok(tiny_to(&dir, "1e-9", &[]), "the tiny run");
    let planted = [
        dir.join(".run.json.tmp4194000"),
        dir.join(".checkpoint.bin.tmp4194000.2"),
        dir.join("particles")
            .join(".particles_000002.vtp.tmp4194000"),
        dir.join("frames").join(".frame_000002.png.4194000.0.tmp"),
    ];
    for p in &planted {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, "half written").unwrap();
    }
    std::fs::write(dir.join(".keep"), "mine").unwrap();
    ok(
        bin()
            .arg("resume")
            .arg(&dir)
            .args(["--t-end", "2e-9", "--quiet"])
            .output()
            .unwrap(),
        "the resume",
    );
    for p in &planted {
        assert!(!p.exists(), "{} is left", p.display());
    }
    assert!(dir.join(".keep").exists());
    assert_eq!(run_json(&dir)["status"], "completed");
    let _ = std::fs::remove_dir_all(&dir);
}
