//! The time-stepping host: builds the GPU state from a scene, advances it in batches of steps without host round
//! trips, and reads back conservation totals (in f64) every `run.readback_interval` steps.

use std::sync::Arc;

use glam::DVec3;

use crate::gpu::engine::{features, step_stages, Features, ParticleState, PhysicsConfig, Stage};
use crate::gpu::layout::{pword, GpuMaterial, GpuStep};
use crate::gpu::{Engine, GpuContext, GpuError, OperatorConfig, StatusError};
use crate::scene::{generate_particles, Material, ParticleSet, Scene, SceneError};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("step {step}, t = {time:.6e} s: {source}")]
    Status {
        step: u64,
        time: f64,
        #[source]
        source: StatusError,
    },
    #[error(
        "step {step}, t = {time:.6e} s: time step collapsed to {dt:.3e} s, below {ratio:e} of the first step \
         ({dt_first:.3e} s): a runaway (raise time.dt_collapse_ratio only if the physics really stiffens)"
    )]
    DtCollapse {
        step: u64,
        time: f64,
        dt: f64,
        dt_first: f64,
        ratio: f64,
    },
    #[error("step {step}: the run reached time.max_steps = {max} before t = {t_stop:.6e} s")]
    MaxSteps { step: u64, max: u64, t_stop: f64 },
    #[error(
        "step {step}, t = {time:.6e} s: runaway: energy error {error:.3e} of the initial kinetic energy exceeds \
         conservation.energy_runaway = {limit:e}; fastest particle {particle} (field velocity, |v| = {speed:.4e} m/s). \
         Lower the time-step constants ([time]) or add stabilisation"
    )]
    Runaway {
        step: u64,
        time: f64,
        error: f64,
        limit: f64,
        particle: usize,
        speed: f64,
    },
    #[error("writing the output: {0}")]
    Output(String),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The scene would not end well (see [`crate::analysis::cost::refusal`]); refused before the first step.
    #[error("refused: {0}")]
    Refused(String),
    /// The output folder cannot be taken (locked by another process, or holding another run's outputs).
    #[error("{0}")]
    Folder(String),
    #[error(
        "interrupted (SIGINT or SIGTERM) at step {step}, t = {time:.6e} s; a checkpoint is written: continue with \
         `splat resume {dir}`"
    )]
    Interrupted { step: u64, time: f64, dir: String },
    #[error(
        "step {step}, t = {time:.6e} s: {what} exceeded its tolerance: {value:.3e} > {tol:.3e}"
    )]
    Conservation {
        step: u64,
        time: f64,
        what: &'static str,
        value: f64,
        tol: f64,
    },
}

mod material;
mod state;

pub use material::*;
pub(crate) use state::spread_radius;
pub use state::*;

pub struct Simulation {
    pub scene: Scene,
    pub engine: Engine,
    pub particles: ParticleSet,
    pub materials: Vec<Material>,
    pub features: Features,
    /// Totals at t = 0.
    pub initial: Totals,
    /// Region of interest: particles beyond it are counted (never dropped). Box (min, max), m.
    pub region: ([f64; 3], [f64; 3]),
    /// Particles on the fallback path per correction, averaged over the last batch of steps.
    pub last_fallback: u32,
    /// Time steps encoded so far (completed steps plus the no-op steps that batches ran past their stop times).
    pub encoded_steps: u64,
    /// Step of the last re-referencing of the hourglass restraint.
    last_reset: u64,
    /// The step record after the last batch (None before the first): sizes the next batch.
    last_step: Option<GpuStep>,
    /// The stages of one time step (mechanics and heat, or heat alone).
    pub step_stages: &'static [Stage],
    /// Per body: a droplet in the splat analytics.
    pub droplet_body: Vec<bool>,
    /// Impulse and angular impulse that clamped particles absorbed before the last flush, N s and N m s, in f64
    /// ([`Self::flush_impulses`]): the GPU's f32 records hold only what came since.
    pub impulse_base: [f64; 3],
    pub ang_impulse_base: [f64; 3],
}

/// The host's share of a simulation's state between batches, which a checkpoint saves beside the GPU buffers
/// ([`Simulation::bookkeeping`], [`Simulation::restore`]).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SimBookkeeping {
    pub initial: Totals,
    pub last_fallback: u32,
    pub encoded_steps: u64,
    pub last_reset: u64,
    pub last_step: Option<GpuStep>,
    pub impulse_base: [f64; 3],
    pub ang_impulse_base: [f64; 3],
}

/// The smallest f32 at or above x (x finite): for f32 y, y < x exactly when y < this.
fn f32_at_or_above(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) >= x {
        f
    } else {
        f32_step(f, true)
    }
}

/// The largest f32 at or below x (x finite): for f32 y, y > x exactly when y > this.
fn f32_at_or_below(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) <= x {
        f
    } else {
        f32_step(f, false)
    }
}

/// The next f32 above (`up`) or below a finite f.
fn f32_step(f: f32, up: bool) -> f32 {
    if f == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let bits = f.to_bits();
    let away = (f > 0.0) == up;
    f32::from_bits(if away { bits + 1 } else { bits - 1 })
}

/// Region of interest around the initial particles: their bounding box grown by this many times its size on each
/// side. Fragments can fly far; they are counted when they leave it.
pub const REGION_GROWTH: f64 = 2.0;

/// Steps to encode in one batch: `interval` (`run.readback_interval`), or fewer when `remaining` simulated
/// seconds at the current `dt` need fewer, plus one for the rounding of the last step. dt may change within the
/// batch: when it grows the batch ends with a few no-op steps, when it shrinks the next batch goes on.
pub fn batch_steps(interval: usize, remaining: f64, dt: f64) -> usize {
    let interval = interval.max(1);
    if remaining <= 0.0 {
        return 1;
    }
    let sized = dt.is_finite() && dt > 0.0 && remaining.is_finite();
    if !sized {
        return interval;
    }
    let needed = (remaining / dt).ceil() + 1.0;
    if needed < interval as f64 {
        needed as usize
    } else {
        interval
    }
}

/// Refuses a scene too large to run before any particle exists: more lattice points than
/// [`crate::scene::MAX_PARTICLES`], or a GPU buffer of the engine's plan ([`crate::gpu::engine::buffer_plan`],
/// for the particles the symmetry planes keep, from the counts alone) beyond one storage binding of
/// `binding_limit` bytes, the limits the engine checks again on the real particles. Returns the particle count.
pub fn check_sizes(scene: &Scene, binding_limit: u64) -> Result<usize, SimError> {
    let n = crate::scene::kept_count(scene)?;
    let mut cfg = OperatorConfig::from_scene(scene);
    cfg.binding_limit = binding_limit;
    let dx = scene.discretisation.dx;
    let plan = crate::gpu::engine::buffer_plan(
        &cfg,
        &features(scene),
        n,
        dx * dx * dx,
        scene.materials.len(),
        scene.bodies.len(),
    );
    for b in &plan {
        crate::gpu::context::check_binding(b.name, b.bytes, binding_limit)?;
    }
    Ok(n)
}

impl Simulation {
    pub fn new(ctx: Arc<GpuContext>, scene: Scene) -> Result<Self, SimError> {
        check_sizes(&scene, ctx.binding_limit())?;
        let particles = generate_particles(&scene)?;
        let materials: Vec<Material> = scene.materials.values().cloned().collect();
        let gm: Vec<GpuMaterial> = materials.iter().map(gpu_material).collect();
        let n = particles.len();
        let mut state = ParticleState {
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            rho: Vec::with_capacity(n),
            pword: Vec::with_capacity(n),
            heat: Vec::with_capacity(n),
        };
        let features = features(&scene);
        for i in 0..n {
            let m = &materials[particles.material[i] as usize];
            let liquid = particles.temperature[i] >= m.melting_temperature;
            state
                .heat
                .push(initial_enthalpy(m, particles.temperature[i]) as f32);
            let hold = scene.bodies[particles.body[i] as usize].hold_temperature;
            state.pos.push(particles.pos[i].map(|x| x as f32));
            state.vel.push(particles.vel[i].map(|x| x as f32));
            state.mass.push(particles.mass[i] as f32);
            state.rho.push(particles.density[i] as f32);
            state.pword.push(
                pword::pack(
                    particles.material[i],
                    particles.fixed[i],
                    liquid,
                    particles.body[i],
                ) | if hold { pword::HOLD_T } else { 0 },
            );
        }
        let cfg = OperatorConfig::from_scene(&scene);
        let mut physics =
            PhysicsConfig::from_sections(&scene.mechanics, &scene.time).with_heat(&scene.heat);
        if features.thermal_contacts {
            physics.contact_table =
                crate::contact::conductance_table(&scene.contacts, &scene.bodies)
                    .unwrap_or_default();
        }
        if features.separation {
            physics.contact_mech = crate::contact::mechanics_table(&scene).unwrap_or_default();
        }
        let mut engine = Engine::with_state(ctx, &cfg, &physics, features, &state, &gm)?;
        let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
        for p in &particles.pos {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let region = {
            let mut a = lo;
            let mut b = hi;
            for k in 0..3 {
                let size = (hi[k] - lo[k]).max(scene.discretisation.dx);
                a[k] -= REGION_GROWTH * size;
                b[k] += REGION_GROWTH * size;
            }
            (a, b)
        };
        let (initial, step_stages) = step_stages(&scene);
        engine.run_repeated(initial, 1)?;
        let droplet_body: Vec<bool> = (0..scene.bodies.len())
            .map(|b| scene.is_droplet(b))
            .collect();
        // The region in f32 bounds that compare with f32 positions exactly as the f64 bounds do.
        let lo32 = region.0.map(f32_at_or_above);
        let hi32 = region.1.map(f32_at_or_below);
        engine.set_totals_config(
            lo32.map(|x| x as f64),
            hi32.map(|x| x as f64),
            &droplet_body,
        );
        let mut sim = Self {
            scene,
            engine,
            particles,
            materials,
            features,
            initial: Totals::default(),
            region,
            last_fallback: 0,
            last_reset: 0,
            last_step: None,
            encoded_steps: 0,
            step_stages,
            droplet_body,
            impulse_base: [0.0; 3],
            ang_impulse_base: [0.0; 3],
        };
        let st = sim.engine.read_status()?;
        sim.last_fallback = st.fallback;
        st.check(sim.scene.neighbours.max_neighbours)
            .map_err(|source| SimError::Status {
                step: 0,
                time: 0.0,
                source,
            })?;
        let s0 = sim.read_state()?;
        sim.initial = sim.current_totals(&s0)?;
        Ok(sim)
    }

    /// The step record after the last batch (None before the first).
    pub fn last_step(&self) -> Option<GpuStep> {
        self.last_step
    }

    /// What a checkpoint saves of the host's side (see [`SimBookkeeping`]).
    pub fn bookkeeping(&self) -> SimBookkeeping {
        SimBookkeeping {
            initial: self.initial.clone(),
            last_fallback: self.last_fallback,
            encoded_steps: self.encoded_steps,
            last_reset: self.last_reset,
            last_step: self.last_step,
            impulse_base: self.impulse_base,
            ang_impulse_base: self.ang_impulse_base,
        }
    }

    /// Puts a checkpoint's state into a simulation built from the same scene: the GPU buffers
    /// ([`Engine::dump_buffers`]) and the host's bookkeeping. The next batch then runs as it would have in the run
    /// that wrote the checkpoint.
    pub fn restore(
        &mut self,
        b: SimBookkeeping,
        buffers: &[(String, Vec<u8>)],
    ) -> Result<(), String> {
        self.engine.restore_buffers(buffers)?;
        self.initial = b.initial;
        self.last_fallback = b.last_fallback;
        self.encoded_steps = b.encoded_steps;
        self.last_reset = b.last_reset;
        self.last_step = b.last_step;
        self.impulse_base = b.impulse_base;
        self.ang_impulse_base = b.ang_impulse_base;
        Ok(())
    }

    /// Reads the whole particle state back.
    pub fn read_state(&self) -> Result<HostState, GpuError> {
        let e = &self.engine;
        Ok(HostState {
            step: e.read_step()?,
            pos: e.field::<4>("pos")?,
            vel: e.field::<4>("vel")?,
            acc: e.field::<4>("acc")?,
            rho: e.field::<1>("rho")?.into_iter().map(|v| v[0]).collect(),
            vol: e.field::<1>("vol")?.into_iter().map(|v| v[0]).collect(),
            mass: e.field::<1>("mass")?.into_iter().map(|v| v[0]).collect(),
            energy: e.field::<4>("energy")?,
            dev: e.field::<8>("dev")?,
            pword: e.read_u32("pword", e.len())?.iter().enumerate().fold(
                vec![0u32; e.len()],
                |mut out, (s, w)| {
                    out[e.order()[s] as usize] = *w;
                    out
                },
            ),
            pressure: e
                .field::<1>("pressure")?
                .into_iter()
                .map(|v| v[0])
                .collect(),
            impulse: e.field::<4>("impulse")?,
            ang_impulse: e.field::<4>("ang_impulse")?,
            energy2: e.field::<4>("energy2")?,
            f_c: e.field::<4>("f_c")?,
            heat: e.field::<4>("heat")?,
        })
    }

    /// The positions, volumes and velocities of the GPU's current state (caller order): what the splat geometry
    /// needs, 36 B/particle through the reused staging buffers instead of the full state.
    #[allow(clippy::type_complexity)]
    pub fn read_geometry(&self) -> Result<(Vec<[f32; 4]>, Vec<f32>, Vec<[f32; 4]>), GpuError> {
        let e = &self.engine;
        Ok((
            e.field::<4>("pos")?,
            e.field::<1>("vol")?.into_iter().map(|v| v[0]).collect(),
            e.field::<4>("vel")?,
        ))
    }

    /// Conservation totals of the GPU's current state, reduced on the GPU ([`Engine::gpu_totals`]), with the
    /// spread radius (a percentile) from the readback `s` of the same state; `None` where the GPU cannot reduce
    /// them (no f64), and then [`Self::totals`] of a full readback gives them.
    pub fn gpu_totals(&self, s: &HostState) -> Result<Option<Totals>, SimError> {
        self.gpu_totals_at(&s.step, spread_radius(s))
    }

    /// [`Self::gpu_totals`] without a readback of the particles: `step` is the state's step record and
    /// `spread_radius` the body-0 spread radius (m) to record, which only a readback of positions gives.
    pub fn gpu_totals_at(
        &self,
        step: &GpuStep,
        spread_radius: f64,
    ) -> Result<Option<Totals>, SimError> {
        use crate::gpu::engine::totals_slot as k;
        let Some(v) = self.engine.gpu_totals()? else {
            return Ok(None);
        };
        let v3 = |at: usize| [v[at], v[at + 1], v[at + 2]];
        let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
        let clamp = add(v3(k::CLAMP_IMPULSE), self.impulse_base);
        let clamp_l = add(v3(k::CLAMP_ANGULAR), self.ang_impulse_base);
        let mut t = Totals {
            step: step.steps as u64,
            time: step.time(),
            dt: step.dt_cfl as f64,
            fallback: self.last_fallback,
            mass: v[k::MASS],
            momentum: add(v3(k::MOMENTUM), clamp),
            particle_momentum: v3(k::MOMENTUM),
            angular_momentum: add(v3(k::ANGULAR_MOMENTUM), clamp_l),
            momentum_scale: v[k::MOMENTUM_SCALE],
            angular_momentum_scale: v[k::ANGULAR_SCALE],
            kinetic: v[k::KINETIC],
            internal: v[k::INTERNAL],
            viscous: v[k::VISCOUS],
            plastic: v[k::PLASTIC],
            artificial_viscosity: v[k::ARTIFICIAL_VISCOSITY],
            hourglass: v[k::HOURGLASS],
            contact_work: v[k::CONTACT_WORK],
            contact_potential: v[k::CONTACT_POTENTIAL],
            friction_heat: v[k::FRICTION_HEAT],
            density_diffusion: v[k::DENSITY_DIFFUSION],
            heat: v[k::HEAT],
            heat_absorbed: v[k::HEAT_ABSORBED],
            heat_scale: v[k::HEAT_SCALE],
            droplet_mass: v[k::DROPLET_MASS],
            droplet_liquid_fraction: v[k::DROPLET_LIQUID]
                / v[k::DROPLET_MASS].max(f64::MIN_POSITIVE),
            max_substrate_temperature: if v[k::MAX_SUBSTRATE_T] <= k::NO_VALUE {
                f64::NAN
            } else {
                v[k::MAX_SUBSTRATE_T]
            },
            stored_closed_form: v[k::STORED_CLOSED_FORM],
            body_force_potential: v[k::BODY_FORCE_POTENTIAL],
            outside: v[k::OUTSIDE] as usize,
            spread_radius,
            droplet_z_min: if v[k::DROPLET_Z_MIN] >= k::NO_MIN {
                f64::INFINITY
            } else {
                v[k::DROPLET_Z_MIN]
            },
            substrate_z_max: if v[k::SUBSTRATE_Z_MAX] <= k::NO_VALUE {
                f64::NEG_INFINITY
            } else {
                v[k::SUBSTRATE_Z_MAX]
            },
            first_solidification: (v[k::FIRST_SOLIDIFICATION] < k::NO_MIN)
                .then_some(v[k::FIRST_SOLIDIFICATION]),
            solidified_particles: v[k::SOLIDIFIED_PARTICLES] as usize,
            droplet_solid_volume: v[k::DROPLET_SOLID_VOLUME],
            ..Default::default()
        };
        t.close(step.dt_last as f64, v[k::FORCE2_OVER_MASS]);
        Ok(Some(t))
    }

    /// The totals of the current state `s` (read back from the GPU just before): reduced on the GPU where it can
    /// ([`Self::gpu_totals`]), else on the host ([`Self::totals`]).
    pub fn current_totals(&self, s: &HostState) -> Result<Totals, SimError> {
        Ok(match self.gpu_totals(s)? {
            Some(t) => t,
            None => self.totals(s),
        })
    }

    /// Conservation totals of a state, in f64, on the host (the twin of `shaders/totals.wgsl`).
    pub fn totals(&self, s: &HostState) -> Totals {
        let mut t = Totals {
            step: s.step.steps as u64,
            time: s.step.time(),
            dt: s.step.dt_cfl as f64,
            fallback: self.last_fallback,
            ..Default::default()
        };
        let g = DVec3::from_array(self.scene.mechanics.gravity);
        let mut p = DVec3::ZERO;
        let mut clamp = DVec3::from_array(self.impulse_base);
        let mut clamp_l = DVec3::from_array(self.ang_impulse_base);
        let mut l = DVec3::ZERO;
        let mut f2m = 0.0;
        let (temp, liq) = s.phase(&self.materials, self.features.dissipation_heating);
        let mut droplet_liquid = 0.0;
        t.max_substrate_temperature = f64::NAN;
        t.droplet_z_min = f64::INFINITY;
        t.substrate_z_max = f64::NEG_INFINITY;
        for i in 0..s.len() {
            let body = (s.pword[i] >> pword::BODY_SHIFT) as usize;
            let m_i = s.mass[i] as f64;
            t.heat += m_i * (s.heat[i][0] as f64 + s.heat[i][1] as f64);
            t.heat_absorbed += m_i * s.heat[i][2] as f64;
            t.heat_scale += m_i * (s.heat[i][0] as f64).abs();
            let z = s.pos[i][2] as f64;
            let finite = s.pos[i][..3].iter().all(|c| c.is_finite());
            if self.droplet_body.get(body).copied().unwrap_or(false) {
                t.droplet_mass += m_i;
                droplet_liquid += m_i * liq[i] as f64;
                t.droplet_solid_volume += s.vol[i] as f64 * (1.0 - liq[i] as f64);
                if finite {
                    t.droplet_z_min = t.droplet_z_min.min(z);
                }
                let ts = s.heat[i][3] as f64;
                if self.features.heat && ts >= 0.0 {
                    t.first_solidification =
                        Some(t.first_solidification.map_or(ts, |f: f64| f.min(ts)));
                }
                if phase_code(s.pword[i]) == PHASE_SOLIDIFIED {
                    t.solidified_particles += 1;
                }
            } else {
                if self.features.heat {
                    let ti = temp[i] as f64;
                    // NaN-initialised maximum: the first temperature replaces it.
                    if t.max_substrate_temperature.is_nan() || ti > t.max_substrate_temperature {
                        t.max_substrate_temperature = ti;
                    }
                }
                if finite {
                    t.substrate_z_max = t.substrate_z_max.max(z);
                }
            }
            let m = s.mass[i] as f64;
            let x = DVec3::new(s.pos[i][0] as f64, s.pos[i][1] as f64, s.pos[i][2] as f64);
            let v = DVec3::new(s.vel[i][0] as f64, s.vel[i][1] as f64, s.vel[i][2] as f64);
            let a = DVec3::new(s.acc[i][0] as f64, s.acc[i][1] as f64, s.acc[i][2] as f64);
            let e = s.energy[i].map(|v| v as f64);
            t.mass += m;
            p += m * v;
            clamp += DVec3::new(
                s.impulse[i][0] as f64,
                s.impulse[i][1] as f64,
                s.impulse[i][2] as f64,
            );
            clamp_l += DVec3::new(
                s.ang_impulse[i][0] as f64,
                s.ang_impulse[i][1] as f64,
                s.ang_impulse[i][2] as f64,
            );
            l += m * x.cross(v);
            t.momentum_scale += m * v.length();
            t.angular_momentum_scale += m * x.length() * v.length();
            t.kinetic += 0.5 * m * v.length_squared();
            t.internal += m * e[0];
            t.viscous += m * e[1];
            t.plastic += m * e[2];
            t.artificial_viscosity += m * e[3];
            t.hourglass += m * s.energy2[i][0] as f64;
            t.density_diffusion += m * s.energy2[i][1] as f64;
            t.contact_work += m * s.energy2[i][2] as f64;
            t.contact_potential += s.f_c[i][3] as f64;
            t.friction_heat += m * s.energy2[i][3] as f64;
            t.body_force_potential -= m * g.dot(x);
            if s.pword[i] & pword::FIXED == 0 {
                f2m += m * a.length_squared();
            }
            let mat = &self.materials[(s.pword[i] & pword::MATERIAL_MASK) as usize];
            t.stored_closed_form += m * eos_energy(mat, s.rho[i] as f64);
            if s.pword[i] & pword::LIQUID == 0 && mat.shear_modulus > 0.0 {
                let d = s.dev[i].map(|v| v as f64);
                let ss = d[0] * d[0]
                    + d[1] * d[1]
                    + d[2] * d[2]
                    + 2.0 * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]);
                t.stored_closed_form += s.vol[i] as f64 * ss / (4.0 * mat.shear());
            }
            let (lo, hi) = self.region;
            if (0..3).any(|k| x[k] < lo[k] || x[k] > hi[k]) || !x.is_finite() {
                t.outside += 1;
            }
        }
        t.spread_radius = spread_radius(s);
        t.momentum = (p + clamp).to_array();
        t.particle_momentum = p.to_array();
        t.angular_momentum = (l + clamp_l).to_array();
        t.droplet_liquid_fraction = droplet_liquid / t.droplet_mass.max(f64::MIN_POSITIVE);
        t.close(s.step.dt_last as f64, f2m);
        t
    }

    /// Runs one batch of `run.readback_interval` steps toward `t_stop` (s) without host round trips, then checks
    /// the status word and the time-step guards. Returns the step record and whether `t_stop` is reached.
    pub fn step_batch(&mut self, t_stop: f64) -> Result<(GpuStep, bool), SimError> {
        self.engine.set_stop_time(t_stop)?;
        let last = match self.last_step {
            Some(s) => s,
            None => self.engine.read_step()?,
        };
        // The stable step dt_cfl, not dt: a step that ended at the last stop was shortened to land on it, and the
        // steps after it in that batch have dt = 0.
        let batch = batch_steps(
            self.scene.run.readback_interval as usize,
            t_stop - last.time(),
            last.dt_cfl as f64,
        );
        self.engine.reset_status();
        self.engine.run_repeated(self.step_stages, batch)?;
        self.encoded_steps += batch as u64;
        let step = self.engine.read_step()?;
        self.last_step = Some(step);
        let st = self.engine.read_status()?;
        // Every encoded step ran the correction, also the no-op ones after the stop.
        self.last_fallback = st.fallback / batch as u32;
        let time = step.time();
        st.check(self.scene.neighbours.max_neighbours)
            .map_err(|source| SimError::Status {
                step: step.steps as u64,
                time,
                source,
            })?;
        let ratio = self.scene.time.dt_collapse_ratio;
        if step.dt_first > 0.0 && (step.dt_cfl as f64) < ratio * step.dt_first as f64 {
            return Err(SimError::DtCollapse {
                step: step.steps as u64,
                time,
                dt: step.dt_cfl as f64,
                dt_first: step.dt_first as f64,
                ratio,
            });
        }
        if step.steps as u64 >= self.scene.time.max_steps {
            return Err(SimError::MaxSteps {
                step: step.steps as u64,
                max: self.scene.time.max_steps,
                t_stop,
            });
        }
        self.flush_impulses()?;
        let every = self.scene.mechanics.hourglass_reset_steps;
        if every > 0
            && self.features.hourglass > 0.0
            && step.steps as u64 >= self.last_reset + every
        {
            self.engine.reset_reference();
            self.last_reset = step.steps as u64;
        }
        Ok((step, step.dt == 0.0 || time >= t_stop))
    }

    /// Moves the clamped particles' impulse records into [`Self::impulse_base`] (f64) and zeroes them on the GPU,
    /// after every batch. Each record then sums only one batch of per-step increments in f32, instead of a whole
    /// run's: accumulated over thousands of steps, their rounding drifted the momentum balance by several 1e-6
    /// (measured in the coarse paper case at 1.5 us; 3e-8 without clamped particles).
    fn flush_impulses(&mut self) -> Result<(), SimError> {
        use crate::gpu::engine::totals_slot as k;
        if !self.engine.has_buffer("impulse") {
            return Ok(());
        }
        let (p, l) = match self.engine.gpu_totals()? {
            Some(v) => (
                [
                    v[k::CLAMP_IMPULSE],
                    v[k::CLAMP_IMPULSE + 1],
                    v[k::CLAMP_IMPULSE + 2],
                ],
                [
                    v[k::CLAMP_ANGULAR],
                    v[k::CLAMP_ANGULAR + 1],
                    v[k::CLAMP_ANGULAR + 2],
                ],
            ),
            None => {
                let sum = |name: &str| -> Result<[f64; 3], SimError> {
                    let f = self.engine.field::<4>(name)?;
                    Ok(std::array::from_fn(|c| f.iter().map(|x| x[c] as f64).sum()))
                };
                (sum("impulse")?, sum("ang_impulse")?)
            }
        };
        for c in 0..3 {
            self.impulse_base[c] += p[c];
            self.ang_impulse_base[c] += l[c];
        }
        self.engine.clear_buffers(&["impulse", "ang_impulse"]);
        Ok(())
    }

    /// Advances to `t_stop` (s) in batches (see [`Self::step_batch`]); `on_batch` sees every batch's step record.
    /// Each batch encodes at most `run.readback_interval` steps, and no more than reaching `t_stop` at the
    /// current dt needs ([`batch_steps`]): steps past the stop would run as no-ops.
    /// Returns the state read at the end.
    pub fn advance_to(
        &mut self,
        t_stop: f64,
        mut on_batch: impl FnMut(&GpuStep),
    ) -> Result<HostState, SimError> {
        loop {
            let (step, reached) = self.step_batch(t_stop)?;
            on_batch(&step);
            if reached {
                break;
            }
        }
        Ok(self.read_state()?)
    }

    /// Relative drifts against the initial totals: (momentum, angular momentum, energy / KE0, energy / E0 scale).
    /// The energy that relative energy errors are measured against: the initial kinetic energy, or in a scene
    /// without motion the heat content sum m |H_c|, J.
    pub fn energy_scale(&self) -> f64 {
        let i = &self.initial;
        if i.kinetic > 0.0 {
            i.kinetic
        } else {
            i.heat_scale.max(f64::MIN_POSITIVE)
        }
    }

    /// With symmetry planes the momentum and angular momentum are those of the mirrored whole
    /// ([`crate::symmetry`]): the plane's reaction changes the computed part's, not the whole's.
    pub fn drifts(&self, t: &Totals) -> Drifts {
        let i = &self.initial;
        let planes = crate::symmetry::Planes::new(&self.scene.symmetry);
        let whole = |x: &Totals| {
            let p = planes.unfold_vector(x.momentum);
            let l = planes.unfold_angular(x.angular_momentum, x.momentum);
            (DVec3::from_array(p), DVec3::from_array(l))
        };
        let (p_t, l_t) = whole(t);
        let (p_i, l_i) = whole(i);
        let copies = planes.multiplicity() as f64;
        let dp = (p_t - p_i).length();
        let p_scale = p_i.length().max(copies * i.momentum_scale);
        let dl = (l_t - l_i).length();
        let l_scale = l_i
            .length()
            .max(copies * i.angular_momentum_scale)
            .max(f64::MIN_POSITIVE);
        let ke0 = self.energy_scale();
        let heat_scale = i.heat_scale.max(f64::MIN_POSITIVE);
        Drifts {
            heat_error_rel: ((t.heat + t.heat_absorbed) - (i.heat + i.heat_absorbed)) / heat_scale,
            momentum_drift_rel: dp / p_scale.max(f64::MIN_POSITIVE),
            angular_momentum_drift_rel: dl / l_scale,
            energy_error_rel_kinetic: (t.total - i.total) / ke0,
            shadow_error_rel_kinetic: (t.shadow - i.shadow) / ke0,
            stored_gap_rel_kinetic: (t.stored_integrated - t.stored_closed_form) / ke0,
        }
    }
}

/// Conservation figures relative to the initial state.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Drifts {
    /// Error of the conducted heat sum m H_c + absorbed, relative to sum m |H_c| at t = 0 (conduction moves heat
    /// and makes none: rounding only).
    pub heat_error_rel: f64,
    pub momentum_drift_rel: f64,
    pub angular_momentum_drift_rel: f64,
    pub energy_error_rel_kinetic: f64,
    pub shadow_error_rel_kinetic: f64,
    pub stored_gap_rel_kinetic: f64,
}

/// Relative tolerance within which the GPU's f32 time counts as having reached a stop time: the GPU lands on the
/// f32 stop time (6e-8 of it from the f64 one) or within its own [`crate::scene::stop::STOP_REACHED_REL`] of it,
/// both inside this.
pub const TIME_MATCH_REL: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::batch_steps;

    #[test]
    fn batches_stop_at_the_steps_needed() {
        assert_eq!(
            batch_steps(50, 1.0, 0.1),
            11,
            "10 steps and one for rounding"
        );
        assert_eq!(batch_steps(50, 100.0, 0.1), 50, "capped at the interval");
        assert_eq!(batch_steps(50, 1.0, 0.0), 50, "no dt yet: the interval");
        assert_eq!(batch_steps(50, f64::NAN, 0.1), 50);
        assert_eq!(batch_steps(50, 0.0, 0.1), 1, "at the stop: one no-op step");
        assert_eq!(batch_steps(0, 1.0, 0.1), 1, "at least one step");
    }
}
