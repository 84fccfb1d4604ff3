//! The buffer plan: every GPU buffer a scene's physics needs, its bytes and group (what [`super::Engine`]
//! allocates and `splat check` prints), the layout of the grid header, and the slots of the GPU totals.

use super::config::{Features, OperatorConfig};
use super::layout::{status_slot, GpuMaterial, GpuStep, MAT4_BYTES};
use super::passes::SCAN_BLOCK;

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
    "f_av",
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

/// Slots of the conservation totals that `shaders/totals.wgsl` reduces on the GPU (f64 each), in its order.
pub mod totals_slot {
    pub const MASS: usize = 0;
    pub const MOMENTUM: usize = 1;
    pub const CLAMP_IMPULSE: usize = 4;
    pub const ANGULAR_MOMENTUM: usize = 7;
    pub const CLAMP_ANGULAR: usize = 10;
    pub const MOMENTUM_SCALE: usize = 13;
    pub const ANGULAR_SCALE: usize = 14;
    pub const KINETIC: usize = 15;
    pub const INTERNAL: usize = 16;
    pub const VISCOUS: usize = 17;
    pub const PLASTIC: usize = 18;
    pub const ARTIFICIAL_VISCOSITY: usize = 19;
    pub const HOURGLASS: usize = 20;
    pub const DENSITY_DIFFUSION: usize = 21;
    pub const BODY_FORCE_POTENTIAL: usize = 22;
    pub const FORCE2_OVER_MASS: usize = 23;
    pub const HEAT: usize = 24;
    pub const HEAT_ABSORBED: usize = 25;
    pub const HEAT_SCALE: usize = 26;
    pub const DROPLET_MASS: usize = 27;
    pub const DROPLET_LIQUID: usize = 28;
    pub const STORED_CLOSED_FORM: usize = 29;
    pub const OUTSIDE: usize = 30;
    pub const MAX_SUBSTRATE_T: usize = 31;
    /// The splat probes: lowest droplet z (a minimum), highest substrate z (a maximum), earliest first
    /// solidification of a droplet particle (a minimum), solidified droplet particles (a count).
    pub const DROPLET_Z_MIN: usize = 32;
    pub const SUBSTRATE_Z_MAX: usize = 33;
    pub const FIRST_SOLIDIFICATION: usize = 34;
    pub const SOLIDIFIED_PARTICLES: usize = 35;
    /// The droplet's solidified volume sum V (1 - f), m^3.
    pub const DROPLET_SOLID_VOLUME: usize = 36;
    /// Contact work sum m energy2.z and contact potential sum U_i of the separating contacts, J.
    pub const CONTACT_WORK: usize = 37;
    pub const CONTACT_POTENTIAL: usize = 38;
    /// Friction heat of the Coulomb contacts sum m energy2.w, J (a part of the contact work).
    pub const FRICTION_HEAT: usize = 39;
    pub const COUNT: usize = 40;
    /// The maximum's value when no particle contributed (WGSL `NO_VALUE`).
    pub const NO_VALUE: f64 = -1.0e300;
    /// The minimum's value when no particle contributed (WGSL `NO_MIN`).
    pub const NO_MIN: f64 = 1.0e300;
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
        if f.artificial_viscosity {
            add("f_av", 16, "artificial viscosity");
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
