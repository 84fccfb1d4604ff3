//! The ParaView time series index (`particles.pvd`): a Collection of
//! `(timestep, file)` pairs, rewritten whole (atomically) on every addition.

use std::io;
use std::path::{Path, PathBuf};

use crate::io::snapshot::xml::{escape, parse_document};
use crate::io::snapshot::{fmt_f64, write_atomic, SnapshotError};

/// Keeps the list of snapshots of a run and rewrites the `.pvd` file on each
/// [`PvdWriter::add`]. Entries keep the order in which they were added.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdWriter {
    /// A writer for `path` with no entry yet. Nothing is written until the
    /// first [`add`](PvdWriter::add).
    pub fn new(path: PathBuf) -> Self {
        PvdWriter {
            path,
            entries: Vec::new(),
        }
    }

    /// Appends `(time, relative_file)` and rewrites the whole file. The file
    /// name is relative to the `.pvd` file's folder, e.g.
    /// `particles/particles_000012.vtp`. A non-finite time or an empty name is
    /// refused (`InvalidInput`). When the write fails the entry is dropped
    /// again, so the list matches what is on disk.
    pub fn add(&mut self, time: f64, relative_file: &str) -> io::Result<()> {
        if !time.is_finite() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("time {time} of '{relative_file}' is not finite"),
            ));
        }
        if relative_file.is_empty() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "empty file name for a .pvd entry",
            ));
        }
        self.entries.push((time, relative_file.to_string()));
        let doc = pvd_document(&self.entries);
        if let Err(e) = write_atomic(&self.path, doc.as_bytes()) {
            self.entries.pop();
            return Err(e);
        }
        Ok(())
    }

    /// A writer that continues from `entries` (a resumed run's), written at once.
    pub fn resume(path: PathBuf, entries: Vec<(f64, String)>) -> io::Result<Self> {
        let w = PvdWriter { path, entries };
        write_atomic(&w.path, pvd_document(&w.entries).as_bytes())?;
        Ok(w)
    }

    /// The entries written so far, in order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// The `.pvd` file this writer maintains.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The `.pvd` document listing `entries`.
pub fn pvd_document(entries: &[(f64, String)]) -> String {
    let mut out = String::with_capacity(200 + entries.len() * 100);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n");
    out.push_str("  <Collection>\n");
    for (t, file) in entries {
        out.push_str("    <DataSet timestep=\"");
        out.push_str(&fmt_f64(*t));
        out.push_str("\" group=\"\" part=\"0\" file=\"");
        out.push_str(&escape(file));
        out.push_str("\"/>\n");
    }
    out.push_str("  </Collection>\n");
    out.push_str("</VTKFile>\n");
    out
}

/// Parses `.pvd` bytes: the `(timestep, file)` pairs in document order.
pub fn parse_pvd(bytes: &[u8]) -> Result<Vec<(f64, String)>, SnapshotError> {
    let fmt = SnapshotError::Format;
    let src = std::str::from_utf8(bytes).map_err(|e| fmt(format!("not UTF-8: {e}")))?;
    let root = parse_document(src)?;
    if root.name != "VTKFile" || root.attr("type") != Some("Collection") {
        return Err(fmt("not a VTKFile of type=\"Collection\"".to_string()));
    }
    let coll = root.single_child("Collection")?;
    let mut out = Vec::new();
    for ds in &coll.children {
        if ds.name != "DataSet" {
            return Err(fmt(format!("unexpected <{}> in <Collection>", ds.name)));
        }
        let t = ds.required_attr("timestep")?;
        let time: f64 = t
            .trim()
            .parse()
            .map_err(|_| fmt(format!("bad timestep '{t}'")))?;
        let file = ds.required_attr("file")?;
        out.push((time, file.to_string()));
    }
    Ok(out)
}

/// Reads a `.pvd` file written by [`PvdWriter`].
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, String)>, SnapshotError> {
    let bytes = std::fs::read(path)?;
    parse_pvd(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::snapshot::snapshot_name;
    use crate::io::snapshot::test_util::{list_dir, scratch_dir};

    #[test]
    fn round_trip_three_entries() {
        let dir = scratch_dir("pvd-roundtrip");
        let path = dir.join("particles.pvd");
        let mut w = PvdWriter::new(path.clone());
        assert!(!path.exists());
        let times = [0.0, 1.234_567_890_123_456_7e-5, 0.1 + 0.2];
        for (i, &t) in times.iter().enumerate() {
            w.add(t, &format!("particles/{}", snapshot_name(i)))
                .unwrap();
            assert_eq!(read_pvd(&path).unwrap().len(), i + 1);
        }
        assert_eq!(w.entries().len(), 3);
        let back = read_pvd(&path).unwrap();
        assert_eq!(back.len(), 3);
        for ((t, f), (bt, bf)) in w.entries().iter().zip(&back) {
            assert_eq!(t.to_bits(), bt.to_bits());
            assert_eq!(f, bf);
        }
        assert_eq!(back[2].1, "particles/particles_000002.vtp");
        assert_eq!(list_dir(&dir), vec!["particles.pvd"]);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("<?xml version=\"1.0\"?>"));
        assert!(text.contains("<VTKFile type=\"Collection\""));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn odd_names_and_bad_times() {
        let dir = scratch_dir("pvd-odd");
        let mut w = PvdWriter::new(dir.join("sub").join("x.pvd"));
        w.add(1e300, "a & <b> \"c\".vtp").unwrap();
        assert!(w.add(f64::NAN, "n.vtp").is_err());
        assert!(w.add(f64::INFINITY, "i.vtp").is_err());
        assert!(w.add(1.0, "").is_err());
        assert_eq!(w.entries().len(), 1);
        let back = read_pvd(w.path()).unwrap();
        assert_eq!(back, vec![(1e300, "a & <b> \"c\".vtp".to_string())]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn failed_write_drops_the_entry() {
        let dir = scratch_dir("pvd-fail");
        let path = dir.join("blocked.pvd");
        std::fs::create_dir_all(path.join("inside")).unwrap();
        let mut w = PvdWriter::new(path);
        assert!(w.add(0.0, "a.vtp").is_err());
        assert!(w.entries().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn empty_and_malformed_documents() {
        assert_eq!(parse_pvd(pvd_document(&[]).as_bytes()).unwrap(), vec![]);
        let doc = pvd_document(&[(0.5, "a.vtp".into()), (1.5, "b.vtp".into())]);
        let half = &doc.as_bytes()[..doc.len() / 2];
        assert!(parse_pvd(half).is_err());
        assert!(parse_pvd(doc.replace("0.5", "zero").as_bytes()).is_err());
        assert!(parse_pvd(doc.replace("Collection\"", "PolyData\"").as_bytes()).is_err());
        assert!(parse_pvd(doc.replace(" file=\"a.vtp\"", "").as_bytes()).is_err());
    }
}
