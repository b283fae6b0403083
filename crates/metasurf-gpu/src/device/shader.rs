//! WGSL sources and the `#import` splicer.
//!
//! How it works: each pass has one file under `shaders/` (`surface/`, `render/`, `grid/`, `bench/`),
//! and shared code lives in `shaders/common/`.
//! A line `#import name` is replaced by the source of module `name`, each module at most once per
//! composed shader (imports inside modules are followed first). The module `atoms` is a variant:
//! the caller chooses which atom lookup (grid, inverted hash, traditional hash) it stands for, so
//! the field code of `common/field.wgsl` is written once. A hand-written splicer of ~40 lines does
//! this; naga_oil would too, but brings its own dialect and a large dependency for no gain here.

use crate::error::{GpuError, ShaderError};
use metasurf_core::atoms::AtomStructure;

/// Shared modules by name (`None` for an unknown name, or `atoms` for a structure with no GPU
/// lookup).
fn module(name: &str, atoms: AtomStructure) -> Option<&'static str> {
    Some(match name {
        "params" => include_str!("../shaders/common/params.wgsl"),
        "grid" => include_str!("../shaders/common/grid.wgsl"),
        "rng" => include_str!("../shaders/common/rng.wgsl"),
        "field" => include_str!("../shaders/common/field.wgsl"),
        "render" => include_str!("../shaders/common/render.wgsl"),
        "atom_bindings" => include_str!("../shaders/common/atom_bindings.wgsl"),
        "atoms" => match atoms {
            AtomStructure::Grid => include_str!("../shaders/common/atoms_grid.wgsl"),
            AtomStructure::InvertedHash => include_str!("../shaders/common/atoms_inverted.wgsl"),
            AtomStructure::TraditionalHash => {
                include_str!("../shaders/common/atoms_traditional.wgsl")
            }
            AtomStructure::BruteForce => return None,
        },
        _ => return None,
    })
}

/// The pass shaders, by file name.
pub const PASSES: &[(&str, &str)] = &[
    ("grid_build", include_str!("../shaders/grid/build.wgsl")),
    ("scan", include_str!("../shaders/grid/scan.wgsl")),
    ("repulsion", include_str!("../shaders/surface/repulsion.wgsl")),
    ("raster_neighbours", include_str!("../shaders/surface/raster_neighbours.wgsl")),
    ("constrain", include_str!("../shaders/surface/constrain.wgsl")),
    ("disperse", include_str!("../shaders/surface/disperse.wgsl")),
    ("integrate", include_str!("../shaders/surface/integrate.wgsl")),
    ("move_atoms", include_str!("../shaders/surface/move_atoms.wgsl")),
    ("fate", include_str!("../shaders/surface/fate.wgsl")),
    ("pbf", include_str!("../shaders/fluid/pbf.wgsl")),
    ("copy", include_str!("../shaders/bench/copy.wgsl")),
    ("splat_atomic", include_str!("../shaders/render/splat_atomic.wgsl")),
    ("splat_shade", include_str!("../shaders/render/splat_shade.wgsl")),
    ("raytrace", include_str!("../shaders/render/raytrace.wgsl")),
    ("field_shade", include_str!("../shaders/render/field_shade.wgsl")),
    ("splat_tiled", include_str!("../shaders/render/splat_tiled.wgsl")),
    ("splat_raster", include_str!("../shaders/render/splat_raster.wgsl")),
    ("splat_raster_shade", include_str!("../shaders/render/splat_raster_shade.wgsl")),
    ("mc", include_str!("../shaders/render/mc.wgsl")),
    ("mc_draw", include_str!("../shaders/render/mc_draw.wgsl")),
    ("resolve", include_str!("../shaders/render/resolve.wgsl")),
];

/// The full source of pass `name` with every `#import` spliced in.
pub fn compose(name: &str, atoms: AtomStructure) -> Result<String, GpuError> {
    let src = PASSES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .ok_or_else(|| ShaderError::UnknownPass(name.to_string()))?;
    compose_source(name, src, atoms)
}

/// [`compose`] for a source that is not one of [`PASSES`] (`name` labels its errors).
pub fn compose_source(name: &str, src: &str, atoms: AtomStructure) -> Result<String, GpuError> {
    let mut out = String::new();
    let mut done = Vec::new();
    splice(name, src, atoms, &mut done, &mut out)?;
    Ok(out)
}

fn splice(
    origin: &str,
    src: &str,
    atoms: AtomStructure,
    done: &mut Vec<String>,
    out: &mut String,
) -> Result<(), GpuError> {
    for (k, line) in src.lines().enumerate() {
        if let Some(name) = line.trim().strip_prefix("#import ") {
            let name = name.trim();
            if done.iter().any(|d| d == name) {
                continue;
            }
            let m = match module(name, atoms) {
                Some(m) => m,
                None if name == "atoms" => {
                    return Err(ShaderError::NoGpuLookup {
                        pass: origin.to_string(),
                        structure: atoms.name(),
                    }
                    .into())
                }
                None => {
                    return Err(ShaderError::UnknownModule {
                        file: origin.to_string(),
                        line: k + 1,
                        module: name.to_string(),
                    }
                    .into())
                }
            };
            done.push(name.to_string());
            splice(name, m, atoms, done, out)?;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(())
}

/// Compiles pass `name` into a module inside a validation error scope, so that a shader error
/// names the pass.
pub fn create_module(
    device: &wgpu::Device,
    name: &str,
    atoms: AtomStructure,
) -> Result<wgpu::ShaderModule, GpuError> {
    let src = compose(name, atoms)?;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(&format!("metasurf.{name}.shader")),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::create(format!("shader {name}.wgsl"), e));
    }
    Ok(module)
}

/// The group-0 bindings that `src` declares: (binding, variable name), in source order. A
/// declaration is a line `@group(0) @binding(k) var<…> name: …` (the form every shader here
/// uses).
pub fn group0_bindings(src: &str) -> Vec<(u32, String)> {
    src.lines()
        .filter_map(|line| {
            let rest = line.trim().strip_prefix("@group(0) @binding(")?;
            let (k, rest) = rest.split_once(')')?;
            let rest = rest.trim().strip_prefix("var")?;
            let rest = match rest.trim_start().strip_prefix('<') {
                Some(r) => r.split_once('>')?.1,
                None => rest,
            };
            let name = rest.trim().split(|c: char| c == ':' || c.is_whitespace()).next()?;
            Some((k.trim().parse().ok()?, name.to_string()))
        })
        .collect()
}

/// Fails unless entry k of `entries` is the variable the shader of pass `pass` declares at
/// group 0, binding k, for every entry.
pub fn check_bindings(pass: &str, entries: &[crate::device::Entry]) -> Result<(), GpuError> {
    let declared = group0_bindings(&compose(pass, AtomStructure::Grid)?);
    for (k, e) in entries.iter().enumerate() {
        let wgsl = declared.iter().find(|(b, _)| *b == k as u32).map(|(_, n)| n.as_str());
        if wgsl != Some(e.name) {
            return Err(ShaderError::BindingName {
                pass: pass.to_string(),
                binding: k as u32,
                wgsl: wgsl.unwrap_or("nothing").to_string(),
                rust: e.name,
            }
            .into());
        }
    }
    Ok(())
}
