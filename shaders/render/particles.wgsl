// Sphere impostors for the splat offscreen renderer.
//
// Particle centres arrive already transformed to view space on the CPU, in
// units of the frame extent: x to the right, y up, z away from the camera.
// Each instance is a screen-aligned quad (triangle strip, 4 vertices); the
// fragment stage discards outside the unit disc, reconstructs the sphere
// normal and writes the depth of the sphere surface so that overlapping
// spheres intersect correctly.

// `Uniforms` and `u`: uniforms.wgsl, prepended.

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) colour: vec4<f32>,
    @location(2) centre_z: f32,
};

fn depth_of(z: f32) -> f32 {
    return clamp(0.5 + 0.5 * z / u.depth_half, 0.0, 1.0);
}

@vertex
fn vs_main(
    @builtin(vertex_index) vi: u32,
    @location(0) centre: vec3<f32>,
    @location(1) colour: vec4<f32>,
) -> VsOut {
    let corner = vec2<f32>(f32(vi & 1u) * 2.0 - 1.0, f32((vi >> 1u) & 1u) * 2.0 - 1.0);
    let xy = (centre.xy + corner * u.radius) * u.scale;
    var out: VsOut;
    out.clip = vec4<f32>(xy, depth_of(centre.z - u.radius), 1.0);
    out.uv = corner;
    out.colour = colour;
    out.centre_z = centre.z;
    return out;
}

struct FsOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_main(in: VsOut) -> FsOut {
    let r2 = dot(in.uv, in.uv);
    if (r2 > 1.0) {
        discard;
    }
    let nz = sqrt(max(1.0 - r2, 0.0));
    // The camera looks along +z, so the visible hemisphere faces -z.
    let n = vec3<f32>(in.uv.x, in.uv.y, -nz);
    let diffuse = max(dot(n, u.light.xyz), 0.0);
    let ambient = u.light.w;
    let shade = ambient + (1.0 - ambient) * diffuse;
    var out: FsOut;
    out.colour = vec4<f32>(in.colour.rgb * shade, 1.0);
    out.depth = depth_of(in.centre_z - nz * u.radius);
    return out;
}
