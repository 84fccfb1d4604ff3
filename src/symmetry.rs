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
//! The schema entry, its checks and the resolved planes live with the scene ([`crate::scene::symmetry`]: the fill
//! needs them); this module adds the neighbour-list encoding of the images.
pub use crate::scene::symmetry::{cut_notes, validate, Axis, Planes, SymmetryPlane};

/// Bits of a neighbour-list entry's slot; the image mask sits above them (WGSL `NBR_SLOT_BITS`).
pub const SLOT_BITS: u32 = 29;
/// The slot's bits of an entry (WGSL `NBR_SLOT_MASK`).
pub const SLOT_MASK: u32 = (1 << SLOT_BITS) - 1;
/// Scenes with symmetry planes hold at most this many particles: the slots an entry can name.
pub const MAX_SYMMETRY_PARTICLES: usize = 1 << SLOT_BITS;
const _: () = assert!(crate::scene::MAX_PARTICLES <= MAX_SYMMETRY_PARTICLES);
