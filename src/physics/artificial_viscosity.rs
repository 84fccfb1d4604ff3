//! The Monaghan (1992) artificial viscosity: a pair force in the mechanics step, after the force pass
//! (`shaders/viscosity_av.wgsl`, twin `src/reference/force.rs`), its power booked as heat by the kicks
//! (`shaders/integrate.wgsl`, energy.w; totals slot `ARTIFICIAL_VISCOSITY`).
//!
//! Scene keys (`[mechanics]`): `av_alpha`, `av_beta` (on when either is > 0), `av_compression_only`, `av_switch`
//! (the Balsara switch, bit [`BALSARA`] of the model's switch) and `av_eta2`. Its coefficients travel in the
//! uniform block (`av_alpha`, `av_beta`, `av_eta2`, flag [`COMPRESSION_ONLY_FLAG`]).

use super::hooks::{Dispatch, PassDef, Size, Stage};
use super::{BufferDef, EnergySlot, Key, Model, Rule, Uniform, UniformValue, Value, Values, ON};

/// Bit of the model's switch: the Balsara (1995) switch scales the force (WGSL `AV_SWITCH`).
pub const BALSARA: u32 = 2;

/// Bit of the uniform block's `flags`: the force acts on approaching pairs only (WGSL
/// `PARAM_AV_COMPRESSION_ONLY`, `shaders/common/common.wgsl`).
pub const COMPRESSION_ONLY_FLAG: u32 = 1;

/// Its keys under `[mechanics]`.
pub const ALPHA: &str = "av_alpha";
pub const BETA: &str = "av_beta";
pub const COMPRESSION_ONLY: &str = "av_compression_only";
pub const SWITCH: &str = "av_switch";
pub const ETA2: &str = "av_eta2";

/// Coefficient alpha (`mechanics.av_alpha`), from the values of `[mechanics]`.
pub fn alpha(v: &Values) -> f64 {
    v.f64(&MODEL, ALPHA)
}

/// Coefficient beta (`mechanics.av_beta`).
pub fn beta(v: &Values) -> f64 {
    v.f64(&MODEL, BETA)
}

/// Only approaching pairs (`mechanics.av_compression_only`).
pub fn compression_only(v: &Values) -> bool {
    v.bool(&MODEL, COMPRESSION_ONLY)
}

/// The Balsara switch (`mechanics.av_switch`).
pub fn balsara(v: &Values) -> bool {
    v.bool(&MODEL, SWITCH)
}

/// The singularity guard eta^2 (`mechanics.av_eta2`).
pub fn eta2(v: &Values) -> f64 {
    v.f64(&MODEL, ETA2)
}

/// `v` with coefficients `alpha` and `beta`.
pub fn with_coefficients(v: Values, alpha: f64, beta: f64) -> Values {
    v.with(&MODEL, ALPHA, Value::F64(alpha))
        .with(&MODEL, BETA, Value::F64(beta))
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
            rule: Rule::NonNegative,
        },
        Key {
            name: BETA,
            doc: "coefficient beta (quadratic term), dimensionless, >= 0; default 0",
            default: Value::F64(0.0),
            rule: Rule::NonNegative,
        },
        Key {
            name: COMPRESSION_ONLY,
            doc: "only approaching pairs (v_ij . x_ij < 0); default true",
            default: Value::Bool(true),
            rule: Rule::Any,
        },
        Key {
            name: SWITCH,
            doc: "the Balsara (1995) switch: scale the force by |div v| / (|div v| + |curl v|), so it acts in \
                  compression and fades in shear; default false",
            default: Value::Bool(false),
            rule: Rule::Any,
        },
        Key {
            name: ETA2,
            doc: "singularity guard eta^2 of mu_ij = h v_ij.x_ij / (r^2 + eta^2 h^2), dimensionless, > 0; \
                  default 0.01 (Monaghan 1992)",
            default: Value::F64(0.01),
            rule: Rule::Positive,
        },
    ],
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
        slot: "ARTIFICIAL_VISCOSITY",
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

fn switch(v: &Values) -> u32 {
    if alpha(v) > 0.0 || beta(v) > 0.0 {
        on(balsara(v))
    } else {
        0
    }
}

fn constants(name: &str, switch: u32) -> Vec<(&'static str, f64)> {
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    match name {
        "viscosity_av" => vec![("AV_SWITCH", b(switch & BALSARA != 0))],
        "integrate" => vec![("HAS_AV", b(switch & ON != 0))],
        _ => vec![],
    }
}

fn uniforms(v: &Values) -> Vec<Uniform> {
    let f32 = |member, value: f64| Uniform {
        member,
        value: UniformValue::F32(value as f32),
    };
    let mut u = vec![
        f32("av_alpha", alpha(v)),
        f32("av_beta", beta(v)),
        f32("av_eta2", eta2(v)),
    ];
    if compression_only(v) {
        u.push(Uniform {
            member: "flags",
            value: UniformValue::Bits(COMPRESSION_ONLY_FLAG),
        });
    }
    u
}

fn dispatches(stage: Stage, switch: u32) -> Vec<Dispatch> {
    match stage {
        Stage::Force => vec![Dispatch {
            pass: "viscosity_av",
            entry: "viscosity_av",
            group: "viscosity_av",
            size: Size::Particles,
            reason: if switch & BALSARA != 0 {
                "m a += F_av (alpha {av_alpha}, Balsara switch)"
            } else {
                "m a += F_av (alpha {av_alpha})"
            },
        }],
        _ => vec![],
    }
}

fn reason_values(v: &Values) -> Vec<(&'static str, String)> {
    vec![("av_alpha", alpha(v).to_string())]
}
