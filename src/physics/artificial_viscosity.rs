//! The Monaghan (1992) artificial viscosity: a pair force in the mechanics step, after the force pass
//! (`shaders/viscosity_av.wgsl`, twin `src/reference/force.rs`), its power booked as heat by the kicks
//! (`shaders/integrate.wgsl`, energy.w; totals slot `ARTIFICIAL_VISCOSITY`).
//!
//! Scene keys (`[mechanics]`): `av_alpha`, `av_beta` (on when either is > 0), `av_compression_only`, `av_switch`
//! (the Balsara switch, bit [`BALSARA`] of the model's switch) and `av_eta2`. Its coefficients travel in the
//! uniform block (`av_alpha`, `av_beta`, `av_eta2`, flag `PARAM_AV_COMPRESSION_ONLY`).

use super::{BufferDef, EnergySlot, Key, Model, Value, ON};
use crate::gpu::config::{Features, PhysicsConfig};
use crate::gpu::layout::{GpuParams, PARAM_AV_COMPRESSION_ONLY};
use crate::gpu::passes::PassDef;
use crate::gpu::stages::{Dispatch, Size, Stage};
use crate::scene::validate::{non_negative, positive};
use crate::scene::{Mechanics, Scene, SceneError};

/// Bit of the model's switch: the Balsara (1995) switch scales the force (WGSL `AV_SWITCH`).
pub const BALSARA: u32 = 2;

/// Its keys under `[mechanics]`.
pub const ALPHA: &str = "av_alpha";
pub const BETA: &str = "av_beta";
pub const COMPRESSION_ONLY: &str = "av_compression_only";
pub const SWITCH: &str = "av_switch";
pub const ETA2: &str = "av_eta2";

/// Coefficient alpha (`mechanics.av_alpha`).
pub fn alpha(m: &Mechanics) -> f64 {
    m.models.f64(&MODEL, ALPHA)
}

/// Coefficient beta (`mechanics.av_beta`).
pub fn beta(m: &Mechanics) -> f64 {
    m.models.f64(&MODEL, BETA)
}

/// Only approaching pairs (`mechanics.av_compression_only`).
pub fn compression_only(m: &Mechanics) -> bool {
    m.models.bool(&MODEL, COMPRESSION_ONLY)
}

/// The Balsara switch (`mechanics.av_switch`).
pub fn balsara(m: &Mechanics) -> bool {
    m.models.bool(&MODEL, SWITCH)
}

/// The singularity guard eta^2 (`mechanics.av_eta2`).
pub fn eta2(m: &Mechanics) -> f64 {
    m.models.f64(&MODEL, ETA2)
}

/// `m` with coefficients `alpha` and `beta`.
pub fn with_coefficients(m: Mechanics, alpha: f64, beta: f64) -> Mechanics {
    let models =
        m.models
            .with(&MODEL, ALPHA, Value::F64(alpha))
            .with(&MODEL, BETA, Value::F64(beta));
    Mechanics { models, ..m }
}

/// The registry's entry.
pub const MODEL: Model = Model {
    name: "artificial_viscosity",
    section: "mechanics",
    keys: &[
        Key {
            name: ALPHA,
            doc: "coefficient alpha (linear term), dimensionless, >= 0; default 0 (off)",
            default: Value::F64(0.0),
        },
        Key {
            name: BETA,
            doc: "coefficient beta (quadratic term), dimensionless, >= 0; default 0",
            default: Value::F64(0.0),
        },
        Key {
            name: COMPRESSION_ONLY,
            doc: "only approaching pairs (v_ij . x_ij < 0); default true",
            default: Value::Bool(true),
        },
        Key {
            name: SWITCH,
            doc: "the Balsara (1995) switch: scale the force by |div v| / (|div v| + |curl v|), so it acts in \
                  compression and fades in shear; default false",
            default: Value::Bool(false),
        },
        Key {
            name: ETA2,
            doc: "singularity guard eta^2 of mu_ij = h v_ij.x_ij / (r^2 + eta^2 h^2), dimensionless, > 0; \
                  default 0.01 (Monaghan 1992)",
            default: Value::F64(0.01),
        },
    ],
    validate,
    switch,
    passes: &[PassDef {
        name: "viscosity_av",
        source: include_str!("../../shaders/viscosity_av.wgsl"),
        entries: &["viscosity_av"],
        neighbours: true,
    }],
    groups: &[("viscosity_av", "viscosity_av", &[])],
    buffers: &[BufferDef {
        name: "f_av",
        bytes_per_particle: 16,
        group: "artificial viscosity",
    }],
    constants,
    uniforms,
    dispatches,
    reason_values,
    energy: &[EnergySlot {
        slot: crate::gpu::plan::totals_slot::ARTIFICIAL_VISCOSITY,
        name: "artificial_viscosity",
        column: "artificial_viscosity_J",
        fraction_column: "dissipation_av_frac",
    }],
    twin: "src/reference/force.rs",
};

/// The switch for the given options: [`ON`], with [`BALSARA`] when `balsara`.
pub const fn on(balsara: bool) -> u32 {
    if balsara {
        ON | BALSARA
    } else {
        ON
    }
}

fn validate(scene: &Scene) -> Result<(), SceneError> {
    let m = &scene.mechanics;
    non_negative("mechanics.av_alpha", alpha(m))?;
    non_negative("mechanics.av_beta", beta(m))?;
    positive("mechanics.av_eta2", eta2(m))
}

fn switch(scene: &Scene, _: &Features) -> u32 {
    let m = &scene.mechanics;
    if alpha(m) > 0.0 || beta(m) > 0.0 {
        on(balsara(m))
    } else {
        0
    }
}

fn constants(name: &str, f: &Features) -> Vec<(&'static str, f64)> {
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    let s = f.models.get(&MODEL);
    match name {
        "viscosity_av" => vec![("AV_SWITCH", b(s & BALSARA != 0))],
        "integrate" => vec![("HAS_AV", b(s & ON != 0))],
        _ => vec![],
    }
}

fn uniforms(ph: &PhysicsConfig, p: &mut GpuParams) {
    let m = &ph.mechanics;
    if compression_only(m) {
        p.flags |= PARAM_AV_COMPRESSION_ONLY;
    }
    p.av_alpha = alpha(m) as f32;
    p.av_beta = beta(m) as f32;
    p.av_eta2 = eta2(m) as f32;
}

fn dispatches(stage: Stage, f: &Features) -> Vec<Dispatch> {
    match stage {
        Stage::Force => vec![Dispatch {
            pass: "viscosity_av",
            entry: "viscosity_av",
            group: "viscosity_av",
            size: Size::Particles,
            reason: if f.models.get(&MODEL) & BALSARA != 0 {
                "m a += F_av (alpha {av_alpha}, Balsara switch)"
            } else {
                "m a += F_av (alpha {av_alpha})"
            },
        }],
        _ => vec![],
    }
}

fn reason_values(scene: &Scene) -> Vec<(&'static str, String)> {
    vec![("av_alpha", alpha(&scene.mechanics).to_string())]
}
