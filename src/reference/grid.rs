//! Twins of the cell-grid passes: grid_bounds/grid_setup, grid_key, grid_scan, grid_scatter, grid_sort_cells,
//! reorder, and a brute-force neighbour search (the neighbours pass's masks are decoded by
//! `Engine::neighbour_lists` and compared with it). The integer passes take their cell coordinates from f32 arithmetic identical to the
//! shader's, so they can be compared exactly; the neighbour distance test is f64.

/// WGSL `CELL_CLAMP`.
pub const CELL_CLAMP: f32 = 1.0e9;

/// WGSL `base_cell`, in the same f32 arithmetic: the base cell of p (non-finite: the origin's) clamped into the
/// region of interest [lo, hi].
pub fn base_cell(p: [f32; 3], inv_cell: f32, lo: [i32; 3], hi: [i32; 3]) -> [i32; 3] {
    let p = finite_or_zero(p);
    let f = |k: usize| {
        ((p[k] * inv_cell).floor().clamp(-CELL_CLAMP, CELL_CLAMP) as i32).clamp(lo[k], hi[k])
    };
    [f(0), f(1), f(2)]
}

fn finite_or_zero(p: [f32; 3]) -> [f32; 3] {
    if p.iter().all(|v| v.is_finite()) {
        p
    } else {
        [0.0; 3]
    }
}

/// The grid of one sort (WGSL grid header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    pub dims: [u32; 3],
    pub origin: [i32; 3],
    pub coarse: u32,
}

impl Grid {
    pub fn cells(&self) -> u32 {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// grid_bounds + grid_setup: the box of occupied base cells, and the smallest integer coarsening whose grid has at
/// most `capacity` cells (counted in f32, as the shader does).
pub fn grid_setup(
    pos: &[[f32; 3]],
    inv_cell: f32,
    lo: [i32; 3],
    hi: [i32; 3],
    capacity: u32,
) -> Grid {
    let mut a = [i32::MAX; 3];
    let mut b = [i32::MIN; 3];
    for p in pos {
        let c = base_cell(*p, inv_cell, lo, hi);
        for k in 0..3 {
            a[k] = a[k].min(c[k]);
            b[k] = b[k].max(c[k]);
        }
    }
    let extent = [0, 1, 2].map(|k| (b[k] - a[k]).max(0) as u32 + 1);
    let at = |f: u32| {
        let d = extent.map(|e| e.div_ceil(f));
        d[0] as f32 * d[1] as f32 * d[2] as f32
    };
    // The smallest fitting factor: at() falls as f grows, so the first f of the doubling sequence that fits bounds
    // it, and a linear scan down from there finds it.
    let mut f = 1u32;
    while at(f) > capacity as f32 {
        f *= 2;
    }
    while f > 1 && at(f - 1) <= capacity as f32 {
        f -= 1;
    }
    Grid {
        dims: extent.map(|e| e.div_ceil(f)),
        origin: a,
        coarse: f,
    }
}

/// grid_key: the grid cell of every particle and the cell counts (capacity + 1 entries, the last zero).
pub fn grid_key(
    pos: &[[f32; 3]],
    inv_cell: f32,
    lo: [i32; 3],
    hi: [i32; 3],
    grid: &Grid,
    capacity: u32,
) -> (Vec<u32>, Vec<u32>) {
    let mut keys = Vec::with_capacity(pos.len());
    let mut counts = vec![0u32; capacity as usize + 1];
    for p in pos {
        let c = base_cell(*p, inv_cell, lo, hi);
        let l = [0, 1, 2].map(|k| (c[k] - grid.origin[k]) as u32 / grid.coarse);
        let key = l[0] + grid.dims[0] * (l[1] + grid.dims[1] * l[2]);
        keys.push(key);
        counts[key as usize] += 1;
    }
    (keys, counts)
}

/// grid_scan: exclusive prefix sum.
pub fn grid_scan(counts: &[u32]) -> Vec<u32> {
    let mut run = 0u32;
    counts
        .iter()
        .map(|c| {
            let s = run;
            run += c;
            s
        })
        .collect()
}

/// grid_scatter followed by grid_sort_cells: particles ordered by cell, by index inside a cell.
pub fn grid_scatter(keys: &[u32], starts: &[u32]) -> Vec<u32> {
    let mut fill = starts.to_vec();
    let mut sorted = vec![0u32; keys.len()];
    for (i, k) in keys.iter().enumerate() {
        sorted[fill[*k as usize] as usize] = i as u32;
        fill[*k as usize] += 1;
    }
    sorted
}

/// grid_sort_cells: sorts each cell's slice (a no-op after the twin's grid_scatter, which ranks by index; kept so
/// the twin has every pass) and returns the grid cell of every new slot.
pub fn grid_sort_cells(sorted: &mut [u32], starts: &[u32]) -> Vec<u32> {
    let mut slot_cell = vec![0u32; sorted.len()];
    for c in 0..starts.len().saturating_sub(1) {
        let (a, b) = (starts[c] as usize, starts[c + 1] as usize);
        sorted[a..b].sort_unstable();
        slot_cell[a..b].fill(c as u32);
    }
    slot_cell
}

/// reorder: dst[k] = src[sorted[k]].
pub fn reorder<T: Copy>(sorted: &[u32], src: &[T]) -> Vec<T> {
    sorted.iter().map(|s| src[*s as usize]).collect()
}

fn dist2(a: [f32; 3], b: [f32; 3]) -> f64 {
    (0..3)
        .map(|k| {
            let d = a[k] as f64 - b[k] as f64;
            d * d
        })
        .sum()
}

/// Brute force: every j != i with |x_j - x_i| < support, O(N^2), f64.
pub fn brute_force_neighbours(pos: &[[f32; 3]], support: f64) -> Vec<Vec<u32>> {
    (0..pos.len())
        .map(|i| {
            (0..pos.len())
                .filter(|&j| j != i && dist2(pos[j], pos[i]) < support * support)
                .map(|j| j as u32)
                .collect()
        })
        .collect()
}

/// grid_plan: whether a step sorts, and the displacement bound carried to the next step. `moved` is the bound
/// since the last sort, `step_max` the largest drift of this step, `skin_half` half the skin (m); `tight`: some
/// particle's list held only its neighbours at the last sort (WGSL `ST_TIGHT`), which then hold for one step only.
pub fn grid_plan(
    moved: f32,
    step_max: f32,
    skin_half: f32,
    force: bool,
    tight: bool,
) -> (bool, f32) {
    let bound = moved + step_max;
    // NaN compares false, as in the shader: a non-finite displacement sorts.
    let within = bound <= skin_half && skin_half > 0.0;
    let sort = force || tight || !within;
    (sort, if sort { 0.0 } else { bound })
}
