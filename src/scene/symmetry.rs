//! Symmetry planes (`[[symmetry]]`) in the scene: the schema entry ([`SymmetryPlane`]) and the resolved planes
//! ([`Planes`]) that the fill cuts the bodies with and the simulation reflects through. Their rules are checked
//! with the rest of the scene ([`crate::scene::validate`]).
//! What the planes do is described in [`crate::symmetry`].
use serde::{Deserialize, Serialize};

/// Axis of a symmetry plane's normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    pub fn name(self) -> &'static str {
        ["x", "y", "z"][self.index()]
    }
}

/// One symmetry plane (`[[symmetry]]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SymmetryPlane {
    /// Axis of the plane's normal: "x", "y" or "z". The computed side is the one the normal points to (x >= at
    /// for "x").
    pub normal: Axis,
    /// Position of the plane along its normal, m.
    pub at: f64,
}

/// Relative distance (in dx) below which a lattice point counts as lying on a plane: such a particle would be its
/// own image, so the plane must lie between lattice planes. A lattice point is a sum of a few multiples of dx, so
/// any genuine offset is a fraction of dx far above this rounding bound.
pub(crate) const ON_PLANE_DX: f64 = 1e-6;

/// The resolved planes of a scene: bit a of `mask` set for a plane with normal axis a, at `at[a]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Planes {
    pub mask: u32,
    pub at: [f64; 3],
}

impl Planes {
    /// The planes of `[[symmetry]]` (not validated: see [`validate`]).
    pub fn new(planes: &[SymmetryPlane]) -> Self {
        let mut p = Planes::default();
        for s in planes {
            p.mask |= 1 << s.normal.index();
            p.at[s.normal.index()] = s.at;
        }
        p
    }

    pub fn is_empty(&self) -> bool {
        self.mask == 0
    }

    /// Copies of the computed part that make up the whole: 2^planes.
    pub fn multiplicity(&self) -> usize {
        1 << self.mask.count_ones()
    }

    /// The reflections of the group, the identity (mask 0) first: every subset of the planes.
    pub fn images(&self) -> impl Iterator<Item = u32> + '_ {
        (0..8u32).filter(move |m| m & !self.mask == 0)
    }

    /// Position `p` reflected through the planes of `m`.
    pub fn reflect_point(&self, m: u32, p: [f64; 3]) -> [f64; 3] {
        let mut q = p;
        for a in 0..3 {
            if m & (1 << a) != 0 {
                q[a] = 2.0 * self.at[a] - p[a];
            }
        }
        q
    }

    /// Vector `v` reflected through the planes of `m`.
    pub fn reflect_vector(m: u32, v: [f64; 3]) -> [f64; 3] {
        let mut q = v;
        for a in 0..3 {
            if m & (1 << a) != 0 {
                q[a] = -v[a];
            }
        }
        q
    }

    /// The whole body's total of a vector quantity (momentum) whose computed part's total is `v`: the sum of its
    /// images, so the components along the normals vanish and the others count `multiplicity` times.
    pub fn unfold_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for m in self.images() {
            let r = Self::reflect_vector(m, v);
            for a in 0..3 {
                out[a] += r[a];
            }
        }
        out
    }

    /// The same for a pseudovector (angular momentum about a point of every plane): a reflection R maps it to
    /// det(R) R L.
    pub fn unfold_pseudovector(&self, l: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for m in self.images() {
            let r = Self::reflect_vector(m, l);
            let sign = if m.count_ones() % 2 == 1 { -1.0 } else { 1.0 };
            for a in 0..3 {
                out[a] += sign * r[a];
            }
        }
        out
    }

    /// The whole body's angular momentum about the origin from the computed part's `l` (about the origin) and
    /// momentum `p`: an image x' = R x + t, v' = R v adds det(R) R L + t x R p, with t the image of the origin.
    pub fn unfold_angular(&self, l: [f64; 3], p: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for m in self.images() {
            let r = Self::reflect_vector(m, l);
            let sign = if m.count_ones() % 2 == 1 { -1.0 } else { 1.0 };
            let t = self.reflect_point(m, [0.0; 3]);
            let rp = Self::reflect_vector(m, p);
            let tx = [
                t[1] * rp[2] - t[2] * rp[1],
                t[2] * rp[0] - t[0] * rp[2],
                t[0] * rp[1] - t[1] * rp[0],
            ];
            for a in 0..3 {
                out[a] += sign * r[a] + tx[a];
            }
        }
        out
    }

    /// The mirrored whole of f32 points: every point and its images, image m of all points after image m - 1's
    /// (the identity first), so per-particle values follow with [`Self::unfold_values`].
    pub fn unfold_points(&self, pos: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.images()
            .flat_map(|m| {
                pos.iter().map(move |p| {
                    let q = self.reflect_point(m, p.map(|x| x as f64));
                    q.map(|x| x as f32)
                })
            })
            .collect()
    }

    /// Per-particle values repeated for each image, in the order of [`Self::unfold_points`].
    pub fn unfold_values<T: Copy>(&self, v: &[T]) -> Vec<T> {
        self.images().flat_map(|_| v.iter().copied()).collect()
    }

    /// Whether a lattice point is on the computed side of every plane.
    pub fn keeps(&self, p: [f64; 3]) -> bool {
        (0..3).all(|a| self.mask & (1 << a) == 0 || p[a] >= self.at[a])
    }

    /// The axis of a plane that the lattice point lies on (within [`ON_PLANE_DX`] dx), if any.
    pub fn on_plane(&self, p: [f64; 3], dx: f64) -> Option<usize> {
        (0..3).find(|&a| self.mask & (1 << a) != 0 && (p[a] - self.at[a]).abs() < ON_PLANE_DX * dx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unfolding_keeps_what_the_group_keeps() {
        let quarter = Planes {
            mask: 0b011,
            at: [0.0; 3],
        };
        assert_eq!(quarter.multiplicity(), 4);
        assert_eq!(quarter.unfold_vector([1.0, 2.0, 3.0]), [0.0, 0.0, 12.0]);
        // Every angular momentum component flips under one of the two reflections: the whole has none.
        assert_eq!(
            quarter.unfold_pseudovector([1.0, 2.0, 3.0]),
            [0.0, 0.0, 0.0]
        );
        let half = Planes {
            mask: 0b001,
            at: [0.5, 0.0, 0.0],
        };
        assert_eq!(half.unfold_pseudovector([1.0, 2.0, 3.0]), [2.0, 0.0, 0.0]);
        assert_eq!(half.reflect_point(1, [1.0, 2.0, 3.0]), [0.0, 2.0, 3.0]);
        // The angular momentum of a particle and its image, summed directly, is the unfolded one.
        let (x, v) = ([1.5, 2.0, -1.0], [0.3, -0.2, 0.7]);
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let at0 = Planes {
            mask: 0b001,
            at: [0.0; 3],
        };
        let l = cross(x, v);
        let li = cross(at0.reflect_point(1, x), Planes::reflect_vector(1, v));
        let direct = [l[0] + li[0], l[1] + li[1], l[2] + li[2]];
        let unfolded = at0.unfold_pseudovector(l);
        for a in 0..3 {
            assert!(
                (direct[a] - unfolded[a]).abs() < 1e-12,
                "{direct:?} vs {unfolded:?}"
            );
        }
        // Off the origin: two planes at x = 0.5, y = -1, a particle and its three images summed directly.
        let off = Planes {
            mask: 0b011,
            at: [0.5, -1.0, 0.0],
        };
        let mut direct = [0.0; 3];
        for m in off.images() {
            let li = cross(off.reflect_point(m, x), Planes::reflect_vector(m, v));
            for a in 0..3 {
                direct[a] += li[a];
            }
        }
        let unfolded = off.unfold_angular(l, v);
        for a in 0..3 {
            assert!(
                (direct[a] - unfolded[a]).abs() < 1e-12,
                "{direct:?} vs {unfolded:?}"
            );
        }
    }
}
