// grid_sort_cells: sorts each bucket's slice of `sorted` by particle index. The ranks from grid_key come from atomics
// and so arrive in a scheduling-dependent order; sorting makes the reorder, the neighbour lists and every sum over
// neighbours deterministic from run to run. Buckets hold ~(2h/dx)^3 = 14 particles at h = 1.2 dx: insertion sort.
// Twin: src/reference/grid.rs::grid_sort_cells.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> cell_count: array<u32>;
@group(0) @binding(4) var<storage, read_write> sorted: array<u32>;

@compute @workgroup_size(256)
fn grid_sort_cells(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = linear_index(gid, nwg);
    if (b >= P.n_buckets) {
        return;
    }
    let start = cell_start[b];
    let end = start + cell_count[b];
    for (var k = start + 1u; k < end; k++) {
        let v = sorted[k];
        var m = k;
        while (m > start && sorted[m - 1u] > v) {
            sorted[m] = sorted[m - 1u];
            m -= 1u;
        }
        sorted[m] = v;
    }
}
