// contact_force: the contact potential between bodies across a separating contact (src/contact.rs module docs),
// after the force pass and only for scenes with such a contact. Those pairs are not in the neighbour lists
// (neighbours.wgsl), so both entry points walk the rows of cells around the particle and take the candidates
// across a separating contact within 2h:
//   contact_field: phi_i = sum_j V0_j W(r_ij) and its gradient g_i = sum_j V0_j grad_i W(x_i - x_j) (towards the
//                  other body), V0 = m / rho0, into contact_phi;
//   contact_force: f_i = -sum_j (a_i V0_j + a_j V0_i) W'(r_ij) x_ij / r_ij, a_k = C V0_k (phi_k - phi_0)_+ / phi_0^2,
//                  plus with friction mu N_ij v_t / max(|v_t|, slip speed), N_ij = |f_ij . n_ij|,
//                  n_ij = normalize(g_lo - g_hi); written to f_c (xyz; w: the particle's stored potential
//                  (1/2) C V0_i ((phi_i - phi_0)_+ / phi_0)^2, J) and added to acc as f_c / m;
//                  and the contact's stable-step candidate cfl_acoustic / omega_i, omega_i^2 = k_i / m_i with
//                  the contact stiffness k_i = CONTACT_STIFFNESS_SIDES C V0_i |g_i|^2 / phi_0^2 (the curvature of
//                  U_i in x_i, and as much again from the partners' U_j), as the acoustic limit treats h / c.
//   contact_heat:  (scenes with heat) m dH_i/dt += sum_j C_ij (T_j - T_i) into heat_rate, after the conduction
//                  rate: C_ij = a_ij / (1 / h_c + dz_ij / lambda_ij), a_ij = (kappa_i + kappa_j) |W'_ij|, with
//                  kappa_i = V0_i |g_i| psi_full / (2 S psi_i sum_j |W'_ij|) from contact_field (contact_kappa),
//                  psi_i = sum_j V0_j W_ij over all particles (psi_full: the full lattice's), n_ij from g, dz_ij
//                  = max(|x_ij . n_ij|, CONTACT_MIN_PATH h) (src/contact.rs).
// Each pair term is evaluated in canonical order (lo = min(i, j)) from the same operands by both threads, so the
// pair forces cancel bit for bit: momentum is exact. contact_force also books the work of the contact force as the
// kicks book the hourglass restraint's (integrate.wgsl), energy2.z -= dt/2 v_h . (f^n + f^{n+1}) / m: kick1's half
// with the previous f_c, kick2's with the new one, both with this step's v_h (in `vel` now) and dt/2. Summed over
// particles that is exactly the work the two kicks of the step do with f_c.
// Twin: src/reference/contact.rs::{contact_field, contact_force, contact_kappa, contact_heat}
// (tests/contact_mechanics.rs, tests/contact.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cells: array<u32>;
@group(0) @binding(4) var<storage, read> cell_key: array<u32>;
@group(0) @binding(5) var<storage, read> nbr: array<u32>;
@group(0) @binding(6) var<storage, read> pword: array<u32>;
@group(0) @binding(7) var<storage, read> contact_mech: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> materials: array<Material>;
@group(0) @binding(10) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> contact_phi: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read_write> f_c: array<vec4<f32>>;
@group(0) @binding(14) var<storage, read> step: Step;
@group(0) @binding(15) var<storage, read_write> energy2: array<vec4<f32>>;
// HAS_CONTACT_HEAT only: the contact's area shares kappa (m^2 / |W'| units), the temperatures and the rate, W.
@group(0) @binding(16) var<storage, read_write> contact_kappa: array<f32>;
@group(0) @binding(17) var<storage, read> temp: array<f32>;
@group(0) @binding(18) var<storage, read_write> heat_rate: array<f32>;
// 1 where the particle has a candidate across a separating contact (neighbours.wgsl): only those walk their rows.
@group(0) @binding(19) var<storage, read> contact_flag: array<u32>;

override HAS_CONTACT_HEAT: bool = false;

// The shortest bulk path of a pair across a contact, in h (src/contact.rs CONTACT_MIN_PATH; contact.wgsl's).
const SEPARATED_MIN_PATH: f32 = 0.25;
const MECH_IDEAL_CONDUCTANCE: f32 = -1.0;

// #import separation

// The partners' share of a particle's contact stiffness: the U_j of the other side's particles curve as much in x_i
// as U_i does (their phi_j gains V0_i grad W_ij), so k_i is twice U_i's own curvature.
const CONTACT_STIFFNESS_SIDES: f32 = 2.0;

// Candidate c of the rows around particle it.i (word wi) into it.j: its table entry when it is a partner across a
// separating contact within 2h, ACROSS_NONE when it is not, ACROSS_END when the rows have run out.
const ACROSS_NONE: i32 = -1;
const ACROSS_END: i32 = -2;

fn across(it: ptr<function, Nbr>, c: u32, wi: u32) -> i32 {
    if (!nbr_slot(it, c)) {
        return ACROSS_END;
    }
    let j = (*it).j;
    let e = separated_entry(wi, pword[j]);
    if (j == (*it).i || e < 0) {
        return ACROSS_NONE;
    }
    let m = (*it).m;
    if (m != 0u && !image_in_reach(m, pos[j].xyz, sqrt(P.search2))) {
        return ACROSS_NONE;
    }
    (*it).xj = mirror_pos(m, pos[j].xyz);
    let d = (*it).xi - (*it).xj;
    if (dot(d, d) >= P.support2) {
        return ACROSS_NONE;
    }
    return e;
}

// Symmetry planes (src/symmetry.rs): the partners of i are the particles of the rows around i (image mask m = 0)
// and, with SYMMETRY, the images through each subset m of the planes that i is within the search radius of (the
// rows around i's own image, as neighbours.wgsl searches them), each with both ends within reach. A partner's
// position is its image's (it.xj), and its vectors (contact gradient, velocity) are read reflected.
fn contact_images() -> u32 {
    return select(1u, 8u, SYMMETRY);
}

// Whether particle i at xi searches image m: its own rows always, an image when i is within reach of its planes.
fn contact_searches(m: u32, xi: vec3<f32>) -> bool {
    return m == 0u || image_in_reach(m, xi, sqrt(P.search2));
}

// The rows of image m of particle i at xi (m = 0: its own rows).
fn contact_rows(i: u32, xi: vec3<f32>, m: u32) -> Nbr {
    if (m == 0u) {
        return nbr_begin_rows(i, xi);
    }
    var it = nbr_begin_cell(i, xi, grid_cell_of(mirror_pos(m, xi)));
    it.m = m;
    return it;
}

fn ref_volume(k: u32) -> f32 {
    return mass[k] / materials[pw_material(pword[k])].rho0;
}

@compute @workgroup_size(256)
fn contact_field(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let xi = pos[i].xyz;
    var out = vec4<f32>(0.0);
    var wsum = 0.0;
    var slope2 = 0.0;
    var full = 0.0;
    // The presence of every particle around i (self included): where the kernel support is cut by a free surface
    // (a body's edge), the contact field is cut alike, and psi_full / psi restores the area share.
    var psi = ref_volume(i) * kernel_wf(0.0, P.h, P.kernel).x;
    if (is_finite_v3(xi) && contact_flag[i] != 0u) {
        let wi = pword[i];
        for (var m = 0u; m < contact_images(); m++) {
            if (!contact_searches(m, xi)) {
                continue;
            }
            var it = contact_rows(i, xi, m);
            for (var c = 0u; c < it.count; c++) {
                if (!nbr_slot(&it, c)) {
                    break;
                }
                let j = it.j;
                if (m == 0u && j == i) {
                    continue;
                }
                if (m != 0u && !image_in_reach(m, pos[j].xyz, sqrt(P.search2))) {
                    continue;
                }
                let d = xi - mirror_pos(m, pos[j].xyz);
                if (separated_entry(wi, pword[j]) < 0) {
                    if (HAS_CONTACT_HEAT) {
                        psi += ref_volume(j) * kernel_wf(sqrt(dot(d, d)), P.h, P.kernel).x;
                    }
                    continue;
                }
                let r2 = dot(d, d);
                if (r2 >= P.support2) {
                    continue;
                }
                let r = sqrt(r2);
                let wf = kernel_wf(r, P.h, P.kernel);
                let v0 = ref_volume(j);
                out += vec4<f32>(v0 * wf.x, (v0 * wf.y) * d);
                wsum += abs(wf.y) * r;
                let m1 = contact_mech[u32(separated_entry(wi, pword[j])) + 1u];
                slope2 = m1.z;
                full = m1.w;
            }
        }
    }
    contact_phi[i] = out;
    if (HAS_CONTACT_HEAT) {
        var kappa = 0.0;
        if (wsum > 0.0) {
            kappa = ref_volume(i) * length(out.yzw) * full / ((out.x + psi) * slope2 * wsum);
        }
        contact_kappa[i] = kappa;
    }
}

@compute @workgroup_size(256)
fn contact_force(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let xi = pos[i].xyz;
    let ci = contact_phi[i];
    var f = vec3<f32>(0.0);
    var stored = 0.0;
    // The friction's dissipated power, half of each pair's to each of its particles, W.
    var friction_power = 0.0;
    if (is_finite_v3(xi) && contact_flag[i] != 0u) {
        let wi = pword[i];
        let v0i = ref_volume(i);
        let vi = vel[i].xyz;
        var first = true;
        for (var m = 0u; m < contact_images(); m++) {
            if (!contact_searches(m, xi)) {
                continue;
            }
            var it = contact_rows(i, xi, m);
            for (var c = 0u; c < it.count; c++) {
                let e = across(&it, c, wi);
                if (e == ACROSS_END) {
                    break;
                }
                if (e < 0) {
                    continue;
                }
                let j = it.j;
                let xj = it.xj;
                let m0 = contact_mech[u32(e)];
                let phi0 = contact_mech[u32(e) + 1u].x;
                let cj_raw = contact_phi[j];
                let cj = vec4<f32>(cj_raw.x, mirror_vec(m, cj_raw.yzw));
                let v0j = ref_volume(j);
                if (first) {
                    let ex = max(ci.x - phi0, 0.0) / phi0;
                    stored = 0.5 * m0.z * v0i * ex * ex;
                    first = false;
                    let k = CONTACT_STIFFNESS_SIDES * m0.z * v0i * dot(ci.yzw, ci.yzw) / (phi0 * phi0);
                    if (k > 0.0) {
                        let dt_i = P.cfl_acoustic * sqrt(mass[i] / k);
                        if (dt_i > 0.0 && is_finite_f(dt_i)) {
                            atomicMin(&status[ST_DT_CAND], bitcast<u32>(dt_i));
                        }
                    }
                }
                // The pair term on lo in canonical order.
                let lo = i < j;
                let x_lo = select(xj, xi, lo);
                let x_hi = select(xi, xj, lo);
                let c_lo = select(cj, ci, lo);
                let c_hi = select(ci, cj, lo);
                let v0_lo = select(v0j, v0i, lo);
                let v0_hi = select(v0i, v0j, lo);
                let d = x_lo - x_hi;
                let wf = kernel_wf(sqrt(dot(d, d)), P.h, P.kernel);
                let inv = 1.0 / (phi0 * phi0);
                let a_lo = m0.z * v0_lo * max(c_lo.x - phi0, 0.0) * inv;
                let a_hi = m0.z * v0_hi * max(c_hi.x - phi0, 0.0) * inv;
                var t = (-(a_lo * v0_hi + a_hi * v0_lo) * wf.y) * d;
                if (m0.x == MECH_FRICTION && m0.y > 0.0) {
                    let gn = c_lo.yzw - c_hi.yzw;
                    let gl = length(gn);
                    if (gl > 0.0) {
                        let n = gn / gl;
                        let load = abs(dot(t, n));
                        let vj = mirror_vec(m, vel[j].xyz);
                        let v_lo = select(vj, vi, lo);
                        let v_hi = select(vi, vj, lo);
                        let vr = v_hi - v_lo;
                        let vt = vr - dot(vr, n) * n;
                        let tf = (m0.y * load / max(length(vt), m0.w)) * vt;
                        t += tf;
                        friction_power += 0.5 * dot(tf, vr);
                    }
                }
                f += select(-t, t, lo);
            }
        }
    }
    let hdt = 0.5 * step.dt;
    let w = hdt * dot(vel[i].xyz, f_c[i].xyz + f) / mass[i];
    if (w != 0.0) {
        energy2[i].z -= w;
    }
    // The friction's heat over the step (its work is in the contact work too: the heat is a share of it, like the
    // viscous heat of the internal energy).
    if (friction_power > 0.0) {
        energy2[i].w += step.dt * friction_power / mass[i];
    }
    f_c[i] = vec4<f32>(f, stored);
    let a_i = acc[i].xyz + f / mass[i];
    acc[i] = vec4<f32>(a_i, 0.0);
    if (!is_finite_v3(a_i)) {
        atomicOr(&status[ST_FLAGS], FLAG_NAN);
        atomicAdd(&status[ST_NAN], 1u);
        atomicOr(&status[ST_BAD_FIELD], BAD_ACCELERATION);
    }
}

@compute @workgroup_size(256)
fn contact_heat(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let xi = pos[i].xyz;
    if (!is_finite_v3(xi) || contact_flag[i] == 0u) {
        return;
    }
    let wi = pword[i];
    let ki = contact_kappa[i];
    let ci = contact_phi[i];
    let ti = temp[i];
    let li = materials[pw_material(wi)].conductivity;
    var q = 0.0;
    for (var m = 0u; m < contact_images(); m++) {
        if (!contact_searches(m, xi)) {
            continue;
        }
        var it = contact_rows(i, xi, m);
        for (var c = 0u; c < it.count; c++) {
            let e = across(&it, c, wi);
            if (e == ACROSS_END) {
                break;
            }
            if (e < 0) {
                continue;
            }
            let j = it.j;
            let xj = it.xj;
            let hc = contact_mech[u32(e) + 1u].y;
            let lj = materials[pw_material(pword[j])].conductivity;
            // The pair in canonical order: Q_lo = C (T_hi - T_lo).
            let lo = i < j;
            let x_lo = select(xj, xi, lo);
            let x_hi = select(xi, xj, lo);
            let cj_raw = contact_phi[j];
            let cj = vec4<f32>(cj_raw.x, mirror_vec(m, cj_raw.yzw));
            let g_lo = select(cj.yzw, ci.yzw, lo);
            let g_hi = select(ci.yzw, cj.yzw, lo);
            let k_lo = select(contact_kappa[j], ki, lo);
            let k_hi = select(ki, contact_kappa[j], lo);
            let t_lo = select(temp[j], ti, lo);
            let t_hi = select(ti, temp[j], lo);
            let l_lo = select(lj, li, lo);
            let l_hi = select(li, lj, lo);
            let d = x_lo - x_hi;
            let r = sqrt(dot(d, d));
            let wabs = abs(kernel_wf(r, P.h, P.kernel).y) * r;
            let gn = g_lo - g_hi;
            let gl = length(gn);
            var dz = r;
            if (gl > 0.0) {
                dz = abs(dot(d, gn / gl));
            }
            dz = max(dz, SEPARATED_MIN_PATH * P.h);
            let lam = 2.0 * l_lo * l_hi / max(l_lo + l_hi, 1e-30);
            var resist = dz / max(lam, 1e-30);
            if (hc != MECH_IDEAL_CONDUCTANCE) {
                resist += 1.0 / max(hc, 1e-30);
            }
            let q_lo = (k_lo + k_hi) * wabs / resist * (t_hi - t_lo);
            q += select(-q_lo, q_lo, lo);
        }
    }
    heat_rate[i] += q;
}
