//! The stop rule: how the time steps land on a stop (the end time, an output time), the same on the host, in
//! the twins and in WGSL (`step_advance` in integrate.wgsl); the validation refuses stops too close to the start.

/// A full step that would leave less than this fraction of a step before the stop is stretched to land on the
/// stop instead (at most 1 + STOP_SNAP of the stable step), so no sliver of a step is left to take: the same rule
/// as WGSL `STOP_SNAP` in integrate.wgsl. Stops closer than it to the start are refused up front
/// (`run.t_end`, `run.output_interval`).
pub const STOP_SNAP: f64 = 1e-3;

/// A remainder to the stop below this fraction of the stop time counts as reached: the GPU keeps the stop in f32
/// (rounded by up to 6e-8 of it), so a remainder this small is rounding, not a step the f32 time could take. It is
/// below the host's [`crate::sim::TIME_MATCH_REL`] (1e-6) by more than that rounding, so a stop the GPU counts as
/// reached the host does too. The same as WGSL `STOP_REACHED_REL` in integrate.wgsl.
pub const STOP_REACHED_REL: f64 = 5e-7;

/// The next step toward a stop `remaining` (s) away, of a stop time `t_stop` (s), with the stable step `dt` (s):
/// 0 when the stop is reached (within [`STOP_REACHED_REL`] of it), the remainder when it is less than
/// 1 + [`STOP_SNAP`] steps away (the last step lands on the stop), else `dt`. WGSL `step_advance` applies the same
/// rule in f32.
pub fn stop_step(remaining: f64, dt: f64, t_stop: f64) -> f64 {
    if remaining <= STOP_REACHED_REL * t_stop {
        0.0
    } else if remaining < (1.0 + STOP_SNAP) * dt {
        remaining
    } else {
        dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stop_rule_is_the_shaders_and_inside_the_hosts_tolerance() {
        let wgsl = include_str!("../../shaders/integrate.wgsl");
        let value = |name: &str| -> f64 {
            let line = wgsl
                .lines()
                .find(|l| l.starts_with(&format!("const {name}: f32 = ")))
                .unwrap_or_else(|| panic!("integrate.wgsl defines {name}"));
            line.split('=')
                .nth(1)
                .unwrap()
                .trim()
                .trim_end_matches(';')
                .parse()
                .unwrap()
        };
        assert_eq!(value("STOP_SNAP"), STOP_SNAP);
        assert_eq!(value("STOP_REACHED_REL"), STOP_REACHED_REL);
        // A stop the GPU counts as reached (its f32 stop time rounded by up to half an f32 epsilon) is reached
        // for the host too.
        assert!(STOP_REACHED_REL + f32::EPSILON as f64 / 2.0 < crate::sim::TIME_MATCH_REL);
        // The last step lands on the stop: stretched by a sliver, clipped, or none left.
        let dt = 4e-11;
        assert_eq!(stop_step(dt * 1.0005, dt, 3e-9), dt * 1.0005);
        assert_eq!(stop_step(dt * 0.5, dt, 3e-9), dt * 0.5);
        assert_eq!(stop_step(dt * 2.0, dt, 3e-9), dt);
        assert_eq!(stop_step(1e-16, dt, 3e-9), 0.0);
        assert_eq!(stop_step(-1e-16, dt, 3e-9), 0.0);
        // A remainder below a thousandth of a step but above the f32 rounding is a step of its own.
        assert_eq!(stop_step(1e-14, dt, 3e-9), 1e-14);
    }
}
