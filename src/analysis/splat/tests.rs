use super::*;
use rand::{Rng, SeedableRng};

/// Lattice spacing of the test scenes, m.
const DX: f64 = 2.0e-6;
/// Sphere radius of the test scenes, in lattice spacings.
const R_CELLS: i64 = 10;
/// Half-width of the test substrate slab, in lattice spacings.
const SLAB_HALF_CELLS: i64 = 15;
/// Number of particle layers of the test substrate slab.
const SLAB_LAYERS: i64 = 3;
/// Offset of the scene from the origin, m (exercises non-zero centroids
/// and negative cell coordinates).
const ORIGIN: [f64; 3] = [-3.1e-5, 4.7e-5, -1.3e-5];

/// How far (in dx) touching test bodies are moved closer than the lattice
/// spacing, so that contact does not hinge on f32 rounding of exactly 1 dx.
const OVERLAP: f64 = 0.1;

/// A particle cloud under construction.
#[derive(Default)]
struct Scene {
    pos: Vec<[f32; 4]>,
    mass: Vec<f32>,
    vol: Vec<f32>,
    droplet: Vec<bool>,
    substrate: Vec<bool>,
    f: Vec<f32>,
    t: Vec<f32>,
}

impl Scene {
    fn push(&mut self, p: [f64; 3], mass: f64, droplet: bool, f: f32, t: f32) {
        self.pos.push([p[0] as f32, p[1] as f32, p[2] as f32, 0.0]);
        self.mass.push(mass as f32);
        self.vol.push(DX.powi(3) as f32);
        self.droplet.push(droplet);
        self.substrate.push(!droplet);
        self.f.push(f);
        self.t.push(t);
    }

    fn figures(&self) -> SplatFigures {
        self.figures_with_link(DEFAULT_LINK_DISTANCE_DX * DX)
    }

    fn figures_with_link(&self, link: f64) -> SplatFigures {
        splat_figures(&SplatInput {
            link_distance: link,
            ..self.input(2.0 * R_CELLS as f64 * DX)
        })
    }

    /// The scene's input with the default link distance and no velocities.
    fn input(&self, droplet_diameter: f64) -> SplatInput<'_> {
        SplatInput {
            pos: &self.pos,
            mass: &self.mass,
            vol: &self.vol,
            droplet: &self.droplet,
            substrate: &self.substrate,
            liquid_fraction: &self.f,
            temperature: &self.t,
            dx: DX,
            droplet_diameter,
            link_distance: DEFAULT_LINK_DISTANCE_DX * DX,
            vel: None,
            substrate_top: None,
        }
    }

    /// Position of droplet particle `i` as stored (f32 rounded), in f64.
    fn p(&self, i: usize) -> [f64; 3] {
        let p = self.pos[i];
        [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
    }
}

/// Lattice offsets (in cells) of a sphere of radius `R_CELLS`.
fn sphere_cells() -> Vec<[i64; 3]> {
    let r = R_CELLS;
    let mut out = Vec::new();
    for i in -r..=r {
        for j in -r..=r {
            for k in -r..=r {
                if i * i + j * j + k * k <= r * r {
                    out.push([i, j, k]);
                }
            }
        }
    }
    out
}

fn at(cells: [i64; 3], shift: [f64; 3]) -> [f64; 3] {
    [
        ORIGIN[0] + shift[0] + cells[0] as f64 * DX,
        ORIGIN[1] + shift[1] + cells[1] as f64 * DX,
        ORIGIN[2] + shift[2] + cells[2] as f64 * DX,
    ]
}

/// Substrate slab whose top layer is at z = ORIGIN z + `top_cells` dx.
fn add_slab(scene: &mut Scene, top_cells: i64) {
    let h = SLAB_HALF_CELLS;
    for i in -h..=h {
        for j in -h..=h {
            for k in 0..SLAB_LAYERS {
                let t = 20.0 + (i + j + k) as f32;
                scene.push(at([i, j, top_cells - k], [0.0; 3]), 1.0e-12, false, 0.0, t);
            }
        }
    }
}

/// Particle mass of the sphere particle number `k`, kg (varied so that
/// mass fractions are not particle-count fractions).
fn sphere_mass(k: usize) -> f64 {
    7.9e-14 * (1.0 + 0.01 * (k % 7) as f64)
}

/// A flat disc of `layers` lattice layers and radius `R_CELLS` resting on the slab reads `layers` particles
/// thick, less the rim's share: the spread diameter counts dx/2 beyond the outermost centres, so the footprint
/// pi (R + dx/2)^2 exceeds the layer's lattice columns (about pi R^2) by (1 + 1/(2 R))^2, 10 % at R = 10 dx.
#[test]
fn a_disc_of_layers_is_that_many_particles_thick() {
    for layers in [1_i64, 2, 3, 5] {
        let mut scene = Scene::default();
        let r = R_CELLS;
        let mut columns = 0usize;
        for i in -r..=r {
            for j in -r..=r {
                if i * i + j * j <= r * r {
                    columns += 1;
                    for k in 0..layers {
                        scene.push(
                            at([i, j, 1 + k], [0.0, 0.0, -OVERLAP * DX]),
                            7.9e-14,
                            true,
                            1.0,
                            1500.0,
                        );
                    }
                }
            }
        }
        add_slab(&mut scene, 0);
        let fig = scene.figures();
        assert!(fig.in_contact, "{layers} layers on the slab touch it");
        // The footprint's columns over the spread disc, from the lattice count and the definition's dx/2 rim.
        let disc = std::f64::consts::PI * ((r as f64 + 0.5) * DX).powi(2);
        let expect = layers as f64 * columns as f64 * DX * DX / disc;
        assert!(
            (fig.thickness_particles - expect).abs() < 1e-3 * expect,
            "{layers} layers: {} particles thick, expected {expect}",
            fig.thickness_particles
        );
        assert!(
            (fig.thickness_particles / layers as f64 - 1.0).abs() < 0.12,
            "{layers} layers read {} particles",
            fig.thickness_particles
        );
        assert_eq!(fig.thickness_particles, fig.thickness_m / DX);
    }
}

#[test]
fn sphere_above_slab_is_not_in_contact() {
    let mut scene = Scene::default();
    let cells = sphere_cells();
    for (k, c) in cells.iter().enumerate() {
        scene.push(at(*c, [0.0; 3]), sphere_mass(k), true, 1.0, 1500.0);
    }
    let nd = cells.len();
    // Sphere bottom at -R dx, slab top 3 dx below it.
    let top = -R_CELLS - 3;
    add_slab(&mut scene, top);
    let fig = scene.figures();

    let d_zmin = (0..nd).map(|i| scene.p(i)[2]).fold(f64::INFINITY, f64::min);
    let s_zmax = (nd..scene.pos.len())
        .map(|i| scene.p(i)[2])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((fig.gap_m - (d_zmin - s_zmax - DX)).abs() < 1e-12);
    assert!(
        (fig.gap_m - 2.0 * DX).abs() < 1e-3 * DX,
        "gap {}",
        fig.gap_m
    );
    assert!(!fig.in_contact);
    assert_eq!(fig.fragments, 0);
    assert_eq!(fig.fragment_mass_fraction, 0.0);
    assert_eq!(fig.splat_particles, nd);

    let d0 = 2.0 * R_CELLS as f64 * DX;
    assert!((fig.spread_factor - 1.0).abs() <= DX / d0 + 1e-3);
    // Spread from the definition: mass-weighted axis, farthest particle.
    let m: Vec<f64> = (0..nd).map(|i| f64::from(scene.mass[i])).collect();
    let m_sum: f64 = m.iter().sum();
    let cx = (0..nd).map(|i| m[i] * scene.p(i)[0]).sum::<f64>() / m_sum;
    let cy = (0..nd).map(|i| m[i] * scene.p(i)[1]).sum::<f64>() / m_sum;
    let r_max = (0..nd)
        .map(|i| (scene.p(i)[0] - cx).hypot(scene.p(i)[1] - cy))
        .fold(0.0, f64::max);
    let expect_spread = 2.0 * (r_max + 0.5 * DX);
    assert!((fig.spread_diameter_m - expect_spread).abs() < 1e-9 * DX);
    assert!((fig.spread_factor - expect_spread / d0).abs() < 1e-12);
    // The extreme particles are at +-R on the lattice axes.
    assert!((expect_spread - (d0 + DX)).abs() < 0.05 * DX);

    let r = R_CELLS as f64 * DX;
    let volume = nd as f64 * DX.powi(3);
    let expect_thickness = volume / (std::f64::consts::PI * (0.5 * expect_spread).powi(2));
    assert!((fig.thickness_m - expect_thickness).abs() < 1e-3 * expect_thickness);
    assert!(
        (fig.thickness_m - 4.0 / 3.0 * r).abs() < 0.2 * 4.0 / 3.0 * r,
        "thickness {} vs 4R/3 {}",
        fig.thickness_m,
        4.0 / 3.0 * r
    );

    // Height: 98th percentile of z - slab top, + dx/2. The sphere spans
    // 3 dx .. 3 dx + 2R above the slab top.
    let mut h: Vec<f64> = (0..nd).map(|i| scene.p(i)[2] - s_zmax).collect();
    h.sort_by(f64::total_cmp);
    let pos = HEIGHT_PERCENTILE * (nd - 1) as f64;
    let (lo, t) = (pos.floor() as usize, pos.fract());
    let expect_h = h[lo] + t * (h[lo + 1] - h[lo]) + 0.5 * DX;
    assert!((fig.height_m - expect_h).abs() < 1e-12);
    assert!(fig.height_m > 3.0 * DX + 1.6 * r && fig.height_m < 3.5 * DX + 2.0 * r);

    assert_eq!(fig.solidified_fraction, 0.0);
    let t_max = scene.t[nd..].iter().fold(f32::MIN, |a, &b| a.max(b));
    assert_eq!(fig.max_substrate_temperature_c, f64::from(t_max));
}

#[test]
fn detached_clusters_are_fragments_with_exact_mass_fraction() {
    let mut scene = Scene::default();
    let cells = sphere_cells();
    // Caps of the sphere beyond +-(R - 2) in x are moved far away (in
    // opposite directions, and up) to become two fragments.
    let cap = R_CELLS - 2;
    let far = 100.0 * DX;
    let mut cap_mass = 0.0;
    let mut total = 0.0;
    let mut main_count = 0;
    for (k, c) in cells.iter().enumerate() {
        let m = f64::from(sphere_mass(k) as f32);
        total += m;
        let shift = if c[0] > cap {
            cap_mass += m;
            [far, 0.0, far]
        } else if c[0] < -cap {
            cap_mass += m;
            [-far, 0.0, far]
        } else {
            main_count += 1;
            [0.0, 0.0, -OVERLAP * DX]
        };
        scene.push(at(*c, shift), m, true, 1.0, 1500.0);
    }
    // Sphere bottom (1 - OVERLAP) dx above the slab top: touching.
    add_slab(&mut scene, -R_CELLS - 1);
    let fig = scene.figures();
    assert!(fig.in_contact);
    assert!((fig.gap_m + OVERLAP * DX).abs() < 1e-3 * DX);
    assert_eq!(fig.fragments, 2);
    assert_eq!(fig.splat_particles, main_count);
    let expect = cap_mass / total;
    assert!(
        (fig.fragment_mass_fraction - expect).abs() < 1e-12 * expect,
        "{} vs {expect}",
        fig.fragment_mass_fraction
    );
    // The main part keeps its full width in y: spread as the sphere's.
    let expect_spread = 2.0 * (R_CELLS as f64 * DX + 0.5 * DX);
    assert!((fig.spread_diameter_m - expect_spread).abs() < 0.05 * DX);
    assert!(
        fig.fragment_max_speed_m_s.is_nan(),
        "no velocities: NaN speeds"
    );

    // Velocities: the +x cap flies off at (3, 0, 5) m/s as a whole; the -x cap's particles alternate between
    // (1, 0, 0) and (-2, 0, 4) m/s. Sizes and centre-of-mass velocities, from the construction.
    let mut vel = vec![[0.0f32; 4]; scene.pos.len()];
    let (mut plus, mut minus) = ((0.0, 0.0, [0.0; 3]), (0.0, 0.0, [0.0; 3]));
    for (k, c) in cells.iter().enumerate() {
        let m = f64::from(scene.mass[k]);
        let v = f64::from(scene.vol[k]);
        let (acc, u) = if c[0] > cap {
            (&mut plus, [3.0, 0.0, 5.0])
        } else if c[0] < -cap {
            let u = if k % 2 == 0 {
                [1.0, 0.0, 0.0]
            } else {
                [-2.0, 0.0, 4.0]
            };
            (&mut minus, u)
        } else {
            continue;
        };
        acc.0 += m;
        acc.1 += v;
        for (p, u) in acc.2.iter_mut().zip(u) {
            *p += m * u;
        }
        vel[k] = [u[0] as f32, u[1] as f32, u[2] as f32, 0.0];
    }
    let fig = splat_figures(&SplatInput {
        vel: Some(&vel),
        ..scene.input(2.0 * R_CELLS as f64 * DX)
    });
    assert_eq!(fig.fragment_list.len(), 2);
    for (m, v, p) in [plus, minus] {
        let frag = fig
            .fragment_list
            .iter()
            .find(|f| (f.mass_kg - m).abs() < 1e-12 * m)
            .expect("a fragment of each cap's mass");
        let d = (6.0 * v / std::f64::consts::PI).cbrt();
        assert!((frag.diameter_m - d).abs() < 1e-12 * d, "diameter");
        for (k, (got, p)) in frag.velocity_m_s.iter().zip(p).enumerate() {
            let u = p / m;
            assert!((got - u).abs() < 1e-9, "velocity {k}: {got} vs {u}");
        }
    }
    let top = fig
        .fragment_list
        .iter()
        .map(|f| f.speed_m_s)
        .fold(0.0, f64::max);
    assert_eq!(fig.fragment_max_speed_m_s, top);
    assert!((fig.fragment_max_speed_m_s - 34f64.sqrt()).abs() < 1e-9);
    assert!(fig.fragment_list[0].mass_kg >= fig.fragment_list[1].mass_kg);
}

#[test]
fn wetted_area_and_frozen_layer_match_a_brute_force_count() {
    let mut scene = Scene::default();
    // A sphere touching the slab; its lower half is solid (f = 0), the rest liquid.
    for (k, c) in sphere_cells().iter().enumerate() {
        let f = if c[2] < 0 { 0.0 } else { 1.0 };
        scene.push(
            at(*c, [0.0, 0.0, -OVERLAP * DX]),
            sphere_mass(k),
            true,
            f,
            1500.0,
        );
    }
    add_slab(&mut scene, -R_CELLS - 1);
    let fig = scene.figures();
    let link2 = (DEFAULT_LINK_DISTANCE_DX * DX).powi(2);
    let p = |i: usize| -> [f64; 3] { std::array::from_fn(|k| f64::from(scene.pos[i][k])) };
    let n = scene.pos.len();
    let contact = (0..n)
        .filter(|&i| scene.droplet[i])
        .filter(|&i| (0..n).any(|j| scene.substrate[j] && dist2(&p(i), &p(j)) <= link2))
        .count();
    assert!(contact > 0);
    assert_eq!(fig.contact_particles, contact);
    // On a flat slab the contact layer is one particle deep: one column per particle.
    assert_eq!(fig.contact_columns, contact);
    let area = contact as f64 * DX * DX;
    assert!((fig.wetted_area_m2 - area).abs() <= 1e-12 * area);
    let footprint = std::f64::consts::PI * (0.5 * fig.spread_diameter_m).powi(2);
    assert!((fig.wetted_area_fraction - area / footprint).abs() <= 1e-12);
    let solid: f64 = (0..n)
        .filter(|&i| scene.droplet[i])
        .map(|i| f64::from(scene.vol[i]) * (1.0 - f64::from(scene.f[i])))
        .sum();
    let t = solid / area;
    assert!(
        (fig.frozen_layer_thickness_m - t).abs() <= 1e-9 * t,
        "{} vs {t}",
        fig.frozen_layer_thickness_m
    );
}

#[test]
fn all_attached_components_form_the_splat() {
    let mut scene = Scene::default();
    // Two separate 3x3x2 blocks resting on the slab, 6 dx apart, and one
    // lone particle high above.
    for (bx, n_layers) in [(-6i64, 2i64), (3, 2)] {
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..n_layers {
                    scene.push(at([bx + i, j, 1 + k], [0.0; 3]), 1.0e-13, true, 1.0, 1500.0);
                }
            }
        }
    }
    scene.push(at([0, 0, 40], [0.0; 3]), 1.0e-13, true, 1.0, 1500.0);
    add_slab(&mut scene, 0);
    let fig = scene.figures();
    assert_eq!(fig.splat_particles, 36);
    assert_eq!(fig.fragments, 1);
    assert!((fig.fragment_mass_fraction - 1.0 / 37.0).abs() < 1e-6);
    // Heights above the slab top are 1 dx and 2 dx.
    assert!((fig.height_m - 2.5 * DX).abs() < 1e-3 * DX);
}

#[test]
fn solidified_fraction_is_mass_weighted() {
    let mut scene = Scene::default();
    // Solid: 3 kg-units; liquid: 1 + 2 kg-units; substrate solid (ignored).
    scene.push([0.0, 0.0, 0.0], 3.0e-13, true, 0.0, 900.0);
    scene.push([DX, 0.0, 0.0], 1.0e-13, true, 1.0, 1500.0);
    scene.push([2.0 * DX, 0.0, 0.0], 2.0e-13, true, 1.0, 1500.0);
    scene.push([0.0, 0.0, -5.0 * DX], 9.0e-13, false, 0.0, 25.0);
    let fig = scene.figures();
    assert!((fig.solidified_fraction - 0.5).abs() < 1e-7);

    // General formula with partial liquid fractions.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut scene = Scene::default();
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..500 {
        let m = rng.gen_range(0.5..2.0) * 1.0e-13;
        let f: f32 = rng.gen_range(0.0..=1.0);
        let m32 = f64::from(m as f32);
        num += m32 * (1.0 - f64::from(f));
        den += m32;
        scene.push([i as f64 * DX, 0.0, 0.0], m, true, f, 1000.0);
    }
    let fig = scene.figures();
    assert!((fig.solidified_fraction - num / den).abs() < 1e-12);
    assert!(fig.max_substrate_temperature_c.is_nan());
    assert_eq!(fig.gap_m, f64::INFINITY);
}

/// A line of `n` droplet particles `spacing` dx apart along `dir`
/// (normalised here), starting at ORIGIN; no substrate.
fn line(n: usize, spacing: f64, dir: [f64; 3]) -> SplatFigures {
    let norm = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let mut scene = Scene::default();
    for k in 0..n {
        let s = k as f64 * spacing * DX / norm;
        let p = [
            ORIGIN[0] + s * dir[0],
            ORIGIN[1] + s * dir[1],
            ORIGIN[2] + s * dir[2],
        ];
        scene.push(p, 1.0e-13, true, 1.0, 1500.0);
    }
    scene.figures()
}

#[test]
fn line_connectivity_follows_link_distance() {
    let n = 60;
    for dir in [
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [1.0, 1.0, 1.0],
        [-0.3, 0.5, -0.8],
    ] {
        let joined = line(n, 1.4, dir);
        assert_eq!(joined.fragments, 0, "dir {dir:?}");
        assert_eq!(joined.splat_particles, n);
        let split = line(n, 1.6, dir);
        assert_eq!(split.fragments, n - 1, "dir {dir:?}");
        assert_eq!(split.splat_particles, 1);
        assert!((split.fragment_mass_fraction - (n - 1) as f64 / n as f64).abs() < 1e-12);
    }
    // Without substrate the reference is the lowest droplet z - dx/2: a
    // horizontal line has height dx.
    let flat = line(n, 1.0, [1.0, 0.0, 0.0]);
    assert!((flat.height_m - DX).abs() < 1e-3 * DX);
    assert!((flat.spread_diameter_m - ((n - 1) as f64 * DX + DX)).abs() < 1e-3 * DX);
}

#[test]
fn non_finite_particles_are_fragments_and_ignored_by_geometry() {
    let mut scene = Scene::default();
    for k in 0..10 {
        scene.push(
            [k as f64 * DX, 0.0, (1.0 - OVERLAP) * DX],
            1.0e-13,
            true,
            1.0,
            1500.0,
        );
    }
    scene.push([f64::NAN, 0.0, 0.0], 1.0e-13, true, 1.0, 1500.0);
    scene.push([0.0, f64::INFINITY, -1.0], 1.0e-13, true, 1.0, 1500.0);
    scene.push([0.0, 0.0, 0.0], 1.0e-13, false, 0.0, 30.0);
    scene.push([0.0, 0.0, f64::NAN], 1.0e-13, false, 0.0, 40.0);
    let fig = scene.figures();
    assert_eq!(fig.fragments, 2);
    assert_eq!(fig.splat_particles, 10);
    assert!(fig.in_contact);
    assert!((fig.gap_m + OVERLAP * DX).abs() < 1e-3 * DX);
    assert!(fig.spread_diameter_m.is_finite());
    assert_eq!(fig.max_substrate_temperature_c, 40.0);
}

#[test]
fn empty_and_degenerate_inputs_do_not_panic() {
    let scene = Scene::default();
    let fig = scene.figures();
    assert_eq!(fig.splat_particles, 0);
    assert_eq!(fig.fragments, 0);
    assert_eq!(fig.gap_m, f64::INFINITY);
    assert!(!fig.in_contact);
    assert!(fig.solidified_fraction.is_nan());
    assert!(fig.max_substrate_temperature_c.is_nan());
    assert_eq!(fig.spread_diameter_m, 0.0);

    // Only substrate.
    let mut scene = Scene::default();
    add_slab(&mut scene, 0);
    let fig = scene.figures();
    assert_eq!(fig.splat_particles, 0);
    assert_eq!(fig.gap_m, f64::INFINITY);
    assert!(fig.max_substrate_temperature_c.is_finite());

    // Massless droplet, zero link distance.
    let mut scene = Scene::default();
    scene.push([0.0; 3], 0.0, true, 1.0, 1500.0);
    scene.push([DX, 0.0, 0.0], 0.0, true, 1.0, 1500.0);
    let fig = scene.figures_with_link(0.0);
    assert_eq!(fig.fragments, 1);
    assert_eq!(fig.splat_particles, 1);
    assert_eq!(fig.fragment_mass_fraction, 0.0);
    assert!(fig.solidified_fraction.is_nan());
}

/// Components by brute force (all pairs) for cross-checking.
fn brute_force_components(pos: &[[f64; 3]], link: f64) -> usize {
    let mut sets = DisjointSets::new(pos.len());
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            if dist2(&pos[i], &pos[j]) <= link * link {
                sets.union(i, j);
            }
        }
    }
    (0..pos.len()).filter(|&i| sets.find(i) == i).count()
}

#[test]
fn grid_components_match_brute_force() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let n = 1500;
    let side = 20.0 * DX;
    let mut scene = Scene::default();
    for _ in 0..n {
        let p = [
            ORIGIN[0] + rng.gen_range(0.0..side),
            ORIGIN[1] + rng.gen_range(0.0..side),
            ORIGIN[2] + rng.gen_range(0.0..side),
        ];
        scene.push(p, 1.0e-13, true, 1.0, 1500.0);
    }
    let link = DEFAULT_LINK_DISTANCE_DX * DX;
    let pos: Vec<[f64; 3]> = (0..n).map(|i| scene.p(i)).collect();
    let expect = brute_force_components(&pos, link);
    assert!(expect > 1, "test scene should have several components");
    let fig = scene.figures_with_link(link);
    assert_eq!(fig.fragments + 1, expect);
}

#[test]
fn many_random_particles_run() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let n = 200_000;
    // About one particle per dx^3.
    let side = (n as f64).cbrt() * DX;
    let mut scene = Scene::default();
    for k in 0..n {
        let p = [
            ORIGIN[0] + rng.gen_range(0.0..side),
            ORIGIN[1] + rng.gen_range(0.0..side),
            ORIGIN[2] + rng.gen_range(0.0..side),
        ];
        let droplet = k % 4 != 0;
        scene.push(p, 1.0e-13, droplet, 0.5, 1000.0);
    }
    let fig = scene.figures();
    assert!(fig.splat_particles > 0);
    assert!(fig.splat_particles <= n);
    assert!(fig.in_contact);
    assert!((fig.solidified_fraction - 0.5).abs() < 1e-6);
}
