// grid_key: the cell grid of the sort (docs/method.md section 6).
//   grid_bounds: the box of occupied base cells (atomic min/max of the clamped base cell coordinates);
//   grid_setup (one thread): grid dimensions and origin, the coarsening factor that keeps the grid within the cell
//                capacity, and a reset of the bounds for the next sort;
//   grid_key:    every particle's grid cell (linear, x fastest) and its rank inside the cell.
// Twin: src/reference/grid.rs::{grid_bounds, grid_setup, grid_key}.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> cells: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> cell_key: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_rank: array<u32>;
@group(0) @binding(6) var<storage, read_write> cell_count: array<atomic<u32>>;
fn cell_of_pos(p: vec3<f32>) -> vec3<i32> {
    return base_cell(p, P.inv_cell, vec3<i32>(P.roi_lo_x, P.roi_lo_y, P.roi_lo_z),
                     vec3<i32>(P.roi_hi_x, P.roi_hi_y, P.roi_hi_z));
}

@compute @workgroup_size(256)
fn grid_bounds(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let c = cell_of_pos(pos[i].xyz);
    atomicMin(&cells[G_MIN], bias_i32(c.x));
    atomicMin(&cells[G_MIN + 1u], bias_i32(c.y));
    atomicMin(&cells[G_MIN + 2u], bias_i32(c.z));
    atomicMax(&cells[G_MAX], bias_i32(c.x));
    atomicMax(&cells[G_MAX + 1u], bias_i32(c.y));
    atomicMax(&cells[G_MAX + 2u], bias_i32(c.z));
}

// Grid cells needed at coarsening f, in f32 (the exact product may not fit a u32).
fn cells_at(extent: vec3<u32>, f: u32) -> f32 {
    let d = (extent + vec3<u32>(f - 1u)) / f;
    return f32(d.x) * f32(d.y) * f32(d.z);
}

@compute @workgroup_size(1)
fn grid_setup() {
    var lo: vec3<i32>;
    var hi: vec3<i32>;
    for (var a = 0u; a < 3u; a++) {
        lo[a] = unbias_i32(atomicLoad(&cells[G_MIN + a]));
        hi[a] = unbias_i32(atomicLoad(&cells[G_MAX + a]));
        atomicStore(&cells[G_MIN + a], 0xffffffffu);
        atomicStore(&cells[G_MAX + a], 0u);
    }
    let extent = vec3<u32>(max(hi - lo, vec3<i32>(0))) + vec3<u32>(1u);
    let cap = f32(P.n_buckets - 1u);
    // The smallest fitting factor (the cell count falls as f grows): doubling, then bisection.
    var f_hi = 1u;
    while (cells_at(extent, f_hi) > cap && f_hi < 0x80000000u) {
        f_hi *= 2u;
    }
    var f_lo = f_hi / 2u;  // does not fit (or is 0)
    while (f_hi - f_lo > 1u) {
        let mid = f_lo + (f_hi - f_lo) / 2u;
        if (cells_at(extent, mid) > cap) {
            f_lo = mid;
        } else {
            f_hi = mid;
        }
    }
    let f = f_hi;
    let d = (extent + vec3<u32>(f - 1u)) / f;
    atomicStore(&cells[G_DIMS], d.x);
    atomicStore(&cells[G_DIMS + 1u], d.y);
    atomicStore(&cells[G_DIMS + 2u], d.z);
    atomicStore(&cells[G_ORIGIN], bitcast<u32>(lo.x));
    atomicStore(&cells[G_ORIGIN + 1u], bitcast<u32>(lo.y));
    atomicStore(&cells[G_ORIGIN + 2u], bitcast<u32>(lo.z));
    atomicStore(&cells[G_COARSE], f);
    atomicStore(&cells[G_NCELLS], d.x * d.y * d.z);
    atomicAdd(&cells[G_SORTS], 1u);
}

@compute @workgroup_size(256)
fn grid_key(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let p = pos[i].xyz;
    if (!is_finite_v3(p)) {
        // A non-finite position is reported; base_cell parks the particle at the origin's cell.
        atomicOr(&status[ST_FLAGS], FLAG_BAD_POS);
        atomicAdd(&status[ST_BAD_POS], 1u);
    }
    let origin = vec3<i32>(bitcast<i32>(atomicLoad(&cells[G_ORIGIN])), bitcast<i32>(atomicLoad(&cells[G_ORIGIN + 1u])),
                           bitcast<i32>(atomicLoad(&cells[G_ORIGIN + 2u])));
    let f = atomicLoad(&cells[G_COARSE]);
    let dx = atomicLoad(&cells[G_DIMS]);
    let dy = atomicLoad(&cells[G_DIMS + 1u]);
    let c = vec3<u32>(cell_of_pos(p) - origin) / f;
    let key = c.x + dx * (c.y + dy * c.z);
    cell_key[i] = key;
    cell_rank[i] = atomicAdd(&cell_count[key], 1u);
}
