// grid_sort_cells: sorts each cell's slice of `sorted` by particle index, records the cell of every new slot in
// `cell_key`, and clears the cell's count for the next sort. The ranks from grid_key come from atomics and so
// arrive in a scheduling-dependent order; sorting makes the reorder and every sum over neighbours deterministic
// from run to run. Cells hold ~(1.1 h / dx)^3 ~ 2-3 particles at h = 1.2 dx: insertion sort.
// Twin: src/reference/grid.rs::grid_sort_cells.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> cells: array<u32>;
@group(0) @binding(3) var<storage, read_write> cell_count: array<u32>;
@group(0) @binding(4) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_key: array<u32>;

@compute @workgroup_size(256)
fn grid_sort_cells(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = linear_index(gid, nwg);
    if (b >= P.n_buckets - 1u) {
        return;
    }
    cell_count[b] = 0u;
    let start = cells[G_START + b];
    let end = cells[G_START + b + 1u];
    for (var k = start + 1u; k < end; k++) {
        let v = sorted[k];
        var m = k;
        while (m > start && sorted[m - 1u] > v) {
            sorted[m] = sorted[m - 1u];
            m -= 1u;
        }
        sorted[m] = v;
    }
    for (var k = start; k < end; k++) {
        cell_key[k] = b;
    }
}
