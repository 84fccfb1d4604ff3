//! ParaView PolyData (`.vtp`) writer for particle snapshots, and a minimal
//! reader of the same format for tests and tools.
//!
//! Layout written (inline base64 "binary" arrays, `header_type="UInt64"`):
//!
//! ```text
//! <?xml version="1.0"?>
//! <VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">
//!   <PolyData>
//!     <FieldData>  TIME (Float64), CYCLE (Int64)  </FieldData>
//!     <Piece NumberOfPoints="n" NumberOfVerts="n" ...>
//!       <PointData>  one DataArray per field  </PointData>
//!       <Points>  Float32 x3  </Points>
//!       <Verts>  connectivity 0..n, offsets 1..=n (Int64)  </Verts>
//!       (a surface mesh instead: NumberOfVerts="0" NumberOfPolys="m" and
//!       <Polys> connectivity 3 per triangle, offsets 3, 6, ..., 3m </Polys>)
//!     </Piece>
//!   </PolyData>
//! </VTKFile>
//! ```
//!
//! Each binary DataArray holds ONE base64 block: an 8-byte little-endian byte
//! count followed by the raw little-endian values.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use base64::engine::general_purpose::STANDARD;
use base64::Engine as _;

use crate::io::snapshot::xml::{escape, parse_document, Element};
use crate::io::snapshot::{write_atomic, FieldData, Snapshot, SnapshotError};

/// One PointData array as read back.
#[derive(Debug, Clone, PartialEq)]
pub enum ArrayData {
    /// `Float32` with `components` values per point (flattened).
    F32 {
        components: usize,
        values: Vec<f32>,
    },
    I32(Vec<i32>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    F64(Vec<f64>),
}

impl ArrayData {
    /// Number of scalar values (tuples times components).
    pub fn len(&self) -> usize {
        match self {
            ArrayData::F32 { values, .. } => values.len(),
            ArrayData::I32(v) => v.len(),
            ArrayData::U32(v) => v.len(),
            ArrayData::I64(v) => v.len(),
            ArrayData::F64(v) => v.len(),
        }
    }

    /// True when the array holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Values per tuple (only `F32` arrays can have more than one).
    pub fn components(&self) -> usize {
        match self {
            ArrayData::F32 { components, .. } => *components,
            _ => 1,
        }
    }
}

/// What [`read_vtp`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct VtpData {
    /// The `TIME` FieldData value, when present.
    pub time: Option<f64>,
    /// The `CYCLE` FieldData value (time step), when present.
    pub cycle: Option<i64>,
    /// Particle positions.
    pub points: Vec<[f32; 3]>,
    /// Every PointData array, by name.
    pub arrays: BTreeMap<String, ArrayData>,
    /// The Polys cells when every one is a triangle (a surface mesh); empty for particles.
    pub triangles: Vec<[u32; 3]>,
}

/// A scalar type that can be stored in a DataArray.
trait Scalar: Copy + std::str::FromStr {
    const SIZE: usize;
    const VTK: &'static str;
    fn put_le(self, out: &mut Vec<u8>);
    /// `b` has exactly `SIZE` bytes.
    fn get_le(b: &[u8]) -> Self;
}

macro_rules! scalar {
    ($t:ty, $n:expr, $vtk:expr) => {
        impl Scalar for $t {
            const SIZE: usize = $n;
            const VTK: &'static str = $vtk;
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get_le(b: &[u8]) -> Self {
                let mut a = [0u8; $n];
                a.copy_from_slice(b);
                <$t>::from_le_bytes(a)
            }
        }
    };
}
scalar!(f32, 4, "Float32");
scalar!(f64, 8, "Float64");
scalar!(i32, 4, "Int32");
scalar!(u32, 4, "UInt32");
scalar!(i64, 8, "Int64");
scalar!(u64, 8, "UInt64");

/// Appends the base64 block (8-byte byte count + little-endian values).
fn push_block<T: Scalar>(out: &mut String, len: usize, values: impl Iterator<Item = T>) {
    let nbytes = len * T::SIZE;
    let mut raw = Vec::with_capacity(8 + nbytes);
    raw.extend_from_slice(&(nbytes as u64).to_le_bytes());
    for v in values {
        v.put_le(&mut raw);
    }
    debug_assert_eq!(raw.len(), 8 + nbytes);
    STANDARD.encode_string(&raw, out);
}

/// Appends a cell array `<tag>` (Verts or Polys): its connectivity and offsets, each as (count, values).
fn push_cells(
    out: &mut String,
    tag: &str,
    connectivity: (usize, impl Iterator<Item = i64>),
    offsets: (usize, impl Iterator<Item = i64>),
) {
    let ind = "        ";
    let _ = writeln!(out, "      <{tag}>");
    let _ = write!(
        out,
        "{ind}<DataArray type=\"Int64\" Name=\"connectivity\" format=\"binary\">"
    );
    push_block(out, connectivity.0, connectivity.1);
    out.push_str("</DataArray>\n");
    let _ = write!(
        out,
        "{ind}<DataArray type=\"Int64\" Name=\"offsets\" format=\"binary\">"
    );
    push_block(out, offsets.0, offsets.1);
    out.push_str("</DataArray>\n");
    let _ = writeln!(out, "      </{tag}>");
}

/// Appends one complete `<DataArray>` line.
fn push_array<T: Scalar>(
    out: &mut String,
    indent: &str,
    name: &str,
    components: usize,
    extra: &str,
    values: &[T],
) {
    let _ = write!(
        out,
        "{indent}<DataArray type=\"{}\" Name=\"{}\"",
        T::VTK,
        escape(name)
    );
    if components != 1 {
        let _ = write!(out, " NumberOfComponents=\"{components}\"");
    }
    let _ = write!(out, "{extra} format=\"binary\">");
    push_block(out, values.len(), values.iter().copied());
    out.push_str("</DataArray>\n");
}

fn validate(snap: &Snapshot) -> Result<(), SnapshotError> {
    let n = snap.positions.len();
    let mut seen = BTreeSet::new();
    for f in &snap.fields {
        if f.name.is_empty() {
            return Err(SnapshotError::Format("a field has an empty name".into()));
        }
        if !seen.insert(f.name) {
            return Err(SnapshotError::Format(format!(
                "field '{}' appears twice",
                f.name
            )));
        }
        if f.data.len() != n {
            return Err(SnapshotError::Length {
                field: f.name.to_string(),
                expected: n,
                got: f.data.len(),
            });
        }
    }
    if let Some(t) = snap.triangles {
        if t.iter().flatten().any(|&i| i as usize >= n) {
            return Err(SnapshotError::Format(
                "a triangle refers to a missing point".into(),
            ));
        }
    }
    Ok(())
}

/// The complete `.vtp` document for `snap`, as written by [`write_vtp`].
pub fn encode_vtp(snap: &Snapshot) -> Result<String, SnapshotError> {
    validate(snap)?;
    let n = snap.positions.len();
    let payload: usize = snap
        .fields
        .iter()
        .map(|f| f.data.len() * f.data.components() * 4)
        .sum::<usize>()
        + n * (12 + 16);
    let mut out = String::with_capacity(1024 + payload / 3 * 4 + 200 * snap.fields.len());

    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    out.push_str("  <PolyData>\n");
    out.push_str("    <FieldData>\n");
    let tuples1 = " NumberOfTuples=\"1\"";
    push_array(&mut out, "      ", "TIME", 1, tuples1, &[snap.time]);
    let cycle = i64::try_from(snap.step).unwrap_or(i64::MAX);
    push_array(&mut out, "      ", "CYCLE", 1, tuples1, &[cycle]);
    out.push_str("    </FieldData>\n");
    let (nverts, npolys) = match snap.triangles {
        None => (n, 0),
        Some(t) => (0, t.len()),
    };
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{nverts}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{npolys}\">"
    );

    out.push_str("      <PointData>\n");
    let ind = "        ";
    for f in &snap.fields {
        match f.data {
            FieldData::F32(v) => push_array(&mut out, ind, f.name, 1, "", v),
            FieldData::Vec3(v) => push_array(&mut out, ind, f.name, 3, "", v.as_flattened()),
            FieldData::I32(v) => push_array(&mut out, ind, f.name, 1, "", v),
            FieldData::U32(v) => push_array(&mut out, ind, f.name, 1, "", v),
        }
    }
    out.push_str("      </PointData>\n");

    out.push_str("      <Points>\n");
    push_array(
        &mut out,
        ind,
        "Points",
        3,
        "",
        snap.positions.as_flattened(),
    );
    out.push_str("      </Points>\n");

    match snap.triangles {
        None => push_cells(
            &mut out,
            "Verts",
            (n, (0..n).map(|i| i as i64)),
            (n, (1..=n).map(|i| i as i64)),
        ),
        Some(t) => push_cells(
            &mut out,
            "Polys",
            (3 * t.len(), t.as_flattened().iter().map(|&i| i64::from(i))),
            (t.len(), (1..=t.len()).map(|k| 3 * k as i64)),
        ),
    }

    out.push_str("    </Piece>\n");
    out.push_str("  </PolyData>\n");
    out.push_str("</VTKFile>\n");
    Ok(out)
}

/// Writes `snap` as a ParaView PolyData file, atomically (see
/// [`write_atomic`]). Every field must have one tuple per position, else
/// [`SnapshotError::Length`] names the field and nothing is written.
pub fn write_vtp(path: &Path, snap: &Snapshot) -> Result<(), SnapshotError> {
    let doc = encode_vtp(snap)?;
    write_atomic(path, doc.as_bytes())?;
    Ok(())
}

// ---------------------------------------------------------------- reader

fn fmt_err(msg: String) -> SnapshotError {
    SnapshotError::Format(msg)
}

#[derive(Clone, Copy)]
enum HeaderType {
    U32,
    U64,
}

/// A decoded DataArray.
struct Decoded {
    name: String,
    data: ArrayData,
}

fn decode_values<T: Scalar>(
    el: &Element,
    name: &str,
    header: HeaderType,
) -> Result<Vec<T>, SnapshotError> {
    let format = el.attr("format").unwrap_or("ascii");
    match format {
        "ascii" => el
            .text
            .split_ascii_whitespace()
            .map(|tok| {
                tok.parse::<T>()
                    .map_err(|_| fmt_err(format!("array '{name}': bad {} value '{tok}'", T::VTK)))
            })
            .collect(),
        "binary" => {
            let text: Vec<u8> = el
                .text
                .bytes()
                .filter(|b| !b.is_ascii_whitespace())
                .collect();
            let raw = STANDARD
                .decode(&text)
                .map_err(|e| fmt_err(format!("array '{name}': bad base64: {e}")))?;
            let (hs, count) = match header {
                HeaderType::U32 if raw.len() >= 4 => (4, u64::from(u32::get_le(&raw[..4]))),
                HeaderType::U64 if raw.len() >= 8 => (8, u64::get_le(&raw[..8])),
                _ => {
                    return Err(fmt_err(format!(
                        "array '{name}': binary block shorter than its header"
                    )))
                }
            };
            let body = &raw[hs..];
            if count != body.len() as u64 {
                return Err(fmt_err(format!(
                    "array '{name}': header says {count} bytes, block holds {}",
                    body.len()
                )));
            }
            if body.len() % T::SIZE != 0 {
                return Err(fmt_err(format!(
                    "array '{name}': {} bytes is not a whole number of {} values",
                    body.len(),
                    T::VTK
                )));
            }
            Ok(body.chunks_exact(T::SIZE).map(T::get_le).collect())
        }
        other => Err(fmt_err(format!(
            "array '{name}': format=\"{other}\" is not supported"
        ))),
    }
}

fn decode_array(el: &Element, header: HeaderType) -> Result<Decoded, SnapshotError> {
    if el.name != "DataArray" {
        return Err(fmt_err(format!("unexpected <{}>", el.name)));
    }
    let name = el.attr("Name").unwrap_or("").to_string();
    let components = match el.attr("NumberOfComponents") {
        None => 1,
        Some(s) => s
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|&c| c >= 1)
            .ok_or_else(|| fmt_err(format!("array '{name}': bad NumberOfComponents '{s}'")))?,
    };
    let ty = el.required_attr("type")?;
    if components != 1 && ty != "Float32" {
        return Err(fmt_err(format!(
            "array '{name}': only Float32 arrays may have several components"
        )));
    }
    let data = match ty {
        "Float32" => ArrayData::F32 {
            components,
            values: decode_values::<f32>(el, &name, header)?,
        },
        "Float64" => ArrayData::F64(decode_values::<f64>(el, &name, header)?),
        "Int32" => ArrayData::I32(decode_values::<i32>(el, &name, header)?),
        "UInt32" => ArrayData::U32(decode_values::<u32>(el, &name, header)?),
        "Int64" => ArrayData::I64(decode_values::<i64>(el, &name, header)?),
        other => {
            return Err(fmt_err(format!(
                "array '{name}': type \"{other}\" is not supported"
            )))
        }
    };
    if data.len() % components != 0 {
        return Err(fmt_err(format!(
            "array '{name}': {} values is not a whole number of {components}-tuples",
            data.len()
        )));
    }
    Ok(Decoded { name, data })
}

fn check_tuples(d: &Decoded, n: usize) -> Result<(), SnapshotError> {
    let expected = n
        .checked_mul(d.data.components())
        .ok_or_else(|| fmt_err(format!("NumberOfPoints {n} is too large")))?;
    if d.data.len() != expected {
        return Err(fmt_err(format!(
            "array '{}' has {} values, expected {expected} ({n} points x {})",
            d.name,
            d.data.len(),
            d.data.components()
        )));
    }
    Ok(())
}

fn parse_count(el: &Element, key: &str) -> Result<usize, SnapshotError> {
    let s = el.required_attr(key)?;
    s.trim()
        .parse::<usize>()
        .map_err(|_| fmt_err(format!("<{}> has a bad {key} '{s}'", el.name)))
}

fn integers(d: Decoded) -> Result<Vec<i64>, SnapshotError> {
    match d.data {
        ArrayData::I64(v) => Ok(v),
        ArrayData::I32(v) => Ok(v.into_iter().map(i64::from).collect()),
        ArrayData::U32(v) => Ok(v.into_iter().map(i64::from).collect()),
        _ => Err(fmt_err(format!("array '{}' must hold integers", d.name))),
    }
}

/// Checks a cell array (`tag` = "Verts" or "Polys"): one offset per cell, offsets rising to the connectivity
/// length, every index a valid point. Returns (connectivity, offsets).
fn check_cells(
    piece: &Element,
    tag: &str,
    n: usize,
    header: HeaderType,
) -> Result<(Vec<i64>, Vec<i64>), SnapshotError> {
    let count_attr = format!("NumberOf{tag}");
    let nverts = match piece.attr(&count_attr) {
        None => 0,
        Some(_) => parse_count(piece, &count_attr)?,
    };
    let Some(verts) = piece.children_named(tag).next() else {
        if nverts != 0 {
            return Err(fmt_err(format!(
                "{count_attr} is {nverts} but <{tag}> is missing"
            )));
        }
        return Ok((Vec::new(), Vec::new()));
    };
    if piece.children_named(tag).count() > 1 {
        return Err(fmt_err(format!("several <{tag}>")));
    }
    let mut conn = None;
    let mut offs = None;
    for el in &verts.children {
        let d = decode_array(el, header)?;
        match d.name.as_str() {
            "connectivity" => conn = Some(integers(d)?),
            "offsets" => offs = Some(integers(d)?),
            _ => {}
        }
    }
    let (Some(conn), Some(offs)) = (conn, offs) else {
        return Err(fmt_err(format!("<{tag}> lacks connectivity or offsets")));
    };
    if offs.len() != nverts {
        return Err(fmt_err(format!(
            "{count_attr} is {nverts} but there are {} offsets",
            offs.len()
        )));
    }
    let mut prev = 0i64;
    for &o in &offs {
        if o < prev {
            return Err(fmt_err(format!("{tag} offsets decrease")));
        }
        prev = o;
    }
    if usize::try_from(prev).ok() != Some(conn.len()) {
        return Err(fmt_err(format!(
            "last {tag} offset is {prev} but connectivity has {} entries",
            conn.len()
        )));
    }
    let limit = i64::try_from(n).unwrap_or(i64::MAX);
    if conn.iter().any(|&c| c < 0 || c >= limit) {
        return Err(fmt_err(format!(
            "{tag} connectivity refers to a missing point"
        )));
    }
    Ok((conn, offs))
}

/// Parses `.vtp` bytes in the layout [`write_vtp`] produces, with arrays in
/// `format="binary"` (one base64 block, UInt32 or UInt64 header) or
/// `format="ascii"`. Appended data and compression are not supported.
pub fn parse_vtp(bytes: &[u8]) -> Result<VtpData, SnapshotError> {
    let src = std::str::from_utf8(bytes).map_err(|e| fmt_err(format!("not UTF-8: {e}")))?;
    let root = parse_document(src)?;
    if root.name != "VTKFile" {
        return Err(fmt_err(format!(
            "root element is <{}>, not <VTKFile>",
            root.name
        )));
    }
    match root.attr("type") {
        Some("PolyData") => {}
        other => {
            return Err(fmt_err(format!(
                "VTKFile type is {other:?}, expected \"PolyData\""
            )))
        }
    }
    match root.attr("byte_order") {
        None | Some("LittleEndian") => {}
        Some(o) => return Err(fmt_err(format!("byte_order \"{o}\" is not supported"))),
    }
    if let Some(c) = root.attr("compressor") {
        return Err(fmt_err(format!("compressor \"{c}\" is not supported")));
    }
    let header = match root.attr("header_type") {
        None | Some("UInt32") => HeaderType::U32,
        Some("UInt64") => HeaderType::U64,
        Some(h) => return Err(fmt_err(format!("header_type \"{h}\" is not supported"))),
    };
    if root.children_named("AppendedData").next().is_some() {
        return Err(fmt_err("AppendedData is not supported".into()));
    }
    let poly = root.single_child("PolyData")?;

    let mut time = None;
    let mut cycle = None;
    for fd in poly.children_named("FieldData") {
        for el in &fd.children {
            let d = decode_array(el, header)?;
            if let Some(t) = el.attr("NumberOfTuples") {
                let t: usize = t
                    .trim()
                    .parse()
                    .map_err(|_| fmt_err(format!("array '{}': bad NumberOfTuples", d.name)))?;
                if t != d.data.len() {
                    return Err(fmt_err(format!(
                        "array '{}' has {} values, NumberOfTuples says {t}",
                        d.name,
                        d.data.len()
                    )));
                }
            }
            match (d.name.as_str(), &d.data) {
                ("TIME", ArrayData::F64(v)) if !v.is_empty() => time = Some(v[0]),
                ("TIME", ArrayData::F32 { values, .. }) if !values.is_empty() => {
                    time = Some(f64::from(values[0]))
                }
                ("CYCLE", ArrayData::I64(v)) if !v.is_empty() => cycle = Some(v[0]),
                ("CYCLE", ArrayData::I32(v)) if !v.is_empty() => cycle = Some(i64::from(v[0])),
                ("TIME" | "CYCLE", _) => {
                    return Err(fmt_err(format!(
                        "FieldData {} is empty or mistyped",
                        d.name
                    )))
                }
                _ => {}
            }
        }
    }

    let piece = poly.single_child("Piece")?;
    let n = parse_count(piece, "NumberOfPoints")?;

    let points_el = piece.single_child("Points")?;
    let [pa] = points_el.children.as_slice() else {
        return Err(fmt_err("<Points> must hold exactly one DataArray".into()));
    };
    let pts = decode_array(pa, header)?;
    check_tuples(&pts, n)?;
    let points = match pts.data {
        ArrayData::F32 {
            components: 3,
            values,
        } => values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        _ => return Err(fmt_err("Points must be Float32 with 3 components".into())),
    };

    let mut arrays = BTreeMap::new();
    if piece.children_named("PointData").count() > 1 {
        return Err(fmt_err("several <PointData>".into()));
    }
    if let Some(pd) = piece.children_named("PointData").next() {
        for el in &pd.children {
            let d = decode_array(el, header)?;
            if d.name.is_empty() {
                return Err(fmt_err("a PointData array has no Name".into()));
            }
            check_tuples(&d, n)?;
            if arrays.contains_key(&d.name) {
                return Err(fmt_err(format!(
                    "PointData array '{}' appears twice",
                    d.name
                )));
            }
            arrays.insert(d.name, d.data);
        }
    }

    check_cells(piece, "Verts", n, header)?;
    let (conn, offs) = check_cells(piece, "Polys", n, header)?;
    let all_triangles = offs
        .iter()
        .enumerate()
        .all(|(k, &o)| o == 3 * (k as i64 + 1));
    let triangles = if all_triangles {
        conn.chunks_exact(3)
            .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
            .collect()
    } else {
        Vec::new()
    };

    Ok(VtpData {
        time,
        cycle,
        points,
        arrays,
        triangles,
    })
}

/// Reads a `.vtp` file written by [`write_vtp`] (or an ASCII equivalent).
pub fn read_vtp(path: &Path) -> Result<VtpData, SnapshotError> {
    let bytes = std::fs::read(path)?;
    parse_vtp(&bytes)
}

#[cfg(test)]
mod tests;
