//! Splat analytics of a droplet impact: contact gap, spread, height, thickness,
//! solidification and fragmentation, computed on the host in `f64` from one
//! particle snapshot.
//!
//! # Definitions
//!
//! Only particles with finite positions take part in the geometry; `dx` is the
//! lattice spacing and `L` the link distance (the caller normally passes
//! [`DEFAULT_LINK_DISTANCE_DX`]` * dx`).
//!
//! - **Components**: the connected components of the droplet particles, two
//!   droplet particles being linked when their distance is at most `L`. A
//!   droplet particle with a non-finite position is a component of its own.
//!   A non-positive or non-finite `L` links nothing.
//! - **Attached**: a component is attached to the substrate when any of its
//!   particles lies within `L` of any substrate particle.
//! - **Splat**: the union of the attached components. When no component is
//!   attached (before contact, or after a full rebound), the splat is the single
//!   component of finite particles with the largest mass (on a tie, the one
//!   holding the lowest-numbered particle). Every other component is a **fragment**.
//! - **Gap** `gap_m`: lowest droplet `z` minus highest substrate `z` minus `dx`
//!   (the distance between the particles' surfaces on the lattice); `+inf`
//!   when either set has no finite particle. `in_contact` is `gap_m <= 0`.
//! - **Spread diameter**: `2 (r_max + dx/2)`, where `r_max` is the largest
//!   horizontal distance of a splat particle from the splat's vertical
//!   centroid axis (through the mass-weighted mean `x`, `y` of the splat; the
//!   plain mean when the splat has no mass). The **spread factor** is the
//!   spread diameter over the initial droplet diameter `D0`.
//! - **Height**: the [`HEIGHT_PERCENTILE`] percentile (linear interpolation
//!   between order statistics) of `z - z_top` over the splat particles, plus
//!   `dx/2`; `z_top` is the caller's `substrate_top` (the substrate's top at
//!   t = 0), else the highest substrate `z`, or, without substrate, the
//!   lowest droplet `z` minus `dx/2`. The **top** is the largest `z - z_top`, plus `dx/2` (a standing body's
//!   length, such as a Taylor bar's).
//! - **Thickness**: the disc-equivalent thickness, splat volume over
//!   `pi (spread diameter / 2)^2`; in particles, the thickness over `dx`.
//! - **Solidified fraction**: `sum m (1 - f) / sum m` over all droplet
//!   particles (`f` is the liquid fraction).
//! - **Fragment mass fraction**: the fragments' mass over the droplet mass.
//! - **Fragments' sizes and velocities**: per fragment, its volume-equivalent diameter (6 V / pi)^(1/3) and its
//!   centre-of-mass velocity (when the caller passes velocities).
//! - **Wetted area**: the distinct horizontal dx x dx columns of the droplet particles within `L` of a substrate
//!   particle (the contact layer's projection), times dx^2; its **fraction** is the wetted area over the splat's
//!   footprint pi (spread diameter / 2)^2.
//! - **Frozen layer thickness**: the droplet's solidified volume sum V (1 - f) over the wetted area.
//! - **Maximum substrate temperature**: the largest temperature over the
//!   substrate particles (NaN temperatures ignored); NaN when there is none.
//!
//! Degenerate inputs do not panic: with no droplet particle (or no finite one)
//! the splat is empty and its spread diameter, spread factor, height and
//! thickness are 0; ratios whose denominator is zero (solidified fraction
//! without droplet mass, spread factor with `D0 <= 0`) are NaN, and the
//! fragment mass fraction is 0 when the droplet has no mass.
//!
//! Neighbour search uses a uniform hash grid with cells of size `L` and a
//! union-find with path compression and union by size, so that snapshots of
//! several 100 000 particles are analysed well within a second.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Default link distance for fragment connectivity, in units of the lattice
/// spacing `dx`. Linked lattice neighbours are 1 dx apart and face diagonals
/// 1.41 dx, so 1.5 dx links a lattice and its face diagonals but not two
/// particles separated by a one-particle gap (2 dx).
pub const DEFAULT_LINK_DISTANCE_DX: f64 = 1.5;

/// Percentile (as a fraction in [0, 1]) of the particle heights above the
/// substrate that defines the splat height; below 1 so that a few particles
/// sticking up (spray, a lone particle on the rim) do not set the height.
pub const HEIGHT_PERCENTILE: f64 = 0.98;

/// Per-particle inputs, all slices of equal length n (caller order).
pub struct SplatInput<'a> {
    /// Positions, m (w unused).
    pub pos: &'a [[f32; 4]],
    /// Masses, kg.
    pub mass: &'a [f32],
    /// Volumes, m^3.
    pub vol: &'a [f32],
    /// The particle belongs to a droplet body.
    pub droplet: &'a [bool],
    /// The particle belongs to a substrate body.
    pub substrate: &'a [bool],
    /// Liquid fraction f in [0, 1].
    pub liquid_fraction: &'a [f32],
    /// Temperature, deg C.
    pub temperature: &'a [f32],
    /// Lattice spacing, m.
    pub dx: f64,
    /// Initial droplet diameter D0, m.
    pub droplet_diameter: f64,
    /// Connectivity distance for fragments, m (the caller passes a multiple of dx).
    pub link_distance: f64,
    /// Velocities, m/s (w unused), for the fragments' velocities; None: the fragments' velocities are NaN.
    pub vel: Option<&'a [[f32; 4]]>,
    /// Height reference: the z of the substrate's top particles at t = 0, m. The current highest substrate
    /// particle rises with the substrate's jets after the impact, so the caller passes the initial one; None: the
    /// current highest substrate z.
    pub substrate_top: Option<f64>,
}

/// Splat figures of one snapshot; see the [module documentation](self) for the
/// definitions.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SplatFigures {
    /// Lowest droplet z - highest substrate z - dx, m (<= 0: in contact); +inf
    /// if either set is empty.
    pub gap_m: f64,
    /// `gap_m <= 0`.
    pub in_contact: bool,
    /// 2 (r_max + dx/2), m, r_max = largest horizontal distance of a splat
    /// particle from the splat's mass-weighted vertical centroid axis.
    pub spread_diameter_m: f64,
    /// `spread_diameter_m / droplet_diameter`.
    pub spread_factor: f64,
    /// [`HEIGHT_PERCENTILE`] percentile of (z - substrate top) over the splat
    /// particles, + dx/2, m.
    pub height_m: f64,
    /// Largest (z - substrate top) over the splat particles, + dx/2, m: a standing body's length above the
    /// substrate (a Taylor bar's final length).
    #[serde(default)]
    pub top_m: f64,
    /// Disc-equivalent thickness, m: splat volume / (pi (spread_diameter/2)^2).
    pub thickness_m: f64,
    /// Droplet mass-weighted solid fraction, sum m (1-f) / sum m over all
    /// droplet particles.
    pub solidified_fraction: f64,
    /// Number of connected groups of droplet particles not in the splat.
    pub fragments: usize,
    /// The fragments' mass / droplet mass.
    pub fragment_mass_fraction: f64,
    /// Number of particles in the splat.
    pub splat_particles: usize,
    /// Droplet particles within the link distance of a substrate particle (the wetted layer).
    pub contact_particles: usize,
    /// Distinct horizontal dx x dx columns that hold a contact particle (the wetted layer's projection: a
    /// cratered interface has contact particles above one another).
    pub contact_columns: usize,
    /// Wetted (contact) area, contact_columns dx^2, m^2.
    pub wetted_area_m2: f64,
    /// Radius of the contact face, m: sqrt(2 <r^2>) over the contact particles, r their horizontal distance from
    /// the splat's centroid axis (the radius of the uniform disc with the same second moment). It reads below the
    /// face's outer radius where the particles thin out towards the rim (a Taylor bar's mushroom: -9 % at
    /// dx = L0/60). 0 without contact.
    pub contact_radius_m: f64,
    /// wetted_area_m2 / (pi (spread_diameter_m / 2)^2): the share of the splat's footprint in contact (0 without a
    /// splat).
    pub wetted_area_fraction: f64,
    /// Frozen layer thickness, m: the droplet's solidified volume sum V (1 - f) over the wetted area (NaN without
    /// a wetted area); comparable with the 1D front 2 lambda sqrt(alpha t) while the splat is thicker than it.
    pub frozen_layer_thickness_m: f64,
    /// Highest temperature over the substrate particles, deg C (NaN if none).
    pub max_substrate_temperature_c: f64,
    /// Volume-equivalent diameter of the largest fragment, m (0 without fragments).
    pub fragment_largest_diameter_m: f64,
    /// Largest centre-of-mass speed of a fragment, m/s (0 without fragments, NaN without velocities).
    pub fragment_max_speed_m_s: f64,
    /// The fragments, heaviest first (at most [`FRAGMENT_LIST_MAX`]; `fragments` counts them all).
    pub fragment_list: Vec<Fragment>,
    /// `thickness_m / dx`: the particles through the splat's disc-equivalent thickness (0 without a splat, NaN
    /// without a positive dx). Below [`crate::analysis::resolution::MIN_PARTICLES_ACROSS_FILM`] the film has no interior
    /// and its figures depend on dx.
    #[serde(default)]
    pub thickness_particles: f64,
}

/// Most fragments listed one by one in [`SplatFigures::fragment_list`] (the heaviest); a spray of more is still
/// counted and weighed in full. 200 keeps `run.json` small and lists every fragment measured so far.
pub const FRAGMENT_LIST_MAX: usize = 200;

/// One fragment: a connected group of droplet particles not in the splat.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Fragment {
    pub particles: usize,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Volume-equivalent diameter (6 V / pi)^(1/3), m.
    pub diameter_m: f64,
    /// Centre of mass, m.
    pub centroid_m: [f64; 3],
    /// Centre-of-mass velocity, m/s (NaN without velocities).
    pub velocity_m_s: [f64; 3],
    /// |velocity_m_s|, m/s.
    pub speed_m_s: f64,
}

/// Multiplier of the cell-key hash (the 64-bit odd constant of rustc's FxHash,
/// about 2^64 / golden ratio): spreads consecutive integer cell coordinates over
/// all bits, which is all a grid of lattice cells needs.
const CELL_HASH_MULTIPLIER: u64 = 0x517c_c1b7_2722_0a95;
/// Bit rotation of the cell-key hash between words (FxHash's choice).
const CELL_HASH_ROTATION: u32 = 5;

/// A fast non-cryptographic hasher for integer cell keys (the grid is keyed by
/// trusted, internally computed coordinates; SipHash would dominate the run
/// time of the neighbour search).
#[derive(Default, Clone, Copy)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(CELL_HASH_ROTATION) ^ v).wrapping_mul(CELL_HASH_MULTIPLIER);
    }

    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// Integer cell coordinates of the hash grid.
type Cell = (i64, i64, i64);

/// Map from a cell to its index in [`SortedGrid::cells`].
type CellIndex = HashMap<Cell, usize, BuildHasherDefault<CellHasher>>;

/// Uniform hash grid whose particles are stored sorted by cell, so that a
/// cell and its neighbours along the last axis are contiguous in memory
/// (the neighbour search is memory bound; hash order made it 3x slower).
struct SortedGrid {
    /// Indices into the input points, in cell order (finite points only).
    order: Vec<usize>,
    /// Positions in cell order.
    pos: Vec<[f64; 3]>,
    /// Occupied cells in ascending order, each with its `[start, end)` range
    /// in `order` / `pos`.
    cells: Vec<(Cell, usize, usize)>,
    /// Cell lookup.
    index: CellIndex,
}

impl SortedGrid {
    /// Grid (cells of size `1 / inv_cell`) of the finite `points`.
    fn new(points: &[[f64; 3]], inv_cell: f64) -> Self {
        let mut keyed: Vec<(Cell, usize)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| is_finite3(p))
            .map(|(i, p)| (cell_of(p, inv_cell), i))
            .collect();
        keyed.sort_unstable();
        let mut cells: Vec<(Cell, usize, usize)> = Vec::new();
        for (k, &(cell, _)) in keyed.iter().enumerate() {
            match cells.last_mut() {
                Some(last) if last.0 == cell => last.2 = k + 1,
                _ => cells.push((cell, k, k + 1)),
            }
        }
        let index: CellIndex = cells.iter().enumerate().map(|(c, e)| (e.0, c)).collect();
        Self {
            order: keyed.iter().map(|&(_, i)| i).collect(),
            pos: keyed.iter().map(|&(_, i)| points[i]).collect(),
            cells,
            index,
        }
    }

    fn len(&self) -> usize {
        self.order.len()
    }

    /// The `[start, end)` range of `cell`, if occupied.
    fn range(&self, cell: Cell) -> Option<(usize, usize)> {
        self.index
            .get(&cell)
            .map(|&c| (self.cells[c].1, self.cells[c].2))
    }
}

/// Sum that is +0 (not the `-0` of `Iterator::sum`) for no terms.
fn sum(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |a, b| a + b)
}

/// Disjoint sets with path compression and union by size.
struct DisjointSets {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }

    fn find(&mut self, i: usize) -> usize {
        let mut root = i;
        while self.parent[root] != root {
            root = self.parent[root];
        }
        let mut j = i;
        while self.parent[j] != root {
            let next = self.parent[j];
            self.parent[j] = root;
            j = next;
        }
        root
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        let (big, small) = if self.size[ra] >= self.size[rb] {
            (ra, rb)
        } else {
            (rb, ra)
        };
        self.parent[small] = big;
        self.size[big] += self.size[small];
    }
}

fn is_finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|c| c.is_finite())
}

fn cell_of(p: &[f64; 3], inv_cell: f64) -> Cell {
    // `as` saturates, so far-away particles land in boundary cells, which only
    // costs distance checks, never correctness.
    (
        (p[0] * inv_cell).floor() as i64,
        (p[1] * inv_cell).floor() as i64,
        (p[2] * inv_cell).floor() as i64,
    )
}

fn offset(c: Cell, o: Cell) -> Cell {
    (
        c.0.saturating_add(o.0),
        c.1.saturating_add(o.1),
        c.2.saturating_add(o.2),
    )
}

/// The 27 cell offsets of the 3x3x3 neighbourhood.
fn neighbourhood() -> impl Iterator<Item = Cell> {
    (-1..=1).flat_map(|a| (-1..=1).flat_map(move |b| (-1..=1).map(move |c| (a, b, c))))
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Percentile `q` in [0, 1] of the ascending `sorted` values, interpolated
/// linearly between order statistics; NaN for an empty slice.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            let t = pos - lo as f64;
            sorted[lo] + t * (sorted[hi] - sorted[lo])
        }
    }
}

/// Computes the splat figures of one snapshot (see the module documentation).
///
/// # Panics
///
/// When the per-particle slices do not all have the same length.
pub fn splat_figures(input: &SplatInput) -> SplatFigures {
    let n = input.pos.len();
    let lengths = [
        input.mass.len(),
        input.vol.len(),
        input.droplet.len(),
        input.substrate.len(),
        input.liquid_fraction.len(),
        input.temperature.len(),
    ];
    assert!(
        lengths.iter().all(|&l| l == n),
        "splat_figures: per-particle slices differ in length (pos {n}, others {lengths:?})"
    );
    let dx = input.dx;
    let half_dx = 0.5 * dx;
    let to_f64 = |p: &[f32; 4]| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];

    // Droplet particles, in local numbering 0..nd.
    let d_idx: Vec<usize> = (0..n).filter(|&i| input.droplet[i]).collect();
    let d_pos: Vec<[f64; 3]> = d_idx.iter().map(|&i| to_f64(&input.pos[i])).collect();
    let d_mass: Vec<f64> = d_idx.iter().map(|&i| f64::from(input.mass[i])).collect();
    let nd = d_idx.len();
    let s_pos: Vec<[f64; 3]> = (0..n)
        .filter(|&i| input.substrate[i])
        .map(|i| to_f64(&input.pos[i]))
        .filter(is_finite3)
        .collect();

    let mut figures = SplatFigures {
        max_substrate_temperature_c: max_substrate_temperature(input),
        ..SplatFigures::default()
    };

    // Gap between the droplet and the substrate.
    let d_zmin = d_pos
        .iter()
        .filter(|p| is_finite3(p))
        .map(|p| p[2])
        .fold(f64::INFINITY, f64::min);
    let s_zmax = s_pos.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
    figures.gap_m = if d_zmin.is_finite() && s_zmax.is_finite() {
        d_zmin - s_zmax - dx
    } else {
        f64::INFINITY
    };
    figures.in_contact = figures.gap_m <= 0.0;

    // Solidified fraction over all droplet particles.
    let d_total_mass = sum(d_mass.iter().copied());
    let d_solid_mass = sum(d_idx
        .iter()
        .zip(&d_mass)
        .map(|(&i, m)| m * (1.0 - f64::from(input.liquid_fraction[i]))));
    figures.solidified_fraction = if d_total_mass > 0.0 {
        d_solid_mass / d_total_mass
    } else {
        f64::NAN
    };

    // Components and attachment. Component ids are droplet-local particle
    // indices (the root particle of each component).
    let link = input.link_distance;
    let mut root: Vec<usize> = (0..nd).collect();
    let mut attached_root = vec![false; nd];
    let mut contact_xy: Vec<[f64; 2]> = Vec::new();
    if link > 0.0 && link.is_finite() {
        let inv_cell = 1.0 / link;
        let link2 = link * link;
        let d_grid = SortedGrid::new(&d_pos, inv_cell);
        let mut sets = DisjointSets::new(d_grid.len());
        link_components(&d_grid, link2, &mut sets);
        let s_grid = SortedGrid::new(&s_pos, inv_cell);
        let mut attached_sorted = vec![false; d_grid.len()];
        let mut attach = Attachment {
            d_pos: &d_grid.pos,
            s_pos: &s_grid.pos,
            link2,
            sets: &mut sets,
            attached_root: &mut attached_sorted,
        };
        // Walk the grid with fewer cells and look up the other one.
        if s_grid.cells.len() <= d_grid.cells.len() {
            for &(cell, s0, s1) in &s_grid.cells {
                for o in neighbourhood() {
                    if let Some((d0, d1)) = d_grid.range(offset(cell, o)) {
                        attach.check(d0..d1, s0..s1);
                    }
                }
            }
        } else {
            for &(cell, d0, d1) in &d_grid.cells {
                for o in neighbourhood() {
                    if let Some((s0, s1)) = s_grid.range(offset(cell, o)) {
                        attach.check(d0..d1, s0..s1);
                    }
                }
            }
        }
        let contact: Vec<&[f64; 3]> = d_grid
            .pos
            .iter()
            .filter(|p| {
                let c = cell_of(p, inv_cell);
                neighbourhood().any(|o| {
                    s_grid.range(offset(c, o)).is_some_and(|(s0, s1)| {
                        s_grid.pos[s0..s1].iter().any(|q| dist2(p, q) <= link2)
                    })
                })
            })
            .collect();
        figures.contact_particles = contact.len();
        contact_xy = contact.iter().map(|p| [p[0], p[1]]).collect();
        figures.contact_columns = contact_columns(&contact, dx);
        for k in 0..d_grid.len() {
            let r = sets.find(k);
            let id = d_grid.order[r];
            root[d_grid.order[k]] = id;
            if attached_sorted[r] {
                attached_root[id] = true;
            }
        }
    }

    // Splat selection.
    let mut in_splat_root = vec![false; nd];
    if attached_root.iter().any(|&a| a) {
        in_splat_root.clone_from(&attached_root);
    } else {
        let mut comp_mass = vec![0.0f64; nd];
        for (i, &r) in root.iter().enumerate() {
            comp_mass[r] += d_mass[i];
        }
        let mut best: Option<usize> = None;
        // Visiting particles in order and replacing only on a strictly larger
        // mass keeps, on a tie, the component with the lowest particle index.
        for (i, &r) in root.iter().enumerate() {
            if is_finite3(&d_pos[i]) && best.is_none_or(|b| comp_mass[r] > comp_mass[b]) {
                best = Some(r);
            }
        }
        if let Some(b) = best {
            in_splat_root[b] = true;
        }
    }
    figures.fragments = (0..nd)
        .filter(|&r| root[r] == r && !in_splat_root[r])
        .count();
    let fragment_mass = sum((0..nd)
        .filter(|&i| !in_splat_root[root[i]])
        .map(|i| d_mass[i]));
    figures.fragment_mass_fraction = if d_total_mass > 0.0 {
        fragment_mass / d_total_mass
    } else {
        0.0
    };
    fragment_list(
        input,
        &d_idx,
        &d_pos,
        &d_mass,
        &root,
        &in_splat_root,
        &mut figures,
    );

    // Wetted area and the frozen layer over it.
    figures.wetted_area_m2 = figures.contact_columns as f64 * dx * dx;
    let solid_volume = sum(d_idx
        .iter()
        .map(|&i| f64::from(input.vol[i]) * (1.0 - f64::from(input.liquid_fraction[i]))));
    figures.frozen_layer_thickness_m = frozen_thickness(solid_volume, figures.wetted_area_m2);

    // Splat geometry.
    let splat: Vec<usize> = (0..nd).filter(|&i| in_splat_root[root[i]]).collect();
    figures.splat_particles = splat.len();
    if splat.is_empty() {
        figures.spread_factor = if input.droplet_diameter > 0.0 {
            0.0
        } else {
            f64::NAN
        };
        return figures;
    }
    let splat_mass = sum(splat.iter().map(|&i| d_mass[i]));
    let (cx, cy) = if splat_mass > 0.0 {
        let sx = sum(splat.iter().map(|&i| d_mass[i] * d_pos[i][0]));
        let sy = sum(splat.iter().map(|&i| d_mass[i] * d_pos[i][1]));
        (sx / splat_mass, sy / splat_mass)
    } else {
        let k = splat.len() as f64;
        let sx = sum(splat.iter().map(|&i| d_pos[i][0]));
        let sy = sum(splat.iter().map(|&i| d_pos[i][1]));
        (sx / k, sy / k)
    };
    if !contact_xy.is_empty() {
        let r2 = sum(contact_xy
            .iter()
            .map(|p| (p[0] - cx).powi(2) + (p[1] - cy).powi(2)));
        figures.contact_radius_m = (2.0 * r2 / contact_xy.len() as f64).sqrt();
    }
    let r_max = splat
        .iter()
        .map(|&i| (d_pos[i][0] - cx).hypot(d_pos[i][1] - cy))
        .fold(0.0f64, f64::max);
    let spread = 2.0 * (r_max + half_dx);
    figures.spread_diameter_m = spread;
    figures.spread_factor = if input.droplet_diameter > 0.0 {
        spread / input.droplet_diameter
    } else {
        f64::NAN
    };

    let z_top = if let Some(z) = input.substrate_top.filter(|z| z.is_finite()) {
        z
    } else if s_zmax.is_finite() {
        s_zmax
    } else {
        d_zmin - half_dx
    };
    let mut heights: Vec<f64> = splat.iter().map(|&i| d_pos[i][2] - z_top).collect();
    heights.sort_by(f64::total_cmp);
    figures.height_m = percentile(&heights, HEIGHT_PERCENTILE) + half_dx;
    figures.top_m = heights.last().map_or(f64::NAN, |h| h + half_dx);

    let splat_volume = sum(splat.iter().map(|&i| f64::from(input.vol[d_idx[i]])));
    let area = std::f64::consts::PI * (0.5 * spread).powi(2);
    figures.thickness_m = if area > 0.0 { splat_volume / area } else { 0.0 };
    figures.thickness_particles = thickness_in_particles(figures.thickness_m, dx);
    figures.wetted_area_fraction = if area > 0.0 {
        figures.wetted_area_m2 / area
    } else {
        0.0
    };

    figures
}

/// Distinct horizontal columns (x, y cells of size dx) of the points.
fn contact_columns(points: &[&[f64; 3]], dx: f64) -> usize {
    if !dx.is_finite() || dx <= 0.0 {
        return 0;
    }
    let mut cols: Vec<(i64, i64)> = points
        .iter()
        .map(|p| ((p[0] / dx).floor() as i64, (p[1] / dx).floor() as i64))
        .collect();
    cols.sort_unstable();
    cols.dedup();
    cols.len()
}

/// A thickness (m) in units of the particle spacing `dx` (m): NaN unless dx is positive and finite.
pub fn thickness_in_particles(thickness: f64, dx: f64) -> f64 {
    if dx.is_finite() && dx > 0.0 {
        thickness / dx
    } else {
        f64::NAN
    }
}

/// The frozen layer thickness of a solidified volume (m^3) over a wetted area (m^2): NaN without an area.
pub fn frozen_thickness(solid_volume: f64, wetted_area: f64) -> f64 {
    if wetted_area > 0.0 {
        solid_volume / wetted_area
    } else {
        f64::NAN
    }
}

/// The fragments' sizes and velocities (components whose root is not in the splat).
fn fragment_list(
    input: &SplatInput,
    d_idx: &[usize],
    d_pos: &[[f64; 3]],
    d_mass: &[f64],
    root: &[usize],
    in_splat_root: &[bool],
    figures: &mut SplatFigures,
) {
    let mut at: HashMap<usize, usize> = HashMap::new();
    let mut list: Vec<(Fragment, f64, [f64; 3], [f64; 3])> = Vec::new();
    for (k, &r) in root.iter().enumerate() {
        if in_splat_root[r] {
            continue;
        }
        let slot = *at.entry(r).or_insert_with(|| {
            list.push(Default::default());
            list.len() - 1
        });
        let (f, vol, mx, mv) = &mut list[slot];
        let i = d_idx[k];
        let m = d_mass[k];
        f.particles += 1;
        f.mass_kg += m;
        *vol += f64::from(input.vol[i]);
        let v = input.vel.map_or([f64::NAN; 3], |v| {
            std::array::from_fn(|c| f64::from(v[i][c]))
        });
        for c in 0..3 {
            mx[c] += m * d_pos[k][c];
            mv[c] += m * v[c];
        }
    }
    let mut out: Vec<Fragment> = list
        .into_iter()
        .map(|(mut f, vol, mx, mv)| {
            let m = f.mass_kg.max(f64::MIN_POSITIVE);
            f.diameter_m = (6.0 * vol.max(0.0) / std::f64::consts::PI).cbrt();
            f.centroid_m = mx.map(|x| x / m);
            f.velocity_m_s = mv.map(|x| x / m);
            f.speed_m_s = f.velocity_m_s.iter().map(|x| x * x).sum::<f64>().sqrt();
            f
        })
        .collect();
    out.sort_by(|a, b| b.mass_kg.total_cmp(&a.mass_kg));
    figures.fragment_largest_diameter_m = out.iter().map(|f| f.diameter_m).fold(0.0, f64::max);
    figures.fragment_max_speed_m_s = if input.vel.is_none() && !out.is_empty() {
        f64::NAN
    } else {
        out.iter().map(|f| f.speed_m_s).fold(0.0, f64::max)
    };
    out.truncate(FRAGMENT_LIST_MAX);
    figures.fragment_list = out;
}

/// Marks the components of droplet particles that touch substrate particles
/// (indices are positions in the sorted grids).
struct Attachment<'a> {
    d_pos: &'a [[f64; 3]],
    s_pos: &'a [[f64; 3]],
    link2: f64,
    sets: &'a mut DisjointSets,
    attached_root: &'a mut [bool],
}

impl Attachment<'_> {
    /// Checks the droplet particles `d` against the substrate particles `s`.
    fn check(&mut self, d: std::ops::Range<usize>, s: std::ops::Range<usize>) {
        let s_pos = &self.s_pos[s];
        for i in d {
            let root = self.sets.find(i);
            if self.attached_root[root] {
                continue;
            }
            let p = &self.d_pos[i];
            if s_pos.iter().any(|q| dist2(p, q) <= self.link2) {
                self.attached_root[root] = true;
            }
        }
    }
}

/// Unites every pair of grid points closer than `sqrt(link2)` (indices are
/// positions in the sorted grid), visiting each pair of neighbouring cells
/// once: the cell itself plus the 13 offsets that are lexicographically
/// positive.
fn link_components(grid: &SortedGrid, link2: f64, sets: &mut DisjointSets) {
    let forward: Vec<Cell> = neighbourhood().filter(|&o| o > (0, 0, 0)).collect();
    let pos = &grid.pos;
    for &(cell, c0, c1) in &grid.cells {
        for i in c0..c1 {
            for j in i + 1..c1 {
                if dist2(&pos[i], &pos[j]) <= link2 {
                    sets.union(i, j);
                }
            }
        }
        for &o in &forward {
            let other_cell = offset(cell, o);
            if other_cell == cell {
                // Saturated coordinates: the "neighbour" is this very cell.
                continue;
            }
            let Some((o0, o1)) = grid.range(other_cell) else {
                continue;
            };
            for i in c0..c1 {
                for j in o0..o1 {
                    if dist2(&pos[i], &pos[j]) <= link2 {
                        sets.union(i, j);
                    }
                }
            }
        }
    }
}

fn max_substrate_temperature(input: &SplatInput) -> f64 {
    let t = input
        .substrate
        .iter()
        .zip(input.temperature)
        .filter(|(s, _)| **s)
        .map(|(_, t)| f64::from(*t))
        .fold(f64::NEG_INFINITY, f64::max);
    if t == f64::NEG_INFINITY {
        f64::NAN
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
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
}
