// Neighbour iteration shared by every pass that sums over neighbours (prepended after common.wgsl to those passes
// only; src/gpu/passes.rs). It needs four bindings in the pass, by these names:
//   pos: array<vec4<f32>>  positions;            cells: array<u32>  grid header + cell starts (grid_*.wgsl);
//   cell_key: array<u32>   grid cell of a slot;  nbr: array<u32>    candidate lists or masks (neighbours.wgsl).
// The candidates of particle i are the slots of the NBR_ROWS rows of 2 NBR_REACH + 1 cells around its cell, taken
// in row order: candidate k is the k-th slot of that sequence. The `nbr` buffer keeps those that lay within the
// search radius 2h + skin at the last sort, in one of two layouts (the override NBR_LIST, fixed per pipeline):
//   list: word i holds the count c of particle i, words (k + 1) n + i (k < c) its candidates' slots (column-major,
//         so neighbouring threads read neighbouring words). A particle with more candidates than the list holds
//         keeps only its neighbours within 2h (at most P.max_nbr, which the list holds) and the next step sorts
//         again (ST_TIGHT, grid_plan.wgsl);
//   mask: bit k of i's P.nbr_words words is set for candidate k; candidates past the mask's end are all visited.
// So a full list or mask costs time, never neighbours. A pair is taken only while |x_j - x_i|^2 < (2h)^2 now: the same set as an exact
// neighbour list, symmetric in i and j. Usage (a plain counted loop: on SIMD CPUs an iterator that returns from
// inside a loop measured 1.75x slower, docs/architecture.md "The engine for large cases"):
//   var it = nbr_begin(i, xi);
//   for (var cand = nbr_first(&it); cand < it.count; cand = nbr_after(&it, cand)) {
//       if (!nbr_take(&it, cand)) { continue; }
//       let j = it.j; let xj = it.xj; ...   (with SYMMETRY: j's fields through mirror_vec / mirror_rows / mirror_mat4)
//   }
// Symmetry planes (src/symmetry.rs; override SYMMETRY, lists only): a list entry is a slot in its low
// NBR_SLOT_BITS bits and, above them, the mask m of the planes through which the neighbour is reflected (0: the
// particle itself; j = i is then allowed, as i's own image). nbr_take puts the image's position into it.xj and m
// into it.m; a pass reads every other field of j reflected the same way (vectors, tensors, the correction matrix),
// so each sum runs over the mirrored whole.

// The layout of `nbr`: lists (true) or masks, fixed per pipeline so that the unused path compiles away.
override NBR_LIST: bool = false;
// The scene has symmetry planes: list entries carry image masks (above). False compiles the images away.
override SYMMETRY: bool = false;
// Bits of a list entry's slot, and its mask; the plane mask of an image sits above them (3 bits: x, y, z).
// Mirrored by src/symmetry.rs SLOT_BITS and SLOT_MASK (a layout test pins them).
const NBR_SLOT_BITS: u32 = 29u;
const NBR_SLOT_MASK: u32 = 0x1fffffffu;

// Which components an image mask m reflects.
fn mirror_flips(m: u32) -> vec3<bool> {
    return (vec3<u32>(m) & vec3<u32>(1u, 2u, 4u)) != vec3<u32>(0u);
}

// Position x reflected through the planes of m: 2 at - x along each plane's normal (x itself for m = 0).
fn mirror_pos(m: u32, x: vec3<f32>) -> vec3<f32> {
    if (!SYMMETRY) {
        return x;
    }
    let at = vec3<f32>(P.sym_at_x, P.sym_at_y, P.sym_at_z);
    return select(x, 2.0 * at - x, mirror_flips(m));
}

// The reflection's diagonal, +-1 per component.
fn mirror_sign(m: u32) -> vec3<f32> {
    return select(vec3<f32>(1.0), vec3<f32>(-1.0), mirror_flips(m));
}

// A vector of neighbour j seen through its image mask.
fn mirror_vec(m: u32, v: vec3<f32>) -> vec3<f32> {
    if (!SYMMETRY) {
        return v;
    }
    return v * mirror_sign(m);
}

// A 3x3 tensor given by rows, reflected: R M R (row a and column b both scaled by the signs).
fn mirror_rows(m: u32, r: array<vec3<f32>, 3>) -> array<vec3<f32>, 3> {
    if (!SYMMETRY) {
        return r;
    }
    let s = mirror_sign(m);
    return array<vec3<f32>, 3>(s.x * s * r[0], s.y * s * r[1], s.z * s * r[2]);
}

// A 3x3 matrix (a deformation gradient), reflected: R F R.
fn mirror_mat3(m: u32, f: mat3x3<f32>) -> mat3x3<f32> {
    if (!SYMMETRY) {
        return f;
    }
    let s = mirror_sign(m);
    return mat3x3<f32>(s.x * s * f[0], s.y * s * f[1], s.z * s * f[2]);
}

// A 4x4 matrix over (1, x, y, z) (the correction B), reflected: S B S with S = diag(1, R).
fn mirror_mat4(m: u32, b: mat4x4<f32>) -> mat4x4<f32> {
    if (!SYMMETRY) {
        return b;
    }
    let s = vec4<f32>(1.0, mirror_sign(m));
    return mat4x4<f32>(s * b[0], s.y * s * b[1], s.z * s * b[2], s.w * s * b[3]);
}

// Whether i at xi is within reach r (m) of every plane of image mask m (a candidate's image is at least as far
// from x_i along a normal as i is from the plane, when both are on the computed side). An image pair is taken only
// when both of its particles are within reach, so that the lists are symmetric also for a particle that crossed
// a plane.
fn image_in_reach(m: u32, xi: vec3<f32>, r: f32) -> bool {
    let at = vec3<f32>(P.sym_at_x, P.sym_at_y, P.sym_at_z);
    let near = abs(xi - at) < vec3<f32>(r);
    let f = mirror_flips(m);
    return (m & ~P.sym_mask) == 0u && (near.x || !f.x) && (near.y || !f.y) && (near.z || !f.z);
}

struct Nbr {
    i: u32,
    xi: vec3<f32>,
    count: u32,    // candidate indices to visit: the list's length, or all candidates of the rows
    cell: vec3<i32>,
    dims: vec3<i32>,
    row: u32,      // next row to open
    row_j0: u32,   // first slot of the open row
    row_k0: u32,   // candidate index of that slot
    row_k1: u32,   // candidate index one past the open row
    j: u32,        // the neighbour taken (its slot)
    m: u32,        // its image mask (0: the particle itself; SYMMETRY only)
    xj: vec3<f32>, // its position (its image's, reflected through the planes of m)
}

fn grid_dims() -> vec3<i32> {
    return vec3<i32>(i32(cells[G_DIMS]), i32(cells[G_DIMS + 1u]), i32(cells[G_DIMS + 2u]));
}

fn cell_coords(c: u32, dims: vec3<i32>) -> vec3<i32> {
    let ux = u32(dims.x);
    let uy = u32(dims.y);
    return vec3<i32>(i32(c % ux), i32((c / ux) % uy), i32(c / (ux * uy)));
}

// First slot and length of row r of the search around `cell` (length 0 outside the grid).
fn nbr_row(cell: vec3<i32>, dims: vec3<i32>, r: u32) -> vec2<u32> {
    let span = u32(2 * NBR_REACH + 1);
    let y = cell.y + i32(r % span) - NBR_REACH;
    let z = cell.z + i32(r / span) - NBR_REACH;
    if (y < 0 || z < 0 || y >= dims.y || z >= dims.z) {
        return vec2<u32>(0u);
    }
    let x0 = max(cell.x - NBR_REACH, 0);
    let x1 = min(cell.x + NBR_REACH, dims.x - 1);
    if (x1 < x0) {
        return vec2<u32>(0u);
    }
    let base = (u32(z) * u32(dims.y) + u32(y)) * u32(dims.x);
    let s0 = cells[G_START + base + u32(x0)];
    let s1 = cells[G_START + base + u32(x1) + 1u];
    return vec2<u32>(s0, s1 - s0);
}

// Opens the next row of the search; false when none is left.
fn nbr_open_row(it: ptr<function, Nbr>) -> bool {
    if ((*it).row >= NBR_ROWS) {
        return false;
    }
    let s = nbr_row((*it).cell, (*it).dims, (*it).row);
    (*it).row += 1u;
    (*it).row_j0 = s.x;
    (*it).row_k0 = (*it).row_k1;
    (*it).row_k1 = (*it).row_k0 + s.y;
    return true;
}

// The slot of candidate k (k at or past the open row's start, candidates visited in increasing order) into
// it.j; false when the rows run out first.
fn nbr_slot(it: ptr<function, Nbr>, k: u32) -> bool {
    while (k >= (*it).row_k1) {
        if (!nbr_open_row(it)) {
            return false;
        }
    }
    (*it).j = (*it).row_j0 + (k - (*it).row_k0);
    return true;
}

fn nbr_within(it: ptr<function, Nbr>, j: u32, r2max: f32) -> bool {
    let d = pos[j].xyz - (*it).xi;
    return j != (*it).i && dot(d, d) < r2max;
}

// The candidates of particle i at xi (finite) from the rows of cells around it: all of them, in row order.
fn nbr_begin_rows(i: u32, xi: vec3<f32>) -> Nbr {
    return nbr_begin_cell(i, xi, cell_coords(cell_key[i], grid_dims()));
}

// The grid cell of any point p (an image of a particle may lie outside the occupied grid: coordinates below 0 or
// past dims, whose rows nbr_row clips).
fn grid_cell_of(p: vec3<f32>) -> vec3<i32> {
    let origin = vec3<i32>(bitcast<i32>(cells[G_ORIGIN]), bitcast<i32>(cells[G_ORIGIN + 1u]),
                           bitcast<i32>(cells[G_ORIGIN + 2u]));
    let f = i32(cells[G_COARSE]);
    let rel = base_cell(p, P.inv_cell, vec3<i32>(P.roi_lo_x, P.roi_lo_y, P.roi_lo_z),
                        vec3<i32>(P.roi_hi_x, P.roi_hi_y, P.roi_hi_z)) - origin;
    // Floor division (i32 division truncates towards zero).
    return select(rel / f, (rel - vec3<i32>(f - 1)) / f, rel < vec3<i32>(0));
}

// The candidates around grid cell `cell`, for particle i at xi.
fn nbr_begin_cell(i: u32, xi: vec3<f32>, cell: vec3<i32>) -> Nbr {
    var it: Nbr;
    it.i = i;
    it.xi = xi;
    it.count = 0u;
    it.row = 0u;
    it.row_j0 = 0u;
    it.row_k0 = 0u;
    it.row_k1 = 0u;
    it.j = 0u;
    it.m = 0u;
    it.xj = vec3<f32>(0.0);
    it.dims = grid_dims();
    it.cell = cell;
    for (var r = 0u; r < NBR_ROWS; r++) {
        it.count += nbr_row(it.cell, it.dims, r).y;
    }
    return it;
}

// Starts the candidates of particle i at xi (finite): its list, or the rows of its mask.
fn nbr_begin(i: u32, xi: vec3<f32>) -> Nbr {
    if (NBR_LIST) {
        var it: Nbr;
        it.i = i;
        it.xi = xi;
        it.count = nbr[i];
        it.j = 0u;
        it.m = 0u;
        it.xj = vec3<f32>(0.0);
        return it;
    }
    return nbr_begin_rows(i, xi);
}

// The first candidate index at or past k0 that may be a neighbour: k0 itself for lists and past the mask, else
// the next marked bit (P.nbr_words * 32 when the mask has none left).
fn nbr_from(it: ptr<function, Nbr>, k0: u32) -> u32 {
    let cap = P.nbr_words * 32u;
    if (NBR_LIST || k0 >= cap) {
        return k0;
    }
    let base = (*it).i * P.nbr_words;
    var w = k0 / 32u;
    var bits = nbr[base + w] & (0xffffffffu << (k0 % 32u));
    loop {
        if (bits != 0u) {
            return w * 32u + firstTrailingBit(bits);
        }
        w += 1u;
        if (w >= P.nbr_words) {
            return cap;
        }
        bits = nbr[base + w];
    }
    return cap;
}

fn nbr_first(it: ptr<function, Nbr>) -> u32 {
    return nbr_from(it, 0u);
}

fn nbr_after(it: ptr<function, Nbr>, k: u32) -> u32 {
    return nbr_from(it, k + 1u);
}

// Candidate k into it.j; true when it is a neighbour now (within 2h, not i itself).
fn nbr_take(it: ptr<function, Nbr>, k: u32) -> bool {
    if (NBR_LIST) {
        let e = nbr[(k + 1u) * P.n + (*it).i];
        var j = e;
        var xj: vec3<f32>;
        if (SYMMETRY) {
            j = e & NBR_SLOT_MASK;
            let m = e >> NBR_SLOT_BITS;
            (*it).m = m;
            xj = mirror_pos(m, pos[j].xyz);
        } else {
            xj = pos[j].xyz;
        }
        (*it).j = j;
        (*it).xj = xj;
        let d = xj - (*it).xi;
        return dot(d, d) < P.support2;
    }
    if (!nbr_slot(it, k)) {
        return false;
    }
    (*it).xj = pos[(*it).j].xyz;
    return nbr_within(it, (*it).j, P.support2);
}
