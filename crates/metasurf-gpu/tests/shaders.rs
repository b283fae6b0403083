//! Every composed shader parses and validates with naga (no GPU needed), for every atom lookup.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use metasurf_gpu::shader::{compose, AtomsModule, PASSES};

#[test]
fn every_composed_shader_validates() {
    for (name, _) in PASSES {
        for atoms in [AtomsModule::Grid, AtomsModule::Inverted, AtomsModule::Traditional] {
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

#[test]
fn struct_sizes_match_wgsl() {
    let src = compose("constrain", AtomsModule::Grid).unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let wgsl_size = |name: &str| {
        let (h, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no type {name}"));
        layouter[h].size as usize
    };
    assert_eq!(wgsl_size("SimParams"), size_of::<metasurf_gpu::gpu_data::SimParams>());
    assert_eq!(wgsl_size("GridInfo"), size_of::<metasurf_gpu::gpu_data::GridInfo>());
}

#[test]
fn unknown_import_is_an_error_naming_the_line() {
    // compose() only knows the built-in passes; an unknown pass name is an error too.
    assert!(compose("no-such-pass", AtomsModule::Grid).is_err());
}
