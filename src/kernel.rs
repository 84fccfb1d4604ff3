//! The smoothing kernels in f64: the host's (contact presence, the GPU's kernel id) and the twins' (re-exported as
//! [`crate::reference::kernel`]), the same as `kernel_wf` and `kernel_w4` in `shaders/common/common.wgsl`.
use crate::scene::KernelKind;

/// The WGSL id of a kernel (`KERNEL_*` in common.wgsl).
pub fn gpu_id(k: KernelKind) -> u32 {
    match k {
        KernelKind::WendlandC2 => 0,
        KernelKind::CubicSpline => 1,
    }
}

/// (W, dW/dr / r) at distance r, support 2h. Wendland C2 (Wendland 1995) and cubic B-spline (Monaghan 1992), 3D.
pub fn kernel_wf(r: f64, h: f64, kind: KernelKind) -> (f64, f64) {
    let q = r / h;
    if q >= 2.0 {
        return (0.0, 0.0);
    }
    let h3 = h * h * h;
    match kind {
        KernelKind::CubicSpline => {
            let sigma = 1.0 / (std::f64::consts::PI * h3);
            if q < 1.0 {
                (
                    sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q),
                    sigma * (-3.0 + 2.25 * q) / (h * h),
                )
            } else {
                let t = 2.0 - q;
                (
                    sigma * 0.25 * t * t * t,
                    sigma * (-0.75 * t * t) / (q * h * h),
                )
            }
        }
        KernelKind::WendlandC2 => {
            let alpha = 21.0 / (16.0 * std::f64::consts::PI * h3);
            let t = 1.0 - 0.5 * q;
            let t3 = t * t * t;
            (
                alpha * t3 * t * (2.0 * q + 1.0),
                -5.0 * alpha * t3 / (h * h),
            )
        }
    }
}

/// w = (W, grad_r W) at r = d = x_j - x_i.
pub fn kernel_w4(d: [f64; 3], h: f64, kind: KernelKind) -> [f64; 4] {
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let (w, f) = kernel_wf(r, h, kind);
    [w, f * d[0], f * d[1], f * d[2]]
}
