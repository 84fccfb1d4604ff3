//! Twin of `shaders/integrate.wgsl` in f64: the kick-drift-kick steps and the time-step control
//! (docs/method.md section 5).
use super::dot3;

/// One particle's integrator state.
#[derive(Debug, Clone, Copy, Default)]
pub struct Particle {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub acc: [f64; 3],
    pub f_av: [f64; 3],
    pub f_hg: [f64; 3],
    pub shift: [f64; 3],
    pub mass: f64,
    pub rho: f64,
    pub fixed: bool,
    pub liquid: bool,
    /// Material sound speed and viscosity.
    pub sound_speed: f64,
    pub viscosity: f64,
    /// energy.w (artificial-viscosity heat) and energy2.x (hourglass work), J/kg.
    pub q_av: f64,
    pub q_hg: f64,
    /// Impulse and angular impulse absorbed while clamped.
    pub impulse: [f64; 3],
    pub ang_impulse: [f64; 3],
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn book_av(p: &mut Particle, hdt: f64) {
    p.q_av -= hdt * dot3(p.vel, p.f_av) / p.mass;
    p.q_hg -= hdt * dot3(p.vel, p.f_hg) / p.mass;
}

fn clamp_impulse(p: &mut Particle, hdt: f64) {
    let j = [
        hdt * p.mass * p.acc[0],
        hdt * p.mass * p.acc[1],
        hdt * p.mass * p.acc[2],
    ];
    let l = cross(p.pos, j);
    for k in 0..3 {
        p.impulse[k] += j[k];
        p.ang_impulse[k] += l[k];
    }
}

/// kick1: v_h = v + dt/2 a (clamped: 0, the impulse booked), then the artificial-viscosity booking.
pub fn kick1(p: &mut Particle, dt: f64) {
    let hdt = 0.5 * dt;
    if p.fixed {
        p.vel = [0.0; 3];
        clamp_impulse(p, hdt);
    } else {
        for k in 0..3 {
            p.vel[k] += hdt * p.acc[k];
        }
    }
    book_av(p, hdt);
}

/// drift: x += dt v_h + shift.
pub fn drift(p: &mut Particle, dt: f64) {
    for k in 0..3 {
        p.pos[k] += dt * p.vel[k] + p.shift[k];
    }
}

/// Time-step constants of kick2's candidate.
#[derive(Debug, Clone, Copy)]
pub struct Cfl {
    pub h: f64,
    pub acoustic: f64,
    pub force: f64,
    pub viscous: f64,
}

/// kick2: the booking with v_h, v = v_h + dt/2 a (clamped: 0); returns the particle's stable dt candidate.
pub fn kick2(p: &mut Particle, dt: f64, c: &Cfl) -> f64 {
    let hdt = 0.5 * dt;
    book_av(p, hdt);
    if p.fixed {
        p.vel = [0.0; 3];
        clamp_impulse(p, hdt);
    } else {
        for k in 0..3 {
            p.vel[k] += hdt * p.acc[k];
        }
    }
    let speed = dot3(p.vel, p.vel).sqrt();
    let mut dt_i = c.acoustic * c.h / (p.sound_speed + speed);
    let amag = dot3(p.acc, p.acc).sqrt();
    if !p.fixed && amag > 0.0 {
        dt_i = dt_i.min(c.force * (c.h / amag).sqrt());
    }
    if p.liquid && p.viscosity > 0.0 {
        dt_i = dt_i.min(c.viscous * p.rho * c.h * c.h / p.viscosity);
    }
    dt_i
}

/// The step record (WGSL `Step`), time as one f64.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepRecord {
    pub dt: f64,
    pub time: f64,
    pub t_stop: f64,
    pub steps: u32,
    pub dt_cfl: f64,
    pub dt_first: f64,
    pub dt_last: f64,
}

/// The stop rule's fraction of a step (WGSL `STOP_SNAP`, [`crate::scene::stop::stop_step`]).
pub use crate::scene::stop::STOP_SNAP;

/// step_advance: t += dt, next dt = min(candidate, growth limit), clamped to the host's stop.
pub fn step_advance(st: &mut StepRecord, candidate: f64, dt_growth: f64, dt_fixed: f64) {
    st.time += st.dt;
    if st.dt > 0.0 {
        st.steps += 1;
        st.dt_last = st.dt;
    }
    let mut dt = candidate;
    if dt_fixed > 0.0 {
        dt = dt_fixed;
    } else if st.dt_cfl > 0.0 {
        dt = dt.min(dt_growth * st.dt_cfl);
    }
    st.dt_cfl = dt;
    if st.dt_first == 0.0 {
        st.dt_first = dt;
    }
    st.dt = crate::scene::stop::stop_step(st.t_stop - st.time, dt, st.t_stop);
}
