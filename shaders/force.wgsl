// force: m_i dv_i/dt = (A sigma)_i + m_i b (paper eqs. 11, 13; numerics.md section 1), with the pair form
//   (A sigma)_i = sum_j V_i sigma_i g_ij - V_j sigma_j g_ji,
// and, in the same neighbour loop and with the same weights, L_i = (G v_h)_i for the booking of the second kick:
// e_i += dt/2 V_i sigma_i : L_i / m_i, the exact negative of the stress power v_h . (A sigma) summed over particles.
// The optional artificial viscosity and hourglass restraint add their forces after it, in passes of their own
// (viscosity_av.wgsl, hourglass.wgsl), so a scene without them neither binds nor loops for them.
// Twin: src/reference/force.rs::force (tests/twin.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(0) @binding(3) var<storage, read> step: Step;
@group(0) @binding(4) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> vol: array<f32>;
@group(0) @binding(6) var<storage, read> cells: array<u32>;
@group(0) @binding(7) var<storage, read> cell_key: array<u32>;
@group(0) @binding(8) var<storage, read> nbr: array<u32>;
@group(0) @binding(9) var<storage, read> bmat: array<mat4x4<f32>>;
@group(0) @binding(10) var<storage, read> pressure: array<f32>;
@group(0) @binding(11) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read> mass: array<f32>;
@group(0) @binding(13) var<storage, read> pword: array<u32>;
@group(0) @binding(14) var<storage, read> dev: array<vec4<f32>>;
@group(0) @binding(15) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> energy: array<vec4<f32>>;
override HAS_VISCOSITY: bool = true;

fn sigma_of(k: u32) -> array<vec3<f32>, 3> {
    return sigma_rows(dev[2u * k], dev[2u * k + 1u], pressure[k]);
}

@compute @workgroup_size(256)
fn force(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let xi = pos[i].xyz;
    let vi_h = vel[i].xyz;
    let bi = bmat[i];
    let vi = vol[i];
    let mi = mass[i];
    let wi = pword[i];
    let si = sigma_of(i);
    var f = vec3<f32>(0.0);
    var l0 = vec3<f32>(0.0);
    var l1 = vec3<f32>(0.0);
    var l2 = vec3<f32>(0.0);
    var it = nbr_begin(i, pos[i].xyz);
    for (var cand = nbr_first(&it); cand < it.count; cand = nbr_after(&it, cand)) {
        if (!nbr_take(&it, cand)) {
            continue;
        }
        let j = it.j;
        let xj = pos[j].xyz;
        let vj = vol[j];
        let bj = bmat[j];
        let sj = sigma_of(j);
        // The pair term in canonical order, t = V_lo sigma_lo g_lo,hi - V_hi sigma_hi g_hi,lo with lo = min(i, j):
        // both threads of a pair evaluate the same operations on the same operands, so their terms are exact
        // negatives whatever FMA contraction a shader compiler applies (numerics.md section 1, pair symmetry).
        let lo = i < j;
        var b_lo = bj;
        var b_hi = bi;
        var s_lo = sj;
        var s_hi = si;
        if (lo) {
            b_lo = bi;
            b_hi = bj;
            s_lo = si;
            s_hi = sj;
        }
        let v_lo = select(vj, vi, lo);
        let v_hi = select(vi, vj, lo);
        let x_lo = select(xj, xi, lo);
        let x_hi = select(xi, xj, lo);
        let pw = pair_weights(b_lo, b_hi, v_lo, v_hi, x_lo, x_hi, P.h, P.kernel);
        let a = v_lo * vec3<f32>(dot(s_lo[0], pw.g_ij), dot(s_lo[1], pw.g_ij), dot(s_lo[2], pw.g_ij));
        let b = v_hi * vec3<f32>(dot(s_hi[0], pw.g_ji), dot(s_hi[1], pw.g_ji), dot(s_hi[2], pw.g_ji));
        let t = a - b;
        f += select(-t, t, lo);
        let g_ij = select(pw.g_ji, pw.g_ij, lo);
        let dv = vel[j].xyz - vi_h;
        l0 += dv.x * g_ij;
        l1 += dv.y * g_ij;
        l2 += dv.z * g_ij;
    }
    let a_i = f / mi + vec3<f32>(P.gravity_x, P.gravity_y, P.gravity_z);
    acc[i] = vec4<f32>(a_i, 0.0);
    // Booking of the second kick with exactly this force's weights.
    let hdt = 0.5 * step.dt;
    let vm = vi / mi;
    var e = energy[i];
    e.x += hdt * vm * (dot(si[0], l0) + dot(si[1], l1) + dot(si[2], l2));
    if (HAS_VISCOSITY && pw_liquid(wi)) {
        let a0 = dev[2u * i];
        let a1 = dev[2u * i + 1u];
        // s : D with D = sym(L); s symmetric and traceless.
        let sd = a0.x * l0.x + a0.y * l1.y + a0.z * l2.z + a0.w * (l0.y + l1.x) + a1.x * (l0.z + l2.x)
            + a1.y * (l1.z + l2.y);
        e.y += hdt * vm * sd;
    }
    energy[i] = e;
    if (!is_finite_v3(a_i)) {
        atomicOr(&status[ST_FLAGS], FLAG_NAN);
        atomicAdd(&status[ST_NAN], 1u);
        atomicOr(&status[ST_BAD_FIELD], BAD_ACCELERATION);
    }
}
