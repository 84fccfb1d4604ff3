//! The Monaghan (1992) artificial viscosity: a pair force in the mechanics step, after the force pass
//! (`shaders/viscosity_av.wgsl`, twin `src/reference/force.rs`), its power booked as heat by the kicks
//! (`shaders/integrate.wgsl`, energy.w; totals slot `ARTIFICIAL_VISCOSITY`).
//!
//! Scene keys (`[mechanics]`): `av_alpha`, `av_beta` (on when either is > 0), `av_compression_only`, `av_switch`
//! (the Balsara switch, bit [`BALSARA`] of the model's switch) and `av_eta2`. Its coefficients travel in the
//! uniform block (`av_alpha`, `av_beta`, `av_eta2`, flag `PARAM_AV_COMPRESSION_ONLY`).

use super::{BufferDef, EnergySlot, Key, Model, ON};
use crate::gpu::config::{Features, PhysicsConfig};
use crate::gpu::layout::{GpuParams, PARAM_AV_COMPRESSION_ONLY};
use crate::gpu::passes::PassDef;
use crate::gpu::stages::{Dispatch, Size, Stage};
use crate::scene::validate::{non_negative, positive};
use crate::scene::{Scene, SceneError};

/// Bit of the model's switch: the Balsara (1995) switch scales the force (WGSL `AV_SWITCH`).
pub const BALSARA: u32 = 2;

/// The registry's entry.
pub const MODEL: Model = Model {
    name: "artificial_viscosity",
    section: "mechanics",
    keys: &[
        Key {
            name: "av_alpha",
            doc: "coefficient alpha (linear term), >= 0; default 0 (off)",
        },
        Key {
            name: "av_beta",
            doc: "coefficient beta (quadratic term), >= 0; default 0",
        },
        Key {
            name: "av_compression_only",
            doc: "only approaching pairs (v_ij . x_ij < 0); default true",
        },
        Key {
            name: "av_switch",
            doc: "the Balsara (1995) switch; default false",
        },
        Key {
            name: "av_eta2",
            doc: "singularity guard eta^2 of mu_ij, > 0; default 0.01",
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
    non_negative("mechanics.av_alpha", m.av_alpha)?;
    non_negative("mechanics.av_beta", m.av_beta)?;
    positive("mechanics.av_eta2", m.av_eta2)
}

fn switch(scene: &Scene, _: &Features) -> u32 {
    let m = &scene.mechanics;
    if m.av_alpha > 0.0 || m.av_beta > 0.0 {
        on(m.av_switch)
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
    if m.av_compression_only {
        p.flags |= PARAM_AV_COMPRESSION_ONLY;
    }
    p.av_alpha = m.av_alpha as f32;
    p.av_beta = m.av_beta as f32;
    p.av_eta2 = m.av_eta2 as f32;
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
    vec![("av_alpha", scene.mechanics.av_alpha.to_string())]
}
