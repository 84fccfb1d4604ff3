//! Surface meshes and surface frames of the paper's case, through the `splat` binary: the meshes written at every
//! output are closed, enclose the droplet's volume at t = 0, are listed in surface.pvd, survive a resume, and go
//! with `--force`; surface frames are drawn and `splat render --style` switches between the styles.

mod cli;
use cli::{bin, config, fresh_dir, ok, run_json};

use std::collections::HashMap;
use std::path::Path;
use std::process::Output;

use splat::io::snapshot::{read_pvd, read_vtp, ArrayData};

/// Particle spacing of the test runs, m (the coarse paper case at 10 um: 208 droplet particles).
const DX: f64 = 1e-5;

/// The shipped coarse paper case at dx = 10 um to 120 ns (past the first contact at ~57 ns), an output every
/// 60 ns, surface frames (its cross-section camera) and meshes.
fn run_paper(out: &Path, extra: &[&str]) -> Output {
    let cfg = config("paper_steel_coarse.toml");
    let mut c = bin();
    c.arg("run").arg(cfg).arg("--out").arg(out).args([
        "--set",
        &format!("discretisation.dx={DX}"),
        "--set",
        "run.output_interval=6e-8",
        "--set",
        "output.frame_style=\"surface\"",
        "--set",
        "output.surface.meshes=true",
        "--set",
        "output.extra_frame_fields=[]",
        "--t-end",
        "1.2e-7",
        "--quiet",
    ]);
    c.args(extra);
    c.output().unwrap()
}

/// Directed edges of a triangle set: a closed, consistently oriented surface has every edge once in each
/// direction.
fn closed_and_oriented(t: &[[u32; 3]]) -> bool {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for tri in t {
        for k in 0..3 {
            *edges.entry((tri[k], tri[(k + 1) % 3])).or_default() += 1;
        }
    }
    !edges.is_empty()
        && edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
}

/// The volume a closed triangle set encloses (divergence theorem), m^3.
fn enclosed_volume(p: &[[f32; 3]], t: &[[u32; 3]]) -> f64 {
    t.iter()
        .map(|tri| {
            let [a, b, c] = tri.map(|i| p[i as usize].map(f64::from));
            (a[0] * (b[1] * c[2] - b[2] * c[1])
                + a[1] * (b[2] * c[0] - b[0] * c[2])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum::<f64>()
        .abs()
}

/// Fraction of the image's pixels that are not the white background.
fn drawn_fraction(path: &Path) -> f64 {
    let img = image::open(path).unwrap().to_rgba8();
    let drawn = img.pixels().filter(|p| p.0[..3] != [255, 255, 255]).count();
    drawn as f64 / img.pixels().count() as f64
}

#[test]
fn the_paper_case_writes_closed_surfaces_and_surface_frames() {
    let dir = fresh_dir("paper");
    ok(run_paper(&dir, &[]), "the surface run");

    let series = read_pvd(&dir.join("surface.pvd")).unwrap();
    let particles = read_pvd(&dir.join("particles.pvd")).unwrap();
    assert_eq!(series.len(), 3, "outputs at 0, 60 and 120 ns");
    for (k, ((t, f), (tp, _))) in series.iter().zip(&particles).enumerate() {
        assert_eq!(t, tp);
        assert_eq!(f, &format!("surface/surface_{k:06}.vtp"));
    }
    let json = run_json(&dir);
    let droplet_particles = json["bodies"][0]["particles"].as_u64().unwrap() as f64;
    for (k, (_, f)) in series.iter().enumerate() {
        let mesh = read_vtp(&dir.join(f)).unwrap();
        assert!(!mesh.triangles.is_empty(), "{f} has no triangles");
        let Some(ArrayData::U32(body)) = mesh.arrays.get("body") else {
            panic!("{f}: no body field");
        };
        for b in [0, 1] {
            let tris: Vec<[u32; 3]> = mesh
                .triangles
                .iter()
                .filter(|t| body[t[0] as usize] == b)
                .copied()
                .collect();
            assert!(
                closed_and_oriented(&tris),
                "{f}: body {b}'s surface is not closed"
            );
            assert!(
                tris.iter()
                    .all(|t| t.iter().all(|&i| body[i as usize] == b)),
                "{f}: a triangle joins two bodies"
            );
            if k == 0 && b == 0 {
                // The droplet's particles stand for N dx^3; a surface within half a marching cube (0.25 dx) of
                // the radius of that volume (3.8 dx) encloses it within 3 x 0.25 / 3.8.
                let v = enclosed_volume(&mesh.points, &tris);
                let v0 = droplet_particles * DX.powi(3);
                let rel = (v - v0).abs() / v0;
                eprintln!("droplet surface at t = 0 encloses {:.4} of N dx^3", v / v0);
                assert!(rel < 3.0 * 0.25 / 3.8, "{v:e} m^3 vs {v0:e} m^3");
            }
        }
        for field in [
            "normal",
            "velocity",
            "pressure",
            "temperature",
            "liquid_fraction",
        ] {
            assert!(mesh.arrays.contains_key(field), "{f}: no {field}");
        }
        // The droplet's vertices carry its temperature (a mean of its particles'), 1380 C before any contact.
        if let (0, Some(ArrayData::F32 { values, .. })) = (k, mesh.arrays.get("temperature")) {
            let hot = (0..values.len()).filter(|&i| body[i] == 0);
            assert!(hot.into_iter().all(|i| (values[i] - 1380.0).abs() < 1.0));
        }
    }
    let st = &json["surface"];
    // The meshes, and for the cross-section frames the surfaces behind the cut: two per output.
    assert_eq!(st["reconstructions"].as_u64(), Some(6), "{st}");
    assert!(st["seconds"].as_f64().unwrap() > 0.0);
    assert!(st["triangles"].as_u64().unwrap() > 0);

    // The frames show the surfaces; `render --style particles` draws the particles instead, and they differ.
    let frame = dir.join("frames/frame_000002.png");
    let surface_png = std::fs::read(&frame).unwrap();
    let f_surface = drawn_fraction(&frame);
    assert!(
        (0.05..0.8).contains(&f_surface),
        "surface frame covers {f_surface}"
    );
    let r = bin()
        .args(["render", "--style", "particles", "--force"])
        .arg(&dir)
        .output()
        .unwrap();
    ok(r, "render --style particles");
    assert_ne!(std::fs::read(&frame).unwrap(), surface_png);
    let bad = bin()
        .args(["render", "--style", "wireframe", "--force"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown frame style `wireframe`"));

    // A resumed, extended run goes on with the series.
    ok(
        bin()
            .args(["resume", "--t-end", "1.8e-7", "--quiet"])
            .arg(&dir)
            .output()
            .unwrap(),
        "resume --t-end",
    );
    let series = read_pvd(&dir.join("surface.pvd")).unwrap();
    assert_eq!(series.len(), 4);
    assert!(dir.join("surface/surface_000003.vtp").is_file());
    assert_eq!(
        run_json(&dir)["surface"]["reconstructions"].as_u64(),
        Some(8)
    );

    // A fresh run with --force and no meshes leaves none of the old ones.
    let again = run_paper(
        &dir,
        &[
            "--force",
            "--set",
            "output.surface.meshes=false",
            "--set",
            "output.frame_style=\"particles\"",
        ],
    );
    ok(again, "the --force run");
    assert!(!dir.join("surface").exists() && !dir.join("surface.pvd").exists());
    assert!(run_json(&dir).get("surface").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_surface_settings_are_refused_by_name() {
    let cfg = config("paper_steel_coarse.toml");
    for (set, key) in [
        ("output.frame_style=\"mesh\"", "output.frame_style"),
        ("output.surface.cube_dx=0", "output.surface.cube_dx"),
        ("output.surface.support_dx=-1", "output.surface.support_dx"),
        (
            "output.surface.iso_threshold=1.5",
            "output.surface.iso_threshold",
        ),
    ] {
        let out = bin()
            .arg("check")
            .arg(&cfg)
            .args(["--no-gpu", "--set", set])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{set} accepted");
        assert!(err.contains(key), "{set}: {err}");
    }
}
