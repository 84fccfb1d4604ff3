// grid_scan: exclusive prefix sum of the cell counts, start[b] = sum_{c < b} cell_count[c], written after the grid
// header of `cells` (at G_START) for b < P.n_buckets (the cell capacity + 1: the last start is the particle count).
// Reduce-then-scan in three dispatches (no decoupled look-back: it has no forward-progress guarantee on
// Vulkan/WebGPU, docs/method.md section 6): scan_reduce sums each block of SCAN_BLOCK counts, scan_blocks scans the
// block sums in one workgroup, scan_apply scans inside each block and adds the block's offset.
// Twin: src/reference/grid.rs::grid_scan.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> cell_count: array<u32>;
@group(0) @binding(3) var<storage, read_write> cells: array<u32>;
@group(0) @binding(4) var<storage, read_write> block_sums: array<u32>;

const PER_THREAD: u32 = 4u;
const SCAN_BLOCK: u32 = 1024u; // WG * PER_THREAD, mirrored in src/gpu/passes.rs

var<workgroup> shared_sums: array<u32, 256>;

fn block_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

fn load_count(k: u32) -> u32 {
    return select(0u, cell_count[k], k < P.n_buckets);
}

// Inclusive Hillis-Steele scan of shared_sums across the workgroup; returns this thread's inclusive value.
fn workgroup_inclusive_scan(lid: u32, v: u32) -> u32 {
    shared_sums[lid] = v;
    workgroupBarrier();
    var offset = 1u;
    while (offset < WG) {
        var add = 0u;
        if (lid >= offset) {
            add = shared_sums[lid - offset];
        }
        workgroupBarrier();
        shared_sums[lid] += add;
        workgroupBarrier();
        offset *= 2u;
    }
    return shared_sums[lid];
}

@compute @workgroup_size(256)
fn scan_reduce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wid, nwg);
    let base = b * SCAN_BLOCK + lid * PER_THREAD;
    var s = 0u;
    for (var k = 0u; k < PER_THREAD; k++) {
        s += load_count(base + k);
    }
    let total = workgroup_inclusive_scan(lid, s);
    if (lid == WG - 1u && b < P.n_blocks) {
        block_sums[b] = total;
    }
}

// One workgroup: exclusive scan of block_sums[0..n_blocks] in place, SCAN_BLOCK at a time with a running carry.
@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_index) lid: u32) {
    var carry = 0u;
    var chunk = 0u;
    while (chunk < P.n_blocks) {
        let base = chunk + lid * PER_THREAD;
        var vals: array<u32, 4>;
        var s = 0u;
        for (var k = 0u; k < PER_THREAD; k++) {
            let idx = base + k;
            vals[k] = select(0u, block_sums[min(idx, P.n_blocks - 1u)], idx < P.n_blocks);
            s += vals[k];
        }
        let incl = workgroup_inclusive_scan(lid, s);
        let chunk_total = shared_sums[WG - 1u];
        var run = carry + incl - s;
        for (var k = 0u; k < PER_THREAD; k++) {
            let idx = base + k;
            if (idx < P.n_blocks) {
                block_sums[idx] = run;
            }
            run += vals[k];
        }
        carry += chunk_total;
        chunk += SCAN_BLOCK;
        workgroupBarrier();
    }
}

@compute @workgroup_size(256)
fn scan_apply(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let b = block_index(wid, nwg);
    let base = b * SCAN_BLOCK + lid * PER_THREAD;
    var vals: array<u32, 4>;
    var s = 0u;
    for (var k = 0u; k < PER_THREAD; k++) {
        vals[k] = load_count(base + k);
        s += vals[k];
    }
    let incl = workgroup_inclusive_scan(lid, s);
    if (b >= P.n_blocks) {
        return;
    }
    var run = block_sums[b] + incl - s;
    for (var k = 0u; k < PER_THREAD; k++) {
        let idx = base + k;
        if (idx < P.n_buckets) {
            cells[G_START + idx] = run;
        }
        run += vals[k];
    }
}
