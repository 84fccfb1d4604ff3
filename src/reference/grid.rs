//! Twins of the cell-list passes: grid_key, grid_scan, grid_scatter, grid_sort_cells, reorder, neighbours, and a
//! brute-force neighbour search. The integer passes take their cell coordinates from f32 arithmetic identical to the
//! shader's, so they can be compared exactly; the neighbour distance test is f64.

/// WGSL `CELL_CLAMP`.
pub const CELL_CLAMP: f32 = 1.0e9;

/// WGSL `cell_of`, in the same f32 arithmetic.
pub fn cell_of(p: [f32; 3], inv_cell: f32) -> [i32; 3] {
    let f = |x: f32| (x * inv_cell).floor().clamp(-CELL_CLAMP, CELL_CLAMP) as i32;
    [f(p[0]), f(p[1]), f(p[2])]
}

/// WGSL `bucket_of` (Teschner et al. 2003 hash).
pub fn bucket_of(c: [i32; 3], n_buckets: u32) -> u32 {
    let u = [c[0] as u32, c[1] as u32, c[2] as u32];
    let h = u[0].wrapping_mul(73856093) ^ u[1].wrapping_mul(19349663) ^ u[2].wrapping_mul(83492791);
    h & (n_buckets - 1)
}

fn finite_or_zero(p: [f32; 3]) -> [f32; 3] {
    if p.iter().all(|v| v.is_finite()) {
        p
    } else {
        [0.0; 3]
    }
}

/// grid_key: bucket of every particle and the bucket counts.
pub fn grid_key(pos: &[[f32; 3]], inv_cell: f32, n_buckets: u32) -> (Vec<u32>, Vec<u32>) {
    let mut keys = Vec::with_capacity(pos.len());
    let mut counts = vec![0u32; n_buckets as usize];
    for p in pos {
        let k = bucket_of(cell_of(finite_or_zero(*p), inv_cell), n_buckets);
        keys.push(k);
        counts[k as usize] += 1;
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

/// grid_scatter followed by grid_sort_cells: particles ordered by bucket, by index inside a bucket.
pub fn grid_scatter(keys: &[u32], starts: &[u32]) -> Vec<u32> {
    let mut fill = starts.to_vec();
    let mut sorted = vec![0u32; keys.len()];
    for (i, k) in keys.iter().enumerate() {
        sorted[fill[*k as usize] as usize] = i as u32;
        fill[*k as usize] += 1;
    }
    sorted
}

/// grid_sort_cells: sorts each bucket's slice. (A no-op after the twin's grid_scatter, which ranks by index;
/// kept so the twin has every pass.)
pub fn grid_sort_cells(sorted: &mut [u32], starts: &[u32], counts: &[u32]) {
    for (s, c) in starts.iter().zip(counts) {
        sorted[*s as usize..(*s + *c) as usize].sort_unstable();
    }
}

/// reorder: dst[k] = src[sorted[k]].
pub fn reorder<T: Copy>(sorted: &[u32], src: &[T]) -> Vec<T> {
    sorted.iter().map(|s| src[*s as usize]).collect()
}

/// neighbours: the 27-cell search over the cell list, distances in f64, self excluded.
pub fn neighbours(pos: &[[f32; 3]], inv_cell: f32, n_buckets: u32, support: f64) -> Vec<Vec<u32>> {
    let (keys, counts) = grid_key(pos, inv_cell, n_buckets);
    let starts = grid_scan(&counts);
    let sorted = grid_scatter(&keys, &starts);
    let mut out = vec![Vec::new(); pos.len()];
    for (i, pi) in pos.iter().enumerate() {
        let ci = cell_of(finite_or_zero(*pi), inv_cell);
        let mut visited: Vec<u32> = Vec::with_capacity(27);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let b = bucket_of(
                        [
                            ci[0].wrapping_add(dx),
                            ci[1].wrapping_add(dy),
                            ci[2].wrapping_add(dz),
                        ],
                        n_buckets,
                    );
                    if visited.contains(&b) {
                        continue;
                    }
                    visited.push(b);
                    let s = starts[b as usize] as usize;
                    for &j in &sorted[s..s + counts[b as usize] as usize] {
                        if j as usize != i && dist2(pos[j as usize], *pi) < support * support {
                            out[i].push(j);
                        }
                    }
                }
            }
        }
    }
    out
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
