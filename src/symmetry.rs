//! Symmetry planes (`[[symmetry]]`): mirror conditions that let a symmetric case be computed on a half, a quarter
//! or an octant of its domain.
//!
//! A plane is axis-aligned: `normal = "x" | "y" | "z"` and `at` (m), at most one per axis. The particles behind a
//! plane (x < at for `normal = "x"`) are not filled; every particle near a plane sees the mirror images of its
//! neighbours instead. An image is the neighbour reflected through the plane: its position 2 at - x along the
//! normal, its vectors (velocity, temperature gradient, normals) with the normal component negated, its tensors
//! (velocity gradient, stress, correction matrix) as R M R with R the reflection. Two planes also give the corner
//! image (reflected through both), three the octant's seven. So each corrected operator has full support at a
//! plane, exactly as in the whole body, and heat sees an insulated plane.
//!
//! On the GPU the images are entries of the neighbour lists (`shaders/common/neighbours.wgsl`: a slot plus the
//! mask of the planes it is reflected through), so every pass that sums over neighbours sees them through the
//! shared neighbour loop; no particle is copied. The mirrored whole conserves energy exactly; the computed part
//! holds 1 / [`Planes::multiplicity`] of it, so energy errors relative to the initial kinetic energy are those of
//! the whole. The plane's reaction changes the part's momentum along the normals (and the angular momentum
//! components a reflection flips): those are zero in the whole by symmetry, so the conservation checks are taken
//! on the whole ([`Planes::unfold_vector`], [`Planes::unfold_pseudovector`]), and the reaction is reported as the
//! part's change of normal momentum.
//!
//! The schema entry and the resolved planes live with the scene ([`crate::scene::symmetry`]: the fill needs them),
//! and so do their checks ([`crate::scene::validate`]); this module adds the neighbour-list encoding of the images
//! and the notes on what the planes cut ([`cut_notes`]).
pub use crate::scene::symmetry::{Axis, Planes, SymmetryPlane};

use crate::scene::symmetry::ON_PLANE_DX;
use crate::scene::Scene;

/// Bits of a neighbour-list entry's slot; the image mask sits above them (WGSL `NBR_SLOT_BITS`).
pub const SLOT_BITS: u32 = 29;
/// The slot's bits of an entry (WGSL `NBR_SLOT_MASK`).
pub const SLOT_MASK: u32 = (1 << SLOT_BITS) - 1;
/// Scenes with symmetry planes hold at most this many particles: the slots an entry can name.
pub const MAX_SYMMETRY_PARTICLES: usize = 1 << SLOT_BITS;
const _: () = assert!(crate::scene::MAX_PARTICLES <= MAX_SYMMETRY_PARTICLES);

/// A neighbour-list entry as (slot, image mask) (the mask is 0 without symmetry planes).
pub fn split_entry(e: u32) -> (u32, u32) {
    (e & SLOT_MASK, e >> SLOT_BITS)
}

/// What the planes do to the bodies, a line each, for the scene summary of `run` and `check`: which bodies a plane
/// cuts, and whether the cut body is its own mirror image (if not, the mirrored whole is not the body as written:
/// the computed part and its image are).
pub fn cut_notes(scene: &Scene) -> Vec<String> {
    let mut out = Vec::new();
    for s in &scene.symmetry {
        let a = s.normal.index();
        for body in &scene.bodies {
            let (lo, hi) = body.shape.bounds();
            if lo[a] < s.at && hi[a] > s.at {
                let symmetric =
                    ((lo[a] + hi[a]) - 2.0 * s.at).abs() < ON_PLANE_DX * scene.discretisation.dx;
                out.push(format!(
                    "body `{}` is cut by the symmetry plane {} = {}: {}",
                    body.name,
                    s.normal.name(),
                    s.at,
                    if symmetric {
                        "it is its own mirror image there, so the whole is the body as written"
                    } else {
                        "it is NOT symmetric about the plane; the whole is its part on the computed side and that \
                         part's mirror image"
                    }
                ));
            }
        }
    }
    out
}
