// grid_scatter: sorted[cell_start[key] + rank] = i, a counting sort of the particles by grid cell.
// Twin: src/reference/grid.rs::grid_scatter.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> cell_key: array<u32>;
@group(0) @binding(3) var<storage, read> cell_rank: array<u32>;
@group(0) @binding(4) var<storage, read> cells: array<u32>;
@group(0) @binding(5) var<storage, read_write> sorted: array<u32>;

@compute @workgroup_size(256)
fn grid_scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    sorted[cells[G_START + cell_key[i]] + cell_rank[i]] = i;
}
