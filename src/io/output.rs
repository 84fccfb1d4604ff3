//! JSON and text outputs, written whole or not at all (see [`crate::io::snapshot::write_atomic`]).

use std::path::Path;

pub use crate::io::snapshot::write_atomic;

/// Serialises `value` as pretty JSON and writes it atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    write_atomic(path, text.as_bytes())
}

/// What a run writes into its output folder, besides `frames_<field>/` folders: what marks a folder as holding a
/// run, and what `--force` clears. Other files in the folder are left alone.
pub const RUN_OUTPUTS: &[&str] = &[
    "run.json",
    "scene.toml",
    "diagnostics.csv",
    "particles.pvd",
    "particles",
    "surface.pvd",
    "surface",
    "frames",
    crate::io::checkpoint::FILE,
];

pub use crate::scene::folder_name_error;

/// The lock file of an output folder: held (advisory `flock`) by the process writing into the folder, released
/// by the operating system when it exits, however it exits.
pub const LOCK_FILE: &str = "run.lock";

/// How a run takes an output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// A new run: the folder must hold no run's outputs, unless `force`, which removes them first.
    Fresh { force: bool },
    /// `splat resume`: the folder's run is continued.
    Resume,
}

/// The held lock of an output folder; dropping it releases the folder.
#[derive(Debug)]
pub struct OutputLock {
    _file: std::fs::File,
}

/// The run outputs that `dir` holds (names from [`RUN_OUTPUTS`], and `frames_*` folders).
pub fn existing_outputs(dir: &Path) -> Vec<String> {
    let mut found: Vec<String> = RUN_OUTPUTS
        .iter()
        .filter(|n| dir.join(n).exists())
        .map(|n| n.to_string())
        .collect();
    if let Ok(rd) = std::fs::read_dir(dir) {
        let mut extra: Vec<String> = rd
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("frames_"))
            .collect();
        extra.sort();
        found.extend(extra);
    }
    found
}

/// Takes the output folder `dir` for one run: creates it, locks it (a second process is refused while the first
/// runs) and, for a fresh run, refuses a folder that holds another run's outputs unless `force`, which removes
/// them (only them). The errors name the folder and the way out.
pub fn claim_output_dir(dir: &Path, claim: Claim) -> Result<OutputLock, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("creating the output folder {}: {e}", dir.display()))?;
    let lock_path = dir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| format!("opening the lock file {}: {e}", lock_path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            return Err(format!(
                "another splat process is writing into {} (it holds {}); wait for it, or choose another --out",
                dir.display(),
                lock_path.display()
            ))
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(format!("locking {}: {e}", lock_path.display()))
        }
    }
    if let Claim::Fresh { force } = claim {
        let found = existing_outputs(dir);
        if !found.is_empty() {
            if !force {
                return Err(format!(
                    "{} holds the outputs of another run ({}); choose another --out, add --force to remove them, \
                     or continue that run with `splat resume {}`",
                    dir.display(),
                    found.join(", "),
                    dir.display()
                ));
            }
            for name in &found {
                let p = dir.join(name);
                let r = if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
                r.map_err(|e| format!("--force: removing {}: {e}", p.display()))?;
            }
        }
    }
    remove_temporaries(dir)?;
    Ok(OutputLock { _file: file })
}

/// Whether `name` is a temporary file of an atomic write: [`write_atomic`]'s `.NAME.tmpPID` (or `.NAME.tmpPID.N`)
/// or a frame's `.NAME.PID.N.tmp` (`crate::render`).
pub fn is_temporary(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.') else {
        return false;
    };
    if rest.len() > ".tmp".len() && rest.ends_with(".tmp") {
        return true;
    }
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    match rest.rsplit_once(".tmp") {
        Some((stem, tail)) if !stem.is_empty() => match tail.split_once('.') {
            Some((pid, n)) => digits(pid) && digits(n),
            None => digits(tail),
        },
        _ => false,
    }
}

/// Removes the temporaries of atomic writes that a killed process left in the run folder `dir` (the folder and
/// its snapshot, surface and frame folders). Called with the folder's lock held: no other process writes there,
/// so every temporary is a dead writer's.
fn remove_temporaries(dir: &Path) -> Result<(), String> {
    let mut folders = vec![dir.to_path_buf()];
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            let ours = RUN_OUTPUTS.contains(&name.as_str()) || name.starts_with("frames_");
            if ours && e.path().is_dir() {
                folders.push(e.path());
            }
        }
    }
    for folder in folders {
        let Ok(rd) = std::fs::read_dir(&folder) else {
            continue;
        };
        for e in rd.filter_map(|e| e.ok()) {
            let path = e.path();
            if is_temporary(&e.file_name().to_string_lossy()) && path.is_file() {
                std::fs::remove_file(&path).map_err(|err| {
                    format!("removing the stale temporary {}: {err}", path.display())
                })?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::is_temporary;

    #[test]
    fn temporaries_are_told_from_outputs() {
        for t in [
            ".run.json.tmp123",
            ".particles_000001.vtp.tmp123.4",
            ".frame_000001.png.123.4.tmp",
        ] {
            assert!(is_temporary(t), "{t}");
        }
        for f in [
            "run.json",
            "run.lock",
            ".keep",
            ".tmp",
            ".tmp123",
            ".a.tmpx",
            "checkpoint.bin",
            "a.tmp",
        ] {
            assert!(!is_temporary(f), "{f}");
        }
    }
}
