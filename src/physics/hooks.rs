//! What a model hands the engine, in the engine's own words: its WGSL files ([`PassDef`]) and its dispatches
//! ([`Dispatch`]) in the stages ([`Stage`]) of the initial evaluation and of a time step. The engine
//! ([`crate::gpu::stages`], [`crate::gpu::passes`]) uses the same types for its own passes and dispatches, so a
//! model's are scheduled, compiled, bound and printed like the engine's.

/// One WGSL file: a pass with one or more entry points sharing one bind-group layout. Its bindings are read from
/// the WGSL itself ([`crate::gpu::passes::bindings`]), so the shader is the one description of what a pass binds.
#[derive(Debug, Clone, Copy)]
pub struct PassDef {
    /// Pass name; equals the file stem under `shaders/` and the twin's module function names.
    pub name: &'static str,
    pub source: &'static str,
    pub entries: &'static [&'static str],
    /// Sums over neighbours: `shaders/common/neighbours.wgsl` is prepended.
    pub neighbours: bool,
}

/// Per-pass encoding: which passes run, for the benchmark's per-pass timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sort into cell order and rebuild the candidate masks, always.
    Search,
    /// The same, when a particle may have moved half the skin since the last sort (decided on the GPU).
    Neighbours,
    Correction,
    /// The correction and, in its neighbour loop, L = G v_h into `velgrad` and, with
    /// [`fused_heat`](crate::gpu::config::Features::fused_heat), (T, G T) into `tgrad` (the temperature pass first).
    CorrectionGradients,
    /// The correction, also writing the condition numbers and T (operator scratch).
    CorrectionDiagnostics,
    GradScalar,
    GradVector,
    AdjointVector,
    AdjointTensor,
    /// v_h = v + dt/2 a.
    Kick1,
    /// L = G v_h into `velgrad`.
    VelocityGradient,
    MaterialHalf1,
    /// x += dt v_h.
    Drift,
    MaterialHalf2,
    /// m a = A sigma + m b, and L = G v_h with the force's own weights into `velgrad` (with
    /// [`fused_heat`](crate::gpu::config::Features::fused_heat) also the conduction rate).
    Force,
    /// The second kick's stress power, dt/2 V sigma:L, with the force's L.
    MaterialBook,
    /// v = v_h + dt/2 a, dt candidate.
    Kick2,
    StepAdvance,
    /// (G rho) into `rho_grad`, then the density-diffusion rate and its application with dt.
    DensityDiffusion,
    /// Particle-shifting displacement of the melt, applied by the next drift.
    Shift,
    /// Conduction and phase change: T from H, (G T), the conduction rate, H += dt rate / m and the phase switch
    /// (with [`fused_heat`](crate::gpu::config::Features::fused_heat) the step runs none of it: the correction and
    /// the force do the first three, [`Stage::HeatApply`] the rest).
    Heat,
    /// H += dt rate / m and the phase switch with the rate the previous step's force summed
    /// ([`fused_heat`](crate::gpu::config::Features::fused_heat); nothing otherwise).
    HeatApply,
    /// The separating contacts' field (phi, grad phi and, with heat, the area shares) at the step's positions, for
    /// both the contact heat and the contact force ([`separation`](crate::gpu::config::Features::separation);
    /// nothing otherwise).
    ContactField,
}

impl Stage {
    /// Every stage.
    pub const ALL: &[Stage] = &[
        Stage::Search,
        Stage::Neighbours,
        Stage::Correction,
        Stage::CorrectionGradients,
        Stage::CorrectionDiagnostics,
        Stage::GradScalar,
        Stage::GradVector,
        Stage::AdjointVector,
        Stage::AdjointTensor,
        Stage::Kick1,
        Stage::VelocityGradient,
        Stage::MaterialHalf1,
        Stage::Drift,
        Stage::MaterialHalf2,
        Stage::Force,
        Stage::MaterialBook,
        Stage::Kick2,
        Stage::StepAdvance,
        Stage::DensityDiffusion,
        Stage::Shift,
        Stage::Heat,
        Stage::HeatApply,
        Stage::ContactField,
    ];
}

/// How many workgroups a dispatch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    /// One thread per particle.
    Particles,
    /// A single workgroup.
    One,
    /// Indirect, from `grid_args` at this byte offset (written by `grid_plan`: zeros when the step does not sort).
    Indirect(u64),
    /// The reorder: a gather and a copy-back per reordered field, indirect over the particles.
    Reorder,
}

/// One dispatch of the schedule: a pass's entry point with a bind group, and why it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dispatch {
    pub pass: &'static str,
    pub entry: &'static str,
    pub group: &'static str,
    pub size: Size,
    /// Why a scene runs it, as `splat check` prints it. `{name}` stands for a value of the scene that
    /// [`crate::gpu::schedule`] fills in (the skin, a coefficient, the conduction form).
    pub reason: &'static str,
}
