// reorder: gathers per-particle data into cell order, dst[k] = src[sorted[k]], for records of 1, 4, 8, 12 or 16
// words (scalars, vec4, 2x vec4 deviators, 3x vec4 tensors, mat4x4), into one scratch buffer shared by all fields;
// copy_xN copies the scratch back into the field (dst[k] = src[k]). Twin: src/reference/grid.rs::reorder.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> src: array<u32>;
@group(0) @binding(4) var<storage, read_write> dst: array<u32>;

fn gather(k: u32, words: u32) {
    let s = sorted[k] * words;
    let d = k * words;
    for (var c = 0u; c < words; c++) {
        dst[d + c] = src[s + c];
    }
}

@compute @workgroup_size(256)
fn reorder_x1(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        gather(k, 1u);
    }
}

@compute @workgroup_size(256)
fn reorder_x4(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        gather(k, 4u);
    }
}

@compute @workgroup_size(256)
fn reorder_x8(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        gather(k, 8u);
    }
}

@compute @workgroup_size(256)
fn reorder_x12(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        gather(k, 12u);
    }
}

@compute @workgroup_size(256)
fn reorder_x16(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        gather(k, 16u);
    }
}

fn copy_back(k: u32, words: u32) {
    for (var c = 0u; c < words; c++) {
        dst[k * words + c] = src[k * words + c];
    }
}

@compute @workgroup_size(256)
fn copy_x1(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        copy_back(k, 1u);
    }
}

@compute @workgroup_size(256)
fn copy_x4(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        copy_back(k, 4u);
    }
}

@compute @workgroup_size(256)
fn copy_x8(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        copy_back(k, 8u);
    }
}

@compute @workgroup_size(256)
fn copy_x12(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k < P.n) {
        copy_back(k, 12u);
    }
}
