//! Rust mirrors of the structs shared with WGSL (`shaders/common/common.wgsl`). One source of truth per struct; the
//! layout test in `tests/layout.rs` pins sizes against the WGSL declarations.

use encase::ShaderType;

/// Mirrors WGSL `Params`. Uniform block of every pass.
#[derive(Debug, Clone, Copy, ShaderType, PartialEq)]
pub struct GpuParams {
    /// Particle count.
    pub n: u32,
    /// Hash-table size (power of two).
    pub n_buckets: u32,
    /// Neighbour-list capacity per particle, self excluded.
    pub max_nbr: u32,
    /// Kernel id, see [`crate::kernel::KernelKind::gpu_id`].
    pub kernel: u32,
    /// Smoothing length h, m.
    pub h: f32,
    /// 1 / cell size, 1/m; the cell size is the support radius 2h.
    pub inv_cell: f32,
    /// Square of the support radius, m^2.
    pub support2: f32,
    /// Condition-number threshold of the h-scaled correction matrix.
    pub cond_max: f32,
    /// Blocks of the bucket prefix sum (`SCAN_BLOCK` buckets each).
    pub n_blocks: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

impl GpuParams {
    /// The bytes of the uniform buffer, laid out by encase.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut buf = encase::UniformBuffer::new(Vec::<u8>::new());
        buf.write(self)
            .expect("GpuParams is a fixed-size uniform struct");
        buf.into_inner()
    }
}

/// Slots of the status word (WGSL `ST_*`).
pub mod status_slot {
    pub const FLAGS: usize = 0;
    pub const FALLBACK: usize = 1;
    pub const OVERFLOW: usize = 2;
    pub const NAN: usize = 3;
    pub const MAX_NBR: usize = 4;
    pub const BAD_POS: usize = 5;
    /// Length of the status array (WGSL `ST_SLOTS`).
    pub const SLOTS: usize = 8;
}

/// Bits of the `FLAGS` slot (WGSL `FLAG_*`).
pub mod status_flag {
    pub const NAN: u32 = 1;
    pub const NBR_OVERFLOW: u32 = 2;
    pub const FALLBACK: u32 = 4;
    pub const BAD_POS: u32 = 8;
}

/// Bytes of one mat4x4<f32> record (the correction matrix B), column-major like WGSL.
pub const MAT4_BYTES: u64 = 64;
