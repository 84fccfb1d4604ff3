// neighbours: the neighbour list of every particle (self excluded), from the 27 cells around it, after the
// particles have been reordered by bucket. Buckets already visited are skipped: two of the 27 cells can hash to the
// same bucket, and visiting it twice would duplicate neighbours. Pairs are kept when |x_j - x_i|^2 < (2h)^2.
// Overflow beyond max_nbr is counted and flagged (the host turns it into an error: a truncated list breaks the pair
// symmetry the conservation rests on). Twin: src/reference/grid.rs::neighbours.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> cell_count: array<u32>;
@group(0) @binding(5) var<storage, read_write> nbr_count: array<u32>;
@group(0) @binding(6) var<storage, read_write> nbr_list: array<u32>;

@compute @workgroup_size(256)
fn neighbours(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    var xi = pos[i].xyz;
    if (!is_finite_v3(xi)) {
        xi = vec3<f32>(0.0);
    }
    let ci = cell_of(xi, P.inv_cell);
    var visited: array<u32, 27>;
    var n_visited = 0u;
    var n = 0u;
    let base = i * P.max_nbr;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            for (var dx = -1; dx <= 1; dx++) {
                let b = bucket_of(ci + vec3<i32>(dx, dy, dz), P.n_buckets);
                var seen = false;
                for (var v = 0u; v < n_visited; v++) {
                    if (visited[v] == b) {
                        seen = true;
                    }
                }
                if (seen) {
                    continue;
                }
                visited[n_visited] = b;
                n_visited += 1u;
                let start = cell_start[b];
                let end = start + cell_count[b];
                for (var j = start; j < end; j++) {
                    if (j == i) {
                        continue;
                    }
                    let d = pos[j].xyz - xi;
                    if (dot(d, d) < P.support2) {
                        if (n < P.max_nbr) {
                            nbr_list[base + n] = j;
                        }
                        n += 1u;
                    }
                }
            }
        }
    }
    atomicMax(&status[ST_MAX_NBR], n);
    if (n > P.max_nbr) {
        atomicOr(&status[ST_FLAGS], FLAG_NBR_OVERFLOW);
        atomicAdd(&status[ST_OVERFLOW], 1u);
    }
    nbr_count[i] = min(n, P.max_nbr);
}
