// force: m_i dv_i/dt = (A sigma)_i + m_i b (paper eqs. 11, 13; docs/method.md section 1), with the pair form
//   (A sigma)_i = sum_j V_i sigma_i g_ij - V_j sigma_j g_ji,
// and, in the same neighbour loop and with the same weights g_ij, L_i = (G v_h)_i into `velgrad`, from which
// material.wgsl's material_book books the second kick, e_i += dt/2 V_i sigma_i : L_i / m_i: summed over particles
// the exact negative of the stress power v_h . (A sigma), because both use these weights.
// With HAS_HEAT (a mechanics step with heat, config.rs `Features::fused_heat`) the same loop sums the conduction
// rate m_i dH_i/dt (conduction.wgsl, with the pair weights of the stress divergence) into `heat_rate`, which
// thermal.wgsl's heat_apply then applies; thermal.wgsl's heat_rate is the same sum for the other scenes.
// The optional artificial viscosity and hourglass restraint add their forces after it, in passes of their own
// (viscosity_av.wgsl, hourglass.wgsl), so a scene without them neither binds nor loops for them.
// Twin: src/reference/force.rs::force (tests/twin.rs); the fused rate against thermal.rs::heat_rate
// (tests/thermal.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vol: array<f32>;
@group(0) @binding(4) var<storage, read> cells: array<u32>;
@group(0) @binding(5) var<storage, read> cell_key: array<u32>;
@group(0) @binding(6) var<storage, read> nbr: array<u32>;
@group(0) @binding(7) var<storage, read> bmat: array<mat4x4<f32>>;
@group(0) @binding(8) var<storage, read> pressure: array<f32>;
@group(0) @binding(9) var<storage, read> mass: array<f32>;
@group(0) @binding(10) var<storage, read> dev: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read_write> velgrad: array<vec4<f32>>;
// HAS_HEAT only: (T, G T) from correction_grad, the conductivity from the temperature pass, and the rate out, W.
@group(0) @binding(14) var<storage, read> tgrad: array<vec4<f32>>;
@group(0) @binding(15) var<storage, read> conductivity: array<f32>;
@group(0) @binding(16) var<storage, read_write> heat_rate: array<f32>;

override HAS_HEAT: bool = false;

// #import conduction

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
    let bi = bmat[i];
    let vi = vol[i];
    let mi = mass[i];
    let si = sigma_of(i);
    let vi_h = vel[i].xyz;
    var f = vec3<f32>(0.0);
    var l0 = vec3<f32>(0.0);
    var l1 = vec3<f32>(0.0);
    var l2 = vec3<f32>(0.0);
    var tg_i = vec4<f32>(0.0);
    var li = 0.0;
    if (HAS_HEAT) {
        tg_i = tgrad[i];
        li = conductivity[i];
    }
    var rate = vec2<f32>(0.0);
    var it = nbr_begin(i, pos[i].xyz);
    for (var cand = nbr_first(&it); cand < it.count; cand = nbr_after(&it, cand)) {
        if (!nbr_take(&it, cand)) {
            continue;
        }
        let j = it.j;
        let xj = it.xj;
        let vj = vol[j];
        let bj = mirror_mat4(it.m, bmat[j]);
        let sj = mirror_rows(it.m, sigma_of(j));
        // The pair term in canonical order, t = V_lo sigma_lo g_lo,hi - V_hi sigma_hi g_hi,lo with lo = min(i, j):
        // both threads of a pair evaluate the same operations on the same operands, so their terms are exact
        // negatives whatever FMA contraction a shader compiler applies (docs/method.md section 1, pair symmetry).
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
        let dv = mirror_vec(it.m, vel[j].xyz) - vi_h;
        l0 += dv.x * g_ij;
        l1 += dv.y * g_ij;
        l2 += dv.z * g_ij;
        if (HAS_HEAT) {
            let tg_j = vec4<f32>(tgrad[j].x, mirror_vec(it.m, tgrad[j].yzw));
            let lj = conductivity[j];
            let tg_lo = select(tg_j, tg_i, lo);
            let tg_hi = select(tg_i, tg_j, lo);
            let canon = conduction_canon(pw, v_lo, v_hi, select(lj, li, lo), select(li, lj, lo), x_lo, x_hi,
                                         tg_lo.x, tg_hi.x, tg_lo.yzw, tg_hi.yzw);
            kahan_add(&rate, select(-canon, canon, lo));
        }
    }
    let a_i = f / mi + vec3<f32>(P.gravity_x, P.gravity_y, P.gravity_z);
    acc[i] = vec4<f32>(a_i, 0.0);
    // L with exactly this force's weights, for material_book.
    velgrad[3u * i] = vec4<f32>(l0, 0.0);
    velgrad[3u * i + 1u] = vec4<f32>(l1, 0.0);
    velgrad[3u * i + 2u] = vec4<f32>(l2, 0.0);
    if (HAS_HEAT) {
        heat_rate[i] = rate.x + rate.y;
    }
    if (!is_finite_v3(a_i)) {
        atomicOr(&status[ST_FLAGS], FLAG_NAN);
        atomicAdd(&status[ST_NAN], 1u);
        atomicOr(&status[ST_BAD_FIELD], BAD_ACCELERATION);
    }
}
