// totals: the conservation totals of a readback reduced on the GPU in f64 (compiled only where the adapter has
// SHADER_F64; elsewhere the host reduces a full readback). Every particle's contributions are formed in f64 from its
// f32 state, exactly as the host's `Simulation::totals` forms them, then summed in a fixed order: each of the
// G = arrayLength(totals_part) / SLOT_COUNT workgroups sums a fixed stride of particles per thread and reduces its
// 64 threads by a fixed tree (totals_partial); one workgroup then reduces the G partials the same way
// (totals_final).
// The order depends on n and G only, so a run's totals are the same on every run of it.
//   Slots (src/gpu/plan.rs `totals_slot`, imported as `SLOT_<NAME>`): mass, momentum (3), clamped impulse (3), angular
//   momentum (3), clamped angular impulse (3), sum m |v|, sum m |x| |v|, kinetic, internal, viscous, plastic,
//   artificial viscosity, restraint work, density-diffusion heat, body-force potential, sum m |a|^2 (free particles),
//   heat content, heat absorbed, sum m |H_c|, droplet mass, droplet liquid mass, stored energy (closed form), particles
//   outside the region, largest substrate temperature (a maximum; NO_VALUE when there is none), then the splat probes:
//   lowest droplet z (a minimum; NO_MIN when none), highest substrate z (a maximum), earliest first solidification of a
//   droplet particle (a minimum over those that have one), solidified droplet particles (melted once, solid now), the
//   droplet's solidified volume sum V (1 - f), the contact work sum m energy2.z, the contact potential sum U_i (f_c.w),
//   and the friction heat sum m energy2.w.
// Twin: src/sim.rs::Simulation::totals (the host reduction of a full readback; tests/scenes.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> materials: array<Material>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> mass: array<f32>;
@group(0) @binding(6) var<storage, read> rho: array<f32>;
@group(0) @binding(7) var<storage, read> vol: array<f32>;
@group(0) @binding(8) var<storage, read> pword: array<u32>;
@group(0) @binding(9) var<storage, read> energy: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> energy2: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> dev: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read> impulse: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read> ang_impulse: array<vec4<f32>>;
@group(0) @binding(14) var<storage, read> heat: array<vec4<f32>>;
// Region of interest (lo.xyz, -), (hi.xyz, -), m, then one word per body: 1 for a droplet body.
@group(0) @binding(15) var<storage, read> totals_cfg: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> totals_part: array<f64>;
@group(0) @binding(17) var<storage, read_write> totals: array<f64>;
// HAS_CONTACT only: the contact force and each particle's contact potential (w), J.
@group(0) @binding(18) var<storage, read> f_c: array<vec4<f32>>;

// Which buffers the scene has (the others are stand-ins, never read).
override HAS_MECHANICS: bool = true;
override HAS_CLAMP: bool = true;
override HAS_ENERGY2: bool = true;
override HAS_CONTACT: bool = true;
override HAS_HEAT: bool = true;
override DISSIPATION_HEATING: bool = true;

// The slots SLOT_<NAME> (SLOT_COUNT of them), and the start values of the maxima (NO_VALUE: below any temperature;
// the host reads it as "no substrate particle") and of the minima (NO_MIN: above any position or time; "none").
// #import totals_slots
const TWG: u32 = 64u;

var<workgroup> sh: array<f64, 64>;

fn v3(a: vec4<f32>) -> vec3<f64> {
    return vec3<f64>(f64(a.x), f64(a.y), f64(a.z));
}

// Stored energy per unit mass of the equation of state, e(rho) = int_rho0^rho p / r^2 dr (with the tension cutoff),
// for linear (as gamma = 1) and Tait laws. e = K / (gamma rho0) f(delta), f(delta) = ((1 + delta)^a - 1) / a
// - delta / (1 + delta), a = gamma - 1 (a -> 0: ln(1 + delta) - delta / (1 + delta)). Near delta = 0 the two terms
// cancel to O(delta^2), so |delta| < EOS_SERIES_MAX takes the series f = sum_{k>=2} c_k delta^k,
// c_k = prod_{m=1}^{k-1} (a - m) / k! + (-1)^k, to delta^EOS_SERIES_TERMS (the first neglected term is about 2e-9
// of f at |delta| = 0.1). In f32: the host twin (`sim::eos_energy`) is f64.
const EOS_SERIES_MAX: f32 = 0.1;
const EOS_SERIES_TERMS: u32 = 10u;

fn eos_f(a: f32, delta: f32) -> f32 {
    if (abs(delta) < EOS_SERIES_MAX) {
        var c = 1.0;       // c_k without the (-1)^k: c_1 = 1, c_k = c_{k-1} (a - (k - 1)) / k
        var sign = 1.0;    // -(-1)^k
        var dk = delta;    // delta^k
        var sum = 0.0;
        for (var k = 2u; k <= EOS_SERIES_TERMS; k++) {
            c = c * (a - f32(k - 1u)) / f32(k);
            sign = -sign;
            dk = dk * delta;
            sum += (c - sign) * dk;
        }
        return sum;
    }
    let x = 1.0 + delta;
    var first = log(x);
    if (abs(a) > 1e-6) {
        first = (pow(x, a) - 1.0) / a;
    }
    return first - delta / x;
}

fn eos_energy_f(m: Material, r: f32) -> f32 {
    var gamma = 1.0;
    if (m.eos == EOS_TAIT) {
        gamma = m.gamma;
    }
    let scale = m.bulk / (gamma * m.rho0);
    let delta = (r - m.rho0) / m.rho0;
    if (eos_pressure(m, r) > m.p_floor) {
        return scale * eos_f(gamma - 1.0, delta);
    }
    // Below the floor p = -pc: the energy at the density where p reaches it, then pc (1 / rho - 1 / rho_c).
    let pc = -m.p_floor;
    var xc = 1.0 - pc / m.bulk;
    if (m.eos == EOS_TAIT) {
        xc = pow(1.0 - gamma * pc / m.bulk, 1.0 / gamma);
    }
    let rc = m.rho0 * xc;
    return scale * eos_f(gamma - 1.0, xc - 1.0) + pc * (1.0 / r - 1.0 / rc);
}

fn phase_of_d(m: Material, h: f64) -> vec2<f64> {
    let c = f64(m.heat_capacity);
    let hs = c * f64(m.melting_temperature);
    let l = f64(m.latent_heat);
    if (h <= hs) {
        return vec2<f64>(h / c, 0.0lf);
    }
    if (h < hs + l) {
        return vec2<f64>(f64(m.melting_temperature), (h - hs) / l);
    }
    return vec2<f64>((h - l) / c, 1.0lf);
}

fn is_max(k: u32) -> bool {
    return k == SLOT_MAX_SUBSTRATE_T || k == SLOT_SUBSTRATE_Z_MAX;
}

fn is_min(k: u32) -> bool {
    return k == SLOT_DROPLET_Z_MIN || k == SLOT_FIRST_SOLIDIFICATION;
}

// The start value of slot k's reduction.
fn identity(k: u32) -> f64 {
    if (is_max(k)) {
        return NO_VALUE;
    }
    if (is_min(k)) {
        return NO_MIN;
    }
    return 0.0lf;
}

fn combine(k: u32, a: f64, b: f64) -> f64 {
    if (is_max(k)) {
        return max(a, b);
    }
    if (is_min(k)) {
        return min(a, b);
    }
    return a + b;
}

// Reduces one value per thread of the workgroup by the fixed tree; thread 0 gets the result.
fn tree(k: u32, t: u32, v: f64) -> f64 {
    sh[t] = v;
    workgroupBarrier();
    for (var s = TWG / 2u; s > 0u; s = s / 2u) {
        if (t < s) {
            sh[t] = combine(k, sh[t], sh[t + s]);
        }
        workgroupBarrier();
    }
    let r = sh[0];
    workgroupBarrier();
    return r;
}

@compute @workgroup_size(64)
fn totals_partial(@builtin(local_invocation_index) t: u32, @builtin(workgroup_id) wg: vec3<u32>) {
    let groups = arrayLength(&totals_part) / SLOT_COUNT;
    var a: array<f64, SLOT_COUNT>;
    for (var k = 0u; k < SLOT_COUNT; k++) {
        a[k] = identity(k);
    }
    let lo = v3(totals_cfg[0]);
    let hi = v3(totals_cfg[1]);
    let g = vec3<f64>(f64(P.gravity_x), f64(P.gravity_y), f64(P.gravity_z));
    for (var i = wg.x * TWG + t; i < P.n; i += groups * TWG) {
        let w = pword[i];
        let mat = materials[pw_material(w)];
        let m = f64(mass[i]);
        let x = v3(pos[i]);
        let v = v3(vel[i]);
        let e = energy[i];
        let droplet = totals_cfg[2u + (w >> PW_BODY_SHIFT)].x > 0.5;
        a[SLOT_MASS] += m;
        a[SLOT_MOMENTUM] += m * v.x;
        a[SLOT_MOMENTUM + 1u] += m * v.y;
        a[SLOT_MOMENTUM + 2u] += m * v.z;
        if (HAS_CLAMP) {
            let im = v3(impulse[i]);
            let il = v3(ang_impulse[i]);
            a[SLOT_CLAMP_IMPULSE] += im.x;
            a[SLOT_CLAMP_IMPULSE + 1u] += im.y;
            a[SLOT_CLAMP_IMPULSE + 2u] += im.z;
            a[SLOT_CLAMP_ANGULAR] += il.x;
            a[SLOT_CLAMP_ANGULAR + 1u] += il.y;
            a[SLOT_CLAMP_ANGULAR + 2u] += il.z;
        }
        let l = m * cross(x, v);
        a[SLOT_ANGULAR_MOMENTUM] += l.x;
        a[SLOT_ANGULAR_MOMENTUM + 1u] += l.y;
        a[SLOT_ANGULAR_MOMENTUM + 2u] += l.z;
        let speed = sqrt(dot(v, v));
        a[SLOT_MOMENTUM_SCALE] += m * speed;
        a[SLOT_ANGULAR_SCALE] += m * sqrt(dot(x, x)) * speed;
        a[SLOT_KINETIC] += 0.5lf * m * dot(v, v);
        a[SLOT_INTERNAL] += m * f64(e.x);
        a[SLOT_VISCOUS] += m * f64(e.y);
        a[SLOT_PLASTIC] += m * f64(e.z);
        a[SLOT_ARTIFICIAL_VISCOSITY] += m * f64(e.w);
        var e2 = vec4<f32>(0.0);
        if (HAS_ENERGY2) {
            e2 = energy2[i];
            a[SLOT_HOURGLASS] += m * f64(e2.x);
            a[SLOT_DENSITY_DIFFUSION] += m * f64(e2.y);
            a[SLOT_CONTACT_WORK] += m * f64(e2.z);
            a[SLOT_FRICTION_HEAT] += m * f64(e2.w);
        }
        if (HAS_CONTACT) {
            a[SLOT_CONTACT_POTENTIAL] += f64(f_c[i].w);
        }
        a[SLOT_BODY_FORCE_POTENTIAL] -= m * dot(g, x);
        if (HAS_MECHANICS && !pw_fixed(w)) {
            let ac = v3(acc[i]);
            a[SLOT_FORCE2_OVER_MASS] += m * dot(ac, ac);
        }
        // Without heat the heat record is zero (as the host reads it), and the phase follows from the dissipated
        // heat alone.
        var hc = vec4<f32>(0.0);
        if (HAS_HEAT) {
            hc = heat[i];
        }
        a[SLOT_HEAT] += m * (f64(hc.x) + f64(hc.y));
        a[SLOT_HEAT_ABSORBED] += m * f64(hc.z);
        a[SLOT_HEAT_SCALE] += m * abs(f64(hc.x));
        var hh = f64(hc.x) + f64(hc.y);
        if (DISSIPATION_HEATING) {
            hh += f64(e.y + e.z + e.w + e2.y + e2.w);
        }
        // The host keeps T and the liquid fraction in f32.
        let ph = phase_of_d(mat, hh);
        let finite = abs(x.x) < 1e300lf && abs(x.y) < 1e300lf && abs(x.z) < 1e300lf;
        if (droplet) {
            a[SLOT_DROPLET_MASS] += m;
            a[SLOT_DROPLET_LIQUID] += m * f64(f32(ph.y));
            if (finite) {
                a[SLOT_DROPLET_Z_MIN] = min(a[SLOT_DROPLET_Z_MIN], x.z);
            }
            if (HAS_HEAT && hc.w >= 0.0) {
                a[SLOT_FIRST_SOLIDIFICATION] = min(a[SLOT_FIRST_SOLIDIFICATION], f64(hc.w));
            }
            if ((w & (PW_LIQUID | PW_MELTED)) == PW_MELTED) {
                a[SLOT_SOLIDIFIED_PARTICLES] += 1.0lf;
            }
            a[SLOT_DROPLET_SOLID_VOLUME] += f64(vol[i]) * (1.0lf - f64(f32(ph.y)));
        } else {
            if (HAS_HEAT) {
                a[SLOT_MAX_SUBSTRATE_T] = max(a[SLOT_MAX_SUBSTRATE_T], f64(f32(ph.x)));
            }
            if (finite) {
                a[SLOT_SUBSTRATE_Z_MAX] = max(a[SLOT_SUBSTRATE_Z_MAX], x.z);
            }
        }
        a[SLOT_STORED_CLOSED_FORM] += m * f64(eos_energy_f(mat, rho[i]));
        if (!pw_liquid(w) && mat.shear > 0.0) {
            let d0 = v3(dev[2u * i]);
            let dw = f64(dev[2u * i].w);
            let d1 = v3(dev[2u * i + 1u]);
            let ss = dot(d0, d0) + 2.0lf * (dw * dw + d1.x * d1.x + d1.y * d1.y);
            a[SLOT_STORED_CLOSED_FORM] += f64(vol[i]) * ss / (4.0lf * f64(mat.shear));
        }
        let out = any(x < lo) || any(x > hi) || !finite;
        if (out) {
            a[SLOT_OUTSIDE] += 1.0lf;
        }
    }
    for (var k = 0u; k < SLOT_COUNT; k++) {
        let r = tree(k, t, a[k]);
        if (t == 0u) {
            totals_part[wg.x * SLOT_COUNT + k] = r;
        }
    }
}

@compute @workgroup_size(64)
fn totals_final(@builtin(local_invocation_index) t: u32) {
    let groups = arrayLength(&totals_part) / SLOT_COUNT;
    for (var k = 0u; k < SLOT_COUNT; k++) {
        var v = identity(k);
        for (var w = t; w < groups; w += TWG) {
            v = combine(k, v, totals_part[w * SLOT_COUNT + k]);
        }
        let r = tree(k, t, v);
        if (t == 0u) {
            totals[k] = r;
        }
    }
}
