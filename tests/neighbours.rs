//! Cell-list neighbour search on the GPU against the f64 brute force and the twins of its integer passes.
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
mod common;
use common::*;
use splat::gpu::engine::GRID_HEADER_WORDS;
use splat::gpu::{Engine, OperatorConfig};
use splat::reference::grid;
use splat::scene::NeighbourMode;

/// Pairs whose squared distance is this close (relative) to the squared support radius may be decided either way
/// by f32 rounding; they are reported, and allowed on either side.
const CUTOFF_AMBIGUITY_REL: f64 = 1e-5;

fn d2(a: [f32; 3], b: [f32; 3]) -> f64 {
    (0..3).map(|k| (a[k] as f64 - b[k] as f64).powi(2)).sum()
}

/// Compares GPU lists with the brute force exactly (up to cut-off-ambiguous pairs); returns the ambiguous count.
fn check_against_brute_force(name: &str, e: &Engine, pos: &[[f32; 3]], support: f64) -> usize {
    let gpu = e.neighbour_lists().unwrap();
    let brute = grid::brute_force_neighbours(pos, support);
    let s2 = support * support;
    let mut ambiguous = 0;
    for i in 0..pos.len() {
        let mut g = gpu[i].clone();
        g.sort_unstable();
        let n_before = g.len();
        g.dedup();
        assert_eq!(
            n_before,
            g.len(),
            "{name}: particle {i} has a duplicated neighbour"
        );
        assert!(
            !g.contains(&(i as u32)),
            "{name}: particle {i} lists itself"
        );
        let b = &brute[i];
        let strict =
            |j: &u32| (d2(pos[*j as usize], pos[i]) - s2).abs() > CUTOFF_AMBIGUITY_REL * s2;
        let gs: Vec<u32> = g.iter().cloned().filter(strict).collect();
        let bs: Vec<u32> = b.iter().cloned().filter(strict).collect();
        ambiguous += g.len() - gs.len();
        assert_eq!(
            gs, bs,
            "{name}: neighbour list of particle {i} differs from the brute force"
        );
    }
    // Symmetry: j in N(i) <=> i in N(j), which the pair form of A relies on.
    for (i, l) in gpu.iter().enumerate() {
        for &j in l {
            assert!(
                gpu[j as usize].contains(&(i as u32)),
                "{name}: {i}->{j} not symmetric"
            );
        }
    }
    ambiguous
}

/// Grid passes vs twins (exact), and the reorder is a permutation that moved the data with it.
fn check_grid_passes(name: &str, e: &Engine, before: &[[f32; 3]], _cfg: &OperatorConfig) {
    let p = e.params;
    let lo = [p.roi_lo_x, p.roi_lo_y, p.roi_lo_z];
    let hi = [p.roi_hi_x, p.roi_hi_y, p.roi_hi_z];
    let cap = p.n_buckets - 1;
    let g = grid::grid_setup(before, p.inv_cell, lo, hi, cap);
    let (keys, counts) = grid::grid_key(before, p.inv_cell, lo, hi, &g, cap);
    let starts = grid::grid_scan(&counts);
    let mut sorted = grid::grid_scatter(&keys, &starts);
    let slot_cell = grid::grid_sort_cells(&mut sorted, &starts);
    let header = GRID_HEADER_WORDS as usize;
    let cells = e.read_u32("cells", header + cap as usize + 1).unwrap();
    assert_eq!(&cells[6..9], &g.dims, "{name}: grid dimensions");
    assert_eq!(
        [cells[9] as i32, cells[10] as i32, cells[11] as i32],
        g.origin,
        "{name}: grid origin"
    );
    assert_eq!(cells[12], g.coarse, "{name}: coarsening");
    assert_eq!(cells[13], g.cells(), "{name}: cells in use");
    assert_eq!(&cells[header..], &starts[..], "{name}: cell starts");
    assert_eq!(
        e.read_u32("cell_key", before.len()).unwrap(),
        slot_cell,
        "{name}: cell of each slot"
    );
    assert!(
        e.read_u32("cell_count", cap as usize + 1)
            .unwrap()
            .iter()
            .all(|c| *c == 0),
        "{name}: cell counts are cleared for the next sort"
    );
    assert_eq!(
        e.read_u32("sorted", before.len()).unwrap(),
        sorted,
        "{name}: sorted"
    );
    // Permutation: every slot's id appears once, and the data travelled with it.
    let ids = e.order().to_vec();
    let mut seen = vec![false; ids.len()];
    for &id in &ids {
        assert!(
            !seen[id as usize],
            "{name}: id {id} duplicated by the reorder"
        );
        seen[id as usize] = true;
    }
    assert!(
        seen.iter().all(|s| *s),
        "{name}: a particle was dropped by the reorder"
    );
    let raw = e.read_f32("pos", 4 * before.len()).unwrap();
    let reordered = grid::reorder(&sorted, before);
    for (k, r) in reordered.iter().enumerate() {
        assert_eq!(
            &raw[4 * k..4 * k + 3],
            r,
            "{name}: slot {k} position not moved with its particle"
        );
    }
}

/// Runs a case with both candidate layouts (lists and masks).
fn run_case(name: &str, pos: &[[f32; 3]], cfg: &OperatorConfig) {
    for mode in [NeighbourMode::List, NeighbourMode::Mask] {
        let cfg = OperatorConfig { mode, ..*cfg };
        run_case_in(&format!("{name} ({mode:?})"), pos, &cfg);
    }
}

fn run_case_in(name: &str, pos: &[[f32; 3]], cfg: &OperatorConfig) {
    let ctx = gpu();
    let vol = vec![1.0f32; pos.len()];
    let mut e = Engine::new(ctx, cfg, pos, &vol).unwrap();
    e.run(&[splat::gpu::Stage::Search]).unwrap();
    let st = e.read_status().unwrap();
    st.check(cfg.max_neighbours).unwrap();
    check_grid_passes(name, &e, pos, cfg);
    let amb = check_against_brute_force(name, &e, pos, 2.0 * cfg.h);
    // A second search starts from the reordered state: still exact, the caller's order still tracked.
    let now: Vec<[f32; 3]> = {
        let raw = e.read_f32("pos", 4 * pos.len()).unwrap();
        raw.chunks(4).map(|c| [c[0], c[1], c[2]]).collect()
    };
    e.run(&[splat::gpu::Stage::Search]).unwrap();
    check_grid_passes(&format!("{name} (2nd search)"), &e, &now, cfg);
    let amb2 = check_against_brute_force(name, &e, pos, 2.0 * cfg.h);
    println!(
        "{name}: {} particles, max neighbours {}, cut-off-ambiguous pairs {amb}/{amb2}",
        pos.len(),
        st.max_neighbours
    );
}

#[test]
fn random_cloud_matches_brute_force() {
    let p = to_f32(&random_cloud(2000, 10.0, 7));
    run_case("random cloud", &p, &config(0.9));
}

#[test]
fn lattice_matches_brute_force() {
    let p = lattice([12, 12, 12], 1.0, [-3.0, -5.0, 2.0]);
    run_case("lattice", &to_f32(&p), &config(1.2));
    let mut q = lattice([10, 10, 10], 0.5, [0.0; 3]);
    jitter(&mut q, 0.2, 3);
    run_case("jittered lattice", &to_f32(&q), &config(0.6));
}

#[test]
fn clustered_matches_brute_force() {
    let mut p = Vec::new();
    for (c, seed) in [
        ([0.0, 0.0, 0.0], 1u64),
        ([5.0, 1.0, 2.0], 2),
        ([-4.0, 3.0, -1.0], 3),
    ] {
        for q in random_cloud(400, 1.0, seed) {
            p.push([c[0] + q[0], c[1] + q[1], c[2] + q[2]]);
        }
    }
    p.extend(random_cloud(300, 20.0, 9));
    let mut cfg = config(0.3);
    cfg.max_neighbours = 512;
    run_case("clustered", &to_f32(&p), &cfg);
}

#[test]
fn widely_separated_and_far_flung() {
    let mut p = lattice([6, 6, 6], 1.0, [0.0; 3]);
    for (k, off) in [1.0e3, -2.5e4, 1.0e6, -1.0e7].iter().enumerate() {
        for q in lattice([3, 3, 2], 1.0, [*off, k as f64, -off]) {
            p.push(q);
        }
    }
    // Beyond the cell clamp (1e9 cells of 2.4 m): these share clamped edge cells; distances still decide.
    p.push([1.0e12, 0.0, 0.0]);
    p.push([1.0e12, 0.5, 0.0]);
    p.push([2.0e12, 0.0, 0.0]);
    p.push([-3.0e15, 7.0, 1.0e14]);
    run_case("widely separated", &to_f32(&p), &config(1.2));
}

#[test]
fn identical_positions() {
    let mut p = lattice([5, 5, 5], 1.0, [0.0; 3]);
    for _ in 0..20 {
        p.push([2.0, 2.0, 2.0]);
    }
    for _ in 0..5 {
        p.push([10.0, 10.0, 10.0]);
    }
    run_case("identical positions", &to_f32(&p), &config(1.2));
}

#[test]
fn multi_chunk_prefix_sum() {
    // 2^21 buckets = 2048 scan blocks: scan_blocks loops over two chunks with a carry.
    let p = to_f32(&random_cloud(1500, 8.0, 11));
    let mut cfg = config(0.8);
    cfg.hash_load = 1024.0;
    assert!(cfg.gpu_params(p.len()).n_blocks > 1024);
    run_case("multi-chunk scan", &p, &cfg);
}

#[test]
fn overflow_is_reported_not_silent() {
    let p = to_f32(&lattice([6, 6, 6], 1.0, [0.0; 3]));
    let mut cfg = config(1.2);
    cfg.max_neighbours = 8;
    let ctx = gpu();
    let vol = vec![1.0f32; p.len()];
    let mut e = Engine::new(ctx, &cfg, &p, &vol).unwrap();
    e.run(&[splat::gpu::Stage::Search]).unwrap();
    let err = e
        .read_status()
        .unwrap()
        .check(cfg.max_neighbours)
        .unwrap_err();
    assert!(err.to_string().contains("max_neighbours"), "{err}");
}

#[test]
fn non_finite_position_is_reported() {
    let mut p = to_f32(&lattice([4, 4, 4], 1.0, [0.0; 3]));
    p[5] = [f32::NAN, 0.0, 0.0];
    let cfg = config(1.2);
    let ctx = gpu();
    let vol = vec![1.0f32; p.len()];
    let mut e = Engine::new(ctx, &cfg, &p, &vol).unwrap();
    e.run(&[splat::gpu::Stage::Search]).unwrap();
    let st = e.read_status().unwrap();
    assert_eq!(st.bad_positions, 1);
    // The count is of particle-steps (a bad particle counts once per step it stays bad), and says so.
    let err = st.check(cfg.max_neighbours).unwrap_err().to_string();
    assert!(err.contains("1 particle-steps"), "{err}");
}

/// The skin: particles drift by less than half the skin and the masks are not rebuilt, yet the pairs the passes see
/// equal the brute force at the new positions; past half the skin the GPU sorts again on its own.
#[test]
fn skin_keeps_neighbours_exact_between_sorts() {
    skin_case(NeighbourMode::List);
    skin_case(NeighbourMode::Mask);
}

fn skin_case(mode: NeighbourMode) {
    use splat::gpu::engine::{Features, ParticleState, PhysicsConfig, Stage};
    use splat::gpu::layout::status_slot;
    use splat::gpu::layout::{GpuMaterial, GpuStep};
    let pos = to_f32(&random_cloud(600, 6.0, 5));
    let n = pos.len();
    // Lists of 256: a random cloud's densest spots then fit (a tight list would sort every step, tested below).
    let cfg = OperatorConfig {
        mode,
        max_neighbours: 256,
        ..config(1.0)
    };
    // Random velocities of unit size: a step of dt moves a particle by at most dt.
    let vel: Vec<[f32; 3]> = to_f32(&random_cloud(n, 2.0, 9))
        .iter()
        .map(|v| {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-6);
            [v[0] / l, v[1] / l, v[2] / l]
        })
        .collect();
    let state = ParticleState {
        pos: pos.clone(),
        vel,
        mass: vec![1.0; n],
        rho: vec![1.0; n],
        pword: vec![0; n],
        heat: Vec::new(),
    };
    let features = Features {
        clamped: false,
        ..Features::default()
    };
    let mut e = Engine::with_state(
        gpu(),
        &cfg,
        &PhysicsConfig::default(),
        features,
        &state,
        &[GpuMaterial::unit()],
    )
    .unwrap();
    e.run(&[Stage::Search]).unwrap();
    let tight = e.read_u32("status", status_slot::SLOTS).unwrap()[status_slot::TIGHT];
    assert_eq!(tight, 0, "{mode:?}: no particle's candidates overflow");
    let sorts0 = e.sorts().unwrap();
    // Half the skin is 0.125 h = 0.125: steps of 0.03 move a particle at most 0.03 each. The twin of grid_plan
    // predicts the step that sorts.
    let dt = 0.03f32;
    let mut resorted_at = None;
    let mut bound = 0.0f32;
    let mut expected = None;
    for step in 1..=8 {
        let (sort, b) = grid::grid_plan(bound, dt, e.params.skin_half, false, false);
        bound = b;
        if sort && expected.is_none() {
            expected = Some(step);
        }
    }
    for step in 1..=8 {
        e.write_step(&GpuStep {
            dt,
            t_stop: 1.0,
            ..GpuStep::default()
        });
        e.run(&[Stage::Drift, Stage::Neighbours]).unwrap();
        let sorts = e.sorts().unwrap() - sorts0;
        let raw = e.read_f32("pos", 4 * n).unwrap();
        let slot_pos: Vec<[f32; 3]> = raw.chunks(4).map(|c| [c[0], c[1], c[2]]).collect();
        let mut now = vec![[0.0f32; 3]; n];
        for (s, id) in e.order().iter().enumerate() {
            now[*id as usize] = slot_pos[s];
        }
        check_against_brute_force(&format!("skin, step {step}"), &e, &now, 2.0 * cfg.h);
        let bound = step as f32 * dt;
        if sorts == 0 {
            assert!(
                bound <= 0.125 + 1e-6,
                "step {step}: moved up to {bound} without a sort"
            );
        } else if resorted_at.is_none() {
            resorted_at = Some(step);
        }
    }
    // 0.03 per step: the bound passes 0.125 at step 5, which sorts.
    assert_eq!(
        expected,
        Some(5),
        "twin: the bound passes half the skin at step 5"
    );
    assert_eq!(
        resorted_at, expected,
        "the GPU sorts when the bound passes half the skin"
    );
    println!("skin 0.25 h, drift 0.03 h per step: sorted again at step 5 of 8, pairs exact at every step");
}

/// A list too short for a particle's candidates (the scene is denser than the mean volume says): that particle keeps
/// exactly its neighbours within 2h, counted, and the next step sorts again although nothing moved.
#[test]
fn overfull_list_keeps_the_neighbours_and_sorts_again() {
    use splat::gpu::engine::NbrLayout;
    use splat::gpu::layout::status_slot;
    let p = to_f32(&lattice([9, 9, 9], 1.0, [0.0; 3]));
    // h = 1.2: 56 lattice neighbours within 2h at most; within 2h + skin (2.7) up to 80 candidates.
    let mut cfg = OperatorConfig {
        mode: NeighbourMode::List,
        ..config(1.2)
    };
    cfg.max_neighbours = 60;
    // Volumes 8x the lattice cell: the estimate of the candidates is 1/8 of the truth, so the list holds
    // max_neighbours = 60 entries.
    let vol = vec![8.0f32; p.len()];
    let mut e = Engine::new(gpu(), &cfg, &p, &vol).unwrap();
    assert_eq!(e.nbr_layout(), NbrLayout::List { cap: 60 });
    e.run(&[splat::gpu::Stage::Search]).unwrap();
    let st = e.read_status().unwrap();
    st.check(cfg.max_neighbours).unwrap();
    let words = e.read_u32("status", status_slot::SLOTS).unwrap();
    assert!(
        words[status_slot::TAIL] > 0 && words[status_slot::TIGHT] == words[status_slot::TAIL],
        "interior particles overflow the list and are marked: tail {}, tight {}",
        words[status_slot::TAIL],
        words[status_slot::TIGHT]
    );
    check_against_brute_force("overfull list", &e, &p, 2.0 * cfg.h);
    let sorts0 = e.sorts().unwrap();
    e.run(&[splat::gpu::Stage::Neighbours]).unwrap();
    assert_eq!(
        e.sorts().unwrap(),
        sorts0 + 1,
        "a tight list holds for one step: the next sorts"
    );
    check_against_brute_force("overfull list, sorted again", &e, &p, 2.0 * cfg.h);
    println!(
        "overfull list: {} of {} particles kept only their neighbours",
        words[status_slot::TIGHT],
        p.len()
    );
}

/// Lists and masks hold the same candidates in the same (row) order, so every pass sums the same pairs in the
/// same order: a moving, heated run with the artificial viscosity and the hourglass restraint on ends bit for bit
/// equal in both layouts.
#[test]
fn list_and_mask_runs_are_bit_identical() {
    use splat::scene::Scene;
    use splat::sim::Simulation;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/tiny_box.toml");
    let run = |mode: &str| {
        let scene = Scene::from_file_with_overrides(
            &path,
            &[
                format!("neighbours.mode=\"{mode}\""),
                "bodies.0.velocity=[30.0, 0.0, -20.0]".into(),
                "bodies.0.temperature=1400".into(),
                "mechanics.av_alpha=0.1".into(),
                "mechanics.hourglass=0.05".into(),
                "run.t_end=2e-9".into(),
            ],
        )
        .unwrap();
        let t_end = scene.run.t_end;
        let mut sim = Simulation::new(gpu(), scene).unwrap();
        let is_list = sim.engine.nbr_layout().is_list();
        let s = sim.advance_to(t_end, |_| {}).unwrap();
        (is_list, s)
    };
    let (l_is_list, l) = run("list");
    let (m_is_list, m) = run("mask");
    assert!(l_is_list && !m_is_list, "the layouts asked for");
    assert!(
        l.step.steps > 0 && l.step.steps == m.step.steps,
        "same steps"
    );
    assert_eq!(l.pos, m.pos, "positions");
    assert_eq!(l.vel, m.vel, "velocities");
    assert_eq!(l.energy, m.energy, "energy ledger");
    assert_eq!(l.dev, m.dev, "deviatoric stress");
    println!("list and mask: {} steps, bit-identical state", l.step.steps);
}

/// Lists that cannot fit one storage binding: asked for explicitly, a clear error before anything large is
/// allocated; with `auto`, the masks instead.
#[test]
fn lists_too_large_for_a_binding_are_refused_or_replaced() {
    use splat::gpu::engine::NbrLayout;
    use splat::gpu::GpuError;
    let p = to_f32(&lattice([21, 21, 21], 1.0, [0.0; 3]));
    let vol = vec![1.0f32; p.len()];
    let ctx = gpu();
    // 4097 words per particle: 9261 particles need 145 MiB, over lavapipe's 128 MiB binding.
    let big = OperatorConfig {
        max_neighbours: 4096,
        ..config(1.2)
    };
    assert!(4 * 4097 * p.len() as u64 > ctx.binding_limit());
    let list = OperatorConfig {
        mode: NeighbourMode::List,
        ..big
    };
    match Engine::new(ctx.clone(), &list, &p, &vol) {
        Err(e @ GpuError::ListTooLarge { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("neighbours.mode") && msg.contains("mask"),
                "{msg}"
            );
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("lists over the binding limit were accepted"),
    }
    let auto = OperatorConfig {
        mode: NeighbourMode::Auto,
        ..big
    };
    let e = Engine::new(ctx, &auto, &p, &vol).unwrap();
    assert!(matches!(e.nbr_layout(), NbrLayout::Mask { .. }));
}
