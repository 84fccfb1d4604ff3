//! The building of the engine's bind groups from the bind-group table ([`crate::gpu::groups`]), and the operator
//! scratch's buffers and groups.

use super::{storage_buffer, Engine};
use crate::gpu::groups::{group_key, reorder_entries, GroupSpec, SCRATCH_GROUPS};
use crate::gpu::plan::OPERATOR_SCRATCH;

impl Engine {
    /// Builds the bind groups of `specs`, one per entry point of each group's pass (keyed `group/entry`, see
    /// [`group_key`]), each binding only what that entry uses.
    pub(in crate::gpu) fn build_groups(&mut self, specs: &[GroupSpec]) {
        let mut built = Vec::new();
        for (key, pass, renames) in specs {
            let rename = |binding: &str| -> String {
                renames
                    .iter()
                    .find(|(b, _)| *b == binding)
                    .map_or(binding, |(_, to)| *to)
                    .to_string()
            };
            for e in &self.passes[pass].entries {
                let g = self.passes[pass].bind(&self.ctx.device, e.name, key, |binding| {
                    self.resolve(&rename(binding))
                });
                let bytes = e
                    .bindings
                    .iter()
                    .map(|b| {
                        let name = rename(&b.name);
                        if self.bufs.contains_key(name.as_str()) || name == "P" {
                            self.resolve(&name).size()
                        } else {
                            0
                        }
                    })
                    .sum();
                built.push((group_key(key, e.name), g, bytes));
            }
        }
        for (k, g, bytes) in built {
            self.groups.insert(k.clone(), g);
            self.group_bytes.insert(k, bytes);
        }
        for (field, words) in &self.reordered {
            let scratch = if self.bufs.contains_key("velgrad") {
                "velgrad"
            } else {
                "scratch"
            };
            let (gather_entry, back_entry) = reorder_entries(*words);
            let gather =
                self.passes["reorder"].bind(&self.ctx.device, gather_entry, field, |b| match b {
                    "src" => self.resolve(field),
                    "dst" => self.resolve(scratch),
                    other => self.resolve(other),
                });
            let back =
                self.passes["reorder"].bind(&self.ctx.device, back_entry, field, |b| match b {
                    "src" => self.resolve(scratch),
                    "dst" => self.resolve(field),
                    other => self.resolve(other),
                });
            self.groups
                .insert(group_key(&format!("reorder_{field}"), gather_entry), gather);
            self.groups
                .insert(group_key(&format!("copy_{field}"), back_entry), back);
        }
    }

    /// Allocates the operator scratch of the tests, the bench and the diagnostics (once).
    pub(in crate::gpu) fn ensure_scratch(&mut self) {
        if self.bufs.contains_key("in_s") {
            return;
        }
        for (name, per) in OPERATOR_SCRATCH {
            let b = storage_buffer(&self.ctx.device, name, per * self.n as u64);
            self.bufs.insert(name, b);
        }
        self.build_groups(SCRATCH_GROUPS);
    }

    /// Frees the operator scratch (and its bind groups) once a run's diagnostics are done with it: it is not run
    /// state, and would hold GPU memory for the whole run. It is allocated again on next use.
    pub fn release_scratch(&mut self) {
        for (name, _) in OPERATOR_SCRATCH {
            self.bufs.remove(name);
        }
        let scratch_group = |k: &String| {
            SCRATCH_GROUPS
                .iter()
                .any(|(g, _, _)| k.starts_with(&format!("{g}/")))
        };
        self.groups.retain(|k, _| !scratch_group(k));
        self.group_bytes.retain(|k, _| !scratch_group(k));
    }
}
