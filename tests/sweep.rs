//! `splat sweep`: the shipped example sweep, run here (`--local`, resumable) and on a real single-node Slurm
//! (`--slurm`, a job array), each collected into a table.
//!
//! The Slurm test needs root and Debian's slurm-wlm and munge; it runs when `SPLAT_SLURM_TEST=1` (`.ci/run` sets
//! it), starting the daemons with `scripts/slurm_local.sh start` and stopping exactly those afterwards.

mod cli;
use cli::{bin, config, fresh_dir, ok};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn example() -> PathBuf {
    config("sweep_example.toml")
}

/// The rows of sweep.csv: header and cells (the example's values hold commas, quoted).
fn sweep_csv(dir: &Path) -> (Vec<String>, Vec<String>) {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (header, lines.map(str::to_string).collect())
}

/// Every case of the example completed, each at its own impact speed, and the table says so.
fn assert_collected(dir: &Path) {
    let (header, rows) = sweep_csv(dir);
    assert_eq!(header[0], "case");
    assert_eq!(header[1], "bodies.0.velocity");
    assert_eq!(rows.len(), 2, "{rows:?}");
    for (k, speed) in [(0, "-150.0"), (1, "-200.0")] {
        assert!(rows[k].starts_with(&format!("case_00{k},")), "{}", rows[k]);
        assert!(rows[k].contains(speed), "{}", rows[k]);
        assert!(rows[k].contains(",completed,"), "{}", rows[k]);
    }
    for f in ["sweep.md", "sweep.json", "sweep.png"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // The cases really differ: the faster impact has more kinetic energy per unit mass to spend.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    let steps = |k: usize| v["rows"][k]["run"]["steps"].as_u64().unwrap();
    assert!(steps(0) > 0 && steps(1) > 0);
    let contact = |k: usize| v["rows"][k]["run"]["first_contact_s"].as_f64().unwrap();
    assert!(
        contact(1) < contact(0),
        "the 200 m/s droplet touches first ({} vs {} s)",
        contact(1),
        contact(0)
    );
}

/// `splat sweep --collect DIR`.
fn collect(dir: &Path) -> Output {
    bin()
        .arg("sweep")
        .arg("--collect")
        .arg(dir)
        .output()
        .unwrap()
}

/// `splat sweep configs/sweep_example.toml --local --out DIR --quiet`.
fn local_sweep(dir: &Path) -> Output {
    bin()
        .arg("sweep")
        .arg(example())
        .arg("--local")
        .arg("--out")
        .arg(dir)
        .arg("--quiet")
        .output()
        .unwrap()
}

#[test]
fn example_sweep_runs_locally_resumably_and_is_collected() {
    let dir = fresh_dir("local");
    // Collecting a folder that is no sweep's fails and writes nothing.
    std::fs::create_dir_all(&dir).unwrap();
    let out = collect(&dir);
    assert!(!out.status.success());
    assert!(!dir.join("sweep.csv").exists());
    // A planned sweep whose cases have not run: refused too, no empty table.
    let out = ok(
        bin()
            .arg("sweep")
            .arg(example())
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap(),
        "planning the sweep",
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 cases"));
    let out = collect(&dir);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("none of the 2 cases has run"));
    assert!(!dir.join("sweep.csv").exists());

    ok(local_sweep(&dir), "the local sweep");
    assert_collected(&dir);
    // Run again: every case is complete and skipped, the results stay.
    let before = std::fs::read(dir.join("case_001").join("diagnostics.csv")).unwrap();
    let out = ok(local_sweep(&dir), "the repeated local sweep");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout)
            .matches("Skipped(\"completed\")")
            .count(),
        2
    );
    assert_eq!(
        std::fs::read(dir.join("case_001").join("diagnostics.csv")).unwrap(),
        before
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Starts the local Slurm (scripts/slurm_local.sh), returns the SLURM_CONF clients need.
fn slurm_start(state: &Path) -> String {
    let out = ok(
        Command::new("bash")
            .arg(root().join("scripts").join("slurm_local.sh"))
            .arg("start")
            .env("SPLAT_SLURM_DIR", state)
            .output()
            .unwrap(),
        "scripts/slurm_local.sh start",
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines()
        .find_map(|l| l.strip_prefix("export SLURM_CONF="))
        .expect("the script prints SLURM_CONF")
        .trim()
        .to_string()
}

/// Stops the daemons the test started, also when it fails.
struct SlurmGuard(PathBuf);

impl Drop for SlurmGuard {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(root().join("scripts").join("slurm_local.sh"))
            .arg("stop")
            .env("SPLAT_SLURM_DIR", &self.0)
            .output();
    }
}

/// The longest the test waits for the array to finish, s.
const SLURM_WAIT_S: u64 = 900;

#[test]
fn example_sweep_runs_as_a_slurm_array_and_is_collected() {
    if std::env::var("SPLAT_SLURM_TEST").ok().as_deref() != Some("1") {
        eprintln!(
            "skipped: set SPLAT_SLURM_TEST=1 (root, Debian) to run the sweep on a local Slurm"
        );
        return;
    }
    let state = fresh_dir("slurm_state");
    let conf = slurm_start(&state);
    let _guard = SlurmGuard(state.clone());
    let dir = fresh_dir("slurm");
    let out = ok(
        bin()
            .arg("sweep")
            .arg(example())
            .arg("--slurm")
            .arg("--out")
            .arg(&dir)
            .arg("--sbatch=--time=00:15:00")
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap(),
        "submitting the sweep",
    );
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(stdout.contains("submitted job array"), "{stdout}");
    let script = std::fs::read_to_string(dir.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-1"), "{script}");
    assert!(script.contains("#SBATCH --time=00:15:00"), "{script}");
    let id = std::fs::read_to_string(dir.join("slurm_job_id"))
        .unwrap()
        .trim()
        .to_string();
    let start = Instant::now();
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-j", &id])
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(SLURM_WAIT_S),
            "the array {id} did not finish in {SLURM_WAIT_S} s"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    ok(collect(&dir), "collecting the array");
    assert_collected(&dir);
    // One log per array task.
    let logs = std::fs::read_dir(dir.join("slurm")).unwrap().count();
    assert_eq!(logs, 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes a sweep file of tiny_box into `dir` (its `name` line and parameters given) and returns its path.
fn tiny_sweep(dir: &Path, name: &str, parameters: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("tiny_sweep.toml");
    let text = format!(
        "{name}\nscene = {:?}\nset = [\"run.t_end=2e-9\", \"output.frames=false\"]\n{parameters}",
        config("tiny_box.toml").display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// `splat sweep FILE --out OUT` and its extra arguments.
fn sweep_of(file: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn sweep_files_refuse_repeated_keys_and_names_outside_runs() {
    let dir = fresh_dir("refused_sweeps");
    let out = dir.join("out");
    let one = "[[parameters]]\nkey = \"time.cfl_acoustic\"\nvalues = [0.2, 0.3]\n";
    // The same key twice: refused, naming it, before anything is written.
    let file = tiny_sweep(&dir, "name = \"twice\"", &format!("{one}{one}"));
    let o = sweep_of(&file, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a repeated key was accepted");
    assert!(
        stderr.contains("`time.cfl_acoustic`") && stderr.contains("twice"),
        "{stderr}"
    );
    assert!(!out.exists());
    // Names that would put runs/<name> elsewhere: refused, whether or not --out is given.
    let escape = dir.join("escaped");
    for name in [
        "../../x".to_string(),
        escape.display().to_string(),
        "..".to_string(),
        "a/b".to_string(),
    ] {
        let file = tiny_sweep(&dir, &format!("name = {name:?}"), one);
        for args in [&["--out", out.to_str().unwrap()][..], &[][..]] {
            let o = bin()
                .current_dir(&dir)
                .arg("sweep")
                .arg(&file)
                .args(args)
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "name {name:?} was accepted");
            assert!(stderr.contains("name"), "{stderr}");
        }
        assert!(!escape.exists() && !dir.join("runs").exists() && !out.exists());
    }
    // `splat trade` names its folder the same way.
    let trade = std::fs::read_to_string(config("trade_example.toml"))
        .unwrap()
        .replace("name = \"trade_example\"", "name = \"../../x\"")
        .replace(
            "scene = \"paper_steel_coarse.toml\"",
            &format!(
                "scene = {:?}",
                config("paper_steel_coarse.toml").display().to_string()
            ),
        );
    let file = dir.join("trade.toml");
    std::fs::write(&file, trade).unwrap();
    let o = bin()
        .current_dir(&dir)
        .arg("trade")
        .arg(&file)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("../../x"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_local_sweep_reports_every_cases_real_state() {
    // Case 0 completes, cases 1 to 3 are refused at their start (more steps than time.max_steps): stopped.
    let dir = fresh_dir("states");
    let out = dir.join("out");
    let file = tiny_sweep(
        &dir,
        "name = \"states\"",
        "[[parameters]]\nkey = \"time.max_steps\"\nvalues = [1000, 30, 31, 32]\n",
    );
    for call in ["first", "second"] {
        // The second call runs nothing (complete and stopped cases are skipped), and says the same.
        let o = sweep_of(&file, &out, &["--local", "--quiet"]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{call} call passed");
        assert!(
            stderr.contains("3 of 4 cases did not complete")
                && stderr.contains("1 completed, 3 stopped"),
            "{call} call: {stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_case_killed_after_its_last_checkpoint_completes_on_the_rerun() {
    // A kill between a case's final checkpoint and its final run.json leaves run.json `running`: the rerun
    // finishes that case's records from its checkpoint, and the sweep completes.
    let dir = fresh_dir("late_kill");
    let out = dir.join("out");
    let file = tiny_sweep(
        &dir,
        "name = \"late_kill\"",
        "[[parameters]]\nkey = \"time.max_steps\"\nvalues = [1000, 2000]\n",
    );
    ok(
        sweep_of(&file, &out, &["--local", "--quiet"]),
        "the first call",
    );
    let run_json = out.join("case_001").join("run.json");
    let done = std::fs::read_to_string(&run_json).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&done).unwrap();
    v["status"] = "running".into();
    std::fs::write(&run_json, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let o = ok(sweep_of(&file, &out, &["--local", "--quiet"]), "the rerun");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("2 completed"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&run_json).unwrap()).unwrap();
    assert_eq!(v["status"], "completed");
    ok(collect(&out), "--collect");
    let _ = std::fs::remove_dir_all(&dir);
}
