//! The pass schedule, built from the scene as data: what runs, in order, and why. `splat check` prints it.

use crate::scene::Scene;

/// One scheduled dispatch group: a pass of the table and the entry points it runs.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ScheduledPass {
    /// Name in the pass table (`shaders/<name>.wgsl`).
    pub pass: &'static str,
    pub entries: Vec<&'static str>,
    /// Why the scene needs it.
    pub reason: &'static str,
}

/// The ordered passes of one evaluation.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Schedule {
    pub passes: Vec<ScheduledPass>,
}

impl Schedule {
    /// The schedule a scene requires. Until the mechanics land, every scene runs the neighbour search, the
    /// correction and one evaluation of the operators (diagnostics of `splat run`).
    pub fn for_scene(_scene: &Scene) -> Self {
        let p = |pass, entries: &[&'static str], reason| ScheduledPass {
            pass,
            entries: entries.to_vec(),
            reason,
        };
        Self {
            passes: vec![
                p(
                    "grid_key",
                    &["grid_key"],
                    "cell list: bucket and rank per particle",
                ),
                p(
                    "grid_scan",
                    &["scan_reduce", "scan_blocks", "scan_apply"],
                    "cell list: prefix sum of bucket counts",
                ),
                p(
                    "grid_scatter",
                    &["grid_scatter"],
                    "cell list: counting-sort scatter",
                ),
                p(
                    "grid_sort_cells",
                    &["grid_sort_cells"],
                    "cell list: deterministic order in buckets",
                ),
                p(
                    "reorder",
                    &["reorder_x4", "reorder_x1"],
                    "particle data into cell order",
                ),
                p("neighbours", &["neighbours"], "27-cell neighbour lists"),
                p(
                    "correction",
                    &["correction"],
                    "T_i, B_i = T_i^-1, condition check and fallback",
                ),
                p(
                    "gradient",
                    &["grad_scalar", "grad_vector"],
                    "operator diagnostics: G on linear fields",
                ),
                p(
                    "adjoint",
                    &["adjoint_vector", "adjoint_tensor"],
                    "operator diagnostics: pair sums of A",
                ),
            ],
        }
    }
}

impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, p) in self.passes.iter().enumerate() {
            writeln!(
                f,
                "  {:>2}. {:<16} [{}]  {}",
                k + 1,
                p.pass,
                p.entries.join(", "),
                p.reason
            )?;
        }
        Ok(())
    }
}
