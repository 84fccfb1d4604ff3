//! The engine's operator API and measurements for the tests, the bench and the diagnostics: neighbour lists
//! decoded on the host, the corrected operators G and A applied to given fields, the correction's matrices and
//! condition numbers, and per-stage GPU times.

use super::config::NbrLayout;
use super::context::GpuError;
use super::engine::Engine;
use super::groups::group_key;
use super::plan::{GRID_HEADER_WORDS, G_SORTS};
use super::stages::{sorts_only, Size, Stage};
use crate::symmetry::split_entry;

impl Engine {
    /// GPU time of each stage, s, the mean of `repeats` runs of the whole list (each stage one compute pass between
    /// two timestamps), or `None` when the adapter has no timestamp queries (`AdapterSummary::timestamps`). A stage
    /// with no dispatches for this scene takes 0.
    pub fn time_stages(
        &mut self,
        stages: &[Stage],
        repeats: usize,
    ) -> Result<Option<Vec<f64>>, GpuError> {
        if !self.ctx.summary.timestamps || stages.is_empty() {
            return Ok(None);
        }
        let dev = &self.ctx.device;
        let count = 2 * stages.len() as u32;
        let set = dev.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("sph.stage_times"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let bytes = 8 * count as u64;
        let resolved = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph.stage_times.resolve"),
            size: bytes.next_multiple_of(wgpu::QUERY_RESOLVE_BUFFER_ALIGNMENT),
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let period_ns = self.ctx.queue.get_timestamp_period() as f64;
        let mut total = vec![0.0f64; stages.len()];
        for _ in 0..repeats.max(1) {
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sph.stage_times"),
            });
            for (k, s) in stages.iter().enumerate() {
                self.encode_timed(
                    &mut enc,
                    *s,
                    Some(wgpu::ComputePassTimestampWrites {
                        query_set: &set,
                        beginning_of_pass_write_index: Some(2 * k as u32),
                        end_of_pass_write_index: Some(2 * k as u32 + 1),
                    }),
                );
            }
            enc.resolve_query_set(&set, 0..count, &resolved, 0);
            self.ctx.queue.submit([enc.finish()]);
            let ticks: Vec<u64> = self.read_raw(&resolved, bytes as usize)?;
            for (k, t) in total.iter_mut().enumerate() {
                *t += ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * period_ns * 1e-9;
            }
        }
        if stages.contains(&Stage::Search) || stages.contains(&Stage::Neighbours) {
            self.order = self.read_u32("ids", self.n)?;
        }
        Ok(Some(
            total
                .into_iter()
                .map(|t| t / repeats.max(1) as f64)
                .collect(),
        ))
    }

    /// Bytes bound by the dispatches of `stages` (each binding once per dispatch); a conditional re-sort counts
    /// its decision only (the bench reports the sorts per step beside it).
    pub fn bound_bytes(&self, stages: &[Stage]) -> u64 {
        let mut total = 0;
        for s in stages {
            for d in self.dispatches(*s) {
                // The conditional search binds only grid_plan unless it sorts; the reorder binds per field.
                if sorts_only(*s, &d) || d.size == Size::Reorder {
                    continue;
                }
                total += self
                    .group_bytes
                    .get(&group_key(d.group, d.entry))
                    .copied()
                    .unwrap_or(0);
            }
        }
        total
    }

    /// Sorts into cell order so far (forced and decided), read from the grid header.
    pub fn sorts(&self) -> Result<u32, GpuError> {
        Ok(self.read_u32("cells", G_SORTS + 1)?[G_SORTS])
    }

    /// How the candidates are stored between sorts.
    pub fn nbr_layout(&self) -> NbrLayout {
        self.nbr_layout
    }

    /// Hash-table size.
    pub fn n_buckets(&self) -> usize {
        self.params.n_buckets as usize
    }

    /// Neighbour lists in the caller's indexing: lists[i] = caller indices of i's neighbours, in the order the
    /// passes visit them. Decoded on the host from the grid and the candidate masks, exactly as
    /// `shaders/common/neighbours.wgsl` iterates them (valid after a search).
    pub fn neighbour_lists(&self) -> Result<Vec<Vec<u32>>, GpuError> {
        let slots = self.slot_neighbours()?;
        let mut out = vec![Vec::new(); self.n];
        for (s, list) in slots.iter().enumerate() {
            out[self.order[s] as usize] = list
                .iter()
                .map(|&e| {
                    let (j, m) = split_entry(e);
                    self.order[j as usize] | m << crate::symmetry::SLOT_BITS
                })
                .collect();
        }
        Ok(out)
    }

    /// Neighbour lists in slot order (slot indices), decoded from the grid and the masks.
    pub fn slot_neighbours(&self) -> Result<Vec<Vec<u32>>, GpuError> {
        let n = self.n;
        let cap = self.params.n_buckets as usize;
        let cells = self.read_u32("cells", GRID_HEADER_WORDS as usize + cap)?;
        let key = self.read_u32("cell_key", n)?;
        let words = self.params.nbr_words as usize;
        let nbr = self.read_u32("nbr", n * words)?;
        let is_list = self.nbr_layout.is_list();
        let pos = self.read_f32("pos", n * 4)?;
        let g = GRID_HEADER_WORDS as usize;
        let dims = [cells[6] as i64, cells[7] as i64, cells[8] as i64];
        let start = |c: usize| cells[g + c] as usize;
        let support2 = self.params.support2;
        let mut out = vec![Vec::new(); n];
        // The same f32 arithmetic as WGSL `nbr_take` and `nbr_within`.
        let within = |i: usize, j: usize| {
            let d = [
                pos[4 * j] - pos[4 * i],
                pos[4 * j + 1] - pos[4 * i + 1],
                pos[4 * j + 2] - pos[4 * i + 2],
            ];
            j != i && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < support2
        };
        let planes = self.cfg.symmetry;
        // An image entry (WGSL `nbr_take` with SYMMETRY): j's position reflected in f32 as `mirror_pos` does.
        let image_within = |i: usize, j: usize, m: u32| {
            let at = planes.at.map(|a| a as f32);
            let mut d2 = 0.0f32;
            for a in 0..3 {
                let x = pos[4 * j + a];
                let xj = if m & (1 << a) != 0 {
                    2.0 * at[a] - x
                } else {
                    x
                };
                let d = xj - pos[4 * i + a];
                d2 += d * d;
            }
            d2 < support2
        };
        for (i, list) in out.iter_mut().enumerate() {
            if is_list {
                for k in 0..nbr[i] as usize {
                    let e = nbr[(k + 1) * n + i];
                    let (j, m) = if planes.is_empty() {
                        (e, 0)
                    } else {
                        split_entry(e)
                    };
                    let keep = if m == 0 {
                        within(i, j as usize)
                    } else {
                        image_within(i, j as usize, m)
                    };
                    if keep {
                        list.push(e);
                    }
                }
                continue;
            }
            // Masks: the marked candidates of the rows, and all of them past the mask's end.
            let masked = 32 * words;
            let c = key[i] as i64;
            let cell = [
                c % dims[0],
                (c / dims[0]) % dims[1],
                c / (dims[0] * dims[1]),
            ];
            // The candidate sequence: rows of 5 cells along x, y inner, z outer.
            let mut k = 0usize;
            for dz in -2..=2i64 {
                for dy in -2..=2i64 {
                    let (y, z) = (cell[1] + dy, cell[2] + dz);
                    if y < 0 || z < 0 || y >= dims[1] || z >= dims[2] {
                        continue;
                    }
                    let x0 = (cell[0] - 2).max(0);
                    let x1 = (cell[0] + 2).min(dims[0] - 1);
                    let base = ((z * dims[1] + y) * dims[0]) as usize;
                    for j in start(base + x0 as usize)..start(base + x1 as usize + 1) {
                        let in_mask = k < masked;
                        let marked = in_mask && (nbr[i * words + k / 32] >> (k % 32)) & 1 == 1;
                        k += 1;
                        if in_mask && !marked {
                            continue;
                        }
                        if within(i, j) {
                            list.push(j as u32);
                        }
                    }
                }
            }
        }
        Ok(out)
    }

    /// Per-particle records of `words` f32 in slot order, returned in caller order.
    pub(super) fn by_caller<const W: usize>(&self, slot_data: &[f32]) -> Vec<[f32; W]> {
        let mut out = vec![[0.0f32; W]; self.n];
        for s in 0..self.n {
            let i = self.order[s] as usize;
            out[i].copy_from_slice(&slot_data[s * W..(s + 1) * W]);
        }
        out
    }

    fn upload_by_caller<const W: usize>(&self, name: &str, data: &[[f32; W]]) {
        assert_eq!(
            data.len(),
            self.n,
            "field length must equal the particle count"
        );
        let mut slot = vec![0.0f32; self.n * W];
        for s in 0..self.n {
            let i = self.order[s] as usize;
            slot[s * W..(s + 1) * W].copy_from_slice(&data[i]);
        }
        self.ctx
            .queue
            .write_buffer(&self.bufs[name], 0, bytemuck::cast_slice(&slot));
    }

    /// Positions (caller order), m.
    pub fn positions(&self) -> Result<Vec<[f32; 4]>, GpuError> {
        let raw = self.read_f32("pos", self.n * 4)?;
        Ok(self.by_caller::<4>(&raw))
    }

    /// Correction matrices B (column-major 4x4), caller order.
    pub fn bmat(&self) -> Result<Vec<[f32; 16]>, GpuError> {
        let raw = self.read_f32("bmat", self.n * 16)?;
        Ok(self.by_caller::<16>(&raw))
    }

    /// Moment matrices T (column-major 4x4), caller order (runs the diagnostic correction).
    pub fn tmat(&mut self) -> Result<Vec<[f32; 16]>, GpuError> {
        self.run(&[Stage::CorrectionDiagnostics])?;
        let raw = self.read_f32("tmat", self.n * 16)?;
        Ok(self.by_caller::<16>(&raw))
    }

    /// Scaled condition numbers (3.4e38 where singular), caller order.
    pub fn condition(&mut self) -> Result<Vec<f32>, GpuError> {
        self.run(&[Stage::CorrectionDiagnostics])?;
        let raw = self.read_f32("cond", self.n)?;
        Ok(self
            .by_caller::<1>(&raw)
            .into_iter()
            .map(|c| c[0])
            .collect())
    }

    /// (f~_i, (G f)_i) for a scalar field given in caller order.
    pub fn grad_scalar(&mut self, f: &[f32]) -> Result<Vec<[f32; 4]>, GpuError> {
        self.ensure_scratch();
        let f1: Vec<[f32; 1]> = f.iter().map(|v| [*v]).collect();
        self.upload_by_caller::<1>("in_s", &f1);
        self.run(&[Stage::GradScalar])?;
        let raw = self.read_f32("out_s", self.n * 4)?;
        Ok(self.by_caller::<4>(&raw))
    }

    /// L_i = (G v)_i, row-major 3x3, for a vector field in caller order.
    pub fn grad_vector(&mut self, v: &[[f32; 3]]) -> Result<Vec<[f32; 9]>, GpuError> {
        self.ensure_scratch();
        let v4: Vec<[f32; 4]> = v.iter().map(|a| [a[0], a[1], a[2], 0.0]).collect();
        self.upload_by_caller::<4>("in_v", &v4);
        self.run(&[Stage::GradVector])?;
        let raw = self.read_f32("out_v", self.n * 12)?;
        Ok(self
            .by_caller::<12>(&raw)
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[4], r[5], r[6], r[8], r[9], r[10]])
            .collect())
    }

    /// (A F)_i (scalar) for a vector field F in caller order.
    pub fn adjoint_vector(&mut self, f: &[[f32; 3]]) -> Result<Vec<f32>, GpuError> {
        self.ensure_scratch();
        let f4: Vec<[f32; 4]> = f.iter().map(|a| [a[0], a[1], a[2], 0.0]).collect();
        self.upload_by_caller::<4>("in_av", &f4);
        self.run(&[Stage::AdjointVector])?;
        let raw = self.read_f32("out_av", self.n)?;
        Ok(self
            .by_caller::<1>(&raw)
            .into_iter()
            .map(|c| c[0])
            .collect())
    }

    /// (A sigma)_i (vector) for a tensor field (row-major 3x3) in caller order.
    pub fn adjoint_tensor(&mut self, s: &[[f32; 9]]) -> Result<Vec<[f32; 3]>, GpuError> {
        self.ensure_scratch();
        let s12: Vec<[f32; 12]> = s
            .iter()
            .map(|a| {
                [
                    a[0], a[1], a[2], 0.0, a[3], a[4], a[5], 0.0, a[6], a[7], a[8], 0.0,
                ]
            })
            .collect();
        self.upload_by_caller::<12>("in_at", &s12);
        self.run(&[Stage::AdjointTensor])?;
        let raw = self.read_f32("out_at", self.n * 4)?;
        Ok(self
            .by_caller::<4>(&raw)
            .into_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect())
    }
}
