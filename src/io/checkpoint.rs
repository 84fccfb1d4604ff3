//! Checkpoints: the whole state of a run in one file, `checkpoint.bin` in its output folder, from which
//! `splat resume` continues it bit for bit.
//!
//! A checkpoint holds every GPU storage buffer of the engine, raw (the uniforms follow from the scene, which the
//! checkpoint carries as TOML), the simulation's host bookkeeping ([`SimBookkeeping`]) and the run loop's
//! ([`RunProgress`]: output counters, the splat tracker, the energy ledger's figures, the rows of
//! `diagnostics.csv` and `particles.pvd`). It is written whole or not at all (temporary file + rename), so a kill
//! at any moment leaves the previous checkpoint or the new one.
//!
//! The file is an 8-byte magic, a little-endian u32 format version, the [`Checkpoint`] in postcard (serde's
//! compact binary form; f64 and f32 values keep their bits, NaN and infinities included), then a little-endian
//! CRC-32 of everything before it. A file of another format version, cut short, or with any byte changed is
//! refused with the reason; none is misread.
//!
//! The checkpoint carries its scene's identity ([`scene_identity`]); `splat resume` refuses a checkpoint whose
//! identity differs from that of the run folder's `scene.toml`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::analysis::records::{Conservation, Dissipation};
use crate::sim::{SimBookkeeping, Totals};

/// The checkpoint's file name in the output folder.
pub const FILE: &str = "checkpoint.bin";
/// First bytes of a checkpoint file.
const MAGIC: &[u8; 8] = b"SPLATCKP";
/// Format version: bumped whenever [`Checkpoint`] changes shape, so that an old file is refused by name, not
/// misread.
pub const VERSION: u32 = 4;
/// Bytes before the body: the magic and the format version.
const HEADER_BYTES: usize = MAGIC.len() + 4;
/// Bytes of the trailing CRC-32.
const CHECKSUM_BYTES: usize = 4;

/// The identity of a scene: the CRC-32 of its resolved TOML (as the run folder's `scene.toml` holds it) with
/// `run.t_end` left out, since `splat resume --t-end` extends a run without making it another; 8 hex digits.
pub fn scene_identity(scene: &crate::scene::Scene) -> String {
    let mut s = scene.clone();
    s.run.t_end = 0.0;
    format!("{:08x}", crc32fast::hash(s.to_toml_string().as_bytes()))
}

pub use crate::analysis::tracker::TrackerState;

/// Where the run loop stands: everything besides the simulation that the next batch's decisions read.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunProgress {
    /// Index of the next regular output time (k x output interval).
    pub k: u64,
    /// Output times after the first contact still to come, s.
    pub after_contact: Vec<f64>,
    pub contact_scheduled: bool,
    /// The end time in force (a stop condition may have lowered `run.t_end`), s.
    pub t_end: f64,
    pub next_analysis: f64,
    pub spread_radius: f64,
    /// The stop time of the output interval under way when the checkpoint was written between outputs (an
    /// interrupted run), s; None at an output.
    pub pending_stop: Option<f64>,
    /// Simulated time of the next periodic checkpoint, s.
    pub next_checkpoint: f64,
    pub warnings: Vec<String>,
    pub stop_reason: String,
    /// Outputs written (the next output's index).
    pub outputs: usize,
    pub steps: u64,
    pub steps_encoded: u64,
    pub t_end_s: f64,
    pub conservation: Conservation,
    pub dissipation: Dissipation,
    pub final_totals: Totals,
    pub tracker: Option<TrackerState>,
    /// `particles.pvd`'s entries: (time, file).
    pub pvd: Vec<(f64, String)>,
    /// `surface.pvd`'s entries, when the surfaces are written.
    pub surface_pvd: Vec<(f64, String)>,
    /// The surface reconstructions so far.
    pub surface: Option<crate::analysis::records::SurfaceStats>,
    /// `diagnostics.csv`'s rows, formatted.
    pub csv_rows: Vec<String>,
    /// Wall time of the run's earlier segments (before the resumes), s: all of it, and the stepping's.
    pub wall_s: f64,
    pub sim_wall_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The scene the run was started with (`scene.toml`), TOML.
    pub scene_toml: String,
    /// [`scene_identity`] of that scene.
    pub scene_id: String,
    pub particles: usize,
    pub sim: SimBookkeeping,
    pub progress: RunProgress,
    /// Every GPU storage buffer, raw, by name ([`crate::gpu::Engine::dump_buffers`]).
    pub buffers: Vec<(String, Vec<u8>)>,
}

impl Checkpoint {
    /// Bytes of GPU state the checkpoint holds.
    pub fn gpu_bytes(&self) -> usize {
        self.buffers.iter().map(|(_, b)| b.len()).sum()
    }
}

/// Writes `cp` to `path` whole or not at all.
pub fn write(path: &Path, cp: &Checkpoint) -> Result<(), String> {
    let bytes = encode(cp).map_err(|e| format!("encoding {}: {e}", path.display()))?;
    crate::io::snapshot::write_atomic(path, &bytes)
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The bytes of a checkpoint file holding `cp`.
pub fn encode(cp: &Checkpoint) -> Result<Vec<u8>, String> {
    let body = postcard::to_stdvec(cp).map_err(|e| e.to_string())?;
    let mut bytes = Vec::with_capacity(HEADER_BYTES + body.len() + CHECKSUM_BYTES);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&body);
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    Ok(bytes)
}

/// Reads a checkpoint; the error names the file and what is wrong with it.
pub fn read(path: &Path) -> Result<Checkpoint, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// The checkpoint in `bytes` (a checkpoint file's contents), or why they are not one.
pub fn decode(bytes: &[u8]) -> Result<Checkpoint, String> {
    if bytes.len() < HEADER_BYTES || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a splat checkpoint (empty, or no checkpoint header)".into());
    }
    let v = &bytes[MAGIC.len()..HEADER_BYTES];
    let version = u32::from_le_bytes([v[0], v[1], v[2], v[3]]);
    if version != VERSION {
        return Err(format!(
            "a checkpoint of format {version}; this splat reads format {VERSION} only (rerun the run, or resume \
             it with the splat that wrote it)"
        ));
    }
    if bytes.len() < HEADER_BYTES + CHECKSUM_BYTES {
        return Err("truncated: no checksum".into());
    }
    let (data, tail) = bytes.split_at(bytes.len() - CHECKSUM_BYTES);
    let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    let actual = crc32fast::hash(data);
    if stored != actual {
        return Err(format!(
            "damaged or truncated: its checksum is {stored:08x}, its contents give {actual:08x}"
        ));
    }
    let (cp, rest): (Checkpoint, _) = postcard::take_from_bytes(&data[HEADER_BYTES..])
        .map_err(|e| format!("damaged: its contents do not decode ({e})"))?;
    if !rest.is_empty() {
        return Err(format!("damaged: {} bytes past its contents", rest.len()));
    }
    Ok(cp)
}
