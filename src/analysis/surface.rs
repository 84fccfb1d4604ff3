//! Surfaces of the bodies, reconstructed from the particles with `splashsurf_lib`.
//!
//! Each body is reconstructed on its own, so the splat and the substrate keep two surfaces where they touch.
//! splashsurf sums an SPH density of the body's particles (its cubic spline kernel, compact support
//! [`SurfaceOutput::support_dx`] dx, each particle a cube of volume dx^3) on a marching-cubes grid of
//! [`SurfaceOutput::cube_dx`] dx and extracts the surface where that density crosses
//! [`SurfaceOutput::iso_threshold`] of the rest density. Positions are shifted to the body's lowest corner and
//! scaled to units of dx before the reconstruction (f32 then resolves the micrometre scale evenly) and mapped back
//! after. A vertex's field value is the SPH interpolation of the particle values there, normalised by the sum of
//! the kernel weights (splashsurf's Shepard correction): a uniform field is reproduced exactly, and the value is
//! a weighted mean of the particles within the kernel's support, so at the surface it leans towards the values
//! inside.

use std::time::Instant;

use splashsurf_lib::nalgebra::Vector3;
use splashsurf_lib::sph_interpolation::SphInterpolator;
use splashsurf_lib::{reconstruct_surface, Parameters, SpatialDecomposition};

use crate::gpu::layout::pword;
use crate::scene::SurfaceOutput;
use crate::sim::HostState;

/// splashsurf's particle radius for a particle of volume dx^3: it treats a particle as a cube of edge twice its
/// radius (`kernel::Volume::cube_particle`), in units of dx.
const PARTICLE_RADIUS_DX: f32 = 0.5;

/// The surface of one body.
pub struct BodySurface {
    /// Body index (scene order).
    pub body: u32,
    /// Vertex positions, m.
    pub vertices: Vec<[f32; 3]>,
    /// Unit vertex normals (area-weighted over the adjacent triangles).
    pub normals: Vec<[f32; 3]>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
    /// Indices of the body's particles that entered the reconstruction (finite positions).
    particles: Vec<usize>,
    /// Vertices in the reconstruction's units (dx, from the body's corner).
    local: Vec<Vector3<f32>>,
    /// None when the body produced no surface.
    interpolator: Option<SphInterpolator<f32>>,
}

impl BodySurface {
    /// The SPH interpolation of a per-particle field (one value per particle of the whole state) at the
    /// vertices. NaN where a contributing particle's value is NaN.
    pub fn interpolate(&self, per_particle: &[f32]) -> Vec<f32> {
        let Some(ip) = &self.interpolator else {
            return Vec::new();
        };
        let q: Vec<f32> = self.particles.iter().map(|&i| per_particle[i]).collect();
        ip.interpolate_scalar_quantity(&q, &self.local, true)
    }

    /// The interpolation of per-particle colours at the vertices (channel by channel).
    pub fn interpolate_colours(&self, per_particle: &[[u8; 3]]) -> Vec<[u8; 3]> {
        let Some(ip) = &self.interpolator else {
            return Vec::new();
        };
        let q: Vec<Vector3<f32>> = self
            .particles
            .iter()
            .map(|&i| {
                let c = per_particle[i].map(f32::from);
                Vector3::new(c[0], c[1], c[2])
            })
            .collect();
        ip.interpolate_vector_quantity(&q, &self.local, true)
            .iter()
            .map(|v| [v.x, v.y, v.z].map(|c| c.round().clamp(0.0, 255.0) as u8))
            .collect()
    }
}

/// The surfaces of all bodies at one moment.
pub struct Surfaces {
    pub bodies: Vec<BodySurface>,
    /// Wall-clock time of the reconstruction, s.
    pub seconds: f64,
}

impl Surfaces {
    /// Total vertex and triangle counts.
    pub fn counts(&self) -> (usize, usize) {
        self.bodies.iter().fold((0, 0), |(v, t), b| {
            (v + b.vertices.len(), t + b.triangles.len())
        })
    }
}

/// Reconstructs the surface of every body of `s` (particle spacing `dx`, m).
pub fn reconstruct(s: &HostState, dx: f64, p: &SurfaceOutput) -> Result<Surfaces, String> {
    reconstruct_where(s, dx, p, |_| true)
}

/// Reconstructs the surface of every body of `s` from the particles at the positions that `keep` (m) accepts
/// (e.g. one half of a cut).
pub fn reconstruct_where(
    s: &HostState,
    dx: f64,
    p: &SurfaceOutput,
    keep: impl Fn([f32; 3]) -> bool,
) -> Result<Surfaces, String> {
    let start = Instant::now();
    let body_of = |i: usize| (s.pword[i] >> pword::BODY_SHIFT) & pword::MATERIAL_MASK;
    let finite = |i: usize| {
        let x = [s.pos[i][0], s.pos[i][1], s.pos[i][2]];
        x.iter().all(|c| c.is_finite()) && keep(x)
    };
    let n_bodies = (0..s.len()).filter(|&i| finite(i)).map(body_of).max();
    let mut bodies = Vec::new();
    for body in 0..n_bodies.map_or(0, |b| b + 1) {
        let particles: Vec<usize> = (0..s.len())
            .filter(|&i| finite(i) && body_of(i) == body)
            .collect();
        if particles.is_empty() {
            continue;
        }
        bodies.push(reconstruct_body(s, body, particles, dx, p)?);
    }
    Ok(Surfaces {
        bodies,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn reconstruct_body(
    s: &HostState,
    body: u32,
    particles: Vec<usize>,
    dx: f64,
    p: &SurfaceOutput,
) -> Result<BodySurface, String> {
    let corner = [0, 1, 2].map(|k| {
        particles
            .iter()
            .map(|&i| f64::from(s.pos[i][k]))
            .fold(f64::MAX, f64::min)
    });
    let to_local = |x: [f32; 4]| {
        let l = [0, 1, 2].map(|k| ((f64::from(x[k]) - corner[k]) / dx) as f32);
        Vector3::new(l[0], l[1], l[2])
    };
    let positions: Vec<Vector3<f32>> = particles.iter().map(|&i| to_local(s.pos[i])).collect();
    let mut params = Parameters::new(PARTICLE_RADIUS_DX, p.support_dx as f32, p.cube_dx as f32);
    // Densities are relative to the rest density: a particle's mass is its volume.
    params.rest_density = 1.0;
    params.iso_surface_threshold = p.iso_threshold as f32;
    params.spatial_decomposition = SpatialDecomposition::default();
    let rec = reconstruct_surface::<i64, f32>(&positions, &params)
        .map_err(|e| format!("surface reconstruction of body {body}: {e:#}"))?;
    let mesh = &rec.mesh;
    let normals = mesh.par_vertex_normals();
    let local = mesh.vertices.clone();
    let vertices = local
        .iter()
        .map(|v| [0, 1, 2].map(|k| (corner[k] + f64::from(v[k]) * dx) as f32))
        .collect();
    let triangles = mesh.triangles.iter().map(|t| t.map(|i| i as u32)).collect();
    let interpolator = match &rec.particle_densities {
        Some(d) if !local.is_empty() => Some(SphInterpolator::new(
            &positions,
            d,
            params.rest_density * (2.0 * PARTICLE_RADIUS_DX).powi(3),
            params.compact_support_radius,
        )),
        _ => None,
    };
    Ok(BodySurface {
        body,
        vertices,
        normals: normals.iter().map(|n| [n.x, n.y, n.z]).collect(),
        triangles,
        particles,
        local,
        interpolator,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ball of radius `r` (units of dx, dx = `dx` m) on the cubic lattice, centred at `c` m, as body `body`.
    fn ball(r: f64, dx: f64, c: [f64; 3], body: u32) -> Vec<([f32; 4], u32)> {
        let n = r.ceil() as i32;
        let mut out = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let l = [i, j, k].map(|x| f64::from(x) + 0.5);
                    if (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt() <= r {
                        let p = [0, 1, 2].map(|a| (c[a] + l[a] * dx) as f32);
                        out.push(([p[0], p[1], p[2], 0.0], body << pword::BODY_SHIFT));
                    }
                }
            }
        }
        out
    }

    fn state(parts: &[([f32; 4], u32)]) -> HostState {
        HostState {
            pos: parts.iter().map(|p| p.0).collect(),
            pword: parts.iter().map(|p| p.1).collect(),
            ..Default::default()
        }
    }

    /// Volume enclosed by a closed triangle mesh (divergence theorem), in the mesh's units cubed.
    fn enclosed_volume(v: &[[f32; 3]], t: &[[u32; 3]]) -> f64 {
        let p = |i: u32| v[i as usize].map(f64::from);
        t.iter()
            .map(|tri| {
                let [a, b, c] = tri.map(p);
                let cross = [
                    b[1] * c[2] - b[2] * c[1],
                    b[2] * c[0] - b[0] * c[2],
                    b[0] * c[1] - b[1] * c[0],
                ];
                (a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0
            })
            .sum()
    }

    /// Every edge of a closed 2-manifold mesh is shared by exactly two triangles, once in each direction.
    fn is_closed_and_oriented(t: &[[u32; 3]]) -> bool {
        let mut edges = std::collections::HashMap::new();
        for tri in t {
            for k in 0..3 {
                *edges.entry((tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn a_lattice_ball_gives_a_closed_surface_around_its_particles_volume() {
        // dx = 10 um far from the origin: the reconstruction's own units must not lose the micrometre scale.
        let dx = 1e-5;
        let r = 6.0;
        let parts = ball(r, dx, [3e-3, -2e-3, 1e-3], 0);
        let s = state(&parts);
        let sf = reconstruct(&s, dx, &SurfaceOutput::default()).unwrap();
        assert_eq!(sf.bodies.len(), 1);
        let b = &sf.bodies[0];
        assert!(b.triangles.len() > 100, "{} triangles", b.triangles.len());
        assert!(is_closed_and_oriented(&b.triangles));
        // The particles stand for a volume N dx^3. A surface placed within half a marching cube (cube_dx / 2) of
        // the radius of that volume encloses it to within 3 (cube_dx / 2) / R.
        let v_particles = parts.len() as f64 * dx.powi(3);
        let v_mesh = enclosed_volume(&b.vertices, &b.triangles).abs();
        let bound = 3.0 * 0.5 * SurfaceOutput::default().cube_dx / r;
        let rel = (v_mesh - v_particles).abs() / v_particles;
        eprintln!(
            "ball R = {r} dx: {} particles, mesh volume / N dx^3 - 1 = {:.4}",
            parts.len(),
            v_mesh / v_particles - 1.0
        );
        assert!(
            rel < bound,
            "mesh volume {v_mesh:e} vs particles {v_particles:e}: {rel:.3} >= {bound:.3}"
        );
        // Normals point away from the centre (outward) and have unit length.
        let c = [3e-3, -2e-3, 1e-3];
        let outward = b
            .vertices
            .iter()
            .zip(&b.normals)
            .filter(|(p, n)| {
                (0..3)
                    .map(|k| (f64::from(p[k]) - c[k]) * f64::from(n[k]))
                    .sum::<f64>()
                    > 0.0
            })
            .count();
        assert!(
            outward as f64 > 0.95 * b.vertices.len() as f64,
            "{outward} of {}",
            b.vertices.len()
        );
        for n in &b.normals {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-4, "normal length {l}");
        }
    }

    #[test]
    fn bodies_get_separate_surfaces_and_interpolation_reproduces_a_linear_field() {
        let dx = 1.0;
        let mut parts = ball(4.0, dx, [0.0, 0.0, 0.0], 0);
        // A second body touching the first (0.5 dx gap between lattice sites): it must not merge with it.
        parts.extend(ball(4.0, dx, [9.0, 0.0, 0.0], 1));
        let s = state(&parts);
        let sf = reconstruct(&s, dx, &SurfaceOutput::default()).unwrap();
        assert_eq!(sf.bodies.iter().map(|b| b.body).collect::<Vec<_>>(), [0, 1]);
        for b in &sf.bodies {
            assert!(is_closed_and_oriented(&b.triangles));
            let cx = if b.body == 0 { 0.0 } else { 9.0 };
            assert!(b.vertices.iter().all(|v| (v[0] - cx).abs() < 6.0));
        }
        // A uniform field comes back exactly; a field linear in x (slope 2) as a weighted mean of the particle
        // values within the support (2 dx), so within slope x support of the vertex's own value.
        let uniform = vec![7.25f32; s.len()];
        let slope = 2.0f32;
        let f: Vec<f32> = s.pos.iter().map(|p| slope * p[0] + 1.0).collect();
        let support = SurfaceOutput::default().support_dx as f32;
        for b in &sf.bodies {
            let u = b.interpolate(&uniform);
            assert!(
                u.iter().all(|x| (x - 7.25).abs() < 1e-5),
                "uniform field changed"
            );
            let at = b.interpolate(&f);
            assert_eq!(at.len(), b.vertices.len());
            let worst = b
                .vertices
                .iter()
                .zip(&at)
                .map(|(v, x)| (x - (slope * v[0] + 1.0)).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < slope * support, "worst linear-field error {worst}");
            let grey = b.interpolate_colours(&vec![[40, 120, 200]; s.len()]);
            assert!(
                grey.iter().all(|c| *c == [40, 120, 200]),
                "uniform colours stay uniform"
            );
        }
    }

    #[test]
    fn particles_left_out_by_the_cut_and_non_finite_ones_are_not_reconstructed() {
        let dx = 1.0;
        let mut parts = ball(4.0, dx, [0.0, 0.0, 0.0], 0);
        parts.push(([f32::NAN, 0.0, 0.0, 0.0], 0));
        let s = state(&parts);
        let half = reconstruct_where(&s, dx, &SurfaceOutput::default(), |x| x[1] >= 0.0).unwrap();
        let b = &half.bodies[0];
        assert!(is_closed_and_oriented(&b.triangles));
        // The cut face lies near y = 0 (within the kernel's reach of the first kept layer at y = 0.5).
        let ymin = b.vertices.iter().map(|v| v[1]).fold(f32::MAX, f32::min);
        assert!((-1.0..=0.5).contains(&ymin), "lowest y {ymin}");
        assert!(b.vertices.iter().all(|v| v.iter().all(|c| c.is_finite())));
    }
}
