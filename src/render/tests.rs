//! GPU tests for the renderer; they need a wgpu adapter (lavapipe is enough).

use crate::render::font::{text_width, GLYPH_H};
use crate::render::overlay::{self, compute_layout, text_colour, tick_labels};
use crate::render::*;

/// Lattice spacing of the test cloud, m.
const H: f32 = 1e-6;

fn test_device() -> Option<(wgpu::Device, wgpu::Queue)> {
    pollster::block_on(async {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = instance
            .enumerate_adapters(wgpu::Backends::PRIMARY)
            .await
            .into_iter()
            .next()?;
        adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("render tests"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::downlevel_defaults()
                    .using_resolution(adapter.limits()),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: Default::default(),
                trace: wgpu::Trace::Off,
            })
            .await
            .ok()
    })
}

fn setup() -> (wgpu::Device, wgpu::Queue, Renderer) {
    let (device, queue) = test_device().expect(
        "no wgpu adapter/device available: the render tests need a Vulkan, Metal or DX12 \
         adapter (on Linux without a GPU install lavapipe, e.g. mesa-vulkan-drivers)",
    );
    let renderer = Renderer::new(&device).expect("Renderer::new failed");
    (device, queue, renderer)
}

/// A 10x10x3 lattice slab (z in 0..3H) with a 6x6x6 block on top
/// (x, y in 2H..8H, z in 3H..9H).
fn cloud() -> Vec<[f32; 3]> {
    let mut p = Vec::new();
    for k in 0..3 {
        for j in 0..10 {
            for i in 0..10 {
                p.push([i as f32 * H, j as f32 * H, k as f32 * H]);
            }
        }
    }
    for k in 0..6 {
        for j in 0..6 {
            for i in 0..6 {
                p.push([(2 + i) as f32 * H, (2 + j) as f32 * H, (3 + k) as f32 * H]);
            }
        }
    }
    p
}

fn base_spec(camera: CameraPreset) -> FrameSpec {
    FrameSpec {
        width: 320,
        height: 240,
        camera,
        center: [4.5 * H, 4.5 * H, 4.0 * H],
        extent: 7.0 * H,
        slab_half_width: 1.0 * H,
        radius: 0.5 * H,
        colour_map: ColourMap::Viridis,
        range: (0.0, 8.0 * H),
        title: "height z m".into(),
        time_label: "t = 70.0 ns".into(),
        background: [255, 255, 255],
        legend: Vec::new(),
    }
}

fn heights(p: &[[f32; 3]]) -> Vec<f32> {
    p.iter().map(|q| q[2]).collect()
}

fn differs(a: &image::Rgba<u8>, bg: [u8; 3]) -> bool {
    (0..3).any(|k| a.0[k].abs_diff(bg[k]) > 3)
}

/// Non-background pixels in the plot area, excluding the time-stamp band.
fn particle_pixels(img: &image::RgbaImage, spec: &FrameSpec) -> (usize, usize) {
    let plot_w = overlay::plot_width(img.width());
    let (mut hit, mut total) = (0, 0);
    for y in 0..img.height() {
        for x in 0..plot_w {
            total += 1;
            if differs(img.get_pixel(x, y), spec.background) {
                hit += 1;
            }
        }
    }
    (hit, total)
}

/// Pixel of view-space point (`x`, `y`) in metres relative to the centre.
fn to_pixel(spec: &FrameSpec, x: f32, y: f32) -> (u32, u32) {
    let plot_w = overlay::plot_width(spec.width) as f32;
    let short = plot_w.min(spec.height as f32);
    let px = plot_w / 2.0 + x / spec.extent * short / 2.0;
    let py = spec.height as f32 / 2.0 - y / spec.extent * short / 2.0;
    (px as u32, py as u32)
}

#[test]
fn cloud_covers_a_sensible_fraction_of_the_plot() {
    let (device, queue, r) = setup();
    let p = cloud();
    let v = heights(&p);
    for camera in [
        CameraPreset::Oblique,
        CameraPreset::Side,
        CameraPreset::Top,
        CameraPreset::CrossSection,
    ] {
        let spec = base_spec(camera);
        let colours = ParticleColours {
            values: &v,
            explicit: None,
        };
        let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
        assert_eq!(img.dimensions(), (320, 240));
        let (hit, total) = particle_pixels(&img, &spec);
        let frac = hit as f64 / total as f64;
        assert!(
            (0.02..0.90).contains(&frac),
            "{camera:?}: particle fraction {frac:.3} outside [0.02, 0.90]"
        );
        // The whole image is opaque.
        assert!(img.pixels().all(|q| q.0[3] == 255));
    }
}

#[test]
fn colour_bar_spans_the_map() {
    let (device, queue, r) = setup();
    let p = cloud();
    let v = heights(&p);
    for map in [ColourMap::Viridis, ColourMap::CoolWarm] {
        let spec = FrameSpec {
            colour_map: map,
            ..base_spec(CameraPreset::Oblique)
        };
        let colours = ParticleColours {
            values: &v,
            explicit: None,
        };
        let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
        let lay = compute_layout(
            spec.width,
            spec.height,
            &spec.title,
            &tick_labels(spec.range),
        );
        assert!(lay.bar_is_drawable());
        let cx = (lay.bar_x0 + lay.bar_x1) / 2;
        let mut distinct: Vec<[u8; 3]> = (lay.bar_y0..lay.bar_y1)
            .map(|y| {
                let q = img.get_pixel(cx, y).0;
                [q[0], q[1], q[2]]
            })
            .collect();
        let top = distinct[0];
        let bottom = *distinct.last().unwrap();
        distinct.sort();
        distinct.dedup();
        assert!(
            distinct.len() >= 20,
            "{map:?}: only {} distinct colours",
            distinct.len()
        );
        assert_eq!(top, map.sample(1.0), "{map:?}: bar top is not the high end");
        assert_eq!(
            bottom,
            map.sample(0.0),
            "{map:?}: bar bottom is not the low end"
        );
        // Tick labels and title are drawn in the margin.
        let fg = text_colour(spec.background);
        let text_px = (lay.bar_x1..spec.width)
            .flat_map(|x| (0..spec.height).map(move |y| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0[..3] == fg)
            .count();
        assert!(text_px > 50, "{map:?}: only {text_px} label pixels");
    }
}

#[test]
fn time_stamp_is_drawn() {
    let (device, queue, r) = setup();
    let p = cloud();
    let v = heights(&p);
    for background in [[255, 255, 255], [10, 12, 30]] {
        let spec = FrameSpec {
            background,
            ..base_spec(CameraPreset::Side)
        };
        let colours = ParticleColours {
            values: &v,
            explicit: None,
        };
        let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
        let lay = compute_layout(
            spec.width,
            spec.height,
            &spec.title,
            &tick_labels(spec.range),
        );
        let fg = text_colour(background);
        let (w, h) = (text_width(&spec.time_label, lay.scale), GLYPH_H * lay.scale);
        let mut lit = 0;
        for y in lay.time_y..lay.time_y + h {
            for x in lay.time_x..lay.time_x + w {
                // Antialiased text: a pixel nearer the text colour than the background is ink.
                let q = img.get_pixel(x, y).0;
                let d = |c: [u8; 3]| {
                    (0..3)
                        .map(|k| (q[k] as i32 - c[k] as i32).abs())
                        .sum::<i32>()
                };
                if d(fg) < d(background) {
                    lit += 1;
                }
            }
        }
        assert!(
            lit > 40,
            "background {background:?}: {lit} time-stamp pixels"
        );
        // The same frame without a label has none there.
        let blank = FrameSpec {
            time_label: String::new(),
            ..spec.clone()
        };
        let img = r.render(&device, &queue, &p, &colours, &blank).unwrap();
        let lit = (lay.time_y..lay.time_y + h)
            .flat_map(|y| (lay.time_x..lay.time_x + w).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0[..3] == fg)
            .count();
        assert_eq!(lit, 0);
    }
}

#[test]
fn cross_section_shows_less_than_side() {
    let (device, queue, r) = setup();
    let p = cloud();
    let v = heights(&p);
    let colours = ParticleColours {
        values: &v,
        explicit: None,
    };
    // Cut at y = 0.5H: only the slab rows y = 0 and y = H are inside; the
    // block (y >= 2H) is outside the cut but visible from the side.
    let mut side = base_spec(CameraPreset::Side);
    side.center[1] = 0.5 * H;
    side.slab_half_width = 0.6 * H;
    let cut = FrameSpec {
        camera: CameraPreset::CrossSection,
        ..side.clone()
    };
    let n_side = particle_pixels(
        &r.render(&device, &queue, &p, &colours, &side).unwrap(),
        &side,
    )
    .0;
    let n_cut = particle_pixels(
        &r.render(&device, &queue, &p, &colours, &cut).unwrap(),
        &cut,
    )
    .0;
    assert!(n_cut > 0, "cross-section is empty");
    assert!(
        (n_cut as f64) < 0.8 * n_side as f64,
        "cross-section {n_cut} px vs side {n_side} px"
    );
}

#[test]
fn explicit_colours_override_the_map() {
    let (device, queue, r) = setup();
    let p = cloud();
    let explicit: Vec<[u8; 3]> = p
        .iter()
        .map(|q| {
            if q[0] < 4.5 * H {
                [255, 0, 0]
            } else {
                [0, 255, 0]
            }
        })
        .collect();
    let spec = base_spec(CameraPreset::Top);
    let colours = ParticleColours {
        values: &[],
        explicit: Some(&explicit),
    };
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let plot_w = overlay::plot_width(spec.width);
    let (mut red, mut green, mut max_r, mut other) = (0, 0, 0u8, 0);
    for y in 0..spec.height {
        for x in 0..plot_w {
            let [pr, pg, pb, _] = img.get_pixel(x, y).0;
            if !differs(img.get_pixel(x, y), spec.background)
                || [pr, pg, pb] == text_colour(spec.background)
            {
                continue;
            }
            if pg == 0 && pb == 0 && pr > 40 {
                red += 1;
                max_r = max_r.max(pr);
            } else if pr == 0 && pb == 0 && pg > 40 {
                green += 1;
            } else {
                other += 1;
            }
        }
    }
    assert!(red > 500 && green > 500, "red {red}, green {green}");
    assert!(
        max_r >= 240,
        "brightest red {max_r}: shading never reaches full colour"
    );
    // Only anti-aliasing-free shading of the two colours: nothing else.
    assert!(
        other < (red + green) / 50,
        "{other} pixels of other colours"
    );
}

#[test]
fn length_mismatch_names_the_argument() {
    let (device, queue, r) = setup();
    let p = cloud();
    let spec = base_spec(CameraPreset::Side);
    let short_values = vec![0.0; p.len() - 1];
    let err = r
        .render(
            &device,
            &queue,
            &p,
            &ParticleColours {
                values: &short_values,
                explicit: None,
            },
            &spec,
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            RenderError::LengthMismatch {
                argument: "colours.values",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("values"), "{err}");

    let values = heights(&p);
    let short_rgb = vec![[1, 2, 3]; 3];
    let err = r
        .render(
            &device,
            &queue,
            &p,
            &ParticleColours {
                values: &values,
                explicit: Some(&short_rgb),
            },
            &spec,
        )
        .unwrap_err();
    assert!(err.to_string().contains("explicit"), "{err}");
    assert!(err.to_string().contains(&p.len().to_string()), "{err}");
}

#[test]
fn size_and_spec_errors() {
    let (device, queue, r) = setup();
    let none = ParticleColours {
        values: &[],
        explicit: None,
    };
    let zero = FrameSpec {
        width: 0,
        ..base_spec(CameraPreset::Side)
    };
    assert!(matches!(
        r.render(&device, &queue, &[], &none, &zero),
        Err(RenderError::ZeroSize { .. })
    ));
    let max = device.limits().max_texture_dimension_2d;
    let huge = FrameSpec {
        height: max + 1,
        ..base_spec(CameraPreset::Side)
    };
    let err = r.render(&device, &queue, &[], &none, &huge).unwrap_err();
    assert!(matches!(err, RenderError::TooLarge { .. }), "{err:?}");
    assert!(err.to_string().contains(&max.to_string()));
    let bad = FrameSpec {
        extent: 0.0,
        ..base_spec(CameraPreset::Side)
    };
    assert!(matches!(
        r.render(&device, &queue, &[], &none, &bad),
        Err(RenderError::InvalidSpec(_))
    ));
}

#[test]
fn png_round_trips() {
    let (device, queue, r) = setup();
    let p = cloud();
    let v = heights(&p);
    let spec = base_spec(CameraPreset::Oblique);
    let colours = ParticleColours {
        values: &v,
        explicit: None,
    };
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let dir = std::env::temp_dir().join(format!("splat_render_png_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("frame.png");
    save_png(&img, &path).unwrap();
    save_png(&img, &path).unwrap(); // overwriting works too
    let back = image::open(&path).unwrap().to_rgba8();
    assert_eq!(back.dimensions(), img.dimensions());
    assert!(back.as_raw() == img.as_raw(), "PNG pixels differ");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != "frame.png")
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_frame_has_background_and_bar() {
    let (device, queue, r) = setup();
    let spec = base_spec(CameraPreset::Oblique);
    let none = ParticleColours {
        values: &[],
        explicit: None,
    };
    let img = r.render(&device, &queue, &[], &none, &spec).unwrap();
    let lay = compute_layout(
        spec.width,
        spec.height,
        &spec.title,
        &tick_labels(spec.range),
    );
    let fg = text_colour(spec.background);
    for y in 0..spec.height {
        for x in 0..lay.plot_w {
            let q = img.get_pixel(x, y).0;
            // Background, text, or the antialiased blend of the two.
            let between = (0..3).all(|k| {
                let (a, b) = (spec.background[k].min(fg[k]), spec.background[k].max(fg[k]));
                (a..=b).contains(&q[k])
            });
            assert!(between, "unexpected pixel {q:?} at ({x}, {y})");
        }
    }
    let cx = (lay.bar_x0 + lay.bar_x1) / 2;
    assert_eq!(
        img.get_pixel(cx, lay.bar_y0).0[..3],
        spec.colour_map.sample(1.0)
    );
}

#[test]
fn nan_values_are_magenta_and_bad_positions_are_skipped() {
    let (device, queue, r) = setup();
    let spec = FrameSpec {
        center: [0.0; 3],
        extent: 2.0 * H,
        radius: 0.5 * H,
        ..base_spec(CameraPreset::Top)
    };
    let p = [
        [0.0, 0.0, 0.0],
        [f32::NAN, 0.0, 0.0],
        [f32::INFINITY, 1.0, 0.0],
    ];
    let v = [f32::NAN, 1.0, 2.0];
    let colours = ParticleColours {
        values: &v,
        explicit: None,
    };
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let (x, y) = to_pixel(&spec, 0.0, 0.0);
    let [pr, pg, pb, _] = img.get_pixel(x, y).0;
    assert!(
        pr == pb && pg == 0 && pr > 60,
        "centre pixel {:?}",
        [pr, pg, pb]
    );
}

#[test]
fn depth_uses_the_sphere_surface() {
    let (device, queue, r) = setup();
    let rad = 0.5 * H;
    let spec = FrameSpec {
        center: [0.0; 3],
        extent: 2.0 * rad,
        radius: rad,
        ..base_spec(CameraPreset::Top)
    };
    let red = [255, 0, 0];
    let green = [0, 255, 0];
    let is_red = |q: [u8; 4]| q[0] > 30 && q[1] == 0;
    let is_green = |q: [u8; 4]| q[1] > 30 && q[0] == 0;

    // A nearer sphere drawn first still hides a farther one drawn later.
    let p = [[0.0, 0.0, 1.0 * H], [0.3 * rad, 0.0, 0.0]];
    let rgb = [red, green];
    let colours = ParticleColours {
        values: &[],
        explicit: Some(&rgb),
    };
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let (x, y) = to_pixel(&spec, 0.0, 0.0);
    assert!(is_red(img.get_pixel(x, y).0), "{:?}", img.get_pixel(x, y));

    // Two spheres at the same depth intersect: each wins on its own side.
    let p = [[-0.3 * rad, 0.0, 0.0], [0.3 * rad, 0.0, 0.0]];
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let (xl, y) = to_pixel(&spec, -0.12 * rad, 0.0);
    let (xr, _) = to_pixel(&spec, 0.12 * rad, 0.0);
    assert!(
        is_red(img.get_pixel(xl, y).0),
        "left {:?}",
        img.get_pixel(xl, y)
    );
    assert!(
        is_green(img.get_pixel(xr, y).0),
        "right {:?}",
        img.get_pixel(xr, y)
    );
}

/// Renders a droplet impacting a substrate; saves it when the environment
/// variable `SPLAT_RENDER_EXAMPLE` names an output path.
#[test]
fn example_frame() {
    let (device, queue, r) = setup();
    let mut p = Vec::new();
    let mut v = Vec::new();
    let n = 24;
    for k in 0..4 {
        for j in 0..n {
            for i in 0..n {
                p.push([i as f32 * H, j as f32 * H, k as f32 * H]);
                v.push(0.0);
            }
        }
    }
    let c = [(n - 1) as f32 * H / 2.0, (n - 1) as f32 * H / 2.0, 10.0 * H];
    let rb = 6.0;
    for k in -6i32..=6 {
        for j in -6i32..=6 {
            for i in -6i32..=6 {
                let d2 = (i * i + j * j + k * k) as f32;
                if d2 <= rb * rb {
                    p.push([
                        c[0] + i as f32 * H,
                        c[1] + j as f32 * H,
                        c[2] + k as f32 * H,
                    ]);
                    v.push(40.0 + 2.0 * k as f32 + 1.5 * (d2.sqrt() - rb));
                }
            }
        }
    }
    let spec = FrameSpec {
        width: 800,
        height: 600,
        camera: CameraPreset::Oblique,
        center: [c[0], c[1], 6.0 * H],
        extent: 16.0 * H,
        slab_half_width: 1.0 * H,
        radius: 0.55 * H,
        colour_map: ColourMap::Viridis,
        range: (0.0, 50.0),
        title: "velocity |v| m/s".into(),
        time_label: "t = 70.0 ns".into(),
        background: [255, 255, 255],
        legend: Vec::new(),
    };
    let colours = ParticleColours {
        values: &v,
        explicit: None,
    };
    let img = r.render(&device, &queue, &p, &colours, &spec).unwrap();
    let (hit, total) = particle_pixels(&img, &spec);
    assert!(hit * 50 > total, "example frame nearly empty");
    if let Some(path) = std::env::var_os("SPLAT_RENDER_EXAMPLE") {
        save_png(&img, std::path::Path::new(&path)).unwrap();
    }
}

/// Vertices, normals and triangles of a mesh.
type Mesh = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[u32; 3]>);

/// A square in the plane z = `z` (world), x and y in [-a, a] around the spec's centre, as two triangles, one
/// colour, normals along +z.
fn square(spec: &FrameSpec, a: f32, z: f32) -> Mesh {
    let c = spec.center;
    let v = [(-a, -a), (a, -a), (a, a), (-a, a)]
        .map(|(x, y)| [c[0] + x, c[1] + y, z])
        .to_vec();
    (v, vec![[0.0, 0.0, 1.0]; 4], vec![[0, 1, 2], [0, 2, 3]])
}

#[test]
fn a_mesh_is_drawn_in_its_colour_where_it_projects_and_nowhere_else() {
    let (device, queue, r) = setup();
    let spec = FrameSpec {
        camera: CameraPreset::Top,
        ..base_spec(CameraPreset::Top)
    };
    let (v, n, t) = square(&spec, 2.0 * H, 4.0 * H);
    let colours = vec![[200, 40, 40]; 4];
    let mesh = MeshInput {
        vertices: &v,
        normals: &n,
        colours: &colours,
        triangles: &t,
    };
    let none = ParticleColours {
        values: &[],
        explicit: None,
    };
    let img = r
        .render_with_meshes(&device, &queue, &[], &none, &[mesh], &spec)
        .unwrap();
    // Inside the square: its colour, shaded (red dominates, never brighter than the colour itself).
    let (px, py) = to_pixel(&spec, 0.0, 0.0);
    let p = img.get_pixel(px, py);
    assert!(
        p[0] > 2 * p[1].max(p[2]) && p[0] <= 200,
        "centre pixel {p:?}"
    );
    // The square's top-down footprint: 4H x 4H of the 14H x 14H view, within one pixel at its edges.
    let (x0, y0) = to_pixel(&spec, -2.0 * H, 2.0 * H);
    let (x1, y1) = to_pixel(&spec, 2.0 * H, -2.0 * H);
    let bg = spec.background;
    let inside = |x: u32, y: u32| differs(img.get_pixel(x, y), bg);
    assert!(inside(x0 + 2, y0 + 2) && inside(x1 - 2, y1 - 2));
    assert!(
        !inside(x0 - 3, py) && !inside(x1 + 3, py) && !inside(px, y0 - 3) && !inside(px, y1 + 3)
    );
}

#[test]
fn meshes_and_particles_share_one_depth_buffer() {
    let (device, queue, r) = setup();
    let spec = base_spec(CameraPreset::Top);
    // A particle at the centre below the square (top view looks down -z: lower z is farther) and one above it.
    let c = spec.center;
    let (v, n, t) = square(&spec, 2.0 * H, 4.0 * H);
    let colours = vec![[200, 40, 40]; 4];
    let mesh = MeshInput {
        vertices: &v,
        normals: &n,
        colours: &colours,
        triangles: &t,
    };
    let green = [[30, 200, 30]];
    for (z, particle_seen) in [(2.0 * H, false), (6.0 * H, true)] {
        let p = [[c[0], c[1], z]];
        let pc = ParticleColours {
            values: &[],
            explicit: Some(&green),
        };
        let img = r
            .render_with_meshes(&device, &queue, &p, &pc, &[mesh], &spec)
            .unwrap();
        let (px, py) = to_pixel(&spec, 0.0, 0.0);
        let q = img.get_pixel(px, py);
        assert_eq!(q[1] > q[0], particle_seen, "z = {z:e}: centre pixel {q:?}");
    }
    // A triangle naming a missing vertex is refused, not drawn.
    let bad = [[0u32, 1, 9]];
    let broken = MeshInput {
        triangles: &bad,
        ..mesh
    };
    let none = ParticleColours {
        values: &[],
        explicit: None,
    };
    assert!(matches!(
        r.render_with_meshes(&device, &queue, &[], &none, &[broken], &spec),
        Err(RenderError::InvalidSpec(_))
    ));
}

/// Every shipped scene's bodies fit their frames with every camera: no particle touches the plot area's border at
/// t = 0 (large scenes drawn with every k-th particle and the extreme ones of each axis, at most about
/// `MAX_DRAWN` in all).
#[test]
fn shipped_scenes_are_not_clipped_by_any_camera() {
    const MAX_DRAWN: usize = 50_000;
    /// Pixels along the plot area's edges that must stay background.
    const BORDER_PX: u32 = 2;
    let (device, queue, r) = setup();
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut checked = 0;
    for entry in std::fs::read_dir(&configs).unwrap() {
        let path = entry.unwrap().path();
        let Ok(mut scene) = crate::scene::Scene::from_file(&path) else {
            continue; // a sweep file, not a scene
        };
        let parts = crate::scene::generate_particles(&scene).unwrap();
        let every = parts.pos.len().div_ceil(MAX_DRAWN);
        let mut drawn: Vec<usize> = (0..parts.pos.len()).step_by(every).collect();
        for k in 0..3 {
            let by = |i: &usize, j: &usize| parts.pos[*i][k].total_cmp(&parts.pos[*j][k]);
            let all = 0..parts.pos.len();
            drawn.extend(all.clone().min_by(by).into_iter().chain(all.max_by(by)));
        }
        let pos: Vec<[f32; 3]> = drawn
            .iter()
            .map(|&i| parts.pos[i].map(|x| x as f32))
            .collect();
        // With symmetry planes a run draws the mirrored whole in the whole's box (frames::frame_box).
        let pos = crate::symmetry::Planes::new(&scene.symmetry).unfold_points(&pos);
        let grey = vec![[90, 90, 90]; pos.len()];
        let colours = ParticleColours {
            values: &[],
            explicit: Some(&grey),
        };
        for cam in crate::scene::CAMERAS {
            scene.output.camera = cam.to_string();
            let mut spec = crate::app::run::frame_spec(
                &scene,
                crate::io::frames::frame_box(&scene, &parts.pos),
                String::new(),
                (0.0, 1.0),
                0.0,
            );
            spec.time_label = String::new();
            let img = r.render(&device, &queue, &pos, &colours, &spec).unwrap();
            let plot_w = overlay::plot_width(spec.width);
            let bg = spec.background;
            let on_border = (0..plot_w)
                .flat_map(|x| (0..spec.height).map(move |y| (x, y)))
                .filter(|&(x, y)| {
                    x < BORDER_PX
                        || x >= plot_w - BORDER_PX
                        || y < BORDER_PX
                        || y >= spec.height - BORDER_PX
                })
                .filter(|&(x, y)| differs(img.get_pixel(x, y), bg))
                .count();
            assert_eq!(
                on_border,
                0,
                "{}: camera {cam} draws {on_border} pixels on the plot's border",
                path.display()
            );
            // Nor is it a speck: the drawn region spans at least half the plot's short side along one axis.
            let drawn: Vec<(u32, u32)> = (0..plot_w)
                .flat_map(|x| (0..spec.height).map(move |y| (x, y)))
                .filter(|&(x, y)| differs(img.get_pixel(x, y), bg))
                .collect();
            let span = |f: fn(&(u32, u32)) -> u32| {
                drawn.iter().map(f).max().unwrap_or(0) - drawn.iter().map(f).min().unwrap_or(0)
            };
            let short = plot_w.min(spec.height);
            assert!(
                2 * span(|p| p.0).max(span(|p| p.1)) >= short,
                "{}: camera {cam}: the scene is a speck",
                path.display()
            );
        }
        checked += 1;
    }
    assert!(checked >= 8, "only {checked} scenes found");
}
