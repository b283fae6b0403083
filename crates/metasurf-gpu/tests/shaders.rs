//! The WGSL side checked without a GPU: every composed shader parses and validates with naga for
//! every GPU atom structure; every struct shared with WGSL has the layout naga gives it, member by
//! member; the render flags agree with their WGSL constants; and the splicer's errors say where.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use metasurf_core::atoms::AtomStructure;
use metasurf_gpu::device::shader::{compose, compose_source, PASSES};
use metasurf_gpu::gpu_data::{
    BuildParams, FateParams, FluidParams, GridInfo, LenParams, McParams, RenderParams, ScanParams,
    SimParams,
};
use metasurf_gpu::render::{RenderFlags, TestSwitches};
use std::mem::offset_of;

fn parse(pass: &str) -> naga::Module {
    let src = compose(pass, AtomStructure::Grid).unwrap();
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{pass}: {}", e.emit_to_string(&src)))
}

#[test]
fn every_composed_shader_validates() {
    for (name, _) in PASSES {
        for atoms in AtomStructure::GPU {
            let src = compose(name, atoms).expect("compose");
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{name} ({atoms:?}): {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name} ({atoms:?}): {e:?}"));
        }
    }
}

/// Asserts that WGSL struct `wgsl` of `module` has the size of `size` and, for every member,
/// the offset the Rust struct gives the member of the same name (`rust`: name → offset). Every
/// WGSL member that is not padding must be listed, so that a member added on one side only fails.
fn check_layout(module: &naga::Module, wgsl: &str, size: usize, rust: &[(&str, usize)]) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (h, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(wgsl))
        .unwrap_or_else(|| panic!("no WGSL struct {wgsl}"));
    assert_eq!(layouter[h].size as usize, size, "{wgsl}: size");
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("{wgsl} is no struct") };
    for m in members {
        let name = m.name.as_deref().unwrap_or("");
        if name.starts_with('_') {
            continue;
        }
        let (_, off) = rust
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("{wgsl}.{name} has no Rust counterpart listed"));
        assert_eq!(m.offset as usize, *off, "{wgsl}.{name}: offset");
    }
    assert_eq!(
        members.iter().filter(|m| !m.name.as_deref().unwrap_or("").starts_with('_')).count(),
        rust.len(),
        "{wgsl}: Rust lists members that WGSL lacks"
    );
}

/// The offsets of the named fields of a Rust struct, named as in WGSL.
macro_rules! offsets {
    ($ty:ty: $($field:ident),* $(,)?) => {
        &[$((stringify!($field), offset_of!($ty, $field))),*]
    };
}

#[test]
fn every_shared_struct_matches_its_wgsl_layout() {
    let constrain = parse("constrain");
    check_layout(
        &constrain,
        "SimParams",
        size_of::<SimParams>(),
        offsets!(SimParams: n, m, seed, step, h_a, fa, iso, eps, h_p, fp, dt, damping, feedback,
            splat_radius, max_step, rescue_dist, dispersion, disp_interval, threshold, proj_tol,
            proj_max_step, raster_size, proj_iterations, count_mode, min_gradient, tracking,
            atom_time),
    );
    check_layout(
        &constrain,
        "GridInfo",
        size_of::<GridInfo>(),
        offsets!(GridInfo: origin, cell, dims, ncells, hi, inv_cell),
    );
    check_layout(
        &parse("grid_build"),
        "BuildParams",
        size_of::<BuildParams>(),
        offsets!(BuildParams: n, cap, radius, with_vel, levels),
    );
    let scan = parse("scan");
    check_layout(&scan, "ScanParams", size_of::<ScanParams>(), offsets!(ScanParams: n, entry));
    assert_eq!(wgsl_const(&scan, "SCAN_BLOCK"), metasurf_gpu::scan::SCAN_BLOCK);
    check_layout(&parse("copy"), "LenParams", size_of::<LenParams>(), offsets!(LenParams: n));
    check_layout(
        &parse("fate"),
        "FateParams",
        size_of::<FateParams>(),
        offsets!(FateParams: cap, m, table_len, slots, sigma_even, rate_dt, split_below, seed_reach,
            fate_index, die_above, off_surface, probe_every, clearance, seed_radius, child_distance,
            estimate_radius, seed_cell),
    );
    check_layout(
        &parse("pbf"),
        "FluidParams",
        size_of::<FluidParams>(),
        offsets!(FluidParams: n, container, tensile_n, wells, dt, h, mass, rest_density, volume,
            epsilon, tensile, inv_w_dq, xsph, poly6, spiky, max_neighbours, gx, gy, gz, top, lox, loy, loz, radius,
            hix, hiy, hiz, advance, dense_density, well),
    );

    check_layout(
        &parse("mc"),
        "McParams",
        size_of::<McParams>(),
        offsets!(McParams: res, cap_cells, cap_tris),
    );
    for pass in ["raytrace", "splat_tiled", "splat_raster", "mc_draw"] {
        check_layout(
            &parse(pass),
            "RenderParams",
            size_of::<RenderParams>(),
            offsets!(RenderParams: view_proj, inv_view_proj, eye, light, width, height, n, flags,
                splat_radius, vis_offset, step, focal_px, glass, glass_top, adaptive,
                test_switches, ray00, ray_dx, ray_dy),
        );
    }
}

/// The value of the WGSL `const name: u32` in `module`.
fn wgsl_const(module: &naga::Module, name: &str) -> u32 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no WGSL constant {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref e => panic!("{name} is not a u32 literal: {e:?}"),
    }
}

#[test]
fn render_flags_match_their_wgsl_constants() {
    let m = parse("raytrace");
    assert_eq!(wgsl_const(&m, "RENDER_MASK"), RenderFlags::MASK.bits());
    assert_eq!(wgsl_const(&m, "RENDER_FIELD_NORMALS"), RenderFlags::FIELD_NORMALS.bits());
    assert_eq!(wgsl_const(&m, "TEST_BREAK_SHADING"), TestSwitches::BREAK_SHADING.bits());
    assert_eq!(wgsl_const(&m, "TEST_BREAK_VISIBILITY"), TestSwitches::BREAK_VISIBILITY.bits());
    assert_eq!(wgsl_const(&m, "TEST_WIDE_FOOTPRINTS"), TestSwitches::WIDE_FOOTPRINTS.bits());
    // Every defined bit has its constant, and no two share one.
    assert_eq!(RenderFlags::all().bits(), 3);
    assert_eq!(TestSwitches::all().bits(), 7);
}

#[test]
fn splicer_errors_name_the_pass_the_line_and_the_module() {
    let src = "fn a() {}\n\n#import nope\n";
    let e = compose_source("test", src, AtomStructure::Grid).unwrap_err().to_string();
    assert_eq!(e, "test.wgsl line 3: unknown module nope");
    let e = compose("no-such-pass", AtomStructure::Grid).unwrap_err().to_string();
    assert_eq!(e, "no shader named no-such-pass");
    // The field passes need a GPU atom lookup; brute force has none.
    let e = compose("constrain", AtomStructure::BruteForce).unwrap_err().to_string();
    assert!(e.contains("constrain") && e.contains("brute-force"), "{e}");
    // Imports are spliced once, in order, with nested imports first.
    let out =
        compose_source("t", "#import params\n#import params\nfn b() {}\n", AtomStructure::Grid)
            .unwrap();
    assert_eq!(out.matches("struct SimParams").count(), 1);
    assert!(out.trim_end().ends_with("fn b() {}"));
}
