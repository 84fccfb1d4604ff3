//! The buffer plan: every GPU buffer a scene's physics needs, its bytes and group (what [`super::Engine`]
//! allocates and `splat check` prints), the layout of the grid header, and the slots of the GPU totals.

use super::config::SCAN_BLOCK;
use super::config::{Features, OperatorConfig};
use super::layout::{status_slot, GpuMaterial, GpuStep, MAT4_BYTES};

/// Words of the grid header at the start of the `cells` buffer (WGSL `G_START`: 256 bytes).
pub const GRID_HEADER_WORDS: u64 = 64;
/// WGSL `G_ARGS`: where the host leaves the search's dispatch sizes in the grid header.
pub(super) const G_ARGS: usize = 20;
/// WGSL `G_SORTS`: sorts so far.
pub(super) const G_SORTS: usize = 14;
/// Indirect dispatch arguments of the search: (x, y, z) per particle, per cell, per scan block, single.
pub const GRID_ARGS_WORDS: u64 = 12;
/// Byte offsets of those triples in `grid_args` (WGSL `ARG_*`).
pub(super) const ARG_PARTICLES: u64 = 0;
pub(super) const ARG_CELLS: u64 = 12;
pub(super) const ARG_BLOCKS: u64 = 24;
pub(super) const ARG_ONE: u64 = 36;

/// One GPU buffer of the engine: its name (the WGSL binding name that binds it), bytes, and what it serves.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PlannedBuffer {
    pub name: &'static str,
    pub bytes: u64,
    /// The group it belongs to in the memory table (`splat check`, docs/architecture.md).
    pub group: &'static str,
}

/// Particle fields that survive a re-sort and are carried through the reorder: (field, words per particle).
/// Everything else is recomputed after the sort.
pub(super) const REORDERED: &[(&str, u32)] = &[
    ("pos", 4),
    ("vol", 1),
    ("ids", 1),
    ("vel", 4),
    ("mass", 1),
    ("rho", 1),
    ("rho_lo", 1),
    ("pword", 1),
    ("dev", 8),
    ("energy", 4),
    ("impulse", 4),
    ("ang_impulse", 4),
    ("refpos", 4),
    ("defgrad", 12),
    ("energy2", 4),
    ("heat", 4),
    // The contact force of the last evaluation: contact_force.wgsl books kick1's half of its work after the sort.
    ("f_c", 4),
];

/// Buffers that only some scenes have; a pass whose WGSL names one that the scene lacks gets a dummy in its place
/// and, by its override switches, never touches it.
pub(super) const OPTIONAL: &[&str] = &[
    "acc",
    "rho_lo",
    "velgrad",
    "pressure",
    "dev",
    "energy",
    "impulse",
    "ang_impulse",
    "refpos",
    "defgrad",
    "f_hg",
    "energy2",
    "rho_grad",
    "rho_rate",
    "shift",
    "heat",
    "temp",
    "tgrad",
    "heat_rate",
    "conductivity",
    "bmat_t",
    "contact",
    "contact_geom",
    "contact_mech",
    "contact_phi",
    "f_c",
    "contact_kappa",
    "contact_flag",
    "cond",
    "tmat",
    "in_s",
    "out_s",
    "in_v",
    "out_v",
    "in_at",
    "out_at",
    "in_av",
    "out_av",
    "scratch",
];

/// Whether `name` is a buffer that only some scenes have: one of [`OPTIONAL`] or a model's
/// ([`crate::physics::Model::buffers`]).
pub(super) fn is_optional(name: &str) -> bool {
    OPTIONAL.contains(&name) || crate::physics::buffers().any(|b| b.name == name)
}

/// Declares the slots of the GPU totals once, as `usize` constants and in [`totals_slot::NAMED`], from which
/// [`totals_slot::wgsl`] writes the WGSL constants that `shaders/totals.wgsl` indexes its accumulator by.
macro_rules! totals_slots {
    ($($(#[$doc:meta])* $name:ident = $value:expr;)*) => {
        $($(#[$doc])* pub const $name: usize = $value;)*
        /// Every slot constant by name, in slot order, with [`COUNT`] last.
        pub const NAMED: &[(&str, usize)] = &[$((stringify!($name), $name)),*];
    };
}

/// Slots of the conservation totals that `shaders/totals.wgsl` reduces on the GPU (f64 each), in its order; a
/// vector total takes three slots from its own.
pub mod totals_slot {
    totals_slots! {
        MASS = 0;
        MOMENTUM = 1;
        CLAMP_IMPULSE = 4;
        ANGULAR_MOMENTUM = 7;
        CLAMP_ANGULAR = 10;
        MOMENTUM_SCALE = 13;
        ANGULAR_SCALE = 14;
        KINETIC = 15;
        INTERNAL = 16;
        VISCOUS = 17;
        PLASTIC = 18;
        ARTIFICIAL_VISCOSITY = 19;
        HOURGLASS = 20;
        DENSITY_DIFFUSION = 21;
        BODY_FORCE_POTENTIAL = 22;
        FORCE2_OVER_MASS = 23;
        HEAT = 24;
        HEAT_ABSORBED = 25;
        HEAT_SCALE = 26;
        DROPLET_MASS = 27;
        DROPLET_LIQUID = 28;
        STORED_CLOSED_FORM = 29;
        OUTSIDE = 30;
        MAX_SUBSTRATE_T = 31;
        /// The splat probes: lowest droplet z (a minimum), highest substrate z (a maximum), earliest first
        /// solidification of a droplet particle (a minimum), solidified droplet particles (a count).
        DROPLET_Z_MIN = 32;
        SUBSTRATE_Z_MAX = 33;
        FIRST_SOLIDIFICATION = 34;
        SOLIDIFIED_PARTICLES = 35;
        /// The droplet's solidified volume sum V (1 - f), m^3.
        DROPLET_SOLID_VOLUME = 36;
        /// Contact work sum m energy2.z and contact potential sum U_i of the separating contacts, J.
        CONTACT_WORK = 37;
        CONTACT_POTENTIAL = 38;
        /// Friction heat of the Coulomb contacts sum m energy2.w, J (a part of the contact work).
        FRICTION_HEAT = 39;
        COUNT = 40;
    }
    /// The maximum's value when no particle contributed (WGSL `NO_VALUE`).
    pub const NO_VALUE: f64 = -1.0e300;
    /// The minimum's value when no particle contributed (WGSL `NO_MIN`).
    pub const NO_MIN: f64 = 1.0e300;

    /// The WGSL declarations of the slots (`const SLOT_<NAME>: u32`, `SLOT_COUNT` the number of slots) and of
    /// [`NO_VALUE`] and [`NO_MIN`], which `shaders/totals.wgsl` imports (`// #import totals_slots`).
    pub fn wgsl() -> String {
        let mut s = String::new();
        for (name, slot) in NAMED {
            s.push_str(&format!("const SLOT_{name}: u32 = {slot}u;\n"));
        }
        s.push_str(&format!("const NO_VALUE: f64 = {NO_VALUE:?}lf;\n"));
        s.push_str(&format!("const NO_MIN: f64 = {NO_MIN:?}lf;\n"));
        s
    }
}

/// Threads per workgroup of the totals reduction (WGSL `TWG`).
pub const TOTALS_WG: u32 = 64;
/// Most workgroups of the first reduction stage: each sums a fixed stride of particles, so the order (and the
/// result) depends on n alone.
pub const TOTALS_MAX_GROUPS: u32 = 256;
/// Bodies the GPU totals distinguish (droplet or not); scenes with more reduce on the host.
pub const TOTALS_MAX_BODIES: usize = 64;

/// Workgroups of the first totals stage for n particles.
pub fn totals_groups(n: usize) -> u32 {
    (n.min(u32::MAX as usize) as u32)
        .div_ceil(TOTALS_WG)
        .clamp(1, TOTALS_MAX_GROUPS)
}

/// Whether `name` is a buffer of the operator scratch.
pub(super) fn is_scratch(name: &str) -> bool {
    OPERATOR_SCRATCH.iter().any(|(s, _)| *s == name)
}

/// Operator scratch of the tests, the bench and `splat check` (allocated on first use, not part of a run).
pub(super) const OPERATOR_SCRATCH: &[(&str, u64)] = &[
    ("in_s", 4),
    ("out_s", 16),
    ("in_v", 16),
    ("out_v", 48),
    ("in_at", 48),
    ("out_at", 16),
    ("in_av", 16),
    ("out_av", 4),
    ("cond", 4),
    ("tmat", MAT4_BYTES),
];

/// The GPU buffers a scene's physics needs for n particles of mean volume `mean_volume` (m^3): exactly what
/// [`super::Engine::with_state`] allocates (a test holds them equal). `splat check` prints it without a GPU.
pub fn buffer_plan(
    cfg: &OperatorConfig,
    f: &Features,
    n: usize,
    mean_volume: f64,
    n_materials: usize,
    n_bodies: usize,
) -> Vec<PlannedBuffer> {
    let n64 = n as u64;
    let cap = cfg.cell_capacity(n) as u64;
    let words = cfg.nbr_layout(n, mean_volume).words() as u64;
    let blocks = (cap + 1).div_ceil(SCAN_BLOCK as u64);
    let mut out = Vec::new();
    let mut add = |name: &'static str, per_particle: u64, group: &'static str| {
        out.push(PlannedBuffer {
            name,
            bytes: per_particle * n64,
            group,
        })
    };
    add("pos", 16, "state");
    add("vol", 4, "state");
    add("ids", 4, "state");
    add("vel", 16, "state");
    add("mass", 4, "state");
    add("rho", 4, "state");
    add("pword", 4, "state");
    add("bmat", MAT4_BYTES, "correction");
    add("cell_key", 4, "neighbour search");
    add("cell_rank", 4, "neighbour search");
    add("sorted", 4, "neighbour search");
    add("nbr", 4 * words, "neighbour search");
    if f.mechanics || f.heat {
        add("dev", 32, "state");
        add("energy", 16, "state");
    }
    if f.mechanics {
        add("acc", 16, "mechanics");
        // Also the scratch of the reorder: L is dead between the first material half step and the search.
        add("velgrad", 48, "mechanics");
        add("pressure", 4, "mechanics");
        add("rho_lo", 4, "mechanics");
        if f.clamped {
            add("impulse", 16, "clamped particles");
            add("ang_impulse", 16, "clamped particles");
        }
        for (m, _) in crate::physics::active(&f.models) {
            for b in m.buffers {
                add(b.name, b.bytes_per_particle, b.group);
            }
        }
        if f.hourglass > 0.0 {
            add("refpos", 16, "hourglass restraint");
            add("defgrad", 48, "hourglass restraint");
            add("f_hg", 16, "hourglass restraint");
        }
        if f.energy2() {
            add("energy2", 16, "stabilisation energy");
        }
        if f.separation {
            add("f_c", 16, "separating contacts");
        }
        if f.density_diffusion > 0.0 {
            add("rho_grad", 16, "density diffusion");
            add("rho_rate", 4, "density diffusion");
        }
        if f.shifting > 0.0 {
            add("shift", 16, "particle shifting");
        }
    } else {
        // The widest reordered field without mechanics: the deviator (8 words) when heat is on, else a vec4.
        let widest = if f.heat { 8 } else { 4 };
        add("scratch", 4 * widest, "neighbour search");
    }
    if f.heat {
        add("heat", 16, "heat");
        add("temp", 4, "heat");
        add("tgrad", 16, "heat");
        add("heat_rate", 4, "heat");
        add("conductivity", 4, "heat");
        if f.thermal_contacts {
            add("bmat_t", MAT4_BYTES, "thermal contacts");
            add("contact_geom", 16, "thermal contacts");
        }
        if f.separation {
            add("contact_kappa", 4, "separating contacts");
        }
    }
    if f.separation && (f.mechanics || f.heat) {
        add("contact_phi", 16, "separating contacts");
        add("contact_flag", 4, "separating contacts");
    }
    for (name, bytes, group) in [
        ("cell_count", 4 * (cap + 1), "neighbour search"),
        (
            "cells",
            4 * (GRID_HEADER_WORDS + cap + 1),
            "neighbour search",
        ),
        ("block_sums", 4 * blocks, "neighbour search"),
        ("grid_args", 4 * GRID_ARGS_WORDS, "neighbour search"),
        ("status", 4 * status_slot::SLOTS as u64, "state"),
        (
            "totals_cfg",
            16 * (2 + TOTALS_MAX_BODIES as u64),
            "reductions",
        ),
        (
            "totals_part",
            8 * totals_slot::COUNT as u64 * totals_groups(n) as u64,
            "reductions",
        ),
        ("totals", 8 * totals_slot::COUNT as u64, "reductions"),
        ("step", std::mem::size_of::<GpuStep>() as u64, "state"),
        (
            "materials",
            (std::mem::size_of::<GpuMaterial>() * n_materials) as u64,
            "state",
        ),
    ] {
        out.push(PlannedBuffer { name, bytes, group });
    }
    if f.separation {
        out.push(PlannedBuffer {
            name: "contact_mech",
            bytes: 16 * (crate::contact::MECH_ENTRY * n_bodies * n_bodies) as u64,
            group: "separating contacts",
        });
    }
    if f.heat && f.thermal_contacts {
        out.push(PlannedBuffer {
            name: "contact",
            bytes: 4 * (n_bodies * n_bodies) as u64,
            group: "thermal contacts",
        });
    }
    out
}

/// The memory table `splat check` prints: the total, then bytes per particle by group.
pub fn format_plan(plan: &[PlannedBuffer], n: usize) -> String {
    let total = plan_bytes(plan);
    let per = |b: u64| b as f64 / n.max(1) as f64;
    let mut s = format!(
        "  GPU memory estimate {:.1} MiB ({:.0} B/particle):\n",
        total as f64 / 1048576.0,
        per(total)
    );
    let mut groups: Vec<&str> = Vec::new();
    for b in plan {
        if !groups.contains(&b.group) {
            groups.push(b.group);
        }
    }
    for g in groups {
        let bytes: u64 = plan.iter().filter(|b| b.group == g).map(|b| b.bytes).sum();
        let names: Vec<&str> = plan
            .iter()
            .filter(|b| b.group == g)
            .map(|b| b.name)
            .collect();
        s.push_str(&format!(
            "    {:<22} {:>6.0} B/particle  ({})\n",
            g,
            per(bytes),
            names.join(", ")
        ));
    }
    s
}

/// Bytes a buffer of `bytes` is allocated with (wgpu needs a multiple of 4; bindings need at least 16).
pub fn padded(bytes: u64) -> u64 {
    bytes.max(16).next_multiple_of(4)
}

/// Total bytes of a plan, as allocated.
pub fn plan_bytes(plan: &[PlannedBuffer]) -> u64 {
    plan.iter().map(|b| padded(b.bytes)).sum()
}

#[cfg(test)]
mod tests {
    use super::totals_slot;

    /// The slots are named in increasing order, [`totals_slot::COUNT`] last, and the WGSL declares each of them.
    #[test]
    fn totals_slots_are_ordered_and_declared() {
        let named = totals_slot::NAMED;
        for w in named.windows(2) {
            assert!(w[0].1 < w[1].1, "{} before {}", w[0].0, w[1].0);
        }
        assert_eq!(named.last(), Some(&("COUNT", totals_slot::COUNT)));
        let wgsl = totals_slot::wgsl();
        for (name, slot) in named {
            assert!(wgsl.contains(&format!("const SLOT_{name}: u32 = {slot}u;")));
        }
    }
}
