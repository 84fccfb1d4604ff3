//! Snapshot output: ParaView PolyData particle files (`.vtp`), the time series
//! index (`.pvd`) and the diagnostics table (`.csv`).
//!
//! Every file is written whole or not at all (see [`write_atomic`]): a reader
//! (ParaView, a plotting script, a test) never sees a half-written file, and a
//! crash leaves the previous version in place.

pub(crate) mod csv;
mod pvd;
mod vtp;
mod xml;

pub use self::csv::{parse_csv, read_csv, CsvLog};
pub use self::pvd::{parse_pvd, pvd_document, read_pvd, PvdWriter};
pub use self::vtp::{encode_vtp, parse_vtp, read_vtp, write_vtp, ArrayData, VtpData};

use std::ffi::OsString;
use std::fs::{self, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Errors of the snapshot writers and readers.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The file system refused.
    #[error("i/o error: {0}")]
    Io(#[from] io::Error),
    /// The content is not what the format requires (reader), or the data cannot
    /// be written in it (writer).
    #[error("format error: {0}")]
    Format(String),
    /// A field (or a table row) has the wrong number of entries.
    #[error("field '{field}' has {got} entries, expected {expected}")]
    Length {
        field: String,
        expected: usize,
        got: usize,
    },
}

/// The values of one per-particle field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldData<'a> {
    F32(&'a [f32]),
    Vec3(&'a [[f32; 3]]),
    I32(&'a [i32]),
    U32(&'a [u32]),
}

impl FieldData<'_> {
    /// Number of tuples (particles) in the field.
    pub fn len(&self) -> usize {
        match self {
            FieldData::F32(v) => v.len(),
            FieldData::Vec3(v) => v.len(),
            FieldData::I32(v) => v.len(),
            FieldData::U32(v) => v.len(),
        }
    }

    /// True when the field holds no tuple.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of components of one tuple (3 for `Vec3`, else 1).
    pub fn components(&self) -> usize {
        match self {
            FieldData::Vec3(_) => 3,
            _ => 1,
        }
    }
}

/// A named per-particle field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field<'a> {
    pub name: &'a str,
    pub data: FieldData<'a>,
}

/// One moment of the simulation, borrowed from the caller's buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot<'a> {
    /// Simulated time in seconds.
    pub time: f64,
    /// Time step index.
    pub step: u64,
    /// Particle positions.
    pub positions: &'a [[f32; 3]],
    /// Per-particle fields; each must have `positions.len()` tuples.
    pub fields: Vec<Field<'a>>,
    /// Triangles (indices into `positions`): a surface mesh, written as Polys instead of one vertex cell per
    /// point; None for particles.
    pub triangles: Option<&'a [[u32; 3]]>,
}

impl<'a> Snapshot<'a> {
    /// A snapshot without fields.
    pub fn new(time: f64, step: u64, positions: &'a [[f32; 3]]) -> Self {
        Snapshot {
            time,
            step,
            positions,
            fields: Vec::new(),
            triangles: None,
        }
    }

    /// Makes the snapshot a triangle mesh over its positions (builder style).
    pub fn with_triangles(mut self, triangles: &'a [[u32; 3]]) -> Self {
        self.triangles = Some(triangles);
        self
    }

    /// Adds a field (builder style).
    pub fn with_field(mut self, name: &'a str, data: FieldData<'a>) -> Self {
        self.fields.push(Field { name, data });
        self
    }
}

/// File name of snapshot `index` inside the `particles/` folder:
/// `particles_000012.vtp`.
pub fn snapshot_name(index: usize) -> String {
    format!("particles_{index:06}.vtp")
}

/// File name of frame `index` inside the `frames/` folder: `frame_000012.png`.
pub fn frame_name(index: usize) -> String {
    format!("frame_{index:06}.png")
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` whole or not at all.
///
/// The bytes go to a temporary file `.NAME.tmpPID` (a counter is appended when
/// that name is taken, e.g. by another thread) in the same folder, which is
/// flushed to disk and then renamed over `path`. The parent folder is created
/// when missing. On failure the temporary file is removed and an existing
/// `path` is left untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let file_name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("path '{}' has no file name", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&dir)?;

    let pid = std::process::id();
    let (tmp, mut file) = {
        let mut attempt = 0u32;
        loop {
            let mut name = OsString::from(".");
            name.push(file_name);
            name.push(format!(".tmp{pid}"));
            if attempt > 0 {
                let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
                name.push(format!(".{n}"));
            }
            let candidate = dir.join(name);
            match OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&candidate)
            {
                Ok(f) => break (candidate, f),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 1000 => {
                    attempt += 1;
                }
                Err(e) => return Err(e),
            }
        }
    };

    let result = file
        .write_all(bytes)
        .and_then(|()| file.sync_all())
        .and_then(|()| {
            drop(file);
            fs::rename(&tmp, path)
        });
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    // Make the rename itself durable. Best effort: not every platform lets a
    // folder be opened and synced, and the data is already in place.
    #[cfg(unix)]
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Formats an `f64` so that parsing it back gives the same bits: Rust's
/// shortest round-trip digits, in plain notation for ordinary magnitudes and in
/// exponent notation (`1.5e-7`) for very small or large ones. Non-finite values
/// print as `NaN`, `inf`, `-inf`.
pub(crate) fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use std::path::PathBuf;

    /// A fresh, empty folder for one test.
    pub fn scratch_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir()
            .join("splat-snapshot-tests")
            .join(format!("{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        dir
    }

    /// Names of the entries of `dir`, sorted.
    pub fn list_dir(dir: &std::path::Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .expect("read dir")
            .map(|e| {
                e.expect("dir entry")
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        names.sort();
        names
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::{list_dir, scratch_dir};
    use super::*;

    #[test]
    fn names() {
        assert_eq!(snapshot_name(12), "particles_000012.vtp");
        assert_eq!(frame_name(12), "frame_000012.png");
        assert_eq!(snapshot_name(0), "particles_000000.vtp");
        assert_eq!(frame_name(1_234_567), "frame_1234567.png");
    }

    #[test]
    fn atomic_write_creates_parent_and_leaves_no_temp() {
        let dir = scratch_dir("atomic-new");
        let path = dir.join("a").join("b").join("out.txt");
        write_atomic(&path, b"hello").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"hello");
        assert_eq!(list_dir(&dir.join("a").join("b")), vec!["out.txt"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn atomic_write_replaces_existing_file_whole() {
        let dir = scratch_dir("atomic-replace");
        let path = dir.join("out.bin");
        let long = vec![b'x'; 10_000];
        write_atomic(&path, &long).unwrap();
        write_atomic(&path, b"short").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"short");
        assert_eq!(list_dir(&dir), vec!["out.bin"]);
        write_atomic(&path, b"").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"");
        assert_eq!(list_dir(&dir), vec!["out.bin"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn atomic_write_uses_another_temp_name_when_taken() {
        let dir = scratch_dir("atomic-taken");
        let taken = dir.join(format!(".out.txt.tmp{}", std::process::id()));
        fs::write(&taken, b"someone else's").unwrap();
        let path = dir.join("out.txt");
        write_atomic(&path, b"mine").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"mine");
        assert_eq!(fs::read(&taken).unwrap(), b"someone else's");
        assert_eq!(list_dir(&dir).len(), 2);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn atomic_write_failure_keeps_old_file_and_cleans_up() {
        let dir = scratch_dir("atomic-fail");
        // The target is a non-empty folder: the rename must fail.
        let path = dir.join("target");
        fs::create_dir_all(path.join("inside")).unwrap();
        assert!(write_atomic(&path, b"data").is_err());
        assert_eq!(list_dir(&dir), vec!["target"]);
        assert!(path.join("inside").is_dir());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn atomic_write_rejects_path_without_file_name() {
        assert!(write_atomic(Path::new("/"), b"x").is_err());
    }

    #[test]
    fn atomic_writes_from_many_threads() {
        let dir = scratch_dir("atomic-threads");
        let path = dir.join("shared.txt");
        std::thread::scope(|s| {
            for t in 0..4u8 {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..20 {
                        write_atomic(path, &[b'a' + t; 1000]).unwrap();
                    }
                });
            }
        });
        let content = fs::read(&path).unwrap();
        assert_eq!(content.len(), 1000);
        assert!(content.iter().all(|&b| b == content[0]));
        assert_eq!(list_dir(&dir), vec!["shared.txt"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn fmt_f64_round_trips() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            0.1 + 0.2,
            1e-7,
            1.5e-300,
            f64::MIN_POSITIVE,
            5e-324,
            1e16,
            123_456_789.123_456_78,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for v in values {
            let s = fmt_f64(v);
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v} -> {s}");
        }
        assert!(fmt_f64(f64::NAN).parse::<f64>().unwrap().is_nan());
        assert_eq!(fmt_f64(0.5), "0.5");
        assert_eq!(fmt_f64(1e300), "1e300");
        assert_eq!(fmt_f64(1.5e-7), "1.5e-7");
    }

    #[test]
    fn field_data_lengths() {
        let v = [[0.0f32; 3]; 4];
        assert_eq!(FieldData::Vec3(&v).len(), 4);
        assert_eq!(FieldData::Vec3(&v).components(), 3);
        assert_eq!(FieldData::U32(&[]).len(), 0);
        assert!(FieldData::I32(&[]).is_empty());
        assert_eq!(FieldData::F32(&[1.0]).components(), 1);
    }
}
