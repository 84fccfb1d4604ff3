//! `splat render`: the frames of a finished run drawn again (another field, camera or style).

use std::path::Path;

use crate::gpu::GpuContext;

/// `splat render` of the run in `dir`; says how many frames it drew.
pub fn render_command(
    ctx: &GpuContext,
    dir: &Path,
    field: Option<&str>,
    camera: Option<&str>,
    style: Option<&str>,
    force: bool,
) -> anyhow::Result<()> {
    let n = crate::io::frames::render_dir(ctx, dir, field, camera, style, force)
        .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    println!("rendered {n} frames into {}", dir.join("frames").display());
    Ok(())
}
