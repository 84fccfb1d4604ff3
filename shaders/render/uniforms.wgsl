// The uniform block of the splat offscreen renderer's shaders (prepended to particles.wgsl and mesh.wgsl by
// src/render/mod.rs; its layout mirrors `Uniforms` there).

struct Uniforms {
    // View-space units -> NDC scale, per axis.
    scale: vec2<f32>,
    // Sphere radius in view-space units (particles only).
    radius: f32,
    // Half of the depth range covered by the depth buffer, view-space units.
    depth_half: f32,
    // xyz: unit vector towards the light (view space); w: ambient term.
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;
