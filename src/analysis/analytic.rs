//! Closed-form references the outputs compare with: the error function, the three-region Neumann freezing front
//! (a superheated liquid frozen by a cold substrate of the same material in ideal contact), the heat crossed
//! between two semi-infinite bodies through a contact conductance, and the observed order of convergence of a
//! figure over three spacings.

use std::f64::consts::PI;

/// erf by its Taylor series (|x| <= 4; the cancellation costs < 1e-10) and the asymptotic erfc beyond.
pub fn erf(x: f64) -> f64 {
    let a = x.abs();
    let v = if a <= 4.0 {
        let mut term = a;
        let mut sum = a;
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= -a * a / n;
            let add = term / (2.0 * n + 1.0);
            sum += add;
            if add.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        2.0 / PI.sqrt() * sum
    } else {
        let z = 1.0 / (2.0 * a * a);
        1.0 - (-a * a).exp() / (a * PI.sqrt()) * (1.0 - z + 3.0 * z * z - 15.0 * z * z * z)
    };
    v.copysign(x)
}

/// Bisection iterations: 200 halvings reach the f64 resolution of any bracket.
const BISECT_ITERATIONS: usize = 200;

/// A root of `f` in `[lo, hi]` by bisection; None unless `f` changes sign over the bracket.
pub fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> Option<f64> {
    // NaN fails too.
    if (f(lo) * f(hi)).partial_cmp(&0.0) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    for _ in 0..BISECT_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Largest Neumann constant searched: lambda = 3 is a front that outruns diffusion 3-fold, far beyond any
/// metal's Stefan number.
const LAMBDA_MAX: f64 = 3.0;

/// The three-region Neumann constant lambda: a liquid at `t_liquid` in ideal contact at t = 0 with a semi-infinite
/// substrate of the same material at `t_substrate` freezes with its front at s = 2 lambda sqrt(alpha t). The solid
/// and the substrate form one medium, T = T_s + B (1 + erf(x / (2 sqrt(alpha t)))), B = (T_m - T_s) / (1 + erf
/// lambda); the liquid T_l - C erfc(x / (2 sqrt(alpha t))), C = (T_l - T_m) / erfc lambda; the Stefan condition
/// lambda sqrt(pi) e^(lambda^2) = (c_p / L) (B - C). Temperatures in deg C, c_p in J/(kg K), L in J/kg. None
/// when the substrate is not below the melting point or the liquid not at or above it.
pub fn three_region_lambda(
    t_substrate: f64,
    t_liquid: f64,
    t_melt: f64,
    heat_capacity: f64,
    latent_heat: f64,
) -> Option<f64> {
    let valid =
        t_substrate < t_melt && t_liquid >= t_melt && latent_heat > 0.0 && heat_capacity > 0.0;
    if !valid {
        return None;
    }
    let b = |l: f64| (t_melt - t_substrate) / (1.0 + erf(l));
    let c = |l: f64| (t_liquid - t_melt) / (1.0 - erf(l));
    bisect(
        |l| l * PI.sqrt() * (l * l).exp() - heat_capacity / latent_heat * (b(l) - c(l)),
        1e-9,
        LAMBDA_MAX,
    )
}

/// The interface temperature of the three-region solution, T_s + (T_m - T_s) / (1 + erf lambda), deg C.
pub fn three_region_interface(t_substrate: f64, t_melt: f64, lambda: f64) -> f64 {
    t_substrate + (t_melt - t_substrate) / (1.0 + erf(lambda))
}

/// Orders searched for the observed order of convergence.
const ORDER_RANGE: (f64, f64) = (0.05, 12.0);

/// Observed order p of a figure f(h) = f* + C h^p from three spacings h1 > h2 > h3 and their values: the root of
/// (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p). None when the differences change sign (no monotone
/// convergence), vanish, or the order lies outside 0.05-12.
pub fn observed_order(h: [f64; 3], f: [f64; 3]) -> Option<f64> {
    if !(h[0] > h[1] && h[1] > h[2] && h[2] > 0.0) || f.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (d1, d2) = (f[0] - f[1], f[1] - f[2]);
    if d1 == 0.0 || d2 == 0.0 || d1.signum() != d2.signum() {
        return None;
    }
    let target = d1 / d2;
    let g = |p: f64| (h[0].powf(p) - h[1].powf(p)) / (h[1].powf(p) - h[2].powf(p)) - target;
    bisect(g, ORDER_RANGE.0, ORDER_RANGE.1)
}

/// Exact heat crossed per unit area, J/m^2, between two semi-infinite bodies at `t1` and `t2` (deg C or K) joined
/// at t = 0 through a contact conductance `h` (W/(m^2 K)), with effusivities e = sqrt(lambda rho c_p)
/// (W s^0.5/(m^2 K)): Q(t) = (h dT / a^2) (exp(a^2 t) erfc(a sqrt t) - 1 + 2 a sqrt(t / pi)),
/// a = h (1 / e1 + 1 / e2) (the surface-resistance solution; Carslaw & Jaeger, Conduction of Heat in Solids, 2nd ed.,
/// section 2.9, for the surface-resistance case). exp(x^2) erfc(x) is evaluated without overflow.
pub fn heat_crossed_exact(t1: f64, t2: f64, h: f64, e1: f64, e2: f64, t: f64) -> f64 {
    let a = h * (1.0 / e1 + 1.0 / e2);
    let x = a * t.sqrt();
    let dt = t1 - t2;
    (h * dt / (a * a)) * (erfcx(x) - 1.0 + 2.0 * x / PI.sqrt())
}

/// Terms of the continued fraction of erfc (backward evaluation; 100 give 1e-12 at x = 1).
const ERFC_CF_TERMS: usize = 100;

/// exp(x^2) erfc(x) for x >= 0: from erf below 1, above by the continued fraction
/// erfc(x) = exp(-x^2) / sqrt(pi) / (x + (1/2) / (x + 1 / (x + (3/2) / (x + ...)))) (Abramowitz & Stegun 7.1.14),
/// which stays accurate where exp(x^2) overflows erfc's own range.
fn erfcx(x: f64) -> f64 {
    if x < 1.0 {
        (x * x).exp() * (1.0 - erf(x))
    } else {
        let mut f = x;
        for k in (1..=ERFC_CF_TERMS).rev() {
            f = x + 0.5 * k as f64 / f;
        }
        1.0 / (PI.sqrt() * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_tabulated_values() {
        // Abramowitz & Stegun table 7.1.
        for (x, v) in [
            (0.5, 0.520_499_877_8),
            (1.0, 0.842_700_792_9),
            (2.0, 0.995_322_265_0),
        ] {
            assert!((erf(x) - v).abs() < 1e-9, "erf({x})");
            assert!((erf(-x) + v).abs() < 1e-9);
        }
    }

    #[test]
    fn three_region_interface_of_the_paper_case() {
        // docs/method.md section 7: the paper's steel (T_m 1280 C, c_p 560, L 84 kJ/kg), 1380 C on 0 C: ~741 C.
        let l = three_region_lambda(0.0, 1380.0, 1280.0, 560.0, 84e3).unwrap();
        let t = three_region_interface(0.0, 1280.0, l);
        assert!((t - 741.0).abs() < 1.0, "interface {t} C, lambda {l}");
        assert!(three_region_lambda(1300.0, 1380.0, 1280.0, 560.0, 84e3).is_none());
    }

    #[test]
    fn observed_order_recovers_a_constructed_power_law() {
        let h = [6.0, 4.0, 3.0];
        for p in [1.0, 2.0, 2.7] {
            let f = h.map(|x: f64| 0.4 + 0.01 * x.powf(p));
            let got = observed_order(h, f).unwrap();
            assert!((got - p).abs() < 1e-9, "order {got} for {p}");
        }
        assert!(observed_order(h, [1.0, 0.9, 0.95]).is_none(), "oscillating");
        assert!(observed_order(h, [1.0, 1.0, 1.0]).is_none(), "flat");
    }

    #[test]
    fn exact_heat_crossed_has_its_limits() {
        // Small a^2 t: the contact resistance dominates, Q ~ h dT t.
        let (e1, e2) = (1.1e4, 5.0e3);
        let q = heat_crossed_exact(100.0, 0.0, 10.0, e1, e2, 1e-6);
        assert!((q / (10.0 * 100.0 * 1e-6) - 1.0).abs() < 1e-3, "{q}");
        // Large a^2 t: ideal contact, Q -> 2 dT e1 e2 / (e1 + e2) sqrt(t / pi) (minus the resistance's lag).
        let t = 1e-3;
        let ideal = 2.0 * 100.0 * e1 * e2 / (e1 + e2) * (t / PI).sqrt();
        let q = heat_crossed_exact(100.0, 0.0, 1e12, e1, e2, t);
        assert!((q / ideal - 1.0).abs() < 1e-4, "{q} vs {ideal}");
        // The two branches of erfcx meet.
        assert!((erfcx(0.999_999_999) / erfcx(1.0) - 1.0).abs() < 1e-8);
        // erfc(2) = 4.677734981047266e-3 (Abramowitz & Stegun table 7.1).
        assert!((erfcx(2.0) * (-4.0f64).exp() / 4.677_734_981_047_266e-3 - 1.0).abs() < 1e-10);
    }
}
