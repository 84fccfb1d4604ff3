//! The structs shared with WGSL, declared once here: each Rust struct and its WGSL declaration come from the same
//! [`shared_struct!`] block, imported into `shaders/common/common.wgsl`; `tests/layout.rs` checks the layouts that
//! naga computes against the Rust ones.

use crate::physics::{Uniform, UniformValue};
use encase::ShaderType;

/// A scalar member type of a shared struct: its WGSL name, and how a model's [`UniformValue`] is written into it.
pub trait WgslScalar {
    const WGSL: &'static str;
    /// Writes `value` into the member; `None` when the value is not of the member's kind.
    fn assign(&mut self, value: UniformValue) -> Option<()>;
}

impl WgslScalar for f32 {
    const WGSL: &'static str = "f32";
    fn assign(&mut self, value: UniformValue) -> Option<()> {
        match value {
            UniformValue::F32(v) => *self = v,
            UniformValue::Bits(_) => return None,
        }
        Some(())
    }
}

impl WgslScalar for u32 {
    const WGSL: &'static str = "u32";
    fn assign(&mut self, value: UniformValue) -> Option<()> {
        match value {
            UniformValue::Bits(b) => *self |= b,
            UniformValue::F32(_) => return None,
        }
        Some(())
    }
}

impl WgslScalar for i32 {
    const WGSL: &'static str = "i32";
    fn assign(&mut self, _: UniformValue) -> Option<()> {
        None
    }
}

/// A struct shared with WGSL, declared once: the Rust struct as written, and its WGSL declaration
/// (`Self::wgsl`), which `src/gpu/passes.rs` puts where `shaders/common/common.wgsl` has
/// `// #import shared_structs`. Members are 4-byte scalars, so both sides lay them out in order, 4 bytes apart.
macro_rules! shared_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident as $wgsl:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty ),*
        }

        impl $name {
            /// The struct's name in WGSL.
            pub const WGSL_NAME: &'static str = stringify!($wgsl);
            /// Its members in order: name and WGSL type.
            pub const MEMBERS: &'static [(&'static str, &'static str)] =
                &[$((stringify!($field), <$ty as WgslScalar>::WGSL)),*];

            /// The WGSL declaration of the struct.
            pub fn wgsl() -> String {
                let mut s = format!("struct {} {{\n", Self::WGSL_NAME);
                for (name, ty) in Self::MEMBERS {
                    s.push_str(&format!("    {name}: {ty},\n"));
                }
                s.push_str("}\n");
                s
            }

            /// Writes a model's value into the member it names (a programming error, caught by every engine
            /// the tests build, when there is no such member or the value is not of its kind).
            pub fn set(&mut self, u: Uniform) {
                let done = match u.member {
                    $( stringify!($field) => WgslScalar::assign(&mut self.$field, u.value), )*
                    _ => None,
                };
                assert!(
                    done.is_some(),
                    "{}: no member `{}` that takes {:?}",
                    Self::WGSL_NAME,
                    u.member,
                    u.value
                );
            }

            /// The members' byte offsets in the Rust struct, in order.
            pub fn offsets() -> Vec<usize> {
                vec![$(std::mem::offset_of!($name, $field)),*]
            }
        }
    };
}

/// The WGSL declarations of every struct shared with the host, for `// #import shared_structs`.
pub fn shared_structs_wgsl() -> String {
    [GpuParams::wgsl(), GpuMaterial::wgsl(), GpuStep::wgsl()].join("\n")
}

shared_struct! {
/// Mirrors WGSL `Params`. Uniform block of every pass.
#[derive(Debug, Clone, Copy, ShaderType, PartialEq, bytemuck::Zeroable)]
pub struct GpuParams as Params {
    /// Particle count.
    pub n: u32,
    /// Entries of the cell-start scan: the grid's cell capacity + 1.
    pub n_buckets: u32,
    /// Largest neighbour count accepted, self excluded.
    pub max_nbr: u32,
    /// Kernel id, see [`crate::kernel::gpu_id`].
    pub kernel: u32,
    /// Smoothing length h, m.
    pub h: f32,
    /// 1 / base cell size, 1/m; the base cell is (2h + skin) / 2.
    pub inv_cell: f32,
    /// Square of the support radius, m^2.
    pub support2: f32,
    /// Condition-number threshold of the h-scaled correction matrix.
    pub cond_max: f32,
    /// Blocks of the bucket prefix sum (`SCAN_BLOCK` buckets each).
    pub n_blocks: u32,
    /// Entries of the materials buffer.
    pub n_materials: u32,
    /// `PARAM_*` bits (WGSL), set by the models ([`crate::physics::Model::uniforms`]): bit 0 = artificial
    /// viscosity on approaching pairs only ([`crate::physics::artificial_viscosity::COMPRESSION_ONLY_FLAG`]).
    pub flags: u32,
    /// u32 words per particle of the `nbr` buffer: candidate mask words, or list capacity + 1 (WGSL override `NBR_LIST`).
    pub nbr_words: u32,
    /// Body force per unit mass, m/s^2 (x, y, z).
    pub gravity_x: f32,
    pub gravity_y: f32,
    pub gravity_z: f32,
    /// Monaghan artificial viscosity alpha.
    pub av_alpha: f32,
    /// Monaghan artificial viscosity beta.
    pub av_beta: f32,
    /// Singularity guard eta^2.
    pub av_eta2: f32,
    /// Acoustic CFL constant.
    pub cfl_acoustic: f32,
    /// Force time-step constant.
    pub cfl_force: f32,
    /// Viscous time-step constant.
    pub cfl_viscous: f32,
    /// Largest dt growth factor per step.
    pub dt_growth: f32,
    /// Fixed dt (s) when > 0.
    pub dt_fixed: f32,
    /// Thermal time-step constant C_t: dt <= C_t rho c_p h^2 / lambda.
    pub cfl_thermal: f32,
    /// Liquid-fraction threshold of the rheology: liquid above it, solid at or below.
    pub liquid_switch: f32,
    /// Exactly 1.0 ([`GpuParams::UNIT`]): a runtime factor that keeps shader compilers from reassociating the
    /// compensated sums (WGSL `two_sum_lo`).
    pub unit: f32,
    /// (2h + skin)^2, m^2: the radius of the candidate masks.
    pub search2: f32,
    /// Half the skin, m: the largest displacement since the last sort before a re-sort.
    pub skin_half: f32,
    /// Region of interest in base cells (inclusive): particles outside are clamped into its border cells.
    pub roi_lo_x: i32,
    pub roi_lo_y: i32,
    pub roi_lo_z: i32,
    pub roi_hi_x: i32,
    pub roi_hi_y: i32,
    pub roi_hi_z: i32,
    /// Width of the phase switch's hysteresis band, in liquid fraction: a liquid freezes at
    /// `liquid_switch - switch_band / 2`, a solid melts above `liquid_switch + switch_band / 2`.
    pub switch_band: f32,
    /// Bodies of the scene: the side of the contact table (`contact` buffer, [`crate::contact`]).
    pub n_bodies: u32,
    /// Symmetry planes (`crate::symmetry::Planes`): bit a set for a plane with normal axis a.
    pub sym_mask: u32,
    /// The planes' positions along x, y and z, m (unused where the mask has no plane).
    pub sym_at_x: f32,
    pub sym_at_y: f32,
    pub sym_at_z: f32,
}
}

shared_struct! {
/// Mirrors WGSL `Material` (storage array element, 64 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable, PartialEq)]
pub struct GpuMaterial as Material {
    /// Reference density, kg/m^3.
    pub rho0: f32,
    /// Bulk modulus K, Pa.
    pub bulk: f32,
    /// Shear modulus G, Pa.
    pub shear: f32,
    /// Yield stress, Pa; `f32::MAX` for a purely elastic material.
    pub yield_stress: f32,
    /// Linear isotropic hardening modulus H, Pa.
    pub hardening: f32,
    /// Dynamic viscosity mu, Pa s.
    pub viscosity: f32,
    /// 0 linear, 1 Tait (WGSL `EOS_*`).
    pub eos: u32,
    /// Tait exponent.
    pub gamma: f32,
    /// Pressure floor, Pa (`-f32::MAX`: no tension cutoff).
    pub p_floor: f32,
    /// Longitudinal sound speed sqrt((K + 4G/3) / rho0), m/s.
    pub sound_speed: f32,
    /// Thermal conductivity lambda, W/(m K).
    pub conductivity: f32,
    /// Specific heat capacity c_p, J/(kg K).
    pub heat_capacity: f32,
    /// Melting temperature T_m, deg C.
    pub melting_temperature: f32,
    /// Latent heat of fusion L, J/kg.
    pub latent_heat: f32,
    pub _pad0: f32,
    pub _pad1: f32,
}
}

impl GpuMaterial {
    /// A unit material: rho0 = 1, K = 1, no shear, no yield, no viscosity, no conduction, c_p = 1, never melts.
    /// Tests and benchmarks start from it and set what they exercise: `GpuMaterial { shear: 5e5, ..GpuMaterial::unit() }`.
    pub fn unit() -> Self {
        Self {
            rho0: 1.0,
            bulk: 1.0,
            shear: 0.0,
            yield_stress: f32::MAX,
            hardening: 0.0,
            viscosity: 0.0,
            eos: 0,
            gamma: 7.0,
            p_floor: -f32::MAX,
            sound_speed: 1.0,
            conductivity: 0.0,
            heat_capacity: 1.0,
            melting_temperature: f32::MAX,
            latent_heat: 0.0,
            _pad0: 0.0,
            _pad1: 0.0,
        }
    }
}

shared_struct! {
/// Mirrors WGSL `Step` (32 bytes).
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    bytemuck::Pod,
    bytemuck::Zeroable,
    PartialEq,
    Default,
    serde::Serialize,
    serde::Deserialize,
)]
pub struct GpuStep as Step {
    /// Step in progress, s (0: paused at t_stop, or the initial force evaluation).
    pub dt: f32,
    /// Time, s, as a Kahan pair t_hi + t_lo.
    pub t_hi: f32,
    pub t_lo: f32,
    /// The host's next stop (output or end time), s.
    pub t_stop: f32,
    /// Steps taken with dt > 0.
    pub steps: u32,
    /// Last unclamped stable step, s.
    pub dt_cfl: f32,
    /// First stable step, s (runaway guard reference).
    pub dt_first: f32,
    /// dt of the last completed step, s.
    pub dt_last: f32,
}
}

impl GpuStep {
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t_hi as f64 + self.t_lo as f64
    }
}

/// Particle word bits (WGSL `PW_*`).
pub mod pword {
    pub const MATERIAL_MASK: u32 = 0xff;
    pub const FIXED: u32 = 0x100;
    pub const LIQUID: u32 = 0x200;
    /// The particle has been liquid at some time (droplet material, or solid that melted): phase history.
    pub const MELTED: u32 = 0x400;
    /// The particle's temperature is held at its initial value (an isothermal wall); the heat it would take is
    /// booked as absorbed.
    pub const HOLD_T: u32 = 0x800;
    /// The solid has a reference configuration for the hourglass restraint: solids from the start, and material
    /// that froze, from the step it froze on (`hourglass.wgsl` `reference_frozen`, where the restraint is on).
    /// Melting clears it.
    pub const REFERENCED: u32 = 0x1000;
    pub const BODY_SHIFT: u32 = 16;

    /// A particle word; a solid starts with its reference ([`REFERENCED`]).
    pub fn pack(material: u32, fixed: bool, liquid: bool, body: u32) -> u32 {
        (material & MATERIAL_MASK)
            | if fixed { FIXED } else { 0 }
            | if liquid { LIQUID | MELTED } else { REFERENCED }
            | (body << BODY_SHIFT)
    }
}

impl GpuParams {
    /// The value of [`GpuParams::unit`].
    pub const UNIT: f32 = 1.0;

    /// The bytes of the uniform buffer, laid out by encase.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut buf = encase::UniformBuffer::new(Vec::<u8>::new());
        buf.write(self)
            .expect("GpuParams is a fixed-size uniform struct");
        buf.into_inner()
    }
}

/// Slots of the status word (WGSL `ST_*`).
pub mod status_slot {
    pub const FLAGS: usize = 0;
    pub const FALLBACK: usize = 1;
    pub const OVERFLOW: usize = 2;
    pub const NAN: usize = 3;
    pub const MAX_NBR: usize = 4;
    pub const BAD_POS: usize = 5;
    pub const BAD_ID: usize = 6;
    pub const BAD_FIELD: usize = 7;
    pub const DT_CAND: usize = 8;
    /// Particles with more candidates than their list or mask holds (summed over sorts since the last reset).
    pub const TAIL: usize = 9;
    /// Particles whose list held only their neighbours within 2h at the last sort: the next step sorts again.
    /// The GPU's own state, not a report: [`crate::gpu::Engine::reset_status`] leaves it (the last slot) alone.
    pub const TIGHT: usize = 15;
    /// Length of the status array (WGSL `ST_SLOTS`).
    pub const SLOTS: usize = 16;
}

/// Bits of the `BAD_FIELD` slot (WGSL `BAD_*`), with their names.
pub const BAD_FIELDS: &[(u32, &str)] = &[
    (1, "position"),
    (2, "velocity"),
    (4, "acceleration"),
    (8, "density"),
    (16, "stress"),
    (32, "energy"),
    (64, "enthalpy"),
];

/// Bits of the `FLAGS` slot (WGSL `FLAG_*`).
pub mod status_flag {
    pub const NAN: u32 = 1;
    pub const NBR_OVERFLOW: u32 = 2;
    pub const FALLBACK: u32 = 4;
    pub const BAD_POS: u32 = 8;
}

/// Bytes of one mat4x4<f32> record (the correction matrix B), column-major like WGSL.
pub const MAT4_BYTES: u64 = 64;

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    /// A model's uniform is written into the member it names: an f32 member takes its value, a u32 member or-s in
    /// its bits; a value of the wrong kind or an unknown member is a programming error.
    #[test]
    fn uniforms_are_set_by_member_name() {
        let mut p = GpuParams::zeroed();
        p.flags = 4;
        p.set(Uniform {
            member: "av_alpha",
            value: UniformValue::F32(0.25),
        });
        p.set(Uniform {
            member: "flags",
            value: UniformValue::Bits(1),
        });
        assert_eq!((p.av_alpha, p.flags, p.av_beta), (0.25, 5, 0.0));
        for u in [
            Uniform {
                member: "no_such_member",
                value: UniformValue::F32(1.0),
            },
            Uniform {
                member: "flags",
                value: UniformValue::F32(1.0),
            },
            Uniform {
                member: "roi_lo_x",
                value: UniformValue::Bits(1),
            },
        ] {
            let refused = std::panic::catch_unwind(move || GpuParams::zeroed().set(u));
            assert!(refused.is_err(), "{u:?} was accepted");
        }
    }
}
