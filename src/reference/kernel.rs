//! Twin of the kernels in `shaders/common/common.wgsl` (`kernel_wf`, `kernel_w4`): the f64 kernels of
//! [`crate::kernel`].
pub use crate::kernel::{gpu_id, kernel_w4, kernel_wf};
