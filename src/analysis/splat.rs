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
    let parts = Parts::of(input);
    let mut figures = SplatFigures {
        max_substrate_temperature_c: max_substrate_temperature(input),
        ..SplatFigures::default()
    };
    let gap = contact_gap(&parts, input.dx, &mut figures);
    let d_total_mass = solidified_fraction(input, &parts, &mut figures);
    let comps = Components::of(&parts, input.link_distance, input.dx, &mut figures);
    let in_splat_root = splat_roots(&parts, &comps);
    fragments(
        input,
        &parts,
        &comps.root,
        &in_splat_root,
        d_total_mass,
        &mut figures,
    );
    wetted_area(input, &parts, &mut figures);
    let splat: Vec<usize> = (0..parts.nd())
        .filter(|&i| in_splat_root[comps.root[i]])
        .collect();
    figures.splat_particles = splat.len();
    if splat.is_empty() {
        figures.spread_factor = if input.droplet_diameter > 0.0 {
            0.0
        } else {
            f64::NAN
        };
        return figures;
    }
    splat_geometry(input, &parts, &splat, &comps.contact_xy, gap, &mut figures);
    figures
}

/// The droplet's particles in local numbering 0..nd (their snapshot indices, positions and masses) and the
/// substrate's finite positions.
struct Parts {
    d_idx: Vec<usize>,
    d_pos: Vec<[f64; 3]>,
    d_mass: Vec<f64>,
    s_pos: Vec<[f64; 3]>,
}

impl Parts {
    fn of(input: &SplatInput) -> Self {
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
        let to_f64 = |p: &[f32; 4]| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
        let d_idx: Vec<usize> = (0..n).filter(|&i| input.droplet[i]).collect();
        let d_pos: Vec<[f64; 3]> = d_idx.iter().map(|&i| to_f64(&input.pos[i])).collect();
        let d_mass: Vec<f64> = d_idx.iter().map(|&i| f64::from(input.mass[i])).collect();
        let s_pos: Vec<[f64; 3]> = (0..n)
            .filter(|&i| input.substrate[i])
            .map(|i| to_f64(&input.pos[i]))
            .filter(is_finite3)
            .collect();
        Self {
            d_idx,
            d_pos,
            d_mass,
            s_pos,
        }
    }

    /// Droplet particles.
    fn nd(&self) -> usize {
        self.d_idx.len()
    }
}

/// The droplet's lowest and the substrate's highest finite z (infinite where a body has none).
#[derive(Clone, Copy)]
struct Gap {
    d_zmin: f64,
    s_zmax: f64,
}

/// The gap between the droplet and the substrate, and whether they touch.
fn contact_gap(parts: &Parts, dx: f64, figures: &mut SplatFigures) -> Gap {
    let d_zmin = parts
        .d_pos
        .iter()
        .filter(|p| is_finite3(p))
        .map(|p| p[2])
        .fold(f64::INFINITY, f64::min);
    let s_zmax = parts
        .s_pos
        .iter()
        .map(|p| p[2])
        .fold(f64::NEG_INFINITY, f64::max);
    figures.gap_m = if d_zmin.is_finite() && s_zmax.is_finite() {
        d_zmin - s_zmax - dx
    } else {
        f64::INFINITY
    };
    figures.in_contact = figures.gap_m <= 0.0;
    Gap { d_zmin, s_zmax }
}

/// The solidified fraction over all droplet particles; the droplet's mass.
fn solidified_fraction(input: &SplatInput, parts: &Parts, figures: &mut SplatFigures) -> f64 {
    let d_total_mass = sum(parts.d_mass.iter().copied());
    let d_solid_mass = sum(parts
        .d_idx
        .iter()
        .zip(&parts.d_mass)
        .map(|(&i, m)| m * (1.0 - f64::from(input.liquid_fraction[i]))));
    figures.solidified_fraction = if d_total_mass > 0.0 {
        d_solid_mass / d_total_mass
    } else {
        f64::NAN
    };
    d_total_mass
}

/// The droplet's linked components and their attachment to the substrate. Component ids are droplet-local
/// particle indices (the root particle of each component).
struct Components {
    root: Vec<usize>,
    attached_root: Vec<bool>,
    /// Horizontal positions of the droplet particles within the link distance of the substrate.
    contact_xy: Vec<[f64; 2]>,
}

impl Components {
    /// The components at link distance `link` (none linked unless it is positive and finite); the contact
    /// particles and columns into `figures`.
    fn of(parts: &Parts, link: f64, dx: f64, figures: &mut SplatFigures) -> Self {
        let nd = parts.nd();
        let mut root: Vec<usize> = (0..nd).collect();
        let mut attached_root = vec![false; nd];
        let mut contact_xy: Vec<[f64; 2]> = Vec::new();
        if link > 0.0 && link.is_finite() {
            let inv_cell = 1.0 / link;
            let link2 = link * link;
            let d_grid = SortedGrid::new(&parts.d_pos, inv_cell);
            let mut sets = DisjointSets::new(d_grid.len());
            link_components(&d_grid, link2, &mut sets);
            let s_grid = SortedGrid::new(&parts.s_pos, inv_cell);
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
        Self {
            root,
            attached_root,
            contact_xy,
        }
    }
}

/// The splat's components (by root): the attached ones, or with none attached the heaviest component with a
/// finite position.
fn splat_roots(parts: &Parts, comps: &Components) -> Vec<bool> {
    let nd = parts.nd();
    let mut in_splat_root = vec![false; nd];
    if comps.attached_root.iter().any(|&a| a) {
        in_splat_root.clone_from(&comps.attached_root);
    } else {
        let mut comp_mass = vec![0.0f64; nd];
        for (i, &r) in comps.root.iter().enumerate() {
            comp_mass[r] += parts.d_mass[i];
        }
        let mut best: Option<usize> = None;
        // Visiting particles in order and replacing only on a strictly larger
        // mass keeps, on a tie, the component with the lowest particle index.
        for (i, &r) in comps.root.iter().enumerate() {
            if is_finite3(&parts.d_pos[i]) && best.is_none_or(|b| comp_mass[r] > comp_mass[b]) {
                best = Some(r);
            }
        }
        if let Some(b) = best {
            in_splat_root[b] = true;
        }
    }
    in_splat_root
}

/// The fragments (the components outside the splat): their count, mass fraction and list.
fn fragments(
    input: &SplatInput,
    parts: &Parts,
    root: &[usize],
    in_splat_root: &[bool],
    d_total_mass: f64,
    figures: &mut SplatFigures,
) {
    let nd = parts.nd();
    figures.fragments = (0..nd)
        .filter(|&r| root[r] == r && !in_splat_root[r])
        .count();
    let fragment_mass = sum((0..nd)
        .filter(|&i| !in_splat_root[root[i]])
        .map(|i| parts.d_mass[i]));
    figures.fragment_mass_fraction = if d_total_mass > 0.0 {
        fragment_mass / d_total_mass
    } else {
        0.0
    };
    fragment_list(
        input,
        &parts.d_idx,
        &parts.d_pos,
        &parts.d_mass,
        root,
        in_splat_root,
        figures,
    );
}

/// The wetted area (the contact columns) and the frozen layer over it.
fn wetted_area(input: &SplatInput, parts: &Parts, figures: &mut SplatFigures) {
    let dx = input.dx;
    figures.wetted_area_m2 = figures.contact_columns as f64 * dx * dx;
    let solid_volume = sum(parts
        .d_idx
        .iter()
        .map(|&i| f64::from(input.vol[i]) * (1.0 - f64::from(input.liquid_fraction[i]))));
    figures.frozen_layer_thickness_m = frozen_thickness(solid_volume, figures.wetted_area_m2);
}

/// The geometry of the (non-empty) `splat`: contact radius, spread, height, top, thickness and wetted area
/// fraction.
fn splat_geometry(
    input: &SplatInput,
    parts: &Parts,
    splat: &[usize],
    contact_xy: &[[f64; 2]],
    gap: Gap,
    figures: &mut SplatFigures,
) {
    let (d_pos, d_mass) = (&parts.d_pos, &parts.d_mass);
    let half_dx = 0.5 * input.dx;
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
    } else if gap.s_zmax.is_finite() {
        gap.s_zmax
    } else {
        gap.d_zmin - half_dx
    };
    let mut heights: Vec<f64> = splat.iter().map(|&i| d_pos[i][2] - z_top).collect();
    heights.sort_by(f64::total_cmp);
    figures.height_m = percentile(&heights, HEIGHT_PERCENTILE) + half_dx;
    figures.top_m = heights.last().map_or(f64::NAN, |h| h + half_dx);

    let splat_volume = sum(splat.iter().map(|&i| f64::from(input.vol[parts.d_idx[i]])));
    let area = std::f64::consts::PI * (0.5 * spread).powi(2);
    figures.thickness_m = if area > 0.0 { splat_volume / area } else { 0.0 };
    figures.thickness_particles = thickness_in_particles(figures.thickness_m, input.dx);
    figures.wetted_area_fraction = if area > 0.0 {
        figures.wetted_area_m2 / area
    } else {
        0.0
    };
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
mod tests;
