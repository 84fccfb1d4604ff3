// force: m_i dv_i/dt = (A sigma)_i + F_av,i + m_i b (paper eqs. 11, 13; numerics.md section 1), with the pair form
//   (A sigma)_i = sum_j V_i sigma_i g_ij - V_j sigma_j g_ji,
// and, in the same neighbour loop and with the same weights, L_i = (G v_h)_i for the booking of the second kick:
// e_i += dt/2 V_i sigma_i : L_i / m_i, the exact negative of the stress power v_h . (A sigma) summed over particles.
// Optional Monaghan artificial viscosity (Monaghan 1992), compression-only by default, on the plain kernel
// gradient: F_av,i = - sum_j m_i m_j Pi_ij grad_i W_ij, Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij,
// mu_ij = h v_ij . x_ij / (r^2 + eta^2 h^2); pair-antisymmetric, its power booked as heat by the kicks.
// Twin: src/reference/force.rs::force (tests/twin.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(0) @binding(3) var<storage, read> step: Step;
@group(0) @binding(4) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> vol: array<f32>;
@group(0) @binding(6) var<storage, read> cells: array<u32>;
@group(0) @binding(7) var<storage, read> cell_key: array<u32>;
@group(0) @binding(8) var<storage, read> nbr_mask: array<u32>;
@group(0) @binding(9) var<storage, read> bmat: array<mat4x4<f32>>;
@group(0) @binding(10) var<storage, read> pressure: array<f32>;
@group(0) @binding(11) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read> mass: array<f32>;
@group(0) @binding(13) var<storage, read> rho: array<f32>;
@group(0) @binding(14) var<storage, read> pword: array<u32>;
@group(0) @binding(15) var<storage, read> dev: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(17) var<storage, read_write> f_av: array<vec4<f32>>;
@group(0) @binding(18) var<storage, read_write> energy: array<vec4<f32>>;
@group(0) @binding(19) var<storage, read> refpos: array<vec4<f32>>;
@group(0) @binding(20) var<storage, read> defgrad: array<vec4<f32>>;
@group(0) @binding(21) var<storage, read_write> f_hg: array<vec4<f32>>;
// Velocity gradient L = G v_h at these positions (rows), for the Balsara switch of the artificial viscosity.
@group(0) @binding(22) var<storage, read> velgrad: array<vec4<f32>>;

override HAS_AV: bool = false;
// Balsara (1995) switch: Pi_ij is scaled by (f_i + f_j) / 2, f = |div v| / (|div v| + |curl v| + 1e-4 c / h), so
// the artificial viscosity acts in compression and fades in shear flow.
override AV_SWITCH: bool = false;
// Guard of the switch's denominator, in units of c / h (Balsara 1995 uses a small multiple of c/h).
const BALSARA_EPS: f32 = 1e-4;

fn balsara(k: u32, c: f32) -> f32 {
    let r0 = velgrad[3u * k].xyz;
    let r1 = velgrad[3u * k + 1u].xyz;
    let r2 = velgrad[3u * k + 2u].xyz;
    let div = abs(r0.x + r1.y + r2.z);
    let curl = length(vec3<f32>(r2.y - r1.z, r0.z - r2.x, r1.x - r0.y));
    return div / (div + curl + BALSARA_EPS * c / P.h);
}
// Elastic residual (hourglass) restraint between solid particles of the same body (after Ganzenmueller 2015):
// the pair's separation error against its reference separation mapped by the average deformation gradient,
//   e_ij = (x_j - x_i) - (F_i + F_j) (X_j - X_i) / 2,   zero for every linear displacement field,
// projected on the pair direction n_ij and restored with stiffness c_hg G V_i V_j W_ij / |X_ij|^2:
//   f_i += c_hg G V_i V_j W_ij / |X_ij|^2 (e_ij . n_ij) n_ij   (central and antisymmetric: momentum and angular
// momentum exact). Its power is booked by the kicks (energy2.x), like the artificial viscosity's.
override HAS_HOURGLASS: bool = false;
override HOURGLASS_COEFF: f32 = 0.0;

fn load_f(k: u32) -> mat3x3<f32> {
    return transpose(mat3x3<f32>(defgrad[3u * k].xyz, defgrad[3u * k + 1u].xyz, defgrad[3u * k + 2u].xyz));
}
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
    let ci = materials[pw_material(wi)].sound_speed;
    let si = sigma_of(i);
    var f = vec3<f32>(0.0);
    var fav = vec3<f32>(0.0);
    var fhg = vec3<f32>(0.0);
    // The restraint's reference configuration is the initial one: only particles that never melted have it.
    let solid_i = !pw_liquid(wi) && (wi & PW_MELTED) == 0u;
    let body_i = wi >> PW_BODY_SHIFT;
    let gi = materials[pw_material(wi)].shear;
    var fi_def = mat3x3<f32>();
    var xref_i = vec3<f32>(0.0);
    if (HAS_HOURGLASS && solid_i) {
        fi_def = load_f(i);
        xref_i = refpos[i].xyz;
    }
    var l0 = vec3<f32>(0.0);
    var l1 = vec3<f32>(0.0);
    var l2 = vec3<f32>(0.0);
    var it = nbr_begin(i, pos[i].xyz);
    while (nbr_next(&it)) {
        let j = it.j;
        let xj = pos[j].xyz;
        let vj = vol[j];
        let pw = pair_weights(bi, bmat[j], vi, vj, xi, xj, P.h, P.kernel);
        let g_ij = pw.g_ij;
        let g_ji = pw.g_ji;
        let sj = sigma_of(j);
        let a = vi * vec3<f32>(dot(si[0], g_ij), dot(si[1], g_ij), dot(si[2], g_ij));
        let b = vj * vec3<f32>(dot(sj[0], g_ji), dot(sj[1], g_ji), dot(sj[2], g_ji));
        f += a - b;
        let dv = vel[j].xyz - vi_h;
        l0 += dv.x * g_ij;
        l1 += dv.y * g_ij;
        l2 += dv.z * g_ij;
        if (HAS_HOURGLASS && solid_i) {
            let wj = pword[j];
            if (!pw_liquid(wj) && (wj & PW_MELTED) == 0u && (wj >> PW_BODY_SHIFT) == body_i) {
                let dref = refpos[j].xyz - xref_i;
                let dcur = xj - xi;
                let e = dcur - 0.5 * ((fi_def + load_f(j)) * dref);
                let r = sqrt(dot(dcur, dcur));
                let r2ref = dot(dref, dref);
                if (r > 0.0 && r2ref > 0.0) {
                    let nrm = dcur / r;
                    let gij = 0.5 * (gi + materials[pw_material(wj)].shear);
                    let kappa = HOURGLASS_COEFF * gij * vi * vj * kernel_wf(r, P.h, P.kernel).x / r2ref;
                    fhg += (kappa * dot(e, nrm)) * nrm;
                }
            }
        }
        if (HAS_AV) {
            let xij = xi - xj;
            let vij = vi_h - vel[j].xyz;
            let vr = dot(vij, xij);
            if (vr < 0.0 || (P.flags & PARAM_AV_COMPRESSION_ONLY) == 0u) {
                let r2 = dot(xij, xij);
                let mu = P.h * vr / (r2 + P.av_eta2 * P.h * P.h);
                let cj = materials[pw_material(pword[j])].sound_speed;
                let cbar = 0.5 * (ci + cj);
                let rbar = 0.5 * (rho[i] + rho[j]);
                var pi_ij = (-P.av_alpha * cbar * mu + P.av_beta * mu * mu) / rbar;
                if (AV_SWITCH) {
                    pi_ij *= 0.5 * (balsara(i, ci) + balsara(j, cj));
                }
                let wf = kernel_wf(sqrt(r2), P.h, P.kernel);
                fav -= (mi * mass[j] * pi_ij * wf.y) * xij;
            }
        }
    }
    let a_i = (f + fav + fhg) / mi + vec3<f32>(P.gravity_x, P.gravity_y, P.gravity_z);
    acc[i] = vec4<f32>(a_i, 0.0);
    if (HAS_AV) {
        f_av[i] = vec4<f32>(fav, 0.0);
    }
    if (HAS_HOURGLASS) {
        f_hg[i] = vec4<f32>(fhg, 0.0);
    }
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
