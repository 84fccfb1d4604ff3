//! The operator engine at run time: particle buffers on the GPU, the passes compiled for a scene's physics, the
//! encoding and submission of stages, readbacks in the caller's particle order, and the dump and restore of the
//! whole GPU state. The configuration, the buffer plan, the stages and the operator API are in the sibling modules,
//! re-exported here.

mod bind;

use std::collections::HashMap;
use std::sync::Arc;

use wgpu::util::DeviceExt;

use super::context::{GpuContext, GpuError};
use super::groups::{group_key, pass_constants, reorder_entries, GROUPS};
use super::layout::{status_slot, GpuMaterial, GpuParams, GpuStep};
use super::passes::{all_passes, groups_for, split_groups, CompiledPass};
use super::status::Status;
use crate::scene::stop::stop_step;

pub use super::config::*;
pub use super::plan::*;
pub use super::stages::*;

/// Staging buffers kept for reuse by the readbacks (the largest ones; a readback of the full state uses about as many
/// sizes as fields).
const STAGING_POOL: usize = 8;

/// Size of the dummy that stands in for absent optional buffers: at least the largest array element a pass
/// declares (a mat4x4<f32>, 64 bytes).
const DUMMY_BYTES: u64 = 256;

pub(super) fn q_init(ctx: &GpuContext, buf: &wgpu::Buffer, bytes: &[u8]) {
    if !bytes.is_empty() {
        ctx.queue.write_buffer(buf, 0, bytes);
    }
}

pub(super) fn storage_buffer(device: &wgpu::Device, name: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(&format!("sph.{name}")),
        size: padded(bytes),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

pub struct Engine {
    /// Bodies of the totals configuration ([`Engine::set_totals_config`]; none set: the GPU totals are off).
    pub(super) totals_bodies: usize,
    pub(super) ctx: Arc<GpuContext>,
    pub cfg: OperatorConfig,
    pub params: GpuParams,
    pub(super) n: usize,
    pub(super) bufs: HashMap<&'static str, wgpu::Buffer>,
    /// Bytes of every buffer in `bufs` that belongs to the run (operator scratch excluded).
    pub(super) run_bytes: u64,
    pub(super) uniform: wgpu::Buffer,
    /// Stand-ins for the buffers of physics the scene does not have, one per name (never touched: override
    /// switches; one per name so that no dispatch binds one buffer both read-only and read-write).
    pub(super) dummies: HashMap<&'static str, wgpu::Buffer>,
    pub features: Features,
    pub(super) passes: HashMap<&'static str, CompiledPass>,
    pub(super) groups: HashMap<String, wgpu::BindGroup>,
    /// Bytes of the buffers each bind group binds (the bench's traffic count).
    pub(super) group_bytes: HashMap<String, u64>,
    /// ids[k] = caller's index of the particle in slot k (valid after `read_order`).
    pub(super) order: Vec<u32>,
    /// The reordered fields this engine has, with their words per particle.
    pub(super) reordered: Vec<(&'static str, u32)>,
    /// How the candidates are stored between sorts (resolved from `neighbours.mode` and the adapter).
    pub(super) nbr_layout: NbrLayout,
    /// Mappable staging buffers of the readbacks, reused (host-visible memory, not in the plan).
    pub(super) staging: std::sync::Mutex<Vec<wgpu::Buffer>>,
}

/// Region of interest of a particle set in base cells: its bounding box grown by [`ROI_GROWTH`] times its size
/// on each side (at least one base cell), clamped to +-[`CELL_CLAMP_I`].
fn roi_cells(pos: &[[f32; 3]], cell: f64) -> ([i32; 3], [i32; 3]) {
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in pos {
        for k in 0..3 {
            let x = p[k] as f64;
            if x.is_finite() {
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let mut a = [0i32; 3];
    let mut b = [0i32; 3];
    for k in 0..3 {
        if lo[k] > hi[k] {
            lo[k] = 0.0;
            hi[k] = 0.0;
        }
        let size = (hi[k] - lo[k]).max(cell);
        let to_cell = |x: f64| {
            (x / cell)
                .floor()
                .clamp(-CELL_CLAMP_I as f64, CELL_CLAMP_I as f64) as i32
        };
        a[k] = to_cell(lo[k] - ROI_GROWTH * size);
        b[k] = to_cell(hi[k] + ROI_GROWTH * size);
    }
    (a, b)
}

/// Growth of the search's region of interest around the initial particles, times their extent on each side (the
/// simulation's own region of interest uses the same factor, [`crate::sim::REGION_GROWTH`]).
pub const ROI_GROWTH: f64 = 2.0;

impl Engine {
    /// Uploads particles (positions in m, volumes in m^3) for the operators alone (unit density, mass = volume,
    /// one default material) and compiles every pass.
    pub fn new(
        ctx: Arc<GpuContext>,
        cfg: &OperatorConfig,
        pos: &[[f32; 3]],
        vol: &[f32],
    ) -> Result<Self, GpuError> {
        assert_eq!(pos.len(), vol.len());
        let state = ParticleState {
            pos: pos.to_vec(),
            vel: vec![[0.0; 3]; pos.len()],
            mass: vol.to_vec(),
            rho: vec![1.0; pos.len()],
            pword: vec![0; pos.len()],
            heat: Vec::new(),
        };
        let material = GpuMaterial::unit();
        Self::with_state(
            ctx,
            cfg,
            &PhysicsConfig::default(),
            Features {
                mechanics: false,
                clamped: false,
                ..Features::default()
            },
            &state,
            &[material],
        )
    }

    /// Uploads a full particle state and the materials, and compiles every pass with `features`.
    pub fn with_state(
        ctx: Arc<GpuContext>,
        cfg: &OperatorConfig,
        physics: &PhysicsConfig,
        features: Features,
        state: &ParticleState,
        materials: &[GpuMaterial],
    ) -> Result<Self, GpuError> {
        let n = state.pos.len();
        assert!(
            state.vel.len() == n
                && state.mass.len() == n
                && state.rho.len() == n
                && state.pword.len() == n,
            "particle state arrays must have equal lengths"
        );
        let vol: Vec<f32> = state
            .mass
            .iter()
            .zip(&state.rho)
            .map(|(m, r)| m / r)
            .collect();
        let mean_volume = vol.iter().map(|v| *v as f64).sum::<f64>() / n.max(1) as f64;
        let mut cfg = *cfg;
        cfg.binding_limit = ctx.binding_limit();
        let cfg = &cfg;
        let mut params = cfg.gpu_params_with(n, physics, materials.len() as u32);
        let layout = cfg.nbr_layout(n, mean_volume);
        params.nbr_words = layout.words();
        let (lo, hi) = roi_cells(&state.pos, cfg.base_cell());
        (params.roi_lo_x, params.roi_lo_y, params.roi_lo_z) = (lo[0], lo[1], lo[2]);
        (params.roi_hi_x, params.roi_hi_y, params.roi_hi_z) = (hi[0], hi[1], hi[2]);
        let device = &ctx.device;
        assert_eq!(
            features.thermal_contacts,
            !physics.contact_table.is_empty(),
            "thermal contacts need both `Features::thermal_contacts` and the physics' contact table"
        );
        assert_eq!(
            features.separation,
            !physics.contact_mech.is_empty(),
            "separating contacts need both `Features::separation` and the physics' mechanics table"
        );
        let n_bodies = physics.n_bodies() as usize;
        let plan = buffer_plan(cfg, &features, n, mean_volume, materials.len(), n_bodies);
        for b in &plan {
            ctx.check_buffer(b.name, b.bytes).map_err(|e| match e {
                GpuError::BufferTooLarge {
                    needed_mib,
                    limit_mib,
                    ..
                } if b.name == "nbr" && layout.is_list() => GpuError::ListTooLarge {
                    needed_mib,
                    limit_mib,
                },
                other => other,
            })?;
        }
        let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let mut bufs = HashMap::new();
        for b in &plan {
            let buf = if b.name == "grid_args" {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("sph.grid_args"),
                    size: b.bytes,
                    usage: usage | wgpu::BufferUsages::INDIRECT,
                    mapped_at_creation: false,
                })
            } else {
                storage_buffer(device, b.name, b.bytes)
            };
            bufs.insert(b.name, buf);
        }
        let run_bytes = plan_bytes(&plan);
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sph.params"),
            contents: &params.to_bytes(),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        // The plan's status, step and materials buffers start with their contents.
        q_init(&ctx, &bufs["step"], bytemuck::bytes_of(&GpuStep::default()));
        q_init(&ctx, &bufs["materials"], bytemuck::cast_slice(materials));
        if let Some(b) = bufs.get("contact") {
            q_init(&ctx, b, bytemuck::cast_slice(&physics.contact_table));
        }
        if let Some(b) = bufs.get("contact_mech") {
            q_init(&ctx, b, bytemuck::cast_slice(&physics.contact_mech));
        }
        let dummies = OPTIONAL
            .iter()
            .copied()
            .chain(crate::physics::buffers().map(|b| b.name))
            .map(|name| (name, storage_buffer(device, "dummy", DUMMY_BYTES)))
            .collect();
        // The totals reduction is f64 WGSL: compiled only where the adapter has SHADER_F64.
        let passes: HashMap<&'static str, CompiledPass> = all_passes()
            .filter(|d| d.name != "totals" || ctx.summary.f64)
            .map(|d| {
                let mut constants = pass_constants(d.name, &features);
                if d.neighbours {
                    constants.push(("NBR_LIST", if layout.is_list() { 1.0 } else { 0.0 }));
                    constants.push(("SYMMETRY", if cfg.symmetry.is_empty() { 0.0 } else { 1.0 }));
                }
                (d.name, CompiledPass::new(device, d, &constants))
            })
            .collect();
        let reordered = REORDERED
            .iter()
            .filter(|(name, _)| bufs.contains_key(name))
            .copied()
            .collect();
        let mut eng = Self {
            ctx: ctx.clone(),
            cfg: *cfg,
            params,
            n,
            bufs,
            run_bytes,
            uniform,
            dummies,
            features,
            passes,
            groups: HashMap::new(),
            group_bytes: HashMap::new(),
            order: (0..n as u32).collect(),
            reordered,
            nbr_layout: layout,
            staging: std::sync::Mutex::new(Vec::new()),
            totals_bodies: usize::MAX,
        };
        eng.build_groups(GROUPS);
        eng.build_groups(&crate::physics::groups().copied().collect::<Vec<_>>());
        if eng.passes.contains_key("totals") {
            eng.build_groups(&[("totals", "totals", &[])]);
        }
        let pos4: Vec<[f32; 4]> = state.pos.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let vel4: Vec<[f32; 4]> = state.vel.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let q = &eng.ctx.queue;
        q.write_buffer(&eng.bufs["pos"], 0, bytemuck::cast_slice(&pos4));
        q.write_buffer(&eng.bufs["vel"], 0, bytemuck::cast_slice(&vel4));
        q.write_buffer(&eng.bufs["vol"], 0, bytemuck::cast_slice(&vol));
        q.write_buffer(&eng.bufs["mass"], 0, bytemuck::cast_slice(&state.mass));
        q.write_buffer(&eng.bufs["rho"], 0, bytemuck::cast_slice(&state.rho));
        q.write_buffer(&eng.bufs["pword"], 0, bytemuck::cast_slice(&state.pword));
        if let Some(b) = eng.bufs.get("heat") {
            // Heat record (H_c, Kahan remainder, absorbed, first solidification time = -1: never).
            let heat: Vec<[f32; 4]> = (0..n)
                .map(|i| [state.heat.get(i).copied().unwrap_or(0.0), 0.0, 0.0, -1.0])
                .collect();
            q.write_buffer(b, 0, bytemuck::cast_slice(&heat));
        }
        if let Some(b) = eng.bufs.get("refpos") {
            // Reference configuration of the hourglass restraint: the initial positions, F = I.
            q.write_buffer(b, 0, bytemuck::cast_slice(&pos4));
            let ident: Vec<[f32; 12]> =
                vec![[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]; n];
            q.write_buffer(&eng.bufs["defgrad"], 0, bytemuck::cast_slice(&ident));
        }
        let ids: Vec<u32> = (0..n as u32).collect();
        q.write_buffer(&eng.bufs["ids"], 0, bytemuck::cast_slice(&ids));
        // Grid header: empty bounds (min = all ones, max = 0), no sorts yet.
        let mut header = vec![0u32; GRID_HEADER_WORDS as usize];
        header[..3].fill(u32::MAX);
        let maxd = eng.ctx.max_groups_per_dim();
        let pp = groups_for(n as u32, maxd);
        let cg = groups_for(eng.params.n_buckets - 1, maxd);
        let bl = split_groups(eng.params.n_blocks, maxd);
        header[G_ARGS..G_ARGS + 12]
            .copy_from_slice(&[pp.0, pp.1, 1, cg.0, cg.1, 1, bl.0, bl.1, 1, 1, 1, 1]);
        q.write_buffer(&eng.bufs["cells"], 0, bytemuck::cast_slice(&header));
        eng.reset_status();
        // Scopes pop in reverse order of pushing.
        let validation = pollster::block_on(scope.pop());
        if let Some(err) = pollster::block_on(oom.pop()) {
            return Err(GpuError::OutOfMemory {
                needed_mib: run_bytes as f64 / 1048576.0,
                message: err.to_string(),
            });
        }
        if let Some(err) = validation {
            return Err(GpuError::Validation {
                context: "engine setup".into(),
                message: err.to_string(),
            });
        }
        Ok(eng)
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Total bytes of the run's GPU buffers, summed over the buffers as wgpu allocated them (operator scratch of
    /// the tests and diagnostics excluded, the dummies of absent physics too: 256 bytes each).
    pub fn memory_bytes(&self) -> u64 {
        self.bufs
            .iter()
            .filter(|(name, _)| !is_scratch(name))
            .map(|(_, b)| b.size())
            .sum()
    }

    /// The bytes the plan of this engine's scene gave before allocation ([`buffer_plan`]).
    pub fn planned_bytes(&self) -> u64 {
        self.run_bytes
    }

    /// Whether the engine has a buffer of this name (optional physics, operator scratch).
    pub fn has_buffer(&self, name: &str) -> bool {
        self.bufs.contains_key(name)
    }

    /// The buffer bound for a WGSL binding name: the uniform block, a buffer of the engine, or the dummy for
    /// optional physics the scene does not have.
    pub(super) fn resolve(&self, name: &str) -> &wgpu::Buffer {
        if name == "P" {
            return &self.uniform;
        }
        match self.bufs.get(name) {
            Some(b) => b,
            None if is_optional(name) => &self.dummies[name],
            None => panic!("no buffer named `{name}`"),
        }
    }

    /// The buffers that hold the run's state (all but the operator scratch), in no order.
    pub(super) fn state_buffer_names(&self) -> impl Iterator<Item = &&'static str> {
        self.bufs.keys().filter(|n| !is_scratch(n))
    }

    pub(super) fn dispatch(
        &self,
        cpass: &mut wgpu::ComputePass<'_>,
        pass: &str,
        entry: &str,
        group: &str,
        groups: (u32, u32),
    ) {
        cpass.push_debug_group(&format!("{pass}.{entry}"));
        cpass.set_pipeline(self.passes[pass].pipeline(entry));
        cpass.set_bind_group(0, &self.groups[&group_key(group, entry)], &[]);
        cpass.dispatch_workgroups(groups.0, groups.1, 1);
        cpass.pop_debug_group();
    }

    pub(super) fn per_particle(&self) -> (u32, u32) {
        groups_for(self.n as u32, self.ctx.max_groups_per_dim())
    }

    /// Encodes one stage into `enc`.
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, stage: Stage) {
        self.encode_timed(enc, stage, None);
    }

    /// [`Self::encode`], the stage's compute pass writing GPU timestamps at its beginning and end when asked.
    pub(super) fn encode_timed(
        &self,
        enc: &mut wgpu::CommandEncoder,
        stage: Stage,
        timestamps: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) {
        // A timed stage always opens its pass (possibly empty), so that both of its timestamps are written.
        let list = if self.n == 0 {
            Vec::new()
        } else {
            self.dispatches(stage)
        };
        if list.is_empty() && timestamps.is_none() {
            return;
        }
        let pp = self.per_particle();
        let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(&format!("sph.{stage:?}")),
            timestamp_writes: timestamps,
        });
        let ind = |c: &mut wgpu::ComputePass<'_>, pass: &str, entry: &str, group: &str, at: u64| {
            c.set_pipeline(self.passes[pass].pipeline(entry));
            c.set_bind_group(0, &self.groups[&group_key(group, entry)], &[]);
            c.dispatch_workgroups_indirect(&self.bufs["grid_args"], at);
        };
        for d in list {
            match d.size {
                Size::Particles => self.dispatch(&mut c, d.pass, d.entry, d.group, pp),
                Size::One => self.dispatch(&mut c, d.pass, d.entry, d.group, (1, 1)),
                Size::Indirect(at) => ind(&mut c, d.pass, d.entry, d.group, at),
                Size::Reorder => {
                    for (field, words) in &self.reordered {
                        let (gather, back) = reorder_entries(*words);
                        let g = format!("reorder_{field}");
                        ind(&mut c, d.pass, gather, &g, ARG_PARTICLES);
                        let g = format!("copy_{field}");
                        ind(&mut c, d.pass, back, &g, ARG_PARTICLES);
                    }
                }
            }
        }
    }

    /// The dispatches of a stage for this engine's physics ([`stage_dispatches`]).
    pub fn dispatches(&self, stage: Stage) -> Vec<Dispatch> {
        stage_dispatches(stage, &self.features)
    }

    /// Encodes and submits stages, waiting for completion.
    pub fn run(&mut self, stages: &[Stage]) -> Result<(), GpuError> {
        self.run_repeated(stages, 1)
    }

    /// Neighbour search (rebuilds the cell list, reorders the particles) and correction.
    pub fn search_and_correct(&mut self) -> Result<(), GpuError> {
        self.run(&[Stage::Search, Stage::Correction])
    }

    /// Clears the report slots of the status word (all but [`status_slot::TIGHT`], which the GPU keeps).
    pub fn reset_status(&self) {
        let mut zeros = [0u32; status_slot::TIGHT];
        zeros[status_slot::BAD_ID] = u32::MAX;
        zeros[status_slot::DT_CAND] = f32::MAX.to_bits();
        self.ctx
            .queue
            .write_buffer(&self.bufs["status"], 0, bytemuck::cast_slice(&zeros));
    }

    /// Reads the status word (and leaves it as it is).
    pub fn read_status(&self) -> Result<Status, GpuError> {
        let w: Vec<u32> = self.read_raw(&self.bufs["status"], status_slot::SLOTS * 4)?;
        Ok(Status::from_words(&w))
    }

    pub(super) fn read_raw<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        bytes: usize,
    ) -> Result<Vec<T>, GpuError> {
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let dev = &self.ctx.device;
        // A staging buffer of the pool that is large enough, else a new one of the next power of two.
        let staging = {
            let mut pool = self.staging.lock().unwrap_or_else(|p| p.into_inner());
            match pool.iter().position(|b| b.size() >= bytes as u64) {
                Some(k) => pool.swap_remove(k),
                None => dev.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("sph.readback"),
                    size: (bytes as u64).next_power_of_two().max(256),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
            }
        };
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("sph.readback"),
        });
        enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes as u64);
        self.ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        dev.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let out = bytemuck::cast_slice::<u8, T>(&view[..bytes]).to_vec();
        drop(view);
        staging.unmap();
        let mut pool = self.staging.lock().unwrap_or_else(|p| p.into_inner());
        pool.push(staging);
        if pool.len() > STAGING_POOL {
            // Keep the largest: they serve every smaller readback.
            pool.sort_by_key(|b| std::cmp::Reverse(b.size()));
            pool.truncate(STAGING_POOL);
        }
        Ok(out)
    }

    /// Reads the time-step record.
    pub fn read_step(&self) -> Result<GpuStep, GpuError> {
        let v: Vec<GpuStep> = self.read_raw(&self.bufs["step"], std::mem::size_of::<GpuStep>())?;
        Ok(v[0])
    }

    /// Re-references the hourglass restraint (WGSL `reference_reset`): X := x and F := I for every particle at
    /// once (a coherent reset, so the pair residuals measure the non-affine motion since now), and every solid gets
    /// its reference ([`pword::REFERENCED`]): material that froze since the last reset joins the restraint.
    pub fn reset_reference(&self) {
        if !self.bufs.contains_key("refpos") || self.n == 0 {
            return;
        }
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.reset_reference"),
            });
        {
            let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sph.reset_reference"),
                timestamp_writes: None,
            });
            let pp = self.per_particle();
            self.dispatch(&mut c, "hourglass", "reference_reset", "hourglass", pp);
            self.dispatch(&mut c, "hourglass", "reference_mark", "hourglass", pp);
        }
        self.ctx.queue.submit([enc.finish()]);
    }

    /// Zeroes the named buffers that exist.
    pub fn clear_buffers(&self, names: &[&str]) {
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.clear"),
            });
        for name in names {
            if let Some(b) = self.bufs.get(*name) {
                enc.clear_buffer(b, 0, None);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
    }

    /// Overwrites the time-step record (tests and restarts).
    pub fn write_step(&self, st: &GpuStep) {
        self.ctx
            .queue
            .write_buffer(&self.bufs["step"], 0, bytemuck::bytes_of(st));
    }

    /// Overwrites a named buffer with raw f32 words in slot order (tests that drive a single pass).
    pub fn write_f32(&self, name: &str, data: &[f32]) {
        self.ctx
            .queue
            .write_buffer(&self.bufs[name], 0, bytemuck::cast_slice(data));
    }

    /// Sets the host's next stop time (an output or the end), s.
    pub fn set_stop_time(&self, t_stop: f64) -> Result<(), GpuError> {
        let mut st = self.read_step()?;
        st.t_stop = t_stop as f32;
        let remaining = st.t_stop as f64 - st.time();
        st.dt = stop_step(remaining, st.dt_cfl as f64, st.t_stop as f64) as f32;
        self.ctx
            .queue
            .write_buffer(&self.bufs["step"], 0, bytemuck::bytes_of(&st));
        Ok(())
    }

    /// Encodes `count` copies of `stages` into one submission (no host round trip), then waits.
    pub fn run_repeated(&mut self, stages: &[Stage], count: usize) -> Result<(), GpuError> {
        if stages.iter().any(|s| {
            matches!(
                s,
                Stage::GradScalar
                    | Stage::GradVector
                    | Stage::AdjointVector
                    | Stage::AdjointTensor
                    | Stage::CorrectionDiagnostics
            )
        }) {
            self.ensure_scratch();
        }
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.steps"),
            });
        for _ in 0..count {
            for s in stages {
                self.encode(&mut enc, *s);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        if stages.contains(&Stage::Search) || stages.contains(&Stage::Neighbours) {
            self.order = self.read_u32("ids", self.n)?;
        }
        Ok(())
    }

    /// Sets what the GPU totals need besides the particle state: the region of interest (particles outside it are
    /// counted), m, and which bodies are droplets (by body id). Scenes with more than [`TOTALS_MAX_BODIES`] bodies
    /// keep their totals on the host ([`Self::gpu_totals`] returns `None`).
    pub fn set_totals_config(&mut self, lo: [f64; 3], hi: [f64; 3], droplet: &[bool]) {
        self.totals_bodies = droplet.len();
        let mut cfg = vec![[0.0f32; 4]; 2 + TOTALS_MAX_BODIES];
        for k in 0..3 {
            cfg[0][k] = lo[k] as f32;
            cfg[1][k] = hi[k] as f32;
        }
        for (b, d) in droplet.iter().take(TOTALS_MAX_BODIES).enumerate() {
            cfg[2 + b][0] = if *d { 1.0 } else { 0.0 };
        }
        self.ctx
            .queue
            .write_buffer(&self.bufs["totals_cfg"], 0, bytemuck::cast_slice(&cfg));
    }

    /// The conservation totals reduced on the GPU (`shaders/totals.wgsl`, slots [`totals_slot`]), deterministic
    /// for a given particle count; `None` where the adapter has no f64, the scene has neither mechanics nor heat,
    /// or more bodies than [`TOTALS_MAX_BODIES`] (the host then reduces a full readback).
    pub fn gpu_totals(&self) -> Result<Option<[f64; totals_slot::COUNT]>, GpuError> {
        let usable = self.passes.contains_key("totals")
            && (self.features.mechanics || self.features.heat)
            && self.totals_bodies <= TOTALS_MAX_BODIES
            && self.n > 0;
        if !usable {
            return Ok(None);
        }
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.totals"),
            });
        {
            let mut c = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sph.totals"),
                timestamp_writes: None,
            });
            let groups = totals_groups(self.n);
            self.dispatch(&mut c, "totals", "totals_partial", "totals", (groups, 1));
            self.dispatch(&mut c, "totals", "totals_final", "totals", (1, 1));
        }
        self.ctx.queue.submit([enc.finish()]);
        let v: Vec<f64> = self.read_raw(&self.bufs["totals"], 8 * totals_slot::COUNT)?;
        let mut out = [0.0; totals_slot::COUNT];
        out.copy_from_slice(&v);
        Ok(Some(out))
    }

    /// A per-particle field of `W` f32 words, in caller order.
    /// A buffer this scene does not have reads as zeros.
    pub fn field<const W: usize>(&self, name: &str) -> Result<Vec<[f32; W]>, GpuError> {
        if !self.bufs.contains_key(name) && is_optional(name) {
            return Ok(vec![[0.0; W]; self.n]);
        }
        let raw = self.read_f32(name, self.n * W)?;
        Ok(self.by_caller::<W>(&raw))
    }

    /// Reads `count` u32 words of a named buffer.
    pub fn read_u32(&self, name: &str, count: usize) -> Result<Vec<u32>, GpuError> {
        self.read_raw(&self.bufs[name], count * 4)
    }

    /// Reads `count` f32 words of a named buffer.
    pub fn read_f32(&self, name: &str, count: usize) -> Result<Vec<f32>, GpuError> {
        self.read_raw(&self.bufs[name], count * 4)
    }

    /// Slot order: order()[k] is the caller's index of the particle now in slot k.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Every storage buffer of the engine, raw, sorted by name: with the uniforms (fixed by the scene) this is the
    /// whole GPU state, so that [`Self::restore_buffers`] continues a run bit for bit (checkpoints).
    pub fn dump_buffers(&self) -> Result<Vec<(String, Vec<u8>)>, GpuError> {
        let mut names: Vec<&&'static str> = self.state_buffer_names().collect();
        names.sort();
        names
            .into_iter()
            .map(|name| {
                let buf = &self.bufs[*name];
                Ok((
                    name.to_string(),
                    self.read_raw::<u8>(buf, buf.size() as usize)?,
                ))
            })
            .collect()
    }

    /// Writes back buffers that [`Self::dump_buffers`] read from an engine of the same scene; every buffer must be
    /// there, each with its size (else the error names the first mismatch and nothing is written).
    pub fn restore_buffers(&mut self, data: &[(String, Vec<u8>)]) -> Result<(), String> {
        let held = self.state_buffer_names().count();
        if data.len() != held {
            return Err(format!(
                "{} GPU buffers saved, this scene has {held}",
                data.len()
            ));
        }
        for (name, bytes) in data {
            match self.bufs.get(name.as_str()).filter(|_| !is_scratch(name)) {
                None => return Err(format!("buffer `{name}` is not in this scene")),
                Some(b) if b.size() != bytes.len() as u64 => {
                    return Err(format!(
                        "buffer `{name}` holds {} B, this scene's {} B",
                        bytes.len(),
                        b.size()
                    ))
                }
                Some(_) => {}
            }
        }
        for (name, bytes) in data {
            self.ctx
                .queue
                .write_buffer(&self.bufs[name.as_str()], 0, bytes);
        }
        self.ctx.queue.submit([]);
        self.order = self
            .read_u32("ids", self.n)
            .map_err(|e| format!("reading the particle order back: {e}"))?;
        Ok(())
    }
}
