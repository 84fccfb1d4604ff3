//! Particle generation: fills every body with a simple cubic lattice.
//!
//! * Box: points `min + (k + 0.5) dx`, k = 0..n-1, with n = round((max - min) / dx)
//!   (at least 1) per axis, so a box whose extent is a multiple of dx is tiled exactly.
//! * Sphere: points `center + (i + 0.5) dx` for integer i, kept when the offset from
//!   the centre has length <= radius; the point set is exactly symmetric about the centre.
//!
//! Every particle gets mass rho0 dx^3 and density rho0 of its material. With
//! `jitter > 0` each coordinate is then displaced by uniform(-jitter, jitter) dx
//! from a deterministic splitmix64 stream seeded by `discretisation.seed`
//! (consumed in body order, then lattice order). Clamping (`fixed_below`) uses the
//! undisplaced lattice position.

use crate::scene::{Body, Scene, SceneError, Shape};

/// Largest number of particles a scene may generate.
pub const MAX_PARTICLES: usize = 200_000_000;

/// Particle arrays (structure of arrays), all of the same length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleSet {
    /// Position, m.
    pub pos: Vec<[f64; 3]>,
    /// Velocity, m/s.
    pub vel: Vec<[f64; 3]>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// Density, kg/m^3.
    pub density: Vec<f64>,
    /// Temperature, deg C.
    pub temperature: Vec<f64>,
    /// Material index into `scene.materials` in `BTreeMap` iteration order.
    pub material: Vec<u32>,
    /// Index of the body in `scene.bodies`.
    pub body: Vec<u32>,
    /// Whether the particle is clamped in place.
    pub fixed: Vec<bool>,
}

impl ParticleSet {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    fn with_capacity(n: usize) -> Self {
        ParticleSet {
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            density: Vec::with_capacity(n),
            temperature: Vec::with_capacity(n),
            material: Vec::with_capacity(n),
            body: Vec::with_capacity(n),
            fixed: Vec::with_capacity(n),
        }
    }
}

/// Index of material `name` in `scene.materials` (`BTreeMap` order).
pub fn material_index(scene: &Scene, name: &str) -> Option<u32> {
    scene
        .materials
        .keys()
        .position(|k| k == name)
        .and_then(|i| u32::try_from(i).ok())
}

/// splitmix64: a small, fast, deterministic 64-bit generator.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        2.0 * unit - 1.0
    }
}

/// Number of lattice cells per axis of a box.
fn box_cells(min: [f64; 3], max: [f64; 3], dx: f64) -> [usize; 3] {
    std::array::from_fn(|k| ((max[k] - min[k]) / dx).round().max(1.0) as usize)
}

/// Half-width m of the index range -m-1..=m covering a sphere of radius r.
fn sphere_half_range(radius: f64, dx: f64) -> i64 {
    (radius / dx).ceil() as i64
}

/// Whether the offset `o` from a cylinder's centre lies inside it (axis `a`, unit; relative slack against
/// rounding at the surface, as the sphere's).
fn in_cylinder(o: [f64; 3], a: [f64; 3], radius: f64, length: f64) -> bool {
    let along = o[0] * a[0] + o[1] * a[1] + o[2] * a[2];
    let r2 = o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - along * along;
    let half = 0.5 * length;
    along.abs() <= half * (1.0 + 1e-12) && r2 <= radius * radius * (1.0 + 1e-12)
}

/// Calls `f` with every undisplaced lattice point of `shape`, in a fixed order.
fn for_each_lattice_point(shape: &Shape, dx: f64, mut f: impl FnMut([f64; 3])) {
    match *shape {
        Shape::Box { min, max } => {
            let [nx, ny, nz] = box_cells(min, max, dx);
            for k in 0..nz {
                let z = min[2] + (k as f64 + 0.5) * dx;
                for j in 0..ny {
                    let y = min[1] + (j as f64 + 0.5) * dx;
                    for i in 0..nx {
                        f([min[0] + (i as f64 + 0.5) * dx, y, z]);
                    }
                }
            }
        }
        Shape::Sphere { center, radius } => {
            let m = sphere_half_range(radius, dx);
            // Offsets (i + 0.5) dx are exactly antisymmetric under i -> -1 - i,
            // so the inclusion test and the point set are symmetric about the centre.
            let r2 = radius * radius * (1.0 + 1e-12);
            let offset = |i: i64| (i as f64 + 0.5) * dx;
            for k in -m - 1..=m {
                let oz = offset(k);
                for j in -m - 1..=m {
                    let oy = offset(j);
                    let dyz = oy * oy + oz * oz;
                    if dyz > r2 {
                        continue;
                    }
                    for i in -m - 1..=m {
                        let ox = offset(i);
                        if ox * ox + dyz <= r2 {
                            f([center[0] + ox, center[1] + oy, center[2] + oz]);
                        }
                    }
                }
            }
        }
        Shape::Cylinder {
            center,
            axis,
            radius,
            length,
        } => {
            // The lattice is centred on the centre as the sphere's (offsets (i + 0.5) dx), so a cylinder along a
            // lattice axis is filled symmetrically; the range covers the bounding sphere.
            let m = sphere_half_range(radius.hypot(0.5 * length), dx);
            let offset = |i: i64| (i as f64 + 0.5) * dx;
            for k in -m - 1..=m {
                for j in -m - 1..=m {
                    for i in -m - 1..=m {
                        let o = [offset(i), offset(j), offset(k)];
                        if in_cylinder(o, axis, radius, length) {
                            f([center[0] + o[0], center[1] + o[1], center[2] + o[2]]);
                        }
                    }
                }
            }
        }
    }
}

/// Rough particle count of a body (exact for boxes), used to refuse absurd
/// scenes before enumerating them.
fn estimated_count(body: &Body, dx: f64) -> f64 {
    match body.shape {
        Shape::Box { min, max } => box_cells(min, max, dx).iter().map(|&n| n as f64).product(),
        Shape::Sphere { radius, .. } => 4.0 / 3.0 * std::f64::consts::PI * (radius / dx).powi(3),
        Shape::Cylinder { radius, length, .. } => {
            std::f64::consts::PI * radius * radius * length / (dx * dx * dx)
        }
    }
}

fn exact_count(body: &Body, dx: f64) -> usize {
    match body.shape {
        Shape::Box { min, max } => box_cells(min, max, dx).iter().product(),
        Shape::Sphere { .. } | Shape::Cylinder { .. } => {
            let mut n = 0usize;
            for_each_lattice_point(&body.shape, dx, |_| n += 1);
            n
        }
    }
}

fn too_many(n: impl std::fmt::Display) -> SceneError {
    SceneError::invalid(
        "discretisation.dx",
        format!("too many particles: {n} (at most {MAX_PARTICLES}); increase dx"),
    )
}

/// Validates the scene and counts the lattice points of its bodies (before the symmetry planes' cut), without
/// making a particle: refuses more than [`MAX_PARTICLES`]. Memory O(1), so that sizes are refused before
/// anything of their size is allocated.
pub fn particle_count(scene: &Scene) -> Result<usize, SceneError> {
    scene.validate()?;
    let dx = scene.discretisation.dx;
    let estimate: f64 = scene.bodies.iter().map(|b| estimated_count(b, dx)).sum();
    if estimate > 2.0 * MAX_PARTICLES as f64 {
        return Err(too_many(format!("about {estimate:.3e}")));
    }
    let total: usize = scene.bodies.iter().map(|b| exact_count(b, dx)).sum();
    if total > MAX_PARTICLES {
        return Err(too_many(total));
    }
    Ok(total)
}

/// The particles the scene will have: [`particle_count`]'s lattice points, less those the symmetry planes cut
/// away (counted point by point when there are planes, without storing one). Memory O(1).
pub fn kept_count(scene: &Scene) -> Result<usize, SceneError> {
    let total = particle_count(scene)?;
    if scene.symmetry.is_empty() {
        return Ok(total);
    }
    let planes = super::symmetry::Planes::new(&scene.symmetry);
    let mut kept = 0usize;
    for body in &scene.bodies {
        for_each_lattice_point(&body.shape, scene.discretisation.dx, |p| {
            if planes.keeps(p) {
                kept += 1;
            }
        });
    }
    Ok(kept)
}

/// Validates the scene and fills its bodies with particles.
pub fn generate_particles(scene: &Scene) -> Result<ParticleSet, SceneError> {
    let total = particle_count(scene)?;
    let dx = scene.discretisation.dx;

    let mut set = ParticleSet::with_capacity(total);
    let jitter = scene.discretisation.jitter * dx;
    let mut rng = SplitMix64(scene.discretisation.seed);
    let volume = dx * dx * dx;
    let planes = super::symmetry::Planes::new(&scene.symmetry);
    for (b, body) in scene.bodies.iter().enumerate() {
        let material = &scene.materials[&body.material];
        let material_id =
            material_index(scene, &body.material).expect("validated scene: body material exists");
        let body_id = u32::try_from(b).expect("fewer than 2^32 bodies");
        let rho0 = material.density;
        let mut on_plane = None;
        for_each_lattice_point(&body.shape, dx, |p| {
            if let Some(a) = planes.on_plane(p, dx) {
                on_plane = Some(a);
            }
            if !planes.keeps(p) {
                return;
            }
            let fixed = body.fixed_below.is_some_and(|z| p[2] < z);
            let pos = if jitter > 0.0 {
                p.map(|x| x + rng.symmetric() * jitter)
            } else {
                p
            };
            set.pos.push(pos);
            // Rigid-body initial velocity: v + omega x (x - centre).
            let c = body.shape.centre();
            let w = body.angular_velocity;
            let r = [pos[0] - c[0], pos[1] - c[1], pos[2] - c[2]];
            set.vel.push([
                body.velocity[0] + w[1] * r[2] - w[2] * r[1],
                body.velocity[1] + w[2] * r[0] - w[0] * r[2],
                body.velocity[2] + w[0] * r[1] - w[1] * r[0],
            ]);
            set.mass.push(rho0 * volume);
            set.density.push(rho0);
            set.temperature.push(body.temperature);
            set.material.push(material_id);
            set.body.push(body_id);
            set.fixed.push(fixed);
        });
        if let Some(a) = on_plane {
            return Err(SceneError::invalid(
                format!("bodies[{b}]"),
                format!(
                    "body `{}` has lattice points on the symmetry plane {} = {}: a particle there would be its \
                     own mirror image; move the plane (or the body) by dx/2 so that it lies between lattice planes",
                    body.name,
                    ["x", "y", "z"][a],
                    planes.at[a]
                ),
            ));
        }
    }
    debug_assert!(planes.mask != 0 || set.len() == total);
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene_with(bodies: &str, extra_discretisation: &str) -> Scene {
        let text = scene_text(bodies, extra_discretisation);
        Scene::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"))
    }

    fn scene_text(bodies: &str, extra_discretisation: &str) -> String {
        format!(
            r#"
name = "fill"
[discretisation]
dx = 1e-6
{extra_discretisation}
[materials.steel]
density = 7870
youngs_modulus = 200e9
shear_modulus = 70e9
viscosity = 5.4e-3
conductivity = 28
heat_capacity = 560
melting_temperature = 1280
latent_heat = 84e3
[materials.water]
density = 1000
bulk_modulus = 2.2e9
shear_modulus = 0
viscosity = 1e-3
conductivity = 0.6
heat_capacity = 4186
melting_temperature = 0
latent_heat = 334e3
{bodies}
"#
        )
    }

    #[test]
    fn box_count_and_masses() {
        let scene = scene_with(
            r#"
[[bodies]]
name = "slab"
shape = "box"
min = [-3e-6, -2e-6, -5e-6]
max = [4e-6, 2e-6, 0.0]
material = "water"
velocity = [1, 2, 3]
temperature = 50
fixed_below = -3e-6
"#,
            "",
        );
        let p = generate_particles(&scene).unwrap();
        assert_eq!(p.len(), 7 * 4 * 5);
        assert!(!p.is_empty());
        let dx3 = 1e-18;
        for i in 0..p.len() {
            assert!((p.mass[i] - 1000.0 * dx3).abs() < 1e-30);
            assert_eq!(p.density[i], 1000.0);
            assert_eq!(p.vel[i], [1.0, 2.0, 3.0]);
            assert_eq!(p.temperature[i], 50.0);
            assert_eq!(p.material[i], 1); // "steel" < "water"
            assert_eq!(p.body[i], 0);
            assert_eq!(p.fixed[i], p.pos[i][2] < -3e-6);
            for k in 0..3 {
                let (lo, hi) = ([-3e-6, -2e-6, -5e-6][k], [4e-6, 2e-6, 0.0][k]);
                assert!(p.pos[i][k] > lo && p.pos[i][k] < hi);
            }
        }
        // Two layers (z = -4.5 dx, -3.5 dx) are clamped.
        assert_eq!(p.fixed.iter().filter(|&&f| f).count(), 2 * 7 * 4);
        assert_eq!(material_index(&scene, "steel"), Some(0));
        assert_eq!(material_index(&scene, "water"), Some(1));
        assert_eq!(material_index(&scene, "lead"), None);
    }

    #[test]
    fn sphere_count_and_symmetry() {
        let center = [1.0e-5, -2.0e-5, 3.0e-5];
        let scene = scene_with(
            &format!(
                "[[bodies]]\nname = \"drop\"\nshape = \"sphere\"\ncenter = {center:?}\n\
                 radius = 8e-6\nmaterial = \"steel\"\n"
            ),
            "",
        );
        let p = generate_particles(&scene).unwrap();
        let expected = 4.0 / 3.0 * std::f64::consts::PI * 8.0f64.powi(3);
        let n = p.len() as f64;
        assert!((n - expected).abs() / expected < 0.1, "{n} vs {expected}");
        let mut centroid = [0.0; 3];
        for x in &p.pos {
            let d2: f64 = (0..3).map(|k| (x[k] - center[k]).powi(2)).sum();
            assert!(d2.sqrt() <= 8e-6 * (1.0 + 1e-9));
            for k in 0..3 {
                centroid[k] += x[k] / n;
            }
        }
        for k in 0..3 {
            assert!((centroid[k] - center[k]).abs() < 1e-12, "{centroid:?}");
        }
        assert!(p.mass.iter().all(|&m| (m - 7870.0 * 1e-18).abs() < 1e-27));
        assert!(p.material.iter().all(|&m| m == 0));
    }

    #[test]
    fn cylinder_count_and_shape() {
        // A bar along z (the Taylor test's) and the same bar along a diagonal: both hold about pi r^2 L / dx^3
        // particles inside the cylinder, centred on the centre.
        for axis in ["[0, 0, 2]", "[1, 1, 1]"] {
            let scene = scene_with(
                &format!(
                    "[[bodies]]\nname = \"bar\"\nshape = \"cylinder\"\ncenter = [0, 0, 2e-5]\naxis = {axis}\n\
                     radius = 5e-6\nlength = 2e-5\nmaterial = \"steel\"\n"
                ),
                "",
            );
            let Shape::Cylinder { axis: a, .. } = scene.bodies[0].shape else {
                panic!("a cylinder")
            };
            assert!(
                (a.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12,
                "axis normalised"
            );
            let p = generate_particles(&scene).unwrap();
            let expected = std::f64::consts::PI * 25.0 * 20.0;
            let n = p.len() as f64;
            assert!(
                (n - expected).abs() / expected < 0.1,
                "{axis}: {n} vs {expected}"
            );
            let mut centroid = [0.0; 3];
            for x in &p.pos {
                let o = [x[0], x[1], x[2] - 2e-5];
                let along = o[0] * a[0] + o[1] * a[1] + o[2] * a[2];
                let r2 = o.iter().map(|v| v * v).sum::<f64>() - along * along;
                assert!(along.abs() <= 1e-5 * (1.0 + 1e-9) && r2 <= 25e-12 * (1.0 + 1e-9));
                for k in 0..3 {
                    centroid[k] += o[k] / n;
                }
            }
            assert!(centroid.iter().all(|c| c.abs() < 1e-12), "{centroid:?}");
        }
        // Its keys are checked like the other shapes'.
        let bad = |extra: &str| {
            Scene::from_toml_str(&scene_text(
                &format!(
                    "[[bodies]]\nname = \"bar\"\nshape = \"cylinder\"\ncenter = [0, 0, 0]\nmaterial = \"steel\"\n{extra}"
                ),
                "",
            ))
            .unwrap_err()
            .to_string()
        };
        assert!(bad("axis = [0, 0, 0]\nradius = 5e-6\nlength = 2e-5").contains("bodies[0].axis"));
        assert!(bad("axis = [0, 0, 1]\nradius = 5e-6").contains("length"));
        assert!(
            bad("axis = [0, 0, 1]\nradius = 5e-6\nlength = 2e-5\nmin = [0, 0, 0]")
                .contains("bodies[0].min")
        );
        assert!(bad("axis = [0, 0, 1]\nradius = 5e-7\nlength = 2e-5").contains("bodies[0].radius"));
    }

    #[test]
    fn jitter_is_bounded_and_deterministic() {
        let bodies = "[[bodies]]\nname = \"b\"\nshape = \"box\"\nmin = [0, 0, 0]\n\
                      max = [4e-6, 4e-6, 4e-6]\nmaterial = \"steel\"\n";
        let plain = generate_particles(&scene_with(bodies, "")).unwrap();
        let a = generate_particles(&scene_with(bodies, "jitter = 0.3\nseed = 7")).unwrap();
        let b = generate_particles(&scene_with(bodies, "jitter = 0.3\nseed = 7")).unwrap();
        let c = generate_particles(&scene_with(bodies, "jitter = 0.3\nseed = 8")).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.pos, c.pos);
        assert_eq!(a.len(), plain.len());
        let mut max_shift: f64 = 0.0;
        for (q, p) in a.pos.iter().zip(&plain.pos) {
            for k in 0..3 {
                let shift = (q[k] - p[k]).abs();
                assert!(shift <= 0.3e-6 * (1.0 + 1e-12), "{shift}");
                max_shift = max_shift.max(shift);
            }
        }
        assert!(max_shift > 0.2e-6, "jitter should use most of its range");
    }

    #[test]
    fn too_many_particles() {
        let scene = scene_with(
            "[[bodies]]\nname = \"big\"\nshape = \"box\"\nmin = [0, 0, 0]\n\
             max = [1e-3, 1e-3, 1e-3]\nmaterial = \"steel\"\n",
            "",
        );
        let e = generate_particles(&scene).unwrap_err().to_string();
        assert!(
            e.contains("discretisation.dx") && e.contains("too many particles"),
            "{e}"
        );
    }

    #[test]
    fn rng_range() {
        let mut rng = SplitMix64(1);
        for _ in 0..10_000 {
            let u = rng.symmetric();
            assert!((-1.0..1.0).contains(&u));
        }
    }
}
