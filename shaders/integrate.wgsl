// integrate: the kick-drift-kick (velocity Verlet) steps of docs/method.md section 5, and the time-step control.
//   kick1: v_h = v + dt/2 a^n;   drift: x += dt v_h;   kick2: v = v_h + dt/2 a^{n+1}, stable-dt candidate;
//   step_advance (one thread): t += dt, next dt = min(candidates, growth limit, time to the host's stop).
// Clamped (fixed) particles keep v = 0. The kicks book the artificial-viscosity power as heat:
// q_av -= dt/2 v_h . F_av / m (its global sum is exactly the work the kick removes), and in the same way the work of
// the hourglass restraint (energy2.x). (The contact force's work is booked the same way by contact_force.wgsl,
// which keeps this pass within 16 storage bindings, the GL backend's limit.)
// Twin: src/reference/integrate.rs::{kick1, drift, kick2, step_advance} (tests/twin.rs).
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> status: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(0) @binding(3) var<storage, read_write> step: Step;
@group(0) @binding(4) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> f_av: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> rho: array<f32>;
@group(0) @binding(10) var<storage, read> pword: array<u32>;
@group(0) @binding(11) var<storage, read> ids: array<u32>;
@group(0) @binding(12) var<storage, read_write> energy: array<vec4<f32>>;
// Impulse absorbed by clamped particles (their force times dt, which the clamp discards), N s: with it, the
// momentum balance of a scene with a fixed base closes too.
@group(0) @binding(13) var<storage, read_write> impulse: array<vec4<f32>>;
@group(0) @binding(14) var<storage, read> f_hg: array<vec4<f32>>;
// Further energy categories per unit mass: x = work of the hourglass restraint (stored in the restraint,
// recoverable: it does not heat the material), y = density-diffusion heat, zw reserved.
@group(0) @binding(15) var<storage, read_write> energy2: array<vec4<f32>>;
// Particle shifting of the melt (shifting.wgsl), added to the drift; zero when shifting is off.
@group(0) @binding(16) var<storage, read> shift: array<vec4<f32>>;
// Angular impulse absorbed by clamped particles about the origin, x x (F dt), N m s: closes the angular-momentum
// balance of a scene with a fixed base, as `impulse` closes the linear one.
@group(0) @binding(17) var<storage, read_write> ang_impulse: array<vec4<f32>>;
// Grid header (common.wgsl G_*): the drift records its largest displacement for the re-sort decision.
@group(0) @binding(18) var<storage, read_write> cells: array<atomic<u32>>;

var<workgroup> wg_moved: atomic<u32>;

// Optional physics of the scene; the buffers of what is off are dummies and never touched.
override HAS_AV: bool = true;
override HAS_HOURGLASS: bool = true;
override HAS_CLAMP: bool = true;   // clamped (fixed) particles: the impulse records exist
override HAS_SHIFT: bool = true;

fn book_av(i: u32, vh: vec3<f32>, hdt: f32) {
    if (HAS_AV) {
        let w = hdt * dot(vh, f_av[i].xyz) / mass[i];
        if (w != 0.0) {
            energy[i].w -= w;
        }
    }
    if (HAS_HOURGLASS) {
        let whg = hdt * dot(vh, f_hg[i].xyz) / mass[i];
        if (whg != 0.0) {
            energy2[i].x -= whg;
        }
    }

}

fn absorb(i: u32, j: vec3<f32>) {
    if (HAS_CLAMP) {
        impulse[i] += vec4<f32>(j, 0.0);
        ang_impulse[i] += vec4<f32>(cross(pos[i].xyz, j), 0.0);
    }
}

@compute @workgroup_size(256)
fn kick1(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let hdt = 0.5 * step.dt;
    var v = vel[i].xyz + hdt * acc[i].xyz;
    if (pw_fixed(pword[i])) {
        v = vec3<f32>(0.0);
        absorb(i, hdt * mass[i] * acc[i].xyz);
    }
    vel[i] = vec4<f32>(v, 0.0);
    book_av(i, v, hdt);
}

@compute @workgroup_size(256)
fn drift(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = linear_index(gid, nwg);
    if (lid == 0u) {
        atomicStore(&wg_moved, 0u);
    }
    workgroupBarrier();
    if (i < P.n) {
        let x0 = pos[i].xyz;
        var x = x0 + step.dt * vel[i].xyz;
        if (HAS_SHIFT) {
            x += shift[i].xyz;
        }
        pos[i] = vec4<f32>(x, pos[i].w);
        // Non-negative f32 order as their bits; a non-finite displacement maps to +Inf (forces a sort).
        let d = length(x - x0);
        atomicMax(&wg_moved, select(0x7f800000u, bitcast<u32>(d), is_finite_f(d)));
    }
    workgroupBarrier();
    if (lid == 0u) {
        atomicMax(&cells[G_STEPMAX], atomicLoad(&wg_moved));
    }
}

fn flag_bad(i: u32, field: u32) {
    atomicOr(&status[ST_FLAGS], FLAG_NAN);
    atomicAdd(&status[ST_NAN], 1u);
    atomicOr(&status[ST_BAD_FIELD], field);
    atomicMin(&status[ST_BAD_ID], ids[i]);
}

@compute @workgroup_size(256)
fn kick2(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= P.n) {
        return;
    }
    let hdt = 0.5 * step.dt;
    let vh = vel[i].xyz;
    book_av(i, vh, hdt);
    let a = acc[i].xyz;
    let w = pword[i];
    var v = vh + hdt * a;
    if (pw_fixed(w)) {
        v = vec3<f32>(0.0);
        absorb(i, hdt * mass[i] * a);
    }
    vel[i] = vec4<f32>(v, 0.0);
    let e = energy[i];
    if (!is_finite_v3(pos[i].xyz)) {
        flag_bad(i, BAD_POSITION);
    }
    if (!is_finite_v3(v)) {
        flag_bad(i, BAD_VELOCITY);
    }
    if (!is_finite_v3(a)) {
        flag_bad(i, BAD_ACCELERATION);
    }
    if (!(rho[i] > 0.0) || !is_finite_f(rho[i])) {
        flag_bad(i, BAD_DENSITY);
    }
    if (!is_finite_f(e.x + e.y + e.z + e.w)) {
        flag_bad(i, BAD_ENERGY);
    }
    // Stable step of this particle (docs/method.md section 5); fixed particles do not move, but their stress does
    // carry sound, so they are included in the acoustic limit.
    let m = materials[pw_material(w)];
    var dt_i = P.cfl_acoustic * P.h / (m.sound_speed + length(v));
    let amag = length(a);
    if (!pw_fixed(w) && amag > 0.0) {
        dt_i = min(dt_i, P.cfl_force * sqrt(P.h / amag));
    }
    if (pw_liquid(w) && m.viscosity > 0.0) {
        dt_i = min(dt_i, P.cfl_viscous * rho[i] * P.h * P.h / m.viscosity);
    }
    if (dt_i > 0.0 && is_finite_f(dt_i)) {
        atomicMin(&status[ST_DT_CAND], bitcast<u32>(dt_i));
    }
}

// stages.rs `STOP_SNAP`: a full step that would leave less than this fraction of a step is stretched to land on
// the stop.
const STOP_SNAP: f32 = 1e-3;
// stages.rs `STOP_REACHED_REL`: a remainder below this fraction of the stop time is f32 rounding: reached.
const STOP_REACHED_REL: f32 = 5e-7;

@compute @workgroup_size(1)
fn step_advance() {
    // t += dt with Kahan compensation (f32 time would drift over 1e4-1e6 steps otherwise).
    // t_lo holds the remainder t_hi could not absorb: the time is t_hi + t_lo.
    let y = step.dt + step.t_lo;
    let t = step.t_hi + y;
    step.t_lo = two_sum_lo(step.t_hi, y, t, P.unit);
    step.t_hi = t;
    if (step.dt > 0.0) {
        step.steps += 1u;
        step.dt_last = step.dt;
    }
    let cand = bitcast<f32>(atomicLoad(&status[ST_DT_CAND]));
    atomicStore(&status[ST_DT_CAND], FLT_MAX_BITS);
    var dt = cand;
    if (P.dt_fixed > 0.0) {
        dt = P.dt_fixed;
    } else if (step.dt_cfl > 0.0) {
        dt = min(dt, P.dt_growth * step.dt_cfl);
    }
    step.dt_cfl = dt;
    if (step.dt_first == 0.0) {
        step.dt_first = dt;
    }
    // Stop exactly at the host's next stop (stages.rs `stop_step`): the last step lands on it, stretched by up to
    // STOP_SNAP of a step rather than leave a sliver; a remainder below STOP_REACHED_REL of the stop time is
    // rounding: reached. dt = 0 makes later steps of the batch no-ops.
    let remaining = (step.t_stop - step.t_hi) - step.t_lo;
    let last = select(dt, remaining, remaining < (1.0 + STOP_SNAP) * dt);
    step.dt = select(last, 0.0, remaining <= STOP_REACHED_REL * step.t_stop);
}
