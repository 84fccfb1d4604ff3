// grid_key: the cell-list key of every particle (its hash bucket) and its rank inside the bucket.
// Twin: src/reference/grid.rs::grid_key. numerics.md section 6.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> cell_key: array<u32>;
@group(0) @binding(4) var<storage, read_write> cell_rank: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_count: array<atomic<u32>>;

@compute @workgroup_size(256)
fn grid_key(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    var p = pos[i].xyz;
    if (!is_finite_v3(p)) {
        // A non-finite position is reported, and the particle parked in bucket of cell 0 so the lists stay valid.
        atomicOr(&status[ST_FLAGS], FLAG_BAD_POS);
        atomicAdd(&status[ST_BAD_POS], 1u);
        p = vec3<f32>(0.0);
    }
    let key = bucket_of(cell_of(p, P.inv_cell), P.n_buckets);
    cell_key[i] = key;
    cell_rank[i] = atomicAdd(&cell_count[key], 1u);
}
