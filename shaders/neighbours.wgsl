// neighbours: every particle's candidates, after the particles have been sorted into cell order, as a list or a
// mask (layouts in common/neighbours.wgsl). Candidate k (the k-th slot of the rows of cells around the particle's
// cell) is kept when it lies within the search radius 2h + skin (self excluded). Particles whose kept candidates
// overflow the list (they keep their neighbours within 2h, ST_TIGHT), or whose candidates run past the mask's
// P.nbr_words * 32 bits (the passes test those by distance), are counted (ST_TAIL). The neighbours within 2h are counted for the largest
// neighbour count, and more than P.max_nbr stops the run (ST_OVERFLOW). With HAS_SEPARATION (a scene with a
// separating contact, src/contact.rs) a candidate across such a contact is left out: the two bodies are separate
// continua for every operator, and contact_force.wgsl couples them. Those scenes use lists (a mask's tail is
// visited unfiltered). With SYMMETRY (lists only) the list also takes the mirror images of the candidates through
// every subset m of the symmetry planes that i is within the search radius of: candidate j's image lies within
// 2h + skin of x_i exactly when j lies within it of i's own image, so the rows around i's image are searched, and
// j's entry is j | m << NBR_SLOT_BITS (j = i included: i's own image). Twin: src/reference/grid.rs::neighbours.
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cells: array<u32>;
@group(0) @binding(4) var<storage, read> cell_key: array<u32>;
@group(0) @binding(5) var<storage, read_write> nbr: array<u32>;
// HAS_SEPARATION only: the bodies of the particles and the mechanics table.
@group(0) @binding(6) var<storage, read> pword: array<u32>;
@group(0) @binding(7) var<storage, read> contact_mech: array<vec4<f32>>;
// HAS_SEPARATION only: 1 where the particle has a candidate across a separating contact within the search radius
// (valid until the next sort, as the lists are), else 0; the contact passes walk the rows of those particles only.
@group(0) @binding(8) var<storage, read_write> contact_flag: array<u32>;

override HAS_SEPARATION: bool = false;

// #import separation

// Whether candidate j may be a neighbour of i: always, unless they are across a separating contact.
fn coupled(wi: u32, j: u32) -> bool {
    if (HAS_SEPARATION) {
        return separated_entry(wi, pword[j]) < 0;
    }
    return true;
}

// Appends i's image candidates within r2max (m^2) to its list (while it has room; `kept` counts all of them),
// counts those within 2h into `n`, and sets `across` when an image across a separating contact is within r2max.
fn image_candidates(i: u32, xi: vec3<f32>, wi: u32, r2max: f32, cap: u32, kept: ptr<function, u32>,
                    n: ptr<function, u32>, across: ptr<function, bool>) {
    let reach = sqrt(P.search2);
    for (var m = 1u; m < 8u; m++) {
        if (!image_in_reach(m, xi, reach)) {
            continue;
        }
        let xm = mirror_pos(m, xi);
        var it = nbr_begin_cell(i, xm, grid_cell_of(xm));
        for (var c = 0u; c < it.count; c++) {
            if (!nbr_slot(&it, c)) {
                break;
            }
            let j = it.j;
            let d = pos[j].xyz - xm;
            let d2 = dot(d, d);
            // Both ends of an image pair must be within reach of the planes of m: a particle that crossed a plane
            // can be within reach of a far particle's image while that particle never searches its own images, and
            // a pair seen from one end only would break the pair cancellation of the adjoint.
            if (d2 >= r2max || !image_in_reach(m, pos[j].xyz, reach)) {
                continue;
            }
            if (!coupled(wi, j)) {
                *across = true;
                continue;
            }
            if (d2 < P.support2) {
                *n += 1u;
            }
            if (*kept < cap) {
                nbr[(*kept + 1u) * P.n + i] = j | (m << NBR_SLOT_BITS);
            }
            *kept += 1u;
        }
    }
}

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
    var wi = 0u;
    if (HAS_SEPARATION) {
        wi = pword[i];
    }
    var it = nbr_begin_rows(i, xi);
    let list = NBR_LIST;
    let base = i * P.nbr_words;
    let cap = select(P.nbr_words * 32u, P.nbr_words - 1u, list);
    var word = 0u;
    var bits = 0u;
    var k = 0u;
    var kept = 0u;
    var n = 0u;
    var across = false;
    loop {
        if (!nbr_slot(&it, k)) {
            break;
        }
        let j = it.j;
        let d = pos[j].xyz - xi;
        let d2 = dot(d, d);
        let joined = coupled(wi, j);
        if (HAS_SEPARATION && !joined && j != i && d2 < P.search2) {
            across = true;
        }
        let r2 = select(3.4e38, d2, joined);
        if (j != i && r2 < P.support2) {
            n += 1u;
        }
        if (list) {
            if (j != i && r2 < P.search2) {
                if (kept < cap) {
                    nbr[(kept + 1u) * P.n + i] = j;
                }
                kept += 1u;
            }
        } else if (k < cap) {
            if (j != i && r2 < P.search2) {
                bits |= 1u << (k % 32u);
            }
            if (k % 32u == 31u) {
                nbr[base + word] = bits;
                word += 1u;
                bits = 0u;
            }
        }
        k += 1u;
    }
    if (SYMMETRY && list) {
        image_candidates(i, xi, wi, P.search2, cap, &kept, &n, &across);
    }
    if (list) {
        if (kept > cap) {
            // Too many candidates: keep only the neighbours within 2h (n <= P.max_nbr <= cap, or the run stops),
            // valid for this step only; grid_plan sorts again next step.
            var it2 = nbr_begin_rows(i, xi);
            kept = 0u;
            for (var c = 0u; c < it2.count; c++) {
                if (nbr_slot(&it2, c) && nbr_within(&it2, it2.j, P.support2) && coupled(wi, it2.j) && kept < cap) {
                    nbr[(kept + 1u) * P.n + i] = it2.j;
                    kept += 1u;
                }
            }
            if (SYMMETRY) {
                var unused = 0u;
                var unused_across = false;
                image_candidates(i, xi, wi, P.support2, cap, &kept, &unused, &unused_across);
                kept = min(kept, cap);
            }
            atomicAdd(&status[ST_TAIL], 1u);
            atomicAdd(&status[ST_TIGHT], 1u);
        }
        nbr[i] = kept;
    } else {
        for (; word < P.nbr_words; word++) {
            nbr[base + word] = bits;
            bits = 0u;
        }
        if (k > cap) {
            atomicAdd(&status[ST_TAIL], 1u);
        }
    }
    if (HAS_SEPARATION) {
        contact_flag[i] = select(0u, 1u, across);
    }
    atomicMax(&status[ST_MAX_NBR], n);
    if (n > P.max_nbr) {
        atomicOr(&status[ST_FLAGS], FLAG_NBR_OVERFLOW);
        atomicAdd(&status[ST_OVERFLOW], 1u);
    }
}
