// neighbours: every particle's candidate mask, after the particles have been sorted into cell order. Candidate k
// (common/neighbours.wgsl: the k-th slot of the rows of cells around the particle's cell) gets bit k when it lies
// within the search radius 2h + skin (self excluded). Candidates beyond the mask's P.mask_words * 32 bits are
// counted (ST_TAIL): the passes test them by distance. The neighbours within 2h are counted for the largest
// neighbour count, and more than P.max_nbr stops the run (ST_OVERFLOW). Twin: src/reference/grid.rs::neighbours.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cells: array<u32>;
@group(0) @binding(4) var<storage, read> cell_key: array<u32>;
@group(0) @binding(5) var<storage, read_write> nbr_mask: array<u32>;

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
    var it = nbr_begin(i, xi);
    let base = i * P.mask_words;
    var word = 0u;
    var bits = 0u;
    var k = 0u;
    var n = 0u;
    let cap = P.mask_words * 32u;
    loop {
        if (!nbr_slot(&it, k)) {
            break;
        }
        let j = it.j;
        let d = pos[j].xyz - xi;
        let r2 = dot(d, d);
        if (j != i && r2 < P.support2) {
            n += 1u;
        }
        if (k < cap) {
            if (j != i && r2 < P.search2) {
                bits |= 1u << (k % 32u);
            }
            if (k % 32u == 31u) {
                nbr_mask[base + word] = bits;
                word += 1u;
                bits = 0u;
            }
        }
        k += 1u;
    }
    for (; word < P.mask_words; word++) {
        nbr_mask[base + word] = bits;
        bits = 0u;
    }
    if (k > cap) {
        atomicAdd(&status[ST_TAIL], 1u);
    }
    atomicMax(&status[ST_MAX_NBR], n);
    if (n > P.max_nbr) {
        atomicOr(&status[ST_FLAGS], FLAG_NBR_OVERFLOW);
        atomicAdd(&status[ST_OVERFLOW], 1u);
    }
}
