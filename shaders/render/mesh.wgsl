// Shaded triangle meshes (reconstructed surfaces) for the splat offscreen renderer.
//
// Vertices arrive already transformed to view space on the CPU, in units of
// the frame extent (x to the right, y up, z away from the camera), with a
// view-space unit normal and an RGBA colour each. The uniforms are those of
// uniforms.wgsl, as for particles.wgsl, so meshes and sphere impostors share one depth buffer.
// Lighting is Lambert + ambient and two-sided: a normal facing away from the
// camera is flipped, so a surface seen from inside is still lit.

// `Uniforms` and `u`: uniforms.wgsl, prepended.

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) colour: vec4<f32>,
};

@vertex
fn vs_main(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec4<f32>,
) -> VsOut {
    var out: VsOut;
    let z = clamp(0.5 + 0.5 * position.z / u.depth_half, 0.0, 1.0);
    out.clip = vec4<f32>(position.xy * u.scale, z, 1.0);
    out.normal = normal;
    out.colour = colour;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    // The camera looks along +z: a visible front face has a normal with z < 0.
    if (n.z > 0.0) {
        n = -n;
    }
    let diffuse = max(dot(n, u.light.xyz), 0.0);
    let ambient = u.light.w;
    let shade = ambient + (1.0 - ambient) * diffuse;
    return vec4<f32>(in.colour.rgb * shade, 1.0);
}
