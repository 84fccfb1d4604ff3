//! The Rust mirrors of WGSL structs and the pass table agree with the shaders (parsed and validated with naga, no
//! GPU needed).
// Index loops mirror the twins; `!(a <= b)` is deliberate: NaN must count as "not below".
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
use encase::ShaderType;
use splat::gpu::layout::status_slot;
use splat::gpu::passes::{
    bindings, common_wgsl, full_source, Access, PASSES, SCAN_BLOCK, WORKGROUP_SIZE,
};

fn parse(src: &str, what: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{what}: {}", e.emit_to_string(src)))
}

/// Member names, offsets and sizes of a struct as naga lays it out from the WGSL the passes compile.
fn naga_layout(name: &str) -> (Vec<String>, Vec<usize>, usize) {
    let module = parse(&common_wgsl(), "common.wgsl");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("struct {name} in common.wgsl"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is a struct")
    };
    (
        members.iter().map(|m| m.name.clone().unwrap()).collect(),
        members.iter().map(|m| m.offset as usize).collect(),
        layouter[handle].size as usize,
    )
}

/// The structs shared with the host are declared once (`shared_struct!` in src/gpu/layout.rs); what naga makes of
/// their WGSL must be the Rust layout: the same members at the same offsets, the same size (for the uniform
/// `Params`, the size encase writes).
#[test]
fn shared_structs_have_the_rust_layout_in_wgsl() {
    use splat::gpu::layout::{GpuMaterial, GpuParams, GpuStep};
    let check = |wgsl: &str, members: &[(&str, &str)], offsets: Vec<usize>, size: usize| {
        let (names, at, bytes) = naga_layout(wgsl);
        let rust: Vec<&str> = members.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, rust, "members of {wgsl}");
        assert_eq!(at, offsets, "offsets of {wgsl}");
        assert_eq!(bytes, size, "size of {wgsl}");
    };
    check(
        GpuParams::WGSL_NAME,
        GpuParams::MEMBERS,
        GpuParams::offsets(),
        GpuParams::min_size().get() as usize,
    );
    check(
        GpuMaterial::WGSL_NAME,
        GpuMaterial::MEMBERS,
        GpuMaterial::offsets(),
        std::mem::size_of::<GpuMaterial>(),
    );
    check(
        GpuStep::WGSL_NAME,
        GpuStep::MEMBERS,
        GpuStep::offsets(),
        std::mem::size_of::<GpuStep>(),
    );
}

fn const_literal(module: &naga::Module, name: &str) -> naga::Literal {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("const {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(l) => l,
        ref e => panic!("const {name} is {e:?}"),
    }
}

fn const_u32(module: &naga::Module, name: &str) -> u32 {
    match const_literal(module, name) {
        naga::Literal::U32(v) => v,
        l => panic!("const {name} is {l:?}"),
    }
}

fn const_f32(module: &naga::Module, name: &str) -> f32 {
    match const_literal(module, name) {
        naga::Literal::F32(v) => v,
        l => panic!("const {name} is {l:?}"),
    }
}

#[test]
fn shared_constants_match() {
    let module = parse(&common_wgsl(), "common.wgsl");
    assert_eq!(const_u32(&module, "WG"), WORKGROUP_SIZE);
    assert_eq!(const_u32(&module, "ST_SLOTS") as usize, status_slot::SLOTS);
    assert_eq!(
        const_u32(&module, "ST_FALLBACK") as usize,
        status_slot::FALLBACK
    );
    assert_eq!(
        const_u32(&module, "ST_OVERFLOW") as usize,
        status_slot::OVERFLOW
    );
    assert_eq!(const_u32(&module, "ST_NAN") as usize, status_slot::NAN);
    assert_eq!(
        const_u32(&module, "ST_MAX_NBR") as usize,
        status_slot::MAX_NBR
    );
    assert_eq!(
        const_u32(&module, "ST_BAD_POS") as usize,
        status_slot::BAD_POS
    );
    let scan = PASSES.iter().find(|p| p.name == "grid_scan").unwrap();
    let m = parse(&full_source(scan), "grid_scan");
    assert_eq!(const_u32(&m, "SCAN_BLOCK"), SCAN_BLOCK);
    // The contact table's value for ideal contact, and the contact flux's shortest path (src/contact.rs).
    let thermal = PASSES.iter().find(|p| p.name == "thermal").unwrap();
    let m = parse(&full_source(thermal), "thermal");
    assert_eq!(
        const_f32(&m, "CONTACT_CONTINUUM"),
        splat::contact::CONTINUUM
    );
    assert_eq!(
        const_f32(&m, "CONTACT_MIN_PATH") as f64,
        splat::contact::CONTACT_MIN_PATH
    );
    // The mechanics table's codes and layout, and the separating contact's heat constants (src/contact.rs).
    let sep = PASSES.iter().find(|p| p.name == "contact_force").unwrap();
    let m = parse(&full_source(sep), "contact_force");
    use splat::contact as c;
    for (name, want) in [
        ("MECH_BONDED", c::MECH_BONDED as f64),
        ("MECH_FRICTIONLESS", c::MECH_FRICTIONLESS as f64),
        ("MECH_FRICTION", c::MECH_FRICTION as f64),
        ("MECH_IDEAL_CONDUCTANCE", c::MECH_IDEAL_CONDUCTANCE as f64),
        ("SEPARATED_MIN_PATH", c::CONTACT_MIN_PATH),
    ] {
        assert_eq!(
            const_f32(&m, name) as f64,
            want,
            "contact_force.wgsl {name}"
        );
    }
    assert_eq!(const_u32(&m, "MECH_ENTRY") as usize, c::MECH_ENTRY);
    // The neighbour-list entry of a mirror image: slot bits and mask (src/symmetry.rs).
    let nb = PASSES.iter().find(|p| p.name == "neighbours").unwrap();
    let m = parse(&full_source(nb), "neighbours");
    assert_eq!(const_u32(&m, "NBR_SLOT_BITS"), splat::symmetry::SLOT_BITS);
    assert_eq!(const_u32(&m, "NBR_SLOT_MASK"), splat::symmetry::SLOT_MASK);
}

#[test]
fn every_pass_validates_and_matches_its_binding_table() {
    for def in splat::gpu::passes::all_passes() {
        let src = full_source(def);
        let module = parse(&src, def.name);
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", def.name, e.emit_to_string(&src)));
        let mut bound: Vec<(u32, String, Access)> = module
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{}: all bindings in group 0", def.name);
                let a = match g.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access }
                        if access.contains(naga::StorageAccess::STORE) =>
                    {
                        Access::ReadWrite
                    }
                    naga::AddressSpace::Storage { .. } => Access::Read,
                    s => panic!("{}: unexpected space {s:?}", def.name),
                };
                Some((b.binding, g.name.clone().unwrap_or_default(), a))
            })
            .collect();
        bound.sort_by_key(|(b, _, _)| *b);
        // The engine's reflection of the WGSL (bindings by name) must read what naga reads.
        let table: Vec<(u32, String, Access)> = bindings(def)
            .into_iter()
            .map(|b| (b.index, b.name, b.access))
            .collect();
        assert_eq!(
            bound, table,
            "bindings of shaders/{}.wgsl vs the engine's reflection",
            def.name
        );
        for e in def.entries {
            assert!(
                module.entry_points.iter().any(|ep| ep.name == *e),
                "{}: no entry point {e}",
                def.name
            );
        }
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("shaders")
            .join(format!("{}.wgsl", def.name));
        assert!(
            file.exists(),
            "pass `{}` has no file {}",
            def.name,
            file.display()
        );
    }
}
