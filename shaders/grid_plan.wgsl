// grid_plan (one thread): decides whether this step sorts: when any particle may have moved half the skin since
// the last sort (the displacement bound: the sum of each step's largest drift, recorded by integrate.wgsl `drift`),
// always without a skin, and when some particle's list held only its neighbours at the last sort (ST_TIGHT). It
// writes the indirect dispatch sizes of every search pass, or zeros, so the decision never leaves the GPU;
// grid_plan_force always sorts (the first evaluation, or positions set by the host).
// Twin: src/reference/grid.rs::grid_plan.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read_write> cells: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> grid_args: array<u32>;


fn plan(force: bool) {
    let moved = bitcast<f32>(atomicLoad(&cells[G_MOVED])) + bitcast<f32>(atomicLoad(&cells[G_STEPMAX]));
    atomicStore(&cells[G_STEPMAX], 0u);
    // NaN compares false: a non-finite displacement sorts (and the status word reports the position).
    // Lists that held only the neighbours within 2h (neighbours.wgsl) hold for this one step.
    let tight = atomicLoad(&status[ST_TIGHT]) > 0u;
    let sort = force || tight || !(P.skin_half > 0.0) || !(moved <= P.skin_half);
    if (sort) {
        atomicStore(&status[ST_TIGHT], 0u);
    }
    atomicStore(&cells[G_MOVED], select(bitcast<u32>(moved), 0u, sort));
    atomicStore(&cells[G_RESORT], select(0u, 1u, sort));
    for (var k = 0u; k < 12u; k++) {
        grid_args[k] = select(0u, atomicLoad(&cells[G_ARGS + k]), sort);
    }
}

@compute @workgroup_size(1)
fn grid_plan() {
    plan(false);
}

@compute @workgroup_size(1)
fn grid_plan_force() {
    plan(true);
}

