//! What a run folder guarantees, through the `splat` binary: a checkpoint of another scene, or a damaged, cut,
//! emptied or old-format one, is refused with the folder's files unchanged; a run killed between its last
//! checkpoint and its last run.json finishes its records on resume; sizes too large to run are refused from the
//! counts, before anything of their size is allocated; a run stopped by an error says why in run.json.

mod cli;
use cli::{bin, config, fresh_dir, ok, run_json};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

/// Virtual memory allowed to a command that must refuse a size before allocating it, KiB: the binary and its
/// libraries mapped, and a margin; far below the gigabytes the refused sizes need.
const REFUSAL_VM_KIB: u64 = 1_000_000;
/// The longest a size refusal may take, s: it counts lattice points and plans buffers, nothing more (the GPU
/// adapter's start included).
const REFUSAL_WALL_S: u64 = 30;

/// Writes the tiny scene into `dir` and returns its path.
fn tiny_scene(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("tiny.toml");
    std::fs::write(&p, cli::tiny_impact(2e-9)).unwrap();
    p
}

/// Runs the tiny scene into `out` (to its 2 ns).
fn run_tiny(scene: &Path, out: &Path) {
    ok(
        bin()
            .arg("run")
            .arg(scene)
            .arg("--out")
            .arg(out)
            .arg("--quiet")
            .output()
            .unwrap(),
        "the tiny run",
    );
}

fn resume(dir: &Path, extra: &[&str]) -> Output {
    bin()
        .arg("resume")
        .arg(dir)
        .arg("--quiet")
        .args(extra)
        .output()
        .unwrap()
}

/// Every file under `dir` (but the lock) with its contents.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "run.lock" {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A refusal: a plain failure (not a panic) whose stderr holds every one of `words`.
fn assert_refused(out: &Output, words: &[&str], what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{what}: {stderr}");
    for w in words {
        assert!(stderr.contains(w), "{what}: no `{w}` in: {stderr}");
    }
}

#[test]
fn a_checkpoint_of_another_scene_is_refused_and_changes_nothing() {
    let dir = fresh_dir("foreign");
    let scene = tiny_scene(&dir);
    let mine = dir.join("mine");
    let other = dir.join("other");
    run_tiny(&scene, &mine);
    ok(
        bin()
            .arg("run")
            .arg(config("tiny_box.toml"))
            .arg("--out")
            .arg(&other)
            .args(["--t-end", "2e-9", "--quiet"])
            .output()
            .unwrap(),
        "the tiny_box run",
    );
    std::fs::copy(other.join("checkpoint.bin"), mine.join("checkpoint.bin")).unwrap();
    let before = files(&mine);
    for extra in [&["--t-end", "3e-9"][..], &[][..]] {
        let out = resume(&mine, extra);
        assert_refused(
            &out,
            &["tiny_box", "tiny_impact", "identity", "another run"],
            "a foreign checkpoint",
        );
        assert!(files(&mine) == before, "the folder's files changed");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn damaged_cut_emptied_and_old_checkpoints_are_refused() {
    let dir = fresh_dir("damaged");
    let scene = tiny_scene(&dir);
    let run = dir.join("run");
    run_tiny(&scene, &run);
    let cp_path = run.join("checkpoint.bin");
    let good = std::fs::read(&cp_path).unwrap();
    let n = good.len();
    let flip = |at: usize| {
        let mut b = good.clone();
        b[at] ^= 0x01;
        b
    };
    let mut old = good.clone();
    old[8..12].copy_from_slice(&3u32.to_le_bytes());
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("a byte 40 before the end flipped", flip(n - 40), "checksum"),
        ("a byte 3 before the end flipped", flip(n - 3), "checksum"),
        ("a byte of the scene flipped", flip(20), "checksum"),
        ("cut in half", good[..n / 2].to_vec(), "checksum"),
        ("its last byte cut", good[..n - 1].to_vec(), "checksum"),
        ("emptied", Vec::new(), "not a splat checkpoint"),
        ("of format 3", old, "format 3"),
    ];
    for (what, bytes, reason) in cases {
        std::fs::write(&cp_path, &bytes).unwrap();
        let before = files(&run);
        let out = resume(&run, &["--t-end", "3e-9"]);
        assert_refused(&out, &["checkpoint.bin", reason], what);
        assert!(files(&run) == before, "{what}: the folder's files changed");
    }
    // The format message names both versions.
    std::fs::write(&cp_path, {
        let mut b = good.clone();
        b[8..12].copy_from_slice(&3u32.to_le_bytes());
        b
    })
    .unwrap();
    let out = resume(&run, &["--t-end", "3e-9"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("format {}", splat::io::checkpoint::VERSION)),
        "{stderr}"
    );
    // The good one resumes.
    std::fs::write(&cp_path, &good).unwrap();
    ok(
        resume(&run, &["--t-end", "3e-9"]),
        "the resume of the good checkpoint",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_killed_after_its_last_checkpoint_finishes_its_records() {
    let dir = fresh_dir("killed_at_end");
    let scene = tiny_scene(&dir);
    let run = dir.join("run");
    run_tiny(&scene, &run);
    let done = std::fs::read_to_string(run.join("run.json")).unwrap();
    let csv = std::fs::read(run.join("diagnostics.csv")).unwrap();
    let pvd = std::fs::read(run.join("particles.pvd")).unwrap();
    // The state a kill between the final checkpoint and the final run.json leaves: run.json says running.
    let mut v: serde_json::Value = serde_json::from_str(&done).unwrap();
    v["status"] = "running".into();
    std::fs::write(
        run.join("run.json"),
        serde_json::to_string_pretty(&v).unwrap(),
    )
    .unwrap();
    ok(resume(&run, &[]), "the resume at the end time");
    let comparable = |mut v: serde_json::Value| {
        let o = v.as_object_mut().unwrap();
        for key in ["wall_s", "particle_steps_per_s"] {
            o.remove(key);
        }
        v
    };
    assert_eq!(
        comparable(run_json(&run)),
        comparable(serde_json::from_str(&done).unwrap())
    );
    assert_eq!(std::fs::read(run.join("diagnostics.csv")).unwrap(), csv);
    assert_eq!(std::fs::read(run.join("particles.pvd")).unwrap(), pvd);
    // Now complete, a resume without --t-end says so.
    let out = resume(&run, &[]);
    assert_refused(&out, &["complete", "--t-end"], "a completed run");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `splat ARGS` under a virtual-memory limit of [`REFUSAL_VM_KIB`] and returns its output and wall time.
fn limited(args: &[&str]) -> (Output, Duration) {
    let start = Instant::now();
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {REFUSAL_VM_KIB} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_splat"))
        .args(args)
        .output()
        .unwrap();
    (out, start.elapsed())
}

#[test]
fn sizes_are_refused_before_anything_of_their_size_exists() {
    let dir = fresh_dir("sizes");
    let scene = tiny_scene(&dir);
    let scene_s = scene.to_str().unwrap();
    // 136 million particles: their buffers outgrow any adapter's storage binding.
    let (out, wall) = limited(&[
        "check",
        scene_s,
        "--no-gpu",
        "--set",
        "discretisation.dx=1e-8",
    ]);
    assert_refused(&out, &["refused", "storage buffer"], "check at dx = 1e-8 m");
    assert!(wall < Duration::from_secs(REFUSAL_WALL_S), "{wall:?}");
    // `run` refuses it before the folder is taken (the adapter's start is not under the memory limit).
    let out_dir = dir.join("huge");
    let start = Instant::now();
    let out = bin()
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out_dir)
        .args(["--quiet", "--set", "discretisation.dx=1e-8"])
        .output()
        .unwrap();
    assert_refused(&out, &["refused", "storage buffer"], "run at dx = 1e-8 m");
    assert!(start.elapsed() < Duration::from_secs(REFUSAL_WALL_S));
    assert!(!out_dir.exists(), "a refused run takes no folder");
    // A sweep of 1e11 cases is refused from its counts.
    let sweep = dir.join("huge_sweep.toml");
    std::fs::write(
        &sweep,
        "scene = \"tiny.toml\"\n[[parameters]]\nkey = \"bodies.0.velocity.2\"\n\
         range = { start = -300.0, stop = -100.0, count = 100000000000 }\n",
    )
    .unwrap();
    let (out, wall) = limited(&["sweep", sweep.to_str().unwrap()]);
    assert_refused(&out, &["MAX_CASES"], "a sweep of 1e11 cases");
    assert!(wall < Duration::from_secs(REFUSAL_WALL_S), "{wall:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_stopped_by_an_error_says_why_in_run_json() {
    // A checkpoint that does not fit its scene (one particle more than the scene makes), written whole with a
    // good checksum: the resumed segment stops with the reason, and run.json says it.
    let dir = fresh_dir("why");
    let scene = tiny_scene(&dir);
    let run = dir.join("run");
    run_tiny(&scene, &run);
    let cp_path = run.join("checkpoint.bin");
    let mut cp = splat::io::checkpoint::read(&cp_path).unwrap();
    cp.particles += 1;
    std::fs::write(&cp_path, splat::io::checkpoint::encode(&cp).unwrap()).unwrap();
    let out = resume(&run, &["--t-end", "3e-9"]);
    assert_refused(&out, &["particles"], "a checkpoint that does not fit");
    let status = run_json(&run)["status"].as_str().unwrap().to_string();
    assert!(
        status.starts_with("stopped:") && status.contains("particles"),
        "{status}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Largest lattice a shipped scene may have to be generated by the test below (the rest are counted only).
const GENERATED_MAX: usize = 2_000_000;

#[test]
fn counted_sizes_are_the_generated_sizes() {
    // What check_sizes plans for is what generation makes: for every shipped scene (symmetry planes included).
    let mut seen = 0;
    for e in std::fs::read_dir(config("")).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let Ok(scene) = splat::scene::Scene::from_file(&path) else {
            continue; // sweep and trade files
        };
        if splat::scene::particle_count(&scene).unwrap() > GENERATED_MAX {
            continue;
        }
        let made = splat::scene::generate_particles(&scene).unwrap().len();
        assert_eq!(
            splat::scene::kept_count(&scene).unwrap(),
            made,
            "{}",
            path.display()
        );
        seen += 1;
    }
    assert!(seen > 3, "{seen} scenes");
    // The tiny scene cut by two planes through its centre keeps a quarter.
    let quarter = format!(
        "{}\n[[symmetry]]\nnormal = \"x\"\nat = 3e-6\n[[symmetry]]\nnormal = \"y\"\nat = 3e-6\n",
        cli::tiny_impact(2e-9)
    );
    let scene = splat::scene::Scene::from_toml_str(&quarter).unwrap();
    let made = splat::scene::generate_particles(&scene).unwrap().len();
    assert_eq!(made, 136 / 4);
    assert_eq!(splat::scene::kept_count(&scene).unwrap(), made);
}
