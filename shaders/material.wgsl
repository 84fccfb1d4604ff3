// material: the per-particle constitutive update of a half step (docs/method.md sections 2 and 5), from the velocity
// gradient L = G v_h of the gradient pass.
//   material_half1: books the stress power of the first kick with the stress, volume and G of the force that
//                   made it (e += dt/2 V sigma:L / m), then advances rho and s by dt/2.
//   material_half2: advances rho and s by dt/2 with L at the new positions and evaluates sigma = -p(rho) I + s.
//   material_book:  after the force, books the stress power of the second kick, e += dt/2 V sigma:L / m, with the
//                   force's sigma and V and the L that the force formed with its own pair weights.
// Density: rho *= exp(-dt/2 tr L) (multiplicative: never negative), carried as rho + rho_lo with the increment
// rho expm1(-dt/2 tr L) added by a compensated sum, so slow compression (|dt tr L| ~ 1e-8, below an f32 ulp) still
// accumulates, and p is evaluated from both (common.wgsl `eos_pressure_lo`). Liquid: s = 2 mu D'. Solid: Jaumann rate
// ds/dt = 2 G D' + Omega s - s Omega (the spin part as an exact rotation, Hughes-Winget), radial return to sqrt(3/2 s:s) <= Y + H eps_p; the plastic work
// (Y + H eps_p) d eps_p is booked as heat (paper eq. 16). Override constants drop what a scene does not need.
// Twin: src/reference/mechanics.rs::{material_half1, material_half2} (tests/twin.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(0) @binding(3) var<storage, read> step: Step;
@group(0) @binding(4) var<storage, read> pword: array<u32>;
@group(0) @binding(5) var<storage, read> mass: array<f32>;
@group(0) @binding(6) var<storage, read> velgrad: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> rho: array<f32>;
@group(0) @binding(8) var<storage, read_write> vol: array<f32>;
@group(0) @binding(9) var<storage, read_write> dev: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> pressure: array<f32>;  // p(rho), Pa: sigma = -p I + s
@group(0) @binding(11) var<storage, read_write> energy: array<vec4<f32>>;
// Deformation gradient F (rows), dF/dt = L F, for the hourglass restraint of solids.
@group(0) @binding(12) var<storage, read_write> defgrad: array<vec4<f32>>;
// The part of the density that rho cannot hold (rho + rho_lo is the density), kg/m^3.
@group(0) @binding(13) var<storage, read_write> rho_lo: array<f32>;

override HAS_HOURGLASS: bool = false;

override HAS_ELASTICITY: bool = true;  // any solid particle with G > 0
override HAS_PLASTICITY: bool = true;  // any finite yield stress
override HAS_VISCOSITY: bool = true;   // any liquid particle with mu > 0

fn load_l(i: u32) -> mat3x3<f32> {
    // Rows of L are stored; WGSL matrices are column-major, so build from rows and transpose.
    return transpose(mat3x3<f32>(velgrad[3u * i].xyz, velgrad[3u * i + 1u].xyz, velgrad[3u * i + 2u].xyz));
}

fn load_s(i: u32) -> mat3x3<f32> {
    let a = dev[2u * i];
    let b = dev[2u * i + 1u];
    return mat3x3<f32>(vec3<f32>(a.x, a.w, b.x), vec3<f32>(a.w, a.y, b.y), vec3<f32>(b.x, b.y, a.z));
}

fn store_s(i: u32, s: mat3x3<f32>, eps_p: f32) {
    dev[2u * i] = vec4<f32>(s[0][0], s[1][1], s[2][2], 0.5 * (s[0][1] + s[1][0]));
    dev[2u * i + 1u] = vec4<f32>(0.5 * (s[0][2] + s[2][0]), 0.5 * (s[1][2] + s[2][1]), eps_p, 0.0);
}

fn ddot(a: mat3x3<f32>, b: mat3x3<f32>) -> f32 {
    return dot(a[0], b[0]) + dot(a[1], b[1]) + dot(a[2], b[2]);
}

fn deviator(a: mat3x3<f32>) -> mat3x3<f32> {
    let tr = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    return a - mat3x3<f32>(vec3<f32>(tr, 0.0, 0.0), vec3<f32>(0.0, tr, 0.0), vec3<f32>(0.0, 0.0, tr));
}

// Advances rho and s by hdt with velocity gradient l; returns the plastic work per unit mass of the update.
fn advance(i: u32, m: Material, liquid: bool, hdt: f32, l: mat3x3<f32>) -> f32 {
    let trl = l[0][0] + l[1][1] + l[2][2];
    let r0 = rho[i];
    let lo0 = rho_lo[i];
    let y = lo0 + (r0 + lo0) * expm1_f(-hdt * trl);
    let r = r0 + y;
    rho_lo[i] = two_sum_lo(r0, y, r, P.unit);
    rho[i] = r;
    vol[i] = mass[i] / r;
    var work = 0.0;
    if (HAS_HOURGLASS && !liquid) {
        let f = transpose(mat3x3<f32>(defgrad[3u * i].xyz, defgrad[3u * i + 1u].xyz, defgrad[3u * i + 2u].xyz));
        let fn_ = transpose(f + hdt * (l * f));
        defgrad[3u * i] = vec4<f32>(fn_[0], 0.0);
        defgrad[3u * i + 1u] = vec4<f32>(fn_[1], 0.0);
        defgrad[3u * i + 2u] = vec4<f32>(fn_[2], 0.0);
    }
    if (HAS_ELASTICITY && !liquid && m.shear > 0.0) {
        let d = 0.5 * (l + transpose(l));
        let w = 0.5 * (l - transpose(l));
        var s = load_s(i);
        var eps_p = dev[2u * i + 1u].z;
        // The spin's rotation over hdt by its Cayley transform (Hughes & Winget 1980): Q = (I - B)^-1 (I + B),
        // B = hdt W / 2, is exactly orthogonal, Q = I + 2 (B + B^2) / (1 + |b|^2) for the skew B with axial
        // vector b. So s -> Q s Q^T keeps s:s and det s (no spurious growth under rotation), and to first order
        // it is the Jaumann term hdt (W s - s W).
        let bw = 0.5 * hdt * w;
        let b2 = bw[1][0] * bw[1][0] + bw[2][0] * bw[2][0] + bw[2][1] * bw[2][1];
        let ident = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
        let q = ident + (2.0 / (1.0 + b2)) * (bw + bw * bw);
        s = q * s * transpose(q) + hdt * 2.0 * m.shear * deviator(d);
        if (HAS_PLASTICITY) {
            let y = m.yield_stress + m.hardening * eps_p;
            let j = sqrt(1.5 * ddot(s, s));
            if (j > y) {
                let de = (j - y) / (3.0 * m.shear + m.hardening);
                let y_new = y + m.hardening * de;
                s = s * (y_new / j);
                eps_p += de;
                work = y_new * de / r;
            }
        }
        store_s(i, s, eps_p);
    }
    return work;
}

fn write_stress(i: u32, m: Material, liquid: bool, l: mat3x3<f32>) {
    var s = load_s(i);
    if (HAS_VISCOSITY && liquid) {
        s = 2.0 * m.viscosity * deviator(0.5 * (l + transpose(l)));
        store_s(i, s, dev[2u * i + 1u].z);
    }
    let p = eos_pressure_lo(m, rho[i], rho_lo[i]);
    pressure[i] = p;
    let sig = load_sigma(i);
    let ok = is_finite_f(rho[i]) && is_finite_v3(sig[0]) && is_finite_v3(sig[1]) && is_finite_v3(sig[2]);
    if (!ok) {
        atomicOr(&status[ST_FLAGS], FLAG_NAN);
        atomicAdd(&status[ST_NAN], 1u);
        atomicOr(&status[ST_BAD_FIELD], select(BAD_STRESS, BAD_DENSITY, !is_finite_f(rho[i])));
    }
}

// sigma = -p I + s from the stored pressure and deviator (common.wgsl `sigma_rows`, the same arithmetic as the
// force pass's, so both see one stress bit for bit).
fn load_sigma(i: u32) -> mat3x3<f32> {
    let r = sigma_rows(dev[2u * i], dev[2u * i + 1u], pressure[i]);
    return mat3x3<f32>(r[0], r[1], r[2]);
}

@compute @workgroup_size(256)
fn material_half1(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let w = pword[i];
    let m = materials[pw_material(w)];
    let liquid = pw_liquid(w);
    let hdt = 0.5 * step.dt;
    let l = load_l(i);
    var e = energy[i];
    // Booking of the first kick: the stress and volume of the force a^n, and L from the same G^n.
    let vm = vol[i] / mass[i];
    e.x += hdt * vm * ddot(load_sigma(i), l);
    if (HAS_VISCOSITY && liquid) {
        e.y += hdt * vm * ddot(load_s(i), 0.5 * (l + transpose(l)));
    }
    e.z += advance(i, m, liquid, hdt, l);
    energy[i] = e;
}

@compute @workgroup_size(256)
fn material_half2(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let w = pword[i];
    let m = materials[pw_material(w)];
    let liquid = pw_liquid(w);
    let l = load_l(i);
    let work = advance(i, m, liquid, 0.5 * step.dt, l);
    energy[i].z += work;
    write_stress(i, m, liquid, l);
}

@compute @workgroup_size(256)
fn material_book(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let liquid = pw_liquid(pword[i]);
    let hdt = 0.5 * step.dt;
    let l = load_l(i);
    let vm = vol[i] / mass[i];
    var e = energy[i];
    e.x += hdt * vm * ddot(load_sigma(i), l);
    if (HAS_VISCOSITY && liquid) {
        e.y += hdt * vm * ddot(load_s(i), 0.5 * (l + transpose(l)));
    }
    energy[i] = e;
}
