// Neighbour iteration shared by every pass that sums over neighbours (prepended after common.wgsl to those passes
// only; src/gpu/passes.rs). It needs four bindings in the pass, by these names:
//   pos: array<vec4<f32>>  positions;            cells: array<u32>     grid header + cell starts (grid_*.wgsl);
//   cell_key: array<u32>   grid cell of a slot;  nbr_mask: array<u32>  candidate masks (neighbours.wgsl).
// The candidates of particle i are the slots of the NBR_ROWS rows of 2 NBR_REACH + 1 cells around its cell, taken
// in row order: candidate k is the k-th slot of that sequence. Bit k of i's mask (P.mask_words words) is set when
// candidate k lay within the search radius 2h + skin at the last sort. Candidates beyond the mask's capacity are
// tested by distance instead, so a full mask costs time, never neighbours. Every pair is yielded only while
// |x_j - x_i|^2 < (2h)^2 now: the same set as an exact neighbour list, symmetric in i and j. Usage:
//   var it = nbr_begin(i, xi);
//   while (nbr_next(&it)) { let j = it.j; ... }

struct Nbr {
    i: u32,
    xi: vec3<f32>,
    cell: vec3<i32>,
    dims: vec3<i32>,
    row: u32,      // next row to open
    row_j0: u32,   // first slot of the open row
    row_k0: u32,   // candidate index of that slot
    row_k1: u32,   // candidate index one past the open row
    word: u32,     // mask word being consumed
    bits: u32,     // its bits not yet visited
    tail: bool,    // past the mask: candidates tested by distance
    k: u32,        // next candidate of the tail
    j: u32,        // the neighbour yielded
}

fn grid_dims() -> vec3<i32> {
    return vec3<i32>(i32(cells[G_DIMS]), i32(cells[G_DIMS + 1u]), i32(cells[G_DIMS + 2u]));
}

fn cell_coords(c: u32, dims: vec3<i32>) -> vec3<i32> {
    let ux = u32(dims.x);
    let uy = u32(dims.y);
    return vec3<i32>(i32(c % ux), i32((c / ux) % uy), i32(c / (ux * uy)));
}

// Opens the next row of the search (rows outside the grid are skipped); false when none is left.
fn nbr_open_row(it: ptr<function, Nbr>) -> bool {
    loop {
        if ((*it).row >= NBR_ROWS) {
            return false;
        }
        let r = (*it).row;
        (*it).row = r + 1u;
        let span = u32(2 * NBR_REACH + 1);
        let y = (*it).cell.y + i32(r % span) - NBR_REACH;
        let z = (*it).cell.z + i32(r / span) - NBR_REACH;
        let d = (*it).dims;
        if (y < 0 || z < 0 || y >= d.y || z >= d.z) {
            continue;
        }
        let x0 = max((*it).cell.x - NBR_REACH, 0);
        let x1 = min((*it).cell.x + NBR_REACH, d.x - 1);
        let base = (u32(z) * u32(d.y) + u32(y)) * u32(d.x);
        let s0 = cells[G_START + base + u32(x0)];
        let s1 = cells[G_START + base + u32(x1) + 1u];
        (*it).row_j0 = s0;
        (*it).row_k0 = (*it).row_k1;
        (*it).row_k1 = (*it).row_k0 + (s1 - s0);
        return true;
    }
    return false;
}

// The slot of candidate k (k at or past the open row's start); false when the rows run out first.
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

fn nbr_begin(i: u32, xi: vec3<f32>) -> Nbr {
    let dims = grid_dims();
    var it: Nbr;
    it.i = i;
    it.xi = xi;
    it.dims = dims;
    it.cell = cell_coords(cell_key[i], dims);
    it.row = 0u;
    it.row_j0 = 0u;
    it.row_k0 = 0u;
    it.row_k1 = 0u;
    it.word = 0u;
    it.bits = nbr_mask[i * P.mask_words];
    it.tail = false;
    it.k = 0u;
    it.j = 0u;
    return it;
}

fn nbr_next(it: ptr<function, Nbr>) -> bool {
    loop {
        if (!(*it).tail) {
            if ((*it).bits == 0u) {
                (*it).word += 1u;
                if ((*it).word >= P.mask_words) {
                    (*it).tail = true;
                    (*it).k = P.mask_words * 32u;
                } else {
                    (*it).bits = nbr_mask[(*it).i * P.mask_words + (*it).word];
                }
                continue;
            }
            let b = firstTrailingBit((*it).bits);
            (*it).bits &= (*it).bits - 1u;
            if (!nbr_slot(it, (*it).word * 32u + b)) {
                return false;
            }
            if (nbr_within(it, (*it).j, P.support2)) {
                return true;
            }
            continue;
        }
        let k = (*it).k;
        (*it).k = k + 1u;
        if (!nbr_slot(it, k)) {
            return false;
        }
        if (nbr_within(it, (*it).j, P.support2)) {
            return true;
        }
    }
    return false;
}
