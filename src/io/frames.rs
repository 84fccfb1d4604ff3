//! Frames: the colours of a frame field, the frame geometry of a scene (the whole scene in every camera's
//! projection), one frame drawn from the particles or from the bodies' reconstructed surfaces, the animation of a
//! folder's frames, and `splat render` over a finished run's snapshots.

use std::path::{Path, PathBuf};

use crate::analysis::surface::Surfaces;
use crate::gpu::layout::pword;
use crate::gpu::GpuContext;
use crate::io::fields::ThermalFields;
use crate::io::output::Claim;
use crate::io::snapshot::{frame_name, write_atomic};
use crate::render::{
    CameraPreset, ColourMap, FrameSpec, MeshInput, ParticleColours, RenderError, Renderer,
};
use crate::scene::Scene;
use crate::sim::HostState;

/// The bodies' surfaces in state `s`: whole, or for a cross-section frame (`cut`) those of the particles behind
/// the frame's plane (y at least the centre of the frame box `box0`), whose cut face shows the plane.
pub(crate) fn surfaces_of(
    scene: &Scene,
    box0: ([f64; 3], [f64; 3]),
    s: &HostState,
    cut: bool,
) -> Result<Surfaces, String> {
    let (dx, p) = (scene.discretisation.dx, &scene.output.surface);
    if cut {
        let y0 = (0.5 * (box0.0[1] + box0.1[1])) as f32;
        crate::analysis::surface::reconstruct_where(s, dx, p, |x| x[1] >= y0)
    } else {
        crate::analysis::surface::reconstruct(s, dx, p)
    }
}

/// File name of surface `index` inside the `surface/` folder: `surface_000012.vtp`.
pub fn surface_name(index: usize) -> String {
    format!("surface_{index:06}.vtp")
}

/// The camera of a scene's `output.camera`.
pub fn camera(name: &str) -> CameraPreset {
    match name {
        "side" => CameraPreset::Side,
        "top" => CameraPreset::Top,
        "cross_section" => CameraPreset::CrossSection,
        _ => CameraPreset::Oblique,
    }
}

/// Colours of the paper's phase pictures: solidified droplet material dark grey, solid that never melted red,
/// melt lime (indexed by [`crate::sim::phase_code`]).
pub const PHASE_COLOURS: [[u8; 3]; 3] = [[0, 255, 0], [64, 64, 64], [220, 20, 20]];

/// The colouring of a frame: per-particle values (mapped through the colour map) or explicit colours with a
/// legend.
pub struct FrameColouring {
    pub values: Vec<f32>,
    pub range: (f32, f32),
    pub title: String,
    pub explicit: Option<Vec<[u8; 3]>>,
    pub legend: Vec<(String, [u8; 3])>,
}

/// Upper end of the thickness frames' colour range, as a percentile of the droplet particles' column thickness.
const THICKNESS_COLOUR_PERCENTILE: f64 = 0.98;

/// Colour of particles that a per-particle frame field does not cover (solid that never melted).
const UNCOVERED_COLOUR: [u8; 3] = [200, 200, 200];

/// Explicit colours of the droplet material (phase history melt or solidified) by `value` (None: the melt
/// colour) over their range on the Viridis-like map (capped at `upper_percentile` of the values when given), the
/// rest grey; with a legend of the range's ends.
fn colour_droplet_material(
    s: &HostState,
    value: impl Fn(usize) -> Option<f32>,
    title: &str,
    unit: (&str, f32),
    upper_percentile: Option<f64>,
) -> FrameColouring {
    let v: Vec<Option<f32>> = (0..s.len())
        .map(|i| {
            if crate::sim::phase_code(s.pword[i]) == crate::sim::PHASE_NEVER_MELTED {
                None
            } else {
                value(i).filter(|x| x.is_finite())
            }
        })
        .collect();
    let mut present: Vec<f32> = v.iter().flatten().copied().collect();
    let mut range = value_range(&present);
    if let Some(q) = upper_percentile {
        // A few stray columns (a fragment above the splat) would otherwise take the whole colour range.
        present.sort_by(f32::total_cmp);
        if let Some(hi) = present.get(((present.len().max(1) - 1) as f64 * q) as usize) {
            if *hi > range.0 {
                range.1 = *hi;
            }
        }
    }
    let colours = (0..s.len())
        .map(|i| match (v[i], crate::sim::phase_code(s.pword[i])) {
            (Some(x), _) => ColourMap::Viridis.colour_of(x, range),
            (None, crate::sim::PHASE_NEVER_MELTED) => UNCOVERED_COLOUR,
            (None, _) => PHASE_COLOURS[0],
        })
        .collect();
    let (name, scale) = unit;
    FrameColouring {
        values: Vec::new(),
        range,
        title: title.into(),
        explicit: Some(colours),
        legend: vec![
            (
                format!("{:.1} {name}", range.0 * scale),
                ColourMap::Viridis.sample(0.0),
            ),
            (
                format!("{:.1} {name}", range.1 * scale),
                ColourMap::Viridis.sample(1.0),
            ),
            ("melt".into(), PHASE_COLOURS[0]),
            ("never melted".into(), UNCOVERED_COLOUR),
        ],
    }
}

/// Per particle of the droplet material, the thickness of its column: the height span of the droplet material in
/// its horizontal dx x dx column, plus dx, m.
fn column_thickness(s: &HostState, dx: f64) -> Vec<f32> {
    use std::collections::HashMap;
    let key = |p: &[f32; 4]| {
        (
            (f64::from(p[0]) / dx).floor() as i64,
            (f64::from(p[1]) / dx).floor() as i64,
        )
    };
    let droplet = |i: usize| crate::sim::phase_code(s.pword[i]) != crate::sim::PHASE_NEVER_MELTED;
    let mut span: HashMap<(i64, i64), (f32, f32)> = HashMap::new();
    for i in (0..s.len()).filter(|&i| droplet(i) && s.pos[i][2].is_finite()) {
        let z = s.pos[i][2];
        let e = span.entry(key(&s.pos[i])).or_insert((z, z));
        e.0 = e.0.min(z);
        e.1 = e.1.max(z);
    }
    (0..s.len())
        .map(|i| {
            span.get(&key(&s.pos[i]))
                .map_or(f32::NAN, |(lo, hi)| hi - lo + dx as f32)
        })
        .collect()
}

/// The colouring of a frame field (scene `output.frame_field`); `speed_max` fixes the speed range and `dx`
/// (m) sizes the columns of the thickness field.
pub fn frame_colouring(
    field: &str,
    s: &HostState,
    th: &ThermalFields,
    speed_max: f32,
    dx: f64,
) -> FrameColouring {
    let plain = |(values, range, title): (Vec<f32>, (f32, f32), String)| FrameColouring {
        values,
        range,
        title,
        explicit: None,
        legend: Vec::new(),
    };
    match field {
        "phase" => FrameColouring {
            values: Vec::new(),
            range: (0.0, 1.0),
            title: "phase".into(),
            explicit: Some(
                s.pword
                    .iter()
                    .map(|w| PHASE_COLOURS[crate::sim::phase_code(*w) as usize])
                    .collect(),
            ),
            legend: vec![
                ("solidified".into(), PHASE_COLOURS[1]),
                ("never melted".into(), PHASE_COLOURS[2]),
                ("melt".into(), PHASE_COLOURS[0]),
            ],
        },
        "solidification_time" => colour_droplet_material(
            s,
            |i| Some(s.heat[i][3]).filter(|t| *t >= 0.0),
            "frozen at",
            ("ns", 1e9),
            None,
        ),
        "thickness" => {
            let t = column_thickness(s, dx);
            colour_droplet_material(
                s,
                |i| Some(t[i]),
                "thickness",
                ("um", 1e6),
                Some(THICKNESS_COLOUR_PERCENTILE),
            )
        }
        "temperature" | "liquid_fraction" if th.temperature.len() == s.len() => {
            let (v, title) = if field == "temperature" {
                (th.temperature.clone(), "temperature C")
            } else {
                (th.liquid_fraction.clone(), "liquid fraction")
            };
            let range = if field == "liquid_fraction" {
                (0.0, 1.0)
            } else {
                value_range(&v)
            };
            plain((v, range, title.into()))
        }
        _ => plain(frame_values(field, s, speed_max)),
    }
}

/// Colour range of a field: its finite minimum and maximum ((0, 1) with none, one unit wide when flat).
fn value_range(v: &[f32]) -> (f32, f32) {
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for x in v.iter().filter(|x| x.is_finite()) {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        (lo, lo + 1.0)
    } else {
        (lo, hi)
    }
}

/// Values and range of a mechanical frame field; `speed_max` fixes the speed range.
pub fn frame_values(field: &str, s: &HostState, speed_max: f32) -> (Vec<f32>, (f32, f32), String) {
    let range_of = value_range;
    match field {
        "pressure" => {
            let v = s.pressure();
            let r = range_of(&v);
            (v, r, "pressure Pa".into())
        }
        "von_mises" => {
            let v = s.von_mises();
            let r = range_of(&v);
            (v, r, "von Mises Pa".into())
        }
        "plastic_strain" => {
            let v: Vec<f32> = s.dev.iter().map(|d| d[6]).collect();
            let r = range_of(&v);
            (v, r, "plastic strain".into())
        }
        "density" => {
            let r = range_of(&s.rho);
            (s.rho.clone(), r, "density kg/m3".into())
        }
        "material" | "body" => {
            let shift = if field == "body" {
                pword::BODY_SHIFT
            } else {
                0
            };
            let v: Vec<f32> = s
                .pword
                .iter()
                .map(|w| ((w >> shift) & pword::MATERIAL_MASK) as f32)
                .collect();
            let r = range_of(&v);
            (v, r, field.to_string())
        }
        _ => {
            let v: Vec<f32> = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .collect();
            // A scene at rest has no speed scale: 0-1 m/s then.
            let top = if speed_max > 0.0 { speed_max } else { 1.0 };
            (v, (0.0, top), "speed |v| m/s".into())
        }
    }
}

/// Room left around the initial bodies in a frame, as a factor on their half-size on screen (the splat spreads
/// within the substrate's box; the room takes what rises above it).
const FRAME_MARGIN: f64 = 1.15;

/// Frame geometry from the initial particles: the centre of their bounding box, and an extent that shows all of
/// it in the camera's projection.
pub fn frame_spec(
    scene: &Scene,
    bbox: ([f64; 3], [f64; 3]),
    field_title: String,
    range: (f32, f32),
    time: f64,
) -> FrameSpec {
    let (lo, hi) = bbox;
    let center = [
        (0.5 * (lo[0] + hi[0])) as f32,
        (0.5 * (lo[1] + hi[1])) as f32,
        (0.5 * (lo[2] + hi[2])) as f32,
    ];
    let dx = scene.discretisation.dx;
    let preset = camera(&scene.output.camera);
    // The whole box on screen, its particles' spheres (radius dx/2) or surface (about as far out) included.
    let half = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
    let extent = FRAME_MARGIN * (crate::render::projected_half_extent(preset, half) + 0.5 * dx);
    let dx = dx as f32;
    FrameSpec {
        width: scene.output.width,
        height: scene.output.height,
        camera: preset,
        center,
        extent: extent as f32,
        slab_half_width: dx,
        radius: 0.5 * dx,
        colour_map: if field_title.starts_with("pressure") || field_title.starts_with("temperature")
        {
            ColourMap::CoolWarm
        } else {
            ColourMap::Viridis
        },
        range,
        title: field_title,
        time_label: format!("t = {:.1} ns", time * 1e9),
        background: [255, 255, 255],
        legend: Vec::new(),
    }
}

/// The bounding box of a set of positions.
/// The frame box of a scene's particles `pos`: their bounding box, of the mirrored whole when the scene has
/// symmetry planes (the particle frames draw the whole).
pub fn frame_box(scene: &Scene, pos: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let planes = crate::symmetry::Planes::new(&scene.symmetry);
    bbox(
        planes
            .images()
            .flat_map(|m| pos.iter().map(move |p| planes.reflect_point(m, *p))),
    )
}

pub fn bbox(pos: impl Iterator<Item = [f64; 3]>) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in pos {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Everything one frame is drawn from.
pub struct FrameInput<'a> {
    pub scene: &'a Scene,
    /// Bounding box of the initial particles (the frame geometry).
    pub box0: ([f64; 3], [f64; 3]),
    pub state: &'a HostState,
    pub thermal: &'a ThermalFields,
    pub field: &'a str,
    pub speed_max: f32,
    pub time: f64,
    /// Time of the droplet's first contact, s: the time stamp then also gives the time since it.
    pub contact: Option<f64>,
    /// The bodies' surfaces: drawn instead of the particles when given (`output.frame_style = "surface"`).
    pub surfaces: Option<&'a Surfaces>,
}

/// Renders one frame coloured by `frame.field` and writes it to `path` (whole or absent).
pub fn render_frame(
    r: &Renderer,
    ctx: &GpuContext,
    frame: &FrameInput,
    path: &Path,
) -> Result<(), String> {
    let s = frame.state;
    let pos: Vec<[f32; 3]> = s.pos.iter().map(|p| [p[0], p[1], p[2]]).collect();
    // With symmetry planes the particle frames show the mirrored whole.
    let planes = crate::symmetry::Planes::new(&frame.scene.symmetry);
    let pos = if planes.is_empty() {
        pos
    } else {
        planes.unfold_points(&pos)
    };
    let fc = frame_colouring(
        frame.field,
        s,
        frame.thermal,
        frame.speed_max,
        frame.scene.discretisation.dx,
    );
    let mut spec = frame_spec(frame.scene, frame.box0, fc.title, fc.range, frame.time);
    spec.legend = fc.legend;
    if let Some(tc) = frame.contact.filter(|tc| frame.time >= *tc) {
        spec.time_label = format!(
            "t = {:.1} ns, {:.1} ns after contact",
            frame.time * 1e9,
            (frame.time - tc) * 1e9
        );
    }
    let img = match frame.surfaces {
        None => {
            let (values, explicit) = (
                planes.unfold_values(&fc.values),
                fc.explicit.as_deref().map(|e| planes.unfold_values(e)),
            );
            let colours = ParticleColours {
                values: &values,
                explicit: explicit.as_deref(),
            };
            r.render(&ctx.device, &ctx.queue, &pos, &colours, &spec)
        }
        Some(sf) => {
            // The frame field's colours at the vertices: the field interpolated then mapped, or explicit colours
            // interpolated.
            let colours: Vec<Vec<[u8; 3]>> = sf
                .bodies
                .iter()
                .map(|b| match &fc.explicit {
                    Some(ex) => b.interpolate_colours(ex),
                    None => b
                        .interpolate(&fc.values)
                        .iter()
                        .map(|v| spec.colour_map.colour_of(*v, spec.range))
                        .collect(),
                })
                .collect();
            let meshes: Vec<MeshInput> = sf
                .bodies
                .iter()
                .zip(&colours)
                .map(|(b, c)| MeshInput {
                    vertices: &b.vertices,
                    normals: &b.normals,
                    colours: c,
                    triangles: &b.triangles,
                })
                .collect();
            let none = ParticleColours {
                values: &[],
                explicit: None,
            };
            r.render_with_meshes(&ctx.device, &ctx.queue, &[], &none, &meshes, &spec)
        }
    }
    .map_err(|e| e.to_string())?;
    crate::render::save_png(&img, path).map_err(|e| e.to_string())
}

/// `splat render DIR`: re-renders `frames/` from the snapshots listed in `DIR/particles.pvd`, using the scene
/// copy `DIR/scene.toml` for the frame geometry; `field` and `camera` override the scene's `[output]`.
pub fn render_dir(
    ctx: &GpuContext,
    dir: &Path,
    field: Option<&str>,
    camera_name: Option<&str>,
    style: Option<&str>,
    force: bool,
) -> Result<usize, String> {
    if !dir.join("scene.toml").is_file() {
        return Err(format!(
            "{} is not a run's folder (it has no scene.toml)",
            dir.display()
        ));
    }
    // The folder's lock: no run may be writing its frames meanwhile.
    let _lock = crate::io::output::claim_output_dir(dir, Claim::Resume)?;
    let frames_dir = dir.join("frames");
    let old: Vec<PathBuf> = std::fs::read_dir(&frames_dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name().is_some_and(|n| {
                        let n = n.to_string_lossy();
                        n.starts_with("frame_") || n == "splat.gif"
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    if !old.is_empty() && !force {
        return Err(format!(
            "{} holds {} frames of the run; add --force to replace them",
            frames_dir.display(),
            old.len()
        ));
    }
    let mut scene = Scene::from_file(&dir.join("scene.toml")).map_err(|e| e.to_string())?;
    // The overrides, each checked against what the scene accepts.
    let o = &mut scene.output;
    for (what, value, allowed, slot) in [
        (
            "field",
            field,
            crate::scene::FRAME_FIELDS,
            &mut o.frame_field,
        ),
        (
            "frame style",
            style,
            crate::scene::FRAME_STYLES,
            &mut o.frame_style,
        ),
        ("camera", camera_name, crate::scene::CAMERAS, &mut o.camera),
    ] {
        if let Some(v) = value {
            if !allowed.contains(&v) {
                return Err(format!(
                    "unknown {what} `{v}`; one of {}",
                    allowed.join(", ")
                ));
            }
            *slot = v.to_string();
        }
    }

    let entries =
        crate::io::snapshot::read_pvd(&dir.join("particles.pvd")).map_err(|e| e.to_string())?;
    if entries.is_empty() {
        return Err(format!(
            "{} lists no snapshots",
            dir.join("particles.pvd").display()
        ));
    }
    // The first contact, for the "after contact" stamp, from the run's own record.
    let contact = std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.pointer("/splat/first_contact_s").and_then(|x| x.as_f64()));
    let renderer = Renderer::new(&ctx.device).map_err(|e| e.to_string())?;
    // Replaced whole: no frame of an earlier rendering stays beside the new ones.
    for p in &old {
        std::fs::remove_file(p).map_err(|e| format!("removing {}: {e}", p.display()))?;
    }
    let mut box0 = None;
    let mut speed_max = 0.0f32;
    for (k, (time, file)) in entries.iter().enumerate() {
        let data =
            crate::io::snapshot::read_vtp(&dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
        let (s, th) = host_state_from_vtp(&data).map_err(|e| format!("{file}: {e}"))?;
        if box0.is_none() {
            let p: Vec<[f64; 3]> = s
                .pos
                .iter()
                .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
                .collect();
            box0 = Some(frame_box(&scene, &p));
            speed_max = s
                .vel
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .fold(0.0, f32::max);
        }
        let box0 = box0.unwrap_or_default();
        let surfaces = (scene.output.frame_style == "surface")
            .then(|| surfaces_of(&scene, box0, &s, scene.output.camera == "cross_section"))
            .transpose()
            .map_err(|e| format!("{file}: {e}"))?;
        let frame = FrameInput {
            scene: &scene,
            box0,
            state: &s,
            thermal: &th,
            field: &scene.output.frame_field,
            speed_max,
            time: *time,
            contact,
            surfaces: surfaces.as_ref(),
        };
        render_frame(&renderer, ctx, &frame, &frames_dir.join(frame_name(k)))?;
    }
    assemble_gif(&frames_dir, &frames_dir.join("splat.gif"))
        .map_err(|e| format!("{}: {e}", frames_dir.join("splat.gif").display()))?;
    Ok(entries.len())
}

/// Display time of one frame of the animation, ms.
pub const GIF_FRAME_DELAY_MS: u32 = 250;
/// Width of the animation's frames, px (the frames are scaled down to it, keeping their aspect): a quarter of the
/// pixels of a default frame keeps a run's animation at a few MB.
pub const GIF_MAX_WIDTH: u32 = 480;
/// Colour quantisation speed of the GIF encoder, 1 (best) to 30 (fastest); 10 is the encoder's balance.
pub const GIF_QUANTISATION_SPEED: i32 = 10;

/// Assembles the frames `frame_NNNNNN.png` of `frames_dir`, in order, into an animated GIF at `path` (looping),
/// written whole or not at all. Returns the frame count; a folder without frames writes nothing.
pub fn assemble_gif(frames_dir: &Path, path: &Path) -> Result<usize, RenderError> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(frames_dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with("frame_") && n.ends_with(".png")
            })
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Ok(0);
    }
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, GIF_QUANTISATION_SPEED);
        enc.set_repeat(Repeat::Infinite)?;
        for f in &files {
            let mut img = image::open(f)?.to_rgba8();
            if img.width() > GIF_MAX_WIDTH {
                let h =
                    (img.height() as u64 * GIF_MAX_WIDTH as u64 / img.width() as u64).max(1) as u32;
                img = image::imageops::resize(
                    &img,
                    GIF_MAX_WIDTH,
                    h,
                    image::imageops::FilterType::Triangle,
                );
            }
            let frame = image::Frame::from_parts(
                img,
                0,
                0,
                image::Delay::from_numer_denom_ms(GIF_FRAME_DELAY_MS, 1),
            );
            enc.encode_frame(frame)?;
        }
    }
    write_atomic(path, &bytes)?;
    Ok(files.len())
}

fn host_state_from_vtp(
    d: &crate::io::snapshot::VtpData,
) -> Result<(HostState, ThermalFields), String> {
    use crate::io::snapshot::ArrayData;
    let n = d.points.len();
    let f32s = |name: &str, comps: usize| -> Result<Vec<f32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::F32 { components, values }) if *components == comps => {
                Ok(values.clone())
            }
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let u32s = |name: &str| -> Result<Vec<u32>, String> {
        match d.arrays.get(name) {
            Some(ArrayData::U32(v)) => Ok(v.clone()),
            Some(_) => Err(format!("array `{name}` has an unexpected type")),
            None => Err(format!("array `{name}` missing")),
        }
    };
    let vel = f32s("velocity", 3)?;
    let rho = f32s("density", 1)?;
    let pressure = f32s("pressure", 1)?;
    let vm = f32s("von_mises", 1)?;
    let eps = f32s("plastic_strain", 1)?;
    let material = u32s("material")?;
    let body = u32s("body")?;
    // Thermal fields and the phase history (absent in snapshots of runs without them).
    let phase = u32s("phase").unwrap_or_else(|_| vec![crate::sim::PHASE_NEVER_MELTED; n]);
    let th = ThermalFields {
        temperature: f32s("temperature", 1).unwrap_or_default(),
        liquid_fraction: f32s("liquid_fraction", 1).unwrap_or_default(),
    };
    let phase_bits = |p: u32| match p {
        crate::sim::PHASE_MELT => pword::LIQUID | pword::MELTED,
        crate::sim::PHASE_SOLIDIFIED => pword::MELTED,
        _ => 0,
    };
    let state = HostState {
        step: Default::default(),
        pos: d.points.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect(),
        vel: vel.chunks(3).map(|v| [v[0], v[1], v[2], 0.0]).collect(),
        acc: vec![[0.0; 4]; n],
        rho,
        vol: vec![0.0; n],
        mass: vec![0.0; n],
        energy: vec![[0.0; 4]; n],
        // A deviator with the snapshot's von Mises stress (uniaxial form) and plastic strain.
        dev: vm
            .iter()
            .zip(&eps)
            .map(|(v, e)| [2.0 * v / 3.0, -v / 3.0, -v / 3.0, 0.0, 0.0, 0.0, *e, 0.0])
            .collect(),
        pword: material
            .iter()
            .zip(&body)
            .zip(&phase)
            .map(|((m, b), p)| {
                (m & pword::MATERIAL_MASK) | (b << pword::BODY_SHIFT) | phase_bits(*p)
            })
            .collect(),
        heat: f32s("solidification_time", 1)
            .map(|t| t.iter().map(|t| [0.0, 0.0, 0.0, *t]).collect())
            .unwrap_or_else(|_| vec![[0.0, 0.0, 0.0, -1.0]; n]),
        impulse: vec![[0.0; 4]; n],
        ang_impulse: vec![[0.0; 4]; n],
        energy2: vec![[0.0; 4]; n],
        f_c: vec![[0.0; 4]; n],
        pressure,
    };
    Ok((state, th))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(points: &[([f32; 3], u32, f32)]) -> HostState {
        let n = points.len();
        HostState {
            pos: points
                .iter()
                .map(|(p, _, _)| [p[0], p[1], p[2], 0.0])
                .collect(),
            pword: points
                .iter()
                .map(|(_, phase, _)| match *phase {
                    crate::sim::PHASE_MELT => pword::LIQUID | pword::MELTED,
                    crate::sim::PHASE_SOLIDIFIED => pword::MELTED,
                    _ => 0,
                })
                .collect(),
            heat: points.iter().map(|(_, _, t)| [0.0, 0.0, 0.0, *t]).collect(),
            vel: vec![[0.0; 4]; n],
            ..Default::default()
        }
    }

    #[test]
    fn column_thickness_is_the_droplet_span_plus_dx() {
        let dx = 1.0;
        let s = state(&[
            // Column (0, 0): droplet material at z = 0, 1, 2 over a substrate particle at z = -1.
            ([0.5, 0.5, 0.0], crate::sim::PHASE_SOLIDIFIED, 1e-9),
            ([0.5, 0.5, 1.0], crate::sim::PHASE_SOLIDIFIED, 2e-9),
            ([0.5, 0.5, 2.0], crate::sim::PHASE_MELT, -1.0),
            ([0.5, 0.5, -1.0], crate::sim::PHASE_NEVER_MELTED, -1.0),
            // Column (3, 0): one particle.
            ([3.2, 0.1, 0.0], crate::sim::PHASE_SOLIDIFIED, 4e-9),
        ]);
        let t = column_thickness(&s, dx);
        assert_eq!(&t[..3], &[3.0, 3.0, 3.0]);
        assert_eq!(t[4], 1.0);
        let fc = frame_colouring(
            "solidification_time",
            &s,
            &ThermalFields::default(),
            1.0,
            dx,
        );
        let c = fc.explicit.unwrap();
        assert_eq!(c[0], ColourMap::Viridis.sample(0.0), "earliest frozen");
        assert_eq!(c[4], ColourMap::Viridis.sample(1.0), "latest frozen");
        assert_eq!(c[2], PHASE_COLOURS[0], "melt");
        assert_eq!(c[3], UNCOVERED_COLOUR, "never melted");
        assert_eq!(fc.legend[0].0, "1.0 ns");
        assert_eq!(fc.legend[1].0, "4.0 ns");
    }
}
