use super::*;
use crate::io::snapshot::test_util::{list_dir, scratch_dir};
use crate::io::snapshot::Field;

struct Sample {
    pos: Vec<[f32; 3]>,
    temp: Vec<f32>,
    vel: Vec<[f32; 3]>,
    phase: Vec<i32>,
    id: Vec<u32>,
}

fn sample() -> Sample {
    let n = 37;
    let pos: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let x = i as f32;
            [x * 0.1, -x * 1e-3, (x * 0.37).sin()]
        })
        .collect();
    let mut temp: Vec<f32> = (0..n).map(|i| 1500.0 + i as f32 * 0.123_456_7).collect();
    temp[0] = -0.0;
    temp[1] = f32::MIN_POSITIVE / 8.0; // subnormal
    temp[2] = f32::MAX;
    temp[3] = f32::INFINITY;
    let vel: Vec<[f32; 3]> = (0..n)
        .map(|i| [i as f32, 1.0 / (i as f32 + 1.0), -3.25])
        .collect();
    let phase: Vec<i32> = (0..n).map(|i| i as i32 - 18).collect();
    let mut id: Vec<u32> = (0..n as u32).map(|i| i * 1_000_003).collect();
    id[n - 1] = u32::MAX;
    Sample {
        pos,
        temp,
        vel,
        phase,
        id,
    }
}

fn bits3(v: &[[f32; 3]]) -> Vec<u32> {
    v.iter().flatten().map(|x| x.to_bits()).collect()
}

#[test]
fn round_trip_is_bit_exact() {
    let dir = scratch_dir("vtp-roundtrip");
    let Sample {
        pos,
        temp,
        vel,
        phase,
        id,
    } = sample();
    let snap = Snapshot {
        time: 1.234_567_890_123e-4,
        step: 987_654,
        positions: &pos,
        triangles: None,
        fields: vec![
            Field {
                name: "temperature",
                data: FieldData::F32(&temp),
            },
            Field {
                name: "velocity",
                data: FieldData::Vec3(&vel),
            },
            Field {
                name: "phase",
                data: FieldData::I32(&phase),
            },
            Field {
                name: "id",
                data: FieldData::U32(&id),
            },
        ],
    };
    let path = dir.join("particles").join("particles_000003.vtp");
    write_vtp(&path, &snap).unwrap();
    assert_eq!(
        list_dir(&dir.join("particles")),
        vec!["particles_000003.vtp"]
    );

    let back = read_vtp(&path).unwrap();
    assert_eq!(back.time.unwrap().to_bits(), snap.time.to_bits());
    assert_eq!(back.cycle, Some(987_654));
    assert_eq!(bits3(&back.points), bits3(&pos));
    assert_eq!(back.arrays.len(), 4);
    match &back.arrays["temperature"] {
        ArrayData::F32 {
            components: 1,
            values,
        } => {
            let a: Vec<u32> = values.iter().map(|x| x.to_bits()).collect();
            let b: Vec<u32> = temp.iter().map(|x| x.to_bits()).collect();
            assert_eq!(a, b);
        }
        other => panic!("temperature read as {other:?}"),
    }
    match &back.arrays["velocity"] {
        ArrayData::F32 {
            components: 3,
            values,
        } => {
            let a: Vec<u32> = values.iter().map(|x| x.to_bits()).collect();
            assert_eq!(a, bits3(&vel));
        }
        other => panic!("velocity read as {other:?}"),
    }
    assert_eq!(back.arrays["phase"], ArrayData::I32(phase.clone()));
    assert_eq!(back.arrays["id"], ArrayData::U32(id.clone()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn header_text() {
    let pos = [[1.0f32, 2.0, 3.0]];
    let doc = encode_vtp(&Snapshot::new(0.5, 7, &pos)).unwrap();
    assert!(doc.starts_with("<?xml version=\"1.0\"?>"));
    assert!(doc.contains(
            "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        ));
    assert!(doc.contains("Name=\"TIME\""));
    assert!(doc.contains("Name=\"CYCLE\""));
    assert!(doc.contains("<Verts>"));
}

#[test]
fn binary_block_layout() {
    // One point: the Points block is 8-byte count (12) + 3 floats.
    let pos = [[1.0f32, 2.0, 3.0]];
    let doc = encode_vtp(&Snapshot::new(0.0, 0, &pos)).unwrap();
    let start = doc.find("Name=\"Points\"").unwrap();
    let open = start + doc[start..].find('>').unwrap() + 1;
    let close = open + doc[open..].find('<').unwrap();
    let raw = STANDARD.decode(&doc[open..close]).unwrap();
    let mut expected = 12u64.to_le_bytes().to_vec();
    for v in [1.0f32, 2.0, 3.0] {
        expected.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(raw, expected);
}

#[test]
fn a_triangle_mesh_round_trips_as_polys() {
    let dir = scratch_dir("vtp-mesh");
    let path = dir.join("mesh.vtp");
    let pos = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let tris = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let body = [0u32, 0, 1, 1];
    let snap = Snapshot::new(2.5e-8, 40, &pos)
        .with_triangles(&tris)
        .with_field("body", FieldData::U32(&body));
    write_vtp(&path, &snap).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("NumberOfVerts=\"0\"") && text.contains("NumberOfPolys=\"4\""));
    assert!(text.contains("<Polys>") && !text.contains("<Verts>"));
    let back = read_vtp(&path).unwrap();
    assert_eq!(back.points, pos);
    assert_eq!(back.triangles, tris);
    assert_eq!(back.arrays["body"], ArrayData::U32(body.to_vec()));
    // Particles have no triangles.
    write_vtp(&path, &Snapshot::new(0.0, 0, &pos)).unwrap();
    assert!(read_vtp(&path).unwrap().triangles.is_empty());
    // A triangle naming a missing point is refused and nothing is written.
    let bad = [[0, 1, 4]];
    std::fs::remove_file(&path).unwrap();
    assert!(write_vtp(&path, &Snapshot::new(0.0, 0, &pos).with_triangles(&bad)).is_err());
    assert!(!path.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn empty_snapshot_is_valid() {
    let dir = scratch_dir("vtp-empty");
    let path = dir.join("empty.vtp");
    let snap = Snapshot::new(0.0, 0, &[])
        .with_field("temperature", FieldData::F32(&[]))
        .with_field("velocity", FieldData::Vec3(&[]));
    write_vtp(&path, &snap).unwrap();
    let back = read_vtp(&path).unwrap();
    assert!(back.points.is_empty());
    assert_eq!(back.time, Some(0.0));
    assert_eq!(back.cycle, Some(0));
    assert_eq!(
        back.arrays["velocity"],
        ArrayData::F32 {
            components: 3,
            values: vec![]
        }
    );
    assert!(back.arrays["temperature"].is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn length_mismatch_names_the_field() {
    let dir = scratch_dir("vtp-length");
    let path = dir.join("bad.vtp");
    let pos = [[0.0f32; 3]; 4];
    let snap = Snapshot::new(0.0, 0, &pos)
        .with_field("ok", FieldData::F32(&[1.0; 4]))
        .with_field("density", FieldData::U32(&[1, 2, 3]));
    match write_vtp(&path, &snap) {
        Err(SnapshotError::Length {
            field,
            expected,
            got,
        }) => {
            assert_eq!(field, "density");
            assert_eq!((expected, got), (4, 3));
        }
        other => panic!("expected a Length error, got {other:?}"),
    }
    let e = write_vtp(&path, &snap).unwrap_err();
    assert!(e.to_string().contains("density"), "{e}");
    assert!(!path.exists());
    assert!(list_dir(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_field_names_are_rejected() {
    let pos = [[0.0f32; 3]; 2];
    let dup = Snapshot::new(0.0, 0, &pos)
        .with_field("a", FieldData::F32(&[1.0; 2]))
        .with_field("a", FieldData::I32(&[1; 2]));
    assert!(matches!(encode_vtp(&dup), Err(SnapshotError::Format(_))));
    let empty = Snapshot::new(0.0, 0, &pos).with_field("", FieldData::F32(&[1.0; 2]));
    assert!(matches!(encode_vtp(&empty), Err(SnapshotError::Format(_))));
}

#[test]
fn odd_field_names_survive() {
    let pos = [[0.0f32; 3]; 2];
    let name = "T <K> & \"rho\" 'x' é";
    let snap = Snapshot::new(0.0, 0, &pos).with_field(name, FieldData::I32(&[5, -6]));
    let doc = encode_vtp(&snap).unwrap();
    let back = parse_vtp(doc.as_bytes()).unwrap();
    assert_eq!(back.arrays[name], ArrayData::I32(vec![5, -6]));
}

#[test]
fn truncated_file_is_an_error() {
    let dir = scratch_dir("vtp-truncated");
    let path = dir.join("cut.vtp");
    let Sample {
        pos,
        temp,
        vel,
        phase,
        id,
    } = sample();
    let snap = Snapshot::new(3.0, 3, &pos)
        .with_field("temperature", FieldData::F32(&temp))
        .with_field("velocity", FieldData::Vec3(&vel))
        .with_field("phase", FieldData::I32(&phase))
        .with_field("id", FieldData::U32(&id));
    write_vtp(&path, &snap).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(read_vtp(&path).is_err());

    // Every cut before the closing tag's '>' must be an error too.
    let last = bytes.iter().rposition(|&b| b == b'>').unwrap();
    for cut in 0..=last {
        assert!(parse_vtp(&bytes[..cut]).is_err(), "accepted a cut at {cut}");
    }
    assert!(parse_vtp(&bytes[..=last]).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn corrupted_files_never_panic() {
    let pos = [[1.0f32, 2.0, 3.0]; 5];
    let snap = Snapshot::new(1.0, 1, &pos)
        .with_field("v", FieldData::Vec3(&pos))
        .with_field("i", FieldData::I32(&[1, 2, 3, 4, 5]));
    let good = encode_vtp(&snap).unwrap().into_bytes();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let alphabet = b"<>/=\"' &;#x0123456789AZaz+\n\xc3\xa9\xff";
    for _ in 0..3000 {
        let mut bad = good.clone();
        for _ in 0..(1 + next() % 4) {
            let i = (next() % bad.len() as u64) as usize;
            match next() % 3 {
                0 => bad[i] = alphabet[(next() % alphabet.len() as u64) as usize],
                1 => {
                    bad.remove(i);
                }
                _ => bad.insert(i, alphabet[(next() % alphabet.len() as u64) as usize]),
            }
        }
        let _ = parse_vtp(&bad);
    }
}

#[test]
fn reads_ascii_arrays() {
    let doc = r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
  <PolyData>
    <FieldData>
      <DataArray type="Float64" Name="TIME" NumberOfTuples="1" format="ascii">2.5</DataArray>
    </FieldData>
    <Piece NumberOfPoints="2" NumberOfVerts="2">
      <PointData>
        <DataArray type="Float32" Name="T" format="ascii">1.5 -2</DataArray>
        <DataArray type="Float32" Name="v" NumberOfComponents="3" format="ascii">
          1 2 3
          4 5 6
        </DataArray>
        <DataArray type="Int32" Name="phase" format="ascii">-1 7</DataArray>
        <DataArray type="UInt32" Name="id" format="ascii">0 4294967295</DataArray>
        <DataArray type="Int64" Name="big" format="ascii">-9000000000 1</DataArray>
        <DataArray type="Float64" Name="d" format="ascii">0.1 1e-300</DataArray>
      </PointData>
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 1 1</DataArray>
      </Points>
      <Verts>
        <DataArray type="Int32" Name="connectivity" format="ascii">0 1</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">1 2</DataArray>
      </Verts>
    </Piece>
  </PolyData>
</VTKFile>
"#;
    let d = parse_vtp(doc.as_bytes()).unwrap();
    assert_eq!(d.time, Some(2.5));
    assert_eq!(d.cycle, None);
    assert_eq!(d.points, vec![[0.0; 3], [1.0; 3]]);
    assert_eq!(
        d.arrays["T"],
        ArrayData::F32 {
            components: 1,
            values: vec![1.5, -2.0]
        }
    );
    assert_eq!(d.arrays["v"].components(), 3);
    assert_eq!(d.arrays["phase"], ArrayData::I32(vec![-1, 7]));
    assert_eq!(d.arrays["id"], ArrayData::U32(vec![0, u32::MAX]));
    assert_eq!(d.arrays["big"], ArrayData::I64(vec![-9_000_000_000, 1]));
    assert_eq!(d.arrays["d"], ArrayData::F64(vec![0.1, 1e-300]));

    // Structural errors.
    let wrong_type = doc.replace("type=\"PolyData\"", "type=\"UnstructuredGrid\"");
    assert!(parse_vtp(wrong_type.as_bytes()).is_err());
    let wrong_count = doc.replace("NumberOfPoints=\"2\"", "NumberOfPoints=\"3\"");
    assert!(parse_vtp(wrong_count.as_bytes()).is_err());
    let short_field = doc.replace("1.5 -2", "1.5");
    assert!(parse_vtp(short_field.as_bytes()).is_err());
    let bad_number = doc.replace("1.5 -2", "1.5 x");
    assert!(parse_vtp(bad_number.as_bytes()).is_err());
    let two_pieces = doc.replace("</Piece>", "</Piece><Piece NumberOfPoints=\"0\"/>");
    assert!(parse_vtp(two_pieces.as_bytes()).is_err());
    let no_piece = doc
        .replace("<Piece ", "<Peace ")
        .replace("</Piece>", "</Peace>");
    assert!(parse_vtp(no_piece.as_bytes()).is_err());
    let bad_conn = doc.replace(">0 1</DataArray>", ">0 2</DataArray>");
    assert!(parse_vtp(bad_conn.as_bytes()).is_err());
    let big_endian = doc.replace("LittleEndian", "BigEndian");
    assert!(parse_vtp(big_endian.as_bytes()).is_err());
    let appended = doc.replace("format=\"ascii\">1.5", "format=\"appended\">1.5");
    assert!(parse_vtp(appended.as_bytes()).is_err());
    let huge = doc.replace(
        "NumberOfPoints=\"2\"",
        "NumberOfPoints=\"18446744073709551615\"",
    );
    assert!(parse_vtp(huge.as_bytes()).is_err());
}

#[test]
fn binary_byte_count_must_match() {
    let pos = [[1.0f32, 2.0, 3.0]];
    let doc = encode_vtp(&Snapshot::new(0.0, 0, &pos)).unwrap();
    let start = doc.find("Name=\"Points\"").unwrap();
    let open = start + doc[start..].find('>').unwrap() + 1;
    let close = open + doc[open..].find('<').unwrap();
    let mut raw = STANDARD.decode(&doc[open..close]).unwrap();
    raw[0] = 16; // claims 16 bytes, holds 12
    let bad = format!("{}{}{}", &doc[..open], STANDARD.encode(&raw), &doc[close..]);
    let e = parse_vtp(bad.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("16"), "{e}");
    let garbage = format!("{}{}{}", &doc[..open], "!!!!", &doc[close..]);
    assert!(parse_vtp(garbage.as_bytes()).is_err());
}

#[test]
fn replaces_existing_snapshot() {
    let dir = scratch_dir("vtp-replace");
    let path = dir.join("p.vtp");
    let big = vec![[1.0f32; 3]; 1000];
    write_vtp(&path, &Snapshot::new(1.0, 1, &big)).unwrap();
    let small = [[2.0f32; 3]; 2];
    write_vtp(&path, &Snapshot::new(2.0, 2, &small)).unwrap();
    let back = read_vtp(&path).unwrap();
    assert_eq!(back.points, small.to_vec());
    assert_eq!(back.time, Some(2.0));
    assert_eq!(list_dir(&dir), vec!["p.vtp"]);
    let _ = std::fs::remove_dir_all(&dir);
}
