//! Colour maps: small control-point tables interpolated linearly in 8-bit RGB.

use crate::render::ColourMap;

/// Colour given to particles whose scalar value is NaN (magenta).
pub const NAN_COLOUR: [u8; 3] = [255, 0, 255];

/// A perceptually ordered dark-blue -> teal -> green -> yellow ramp
/// (viridis-like; control points chosen by hand for this module).
const VIRIDIS_LIKE: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 40, 120],
    [62, 74, 137],
    [49, 104, 142],
    [38, 130, 142],
    [31, 158, 137],
    [53, 183, 121],
    [110, 206, 88],
    [253, 231, 37],
];

/// A diverging blue -> light grey -> red ramp (coolwarm-like).
const COOLWARM_LIKE: [[u8; 3]; 7] = [
    [59, 76, 192],
    [98, 130, 234],
    [141, 176, 254],
    [221, 221, 221],
    [245, 164, 135],
    [222, 96, 77],
    [180, 4, 38],
];

impl ColourMap {
    /// Colour at position `t` in [0, 1] (clamped; NaN gives [`NAN_COLOUR`]).
    pub fn sample(self, t: f32) -> [u8; 3] {
        if t.is_nan() {
            return NAN_COLOUR;
        }
        let table: &[[u8; 3]] = match self {
            ColourMap::Viridis => &VIRIDIS_LIKE,
            ColourMap::CoolWarm => &COOLWARM_LIKE,
        };
        let t = t.clamp(0.0, 1.0);
        let segments = (table.len() - 1) as f32;
        let pos = t * segments;
        let i = (pos.floor() as usize).min(table.len() - 2);
        let f = pos - i as f32;
        let (a, b) = (table[i], table[i + 1]);
        let mut out = [0u8; 3];
        for k in 0..3 {
            let v = f32::from(a[k]) + (f32::from(b[k]) - f32::from(a[k])) * f;
            out[k] = v.round().clamp(0.0, 255.0) as u8;
        }
        out
    }

    /// Colour of scalar `value` when `range` is mapped onto the map;
    /// out-of-range values are clamped, NaN gives [`NAN_COLOUR`].
    pub fn colour_of(self, value: f32, range: (f32, f32)) -> [u8; 3] {
        if value.is_nan() {
            return NAN_COLOUR;
        }
        self.sample(normalise(value, range))
    }
}

/// Position of `value` in `range` as a fraction, clamped to [0, 1]; a
/// degenerate range maps everything to the middle.
pub(crate) fn normalise(value: f32, range: (f32, f32)) -> f32 {
    let (lo, hi) = (f64::from(range.0), f64::from(range.1));
    let span = hi - lo;
    if span == 0.0 || !span.is_finite() {
        return 0.5;
    }
    ((f64::from(value) - lo) / span).clamp(0.0, 1.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_clamping() {
        for (map, lo, hi) in [
            (ColourMap::Viridis, VIRIDIS_LIKE[0], VIRIDIS_LIKE[8]),
            (ColourMap::CoolWarm, COOLWARM_LIKE[0], COOLWARM_LIKE[6]),
        ] {
            assert_eq!(map.sample(0.0), lo);
            assert_eq!(map.sample(1.0), hi);
            assert_eq!(map.sample(-3.0), lo);
            assert_eq!(map.sample(7.0), hi);
            assert_eq!(map.colour_of(f32::INFINITY, (0.0, 1.0)), hi);
            assert_eq!(map.colour_of(f32::NEG_INFINITY, (0.0, 1.0)), lo);
            assert_eq!(map.colour_of(f32::NAN, (0.0, 1.0)), NAN_COLOUR);
            assert_eq!(map.colour_of(20.0, (10.0, 30.0)), map.sample(0.5));
        }
        assert_eq!(ColourMap::CoolWarm.sample(0.5), [221, 221, 221]);
        assert_eq!(normalise(5.0, (5.0, 5.0)), 0.5);
    }

    #[test]
    fn viridis_like_brightens_monotonically() {
        let lum =
            |c: [u8; 3]| 0.3 * f32::from(c[0]) + 0.59 * f32::from(c[1]) + 0.11 * f32::from(c[2]);
        let mut prev = -1.0;
        for i in 0..=100 {
            let l = lum(ColourMap::Viridis.sample(i as f32 / 100.0));
            assert!(l >= prev - 0.5, "luminance drops at {i}");
            prev = l;
        }
    }
}
