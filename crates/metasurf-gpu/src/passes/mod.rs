//! One struct per GPU pass: its pipeline(s), layouts and bind groups, and an `encode`.
//!
//! How it works: a pass is built once from the buffers it reads and writes (they have a fixed
//! capacity), so a step only records dispatches. Passes that evaluate the atom field (constrain,
//! disperse) take the atom lookup's bind group as group 1, built by [`crate::atoms`].

pub mod constrain;
pub mod copy;
pub mod disperse;
pub mod grid;
pub mod integrate;
pub mod mc;
pub mod raster;
pub mod raytrace;
pub mod repulsion;
pub mod splats;

use crate::error::GpuError;
use crate::shader::{create_module, AtomsModule};
use crate::util::{compute_pipeline, layout, Kind};

/// A compute pipeline with its own group-0 layout (and optionally the atoms' group 1).
#[derive(Debug)]
pub struct ComputeStage {
    pub pipeline: wgpu::ComputePipeline,
    pub layout: wgpu::BindGroupLayout,
}

impl ComputeStage {
    pub fn new(
        device: &wgpu::Device,
        shader: &str,
        entry: &str,
        kinds: &[Kind],
        atoms: Option<(&wgpu::BindGroupLayout, AtomsModule)>,
    ) -> Result<Self, GpuError> {
        let module = create_module(device, shader, atoms.map_or(AtomsModule::Grid, |a| a.1))?;
        Self::with_module(device, shader, &module, entry, kinds, atoms.map(|a| a.0))
    }

    pub fn with_module(
        device: &wgpu::Device,
        shader: &str,
        module: &wgpu::ShaderModule,
        entry: &str,
        kinds: &[Kind],
        atoms: Option<&wgpu::BindGroupLayout>,
    ) -> Result<Self, GpuError> {
        let label = format!("metasurf.{shader}.{entry}");
        let layout = layout(device, &label, kinds, wgpu::ShaderStages::COMPUTE);
        let mut layouts = vec![&layout];
        layouts.extend(atoms);
        let pipeline = compute_pipeline(device, &label, &layouts, module, entry)?;
        Ok(Self { pipeline, layout })
    }
}

/// Records one timed compute pass `name`: `stage` over `n` threads with group 0 = `bind` and,
/// for the field passes, group 1 = the atom lookup.
pub fn encode_stage(
    enc: &mut wgpu::CommandEncoder,
    timer: &mut crate::timing::PassTimer,
    name: &'static str,
    stage: &ComputeStage,
    bind: &wgpu::BindGroup,
    atoms: Option<&wgpu::BindGroup>,
    n: u32,
) {
    encode_pipeline(enc, timer, name, &stage.pipeline, bind, atoms, n);
}

/// [`encode_stage`] for a pipeline that shares its layout with others (one bind group serves
/// several entry points). A single-invocation shader (`@workgroup_size(1)`) takes `n` = 1.
pub fn encode_pipeline(
    enc: &mut wgpu::CommandEncoder,
    timer: &mut crate::timing::PassTimer,
    name: &'static str,
    pipeline: &wgpu::ComputePipeline,
    bind: &wgpu::BindGroup,
    atoms: Option<&wgpu::BindGroup>,
    n: u32,
) {
    let mut pass = timer.compute_pass(enc, name);
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind, &[]);
    if let Some(a) = atoms {
        pass.set_bind_group(1, a, &[]);
    }
    crate::util::dispatch(&mut pass, n);
}

/// The layout of the atom lookup's bind group (group 1 of constrain and disperse): lookup info,
/// index table, position pool, velocity pool.
pub fn atoms_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    layout(
        device,
        "metasurf.atoms.layout",
        &[Kind::Read, Kind::Read, Kind::Read, Kind::Read],
        wgpu::ShaderStages::COMPUTE,
    )
}
