//! Offscreen renderer for particle snapshots and reconstructed surfaces.
//!
//! Particles are drawn as shaded sphere impostors (one instanced quad each;
//! the fragment shader discards outside the disc, reconstructs the sphere
//! normal, applies Lambert + ambient shading and writes the sphere-surface
//! depth so that overlapping spheres intersect correctly). Surfaces are
//! triangle meshes with per-vertex normals and colours, lit the same way
//! (two-sided), in the same depth buffer. The camera is orthographic.
//! Colours come from a scalar field through a colour map, or from explicit
//! per-particle RGB (categorical colouring). A colour bar with tick labels
//! and title, and a time stamp, are drawn on the CPU into the read-back image
//! with the bundled TrueType font (see `font`).
//!
//! All view-space maths is done on the CPU in `f64`, relative to the frame
//! centre and in units of the frame extent, so micrometre-scale scenes keep
//! full precision on the GPU.

mod colour;
pub(crate) mod font;
mod overlay;

use std::path::Path;

use wgpu::util::DeviceExt;

pub use crate::render::colour::NAN_COLOUR;

const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// View-space direction towards the light (x right, y up, z into the screen):
/// upper left, in front of the scene.
const LIGHT_DIR: [f64; 3] = [-0.4, 0.55, -0.73];
const AMBIENT: f32 = 0.25;

/// Orthographic camera presets. "Up" is world +z except for [`Top`](Self::Top).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraPreset {
    /// Looks from direction (1, -1.4, 0.9) towards the centre, z up.
    Oblique,
    /// Looks along +y, z up (x to the right).
    Side,
    /// Looks down -z, y up (x to the right).
    Top,
    /// Like [`Side`](Self::Side), but only particles with
    /// `|y - center.y| < slab_half_width` are drawn (the impact-axis cut).
    CrossSection,
}

/// Colour maps for scalar fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColourMap {
    /// Sequential dark blue -> green -> yellow (viridis-like).
    Viridis,
    /// Diverging blue -> grey -> red (coolwarm-like).
    CoolWarm,
}

/// Everything about a frame except the particle data.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSpec {
    pub width: u32,
    pub height: u32,
    pub camera: CameraPreset,
    /// Look-at point, m.
    pub center: [f32; 3],
    /// Half-size of the region to show, m (sets the orthographic zoom; the
    /// square `[-extent, extent]^2` around the centre fits in the plot area).
    pub extent: f32,
    /// Half-width of the slab shown by [`CameraPreset::CrossSection`], m.
    pub slab_half_width: f32,
    /// Particle display radius, m.
    pub radius: f32,
    pub colour_map: ColourMap,
    /// Value range mapped onto the colour map; values outside are clamped.
    pub range: (f32, f32),
    /// Colour bar title, e.g. "velocity |v| m/s".
    pub title: String,
    /// Time stamp drawn at the top left, e.g. "t = 70.0 ns".
    pub time_label: String,
    pub background: [u8; 3],
    /// Categorical legend (label, colour) drawn instead of the colour bar when not empty (explicit colours).
    pub legend: Vec<(String, [u8; 3])>,
}

impl Default for FrameSpec {
    fn default() -> Self {
        FrameSpec {
            width: 800,
            height: 600,
            camera: CameraPreset::Oblique,
            center: [0.0; 3],
            extent: 1.0,
            slab_half_width: 0.1,
            radius: 0.01,
            colour_map: ColourMap::Viridis,
            range: (0.0, 1.0),
            title: String::new(),
            time_label: String::new(),
            background: [255, 255, 255],
            legend: Vec::new(),
        }
    }
}

/// Per-particle colouring.
///
/// `values` is mapped through the frame's colour map (NaN is drawn
/// magenta). When `explicit` is `Some`, its RGB overrides the map for every
/// particle, and `values` may then be empty.
#[derive(Clone, Copy, Debug)]
pub struct ParticleColours<'a> {
    pub values: &'a [f32],
    pub explicit: Option<&'a [[u8; 3]]>,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("frame size must be non-zero, got {width}x{height}")]
    ZeroSize { width: u32, height: u32 },
    #[error("length mismatch: `{argument}` has {actual} entries but `positions` has {expected}")]
    LengthMismatch {
        argument: &'static str,
        expected: usize,
        actual: usize,
    },
    #[error("frame {width}x{height} exceeds the device's max texture dimension {max_dimension}")]
    TooLarge {
        width: u32,
        height: u32,
        max_dimension: u32,
    },
    #[error("{what} needs {bytes} bytes, more than the device's max buffer size {max_bytes}")]
    BufferTooLarge {
        what: &'static str,
        bytes: u64,
        max_bytes: u64,
    },
    #[error("invalid frame spec: {0}")]
    InvalidSpec(String),
    #[error("GPU error: {0}")]
    Gpu(String),
    #[error("failed to read the frame back from the GPU: {0}")]
    Readback(String),
    #[error("image encoding failed: {0}")]
    Image(#[from] image::ImageError),
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
}

#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct Instance {
    /// View-space centre in extent units.
    centre: [f32; 3],
    colour: [u8; 4],
}

/// A triangle mesh to draw (world space), e.g. a reconstructed surface.
#[derive(Clone, Copy, Debug)]
pub struct MeshInput<'a> {
    pub vertices: &'a [[f32; 3]],
    /// Unit normal per vertex (any orientation: the shading is two-sided).
    pub normals: &'a [[f32; 3]],
    /// Colour per vertex.
    pub colours: &'a [[u8; 3]],
    /// Vertex indices, three per triangle.
    pub triangles: &'a [[u32; 3]],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct MeshVertex {
    /// View-space position in extent units.
    position: [f32; 3],
    /// View-space unit normal.
    normal: [f32; 3],
    colour: [u8; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    scale: [f32; 2],
    radius: f32,
    depth_half: f32,
    light: [f32; 4],
}

/// Orthographic camera basis: (right, up, forward), world space, unit length.
fn camera_basis(preset: CameraPreset) -> [[f64; 3]; 3] {
    match preset {
        CameraPreset::Side | CameraPreset::CrossSection => {
            [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
        }
        CameraPreset::Top => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
        CameraPreset::Oblique => {
            let fwd = normalize([-1.0, 1.4, -0.9]);
            let right = normalize(cross(fwd, [0.0, 0.0, 1.0]));
            let up = cross(right, fwd);
            [right, up, fwd]
        }
    }
}

/// Half the size on screen, along the larger of the camera's right and up axes, of a box with half-sizes
/// `half` (world units): the extent that shows the whole box.
pub fn projected_half_extent(preset: CameraPreset, half: [f64; 3]) -> f64 {
    let [right, up, _] = camera_basis(preset);
    let span = |axis: [f64; 3]| (0..3).map(|k| axis[k].abs() * half[k]).sum::<f64>();
    span(right).max(span(up))
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Renders particle frames offscreen. Pipelines are created once and reused.
pub struct Renderer {
    pipeline: wgpu::RenderPipeline,
    mesh_pipeline: wgpu::RenderPipeline,
    bind_group_layout: wgpu::BindGroupLayout,
}

/// Runs `f` inside validation and out-of-memory error scopes, turning any
/// captured error into [`RenderError::Gpu`].
fn gpu_scoped<T>(
    device: &wgpu::Device,
    f: impl FnOnce() -> Result<T, RenderError>,
) -> Result<T, RenderError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let out = f();
    let validation = pollster::block_on(validation.pop());
    let oom = pollster::block_on(oom.pop());
    if let Some(e) = validation.or(oom) {
        return Err(RenderError::Gpu(e.to_string()));
    }
    out
}

/// The uniform block shared by the render shaders, prepended to each (WGSL has no include).
const UNIFORMS_WGSL: &str = include_str!("../../shaders/render/uniforms.wgsl");

/// A render pipeline of the frame's colour and depth formats (depth test on, no culling, no blending) from the
/// WGSL `source` (entry points `vs_main`, `fs_main`) named `label`.
fn draw_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    (label, source): (&str, &str),
    vertices: wgpu::VertexBufferLayout,
    topology: wgpu::PrimitiveTopology,
) -> wgpu::RenderPipeline {
    let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(format!("{UNIFORMS_WGSL}\n{source}").into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: &shader,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(vertices)],
        },
        primitive: wgpu::PrimitiveState {
            topology,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &shader,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOUR_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl Renderer {
    pub fn new(device: &wgpu::Device) -> Result<Self, RenderError> {
        gpu_scoped(device, || {
            let bind_group_layout =
                device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("render::uniforms"),
                    entries: &[wgpu::BindGroupLayoutEntry {
                        binding: 0,
                        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                        ty: wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Uniform,
                            has_dynamic_offset: false,
                            min_binding_size: wgpu::BufferSize::new(
                                std::mem::size_of::<Uniforms>() as u64,
                            ),
                        },
                        count: None,
                    }],
                });
            let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("render"),
                bind_group_layouts: &[Some(&bind_group_layout)],
                immediate_size: 0,
            });
            let pipeline = draw_pipeline(
                device,
                &layout,
                (
                    "render::particles",
                    include_str!("../../shaders/render/particles.wgsl"),
                ),
                wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Instance>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
                },
                wgpu::PrimitiveTopology::TriangleStrip,
            );
            let mesh_pipeline = draw_pipeline(
                device,
                &layout,
                (
                    "render::mesh",
                    include_str!("../../shaders/render/mesh.wgsl"),
                ),
                wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![
                        0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4
                    ],
                },
                wgpu::PrimitiveTopology::TriangleList,
            );
            Ok(Renderer {
                pipeline,
                mesh_pipeline,
                bind_group_layout,
            })
        })
    }

    /// Renders one frame of particles and reads it back as an RGBA image (row 0 = top).
    pub fn render(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        positions: &[[f32; 3]],
        colours: &ParticleColours,
        spec: &FrameSpec,
    ) -> Result<image::RgbaImage, RenderError> {
        self.render_with_meshes(device, queue, positions, colours, &[], spec)
    }

    /// Renders particles and triangle meshes together (one depth buffer) and reads the frame back as an RGBA
    /// image (row 0 = top). The cross-section camera cuts particles only: meshes are drawn whole.
    pub fn render_with_meshes(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        positions: &[[f32; 3]],
        colours: &ParticleColours,
        meshes: &[MeshInput],
        spec: &FrameSpec,
    ) -> Result<image::RgbaImage, RenderError> {
        let (width, height) = (spec.width, spec.height);
        if width == 0 || height == 0 {
            return Err(RenderError::ZeroSize { width, height });
        }
        let n = positions.len();
        match colours.explicit {
            Some(ex) if ex.len() != n => {
                return Err(RenderError::LengthMismatch {
                    argument: "colours.explicit",
                    expected: n,
                    actual: ex.len(),
                });
            }
            Some(_) if colours.values.is_empty() => {}
            _ if colours.values.len() != n => {
                return Err(RenderError::LengthMismatch {
                    argument: "colours.values",
                    expected: n,
                    actual: colours.values.len(),
                });
            }
            _ => {}
        }
        for m in meshes {
            for (argument, actual) in [
                ("mesh normals", m.normals.len()),
                ("mesh colours", m.colours.len()),
            ] {
                if actual != m.vertices.len() {
                    return Err(RenderError::LengthMismatch {
                        argument,
                        expected: m.vertices.len(),
                        actual,
                    });
                }
            }
            if m.triangles
                .iter()
                .flatten()
                .any(|&i| i as usize >= m.vertices.len())
            {
                return Err(RenderError::InvalidSpec(
                    "a mesh triangle refers to a missing vertex".into(),
                ));
            }
        }
        validate_spec(spec)?;
        let limits = device.limits();
        let max_dimension = limits.max_texture_dimension_2d;
        if width > max_dimension || height > max_dimension {
            return Err(RenderError::TooLarge {
                width,
                height,
                max_dimension,
            });
        }
        let padded_row =
            u64::from(width * 4).next_multiple_of(u64::from(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT));
        let readback_bytes = padded_row * u64::from(height);
        if readback_bytes > limits.max_buffer_size {
            return Err(RenderError::BufferTooLarge {
                what: "frame read-back",
                bytes: readback_bytes,
                max_bytes: limits.max_buffer_size,
            });
        }

        let (instances, depth_max) = build_instances(positions, colours, spec);
        let (mesh_vertices, mesh_indices, mesh_depth_max) = build_mesh_vertices(meshes, spec);
        let depth_max = depth_max.max(mesh_depth_max);
        for (what, bytes) in [
            (
                "particle instances",
                std::mem::size_of_val(instances.as_slice()),
            ),
            (
                "mesh vertices",
                std::mem::size_of_val(mesh_vertices.as_slice()),
            ),
            (
                "mesh indices",
                std::mem::size_of_val(mesh_indices.as_slice()),
            ),
        ] {
            if bytes as u64 > limits.max_buffer_size {
                return Err(RenderError::BufferTooLarge {
                    what,
                    bytes: bytes as u64,
                    max_bytes: limits.max_buffer_size,
                });
            }
        }

        let plot_w = overlay::plot_width(width);
        let short = f64::from(plot_w.min(height));
        let radius_units = f64::from(spec.radius) / f64::from(spec.extent);
        let light = normalize(LIGHT_DIR);
        let uniforms = Uniforms {
            scale: [
                (short / f64::from(plot_w)) as f32,
                (short / f64::from(height)) as f32,
            ],
            radius: radius_units as f32,
            depth_half: (depth_max + 2.0 * radius_units + 1.0) as f32,
            light: [light[0] as f32, light[1] as f32, light[2] as f32, AMBIENT],
        };

        let readback = gpu_scoped(device, || {
            self.encode_and_submit(
                device,
                queue,
                &instances,
                (&mesh_vertices, &mesh_indices),
                &uniforms,
                (width, height, plot_w),
                spec.background,
                padded_row,
            )
        })?;

        let (tx, rx) = std::sync::mpsc::channel();
        readback.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut img = image::RgbaImage::new(width, height);
        {
            let view = readback
                .get_mapped_range(..)
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            let row_bytes = (width * 4) as usize;
            for (y, dst) in img.chunks_exact_mut(row_bytes).enumerate() {
                let start = y * padded_row as usize;
                dst.copy_from_slice(&view[start..start + row_bytes]);
            }
        }
        readback.unmap();

        overlay::draw(&mut img, spec);
        Ok(img)
    }

    #[allow(clippy::too_many_arguments)]
    fn encode_and_submit(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        instances: &[Instance],
        (mesh_vertices, mesh_indices): (&[MeshVertex], &[u32]),
        uniforms: &Uniforms,
        (width, height, plot_w): (u32, u32, u32),
        background: [u8; 3],
        padded_row: u64,
    ) -> Result<wgpu::Buffer, RenderError> {
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("render::colour"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOUR_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("render::depth"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let target_view = target.create_view(&Default::default());
        let depth_view = depth.create_view(&Default::default());
        let uniform_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("render::uniforms"),
            contents: bytemuck::bytes_of(uniforms),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render::uniforms"),
            layout: &self.bind_group_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform_buffer.as_entire_binding(),
            }],
        });
        let instance_buffer = (!instances.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("render::instances"),
                contents: bytemuck::cast_slice(instances),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let mesh_buffers = (!mesh_indices.is_empty()).then(|| {
            let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("render::mesh_vertices"),
                contents: bytemuck::cast_slice(mesh_vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
            let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("render::mesh_indices"),
                contents: bytemuck::cast_slice(mesh_indices),
                usage: wgpu::BufferUsages::INDEX,
            });
            (vertices, indices)
        });
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render::readback"),
            size: padded_row * u64::from(height),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });

        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("render::frame"),
        });
        {
            let [r, g, b] = background.map(|c| f64::from(c) / 255.0);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("render::particles"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_viewport(0.0, 0.0, plot_w as f32, height as f32, 0.0, 1.0);
            pass.set_scissor_rect(0, 0, plot_w, height);
            pass.set_bind_group(0, &bind_group, &[]);
            if let Some(buffer) = &instance_buffer {
                pass.set_pipeline(&self.pipeline);
                pass.set_vertex_buffer(0, buffer.slice(..));
                pass.draw(0..4, 0..instances.len() as u32);
            }
            if let Some((vertices, indices)) = &mesh_buffers {
                pass.set_pipeline(&self.mesh_pipeline);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh_indices.len() as u32, 0, 0..1);
            }
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row as u32),
                    rows_per_image: Some(height),
                },
            },
            size,
        );
        queue.submit([encoder.finish()]);
        Ok(readback)
    }
}

fn validate_spec(spec: &FrameSpec) -> Result<(), RenderError> {
    let bad = |what: &str| Err(RenderError::InvalidSpec(what.to_string()));
    if !(spec.extent.is_finite() && spec.extent > 0.0) {
        return bad(&format!(
            "extent must be finite and > 0, got {}",
            spec.extent
        ));
    }
    if !(spec.radius.is_finite() && spec.radius > 0.0) {
        return bad(&format!(
            "radius must be finite and > 0, got {}",
            spec.radius
        ));
    }
    if spec.center.iter().any(|c| !c.is_finite()) {
        return bad(&format!("center must be finite, got {:?}", spec.center));
    }
    if !(spec.range.0.is_finite() && spec.range.1.is_finite()) {
        return bad(&format!("range must be finite, got {:?}", spec.range));
    }
    if spec.camera == CameraPreset::CrossSection
        && !(spec.slab_half_width.is_finite() && spec.slab_half_width > 0.0)
    {
        return bad(&format!(
            "slab_half_width must be finite and > 0 for CrossSection, got {}",
            spec.slab_half_width
        ));
    }
    Ok(())
}

/// View-space instances (extent units) and the largest |depth| among them.
/// Particles with non-finite positions, or outside the cross-section slab,
/// are dropped.
fn build_instances(
    positions: &[[f32; 3]],
    colours: &ParticleColours,
    spec: &FrameSpec,
) -> (Vec<Instance>, f64) {
    let [right, up, fwd] = camera_basis(spec.camera);
    let c = spec.center.map(f64::from);
    let inv_extent = 1.0 / f64::from(spec.extent);
    let slab = (spec.camera == CameraPreset::CrossSection).then(|| f64::from(spec.slab_half_width));
    let mut depth_max = 0.0f64;
    let mut out = Vec::with_capacity(positions.len());
    for (i, p) in positions.iter().enumerate() {
        let d = [
            f64::from(p[0]) - c[0],
            f64::from(p[1]) - c[1],
            f64::from(p[2]) - c[2],
        ];
        if let Some(half) = slab {
            if d[1].abs().partial_cmp(&half) != Some(std::cmp::Ordering::Less) {
                continue;
            }
        }
        let v = [
            dot(d, right) * inv_extent,
            dot(d, up) * inv_extent,
            dot(d, fwd) * inv_extent,
        ];
        if !v.iter().all(|x| x.is_finite() && x.abs() < 1e30) {
            continue;
        }
        depth_max = depth_max.max(v[2].abs());
        let rgb = match colours.explicit {
            Some(ex) => ex[i],
            None => spec.colour_map.colour_of(colours.values[i], spec.range),
        };
        out.push(Instance {
            centre: v.map(|x| x as f32),
            colour: [rgb[0], rgb[1], rgb[2], 255],
        });
    }
    (out, depth_max)
}

/// View-space vertices (extent units) and indices of `meshes`, merged, and the largest |depth| among them.
/// Triangles with a non-finite vertex are dropped; a zero normal is replaced by one facing the camera.
fn build_mesh_vertices(meshes: &[MeshInput], spec: &FrameSpec) -> (Vec<MeshVertex>, Vec<u32>, f64) {
    let [right, up, fwd] = camera_basis(spec.camera);
    let c = spec.center.map(f64::from);
    let inv_extent = 1.0 / f64::from(spec.extent);
    let mut depth_max = 0.0f64;
    let mut vertices = Vec::with_capacity(meshes.iter().map(|m| m.vertices.len()).sum());
    let mut indices = Vec::with_capacity(meshes.iter().map(|m| 3 * m.triangles.len()).sum());
    for m in meshes {
        let base = vertices.len() as u32;
        let mut finite = Vec::with_capacity(m.vertices.len());
        for ((p, n), rgb) in m.vertices.iter().zip(m.normals).zip(m.colours) {
            let d = [0, 1, 2].map(|k| f64::from(p[k]) - c[k]);
            let v = [dot(d, right), dot(d, up), dot(d, fwd)].map(|x| x * inv_extent);
            let ok = v.iter().all(|x| x.is_finite() && x.abs() < 1e30);
            finite.push(ok);
            if ok {
                depth_max = depth_max.max(v[2].abs());
            }
            let nw = n.map(f64::from);
            let nv = [dot(nw, right), dot(nw, up), dot(nw, fwd)];
            let normal = if dot(nv, nv) > 0.0 && nv.iter().all(|x| x.is_finite()) {
                normalize(nv)
            } else {
                [0.0, 0.0, -1.0]
            };
            vertices.push(MeshVertex {
                position: v.map(|x| if ok { x as f32 } else { 0.0 }),
                normal: normal.map(|x| x as f32),
                colour: [rgb[0], rgb[1], rgb[2], 255],
            });
        }
        for t in m.triangles {
            if t.iter().all(|&i| finite[i as usize]) {
                indices.extend(t.iter().map(|&i| base + i));
            }
        }
    }
    (vertices, indices, depth_max)
}

/// Saves `img` as PNG atomically: written to a temporary file in the same
/// folder, then renamed over `path`.
pub fn save_png(img: &image::RgbaImage, path: &Path) -> Result<(), RenderError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| {
            RenderError::Io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("not a file path: {}", path.display()),
            ))
        })?
        .to_string_lossy();
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let unique = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.{}.{unique}.tmp", std::process::id()));
    let result = img
        .save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(RenderError::from)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(RenderError::from));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests;
