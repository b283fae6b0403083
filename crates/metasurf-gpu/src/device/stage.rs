//! A compute stage: one entry point's pipeline with its group-0 layout, and how a pass records it.
//!
//! How it works: every pass struct (`surface/`, `render/`, `grid.rs`, …) is built once from the
//! buffers it reads and writes (they have a fixed capacity), so a step only records dispatches.
//! Passes that evaluate the atom field (constrain, disperse, ray tracing, marching cubes) take the
//! atom lookup's bind group as group 1, built by [`crate::atoms`].

use crate::device::shader::create_module;
use crate::device::{compute_pipeline, layout, Kind};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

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
        atoms: Option<(&wgpu::BindGroupLayout, AtomStructure)>,
    ) -> Result<Self, GpuError> {
        let module = create_module(device, shader, atoms.map_or(AtomStructure::Grid, |a| a.1))?;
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
    timer: &mut crate::device::timing::PassTimer,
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
    timer: &mut crate::device::timing::PassTimer,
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
    crate::device::dispatch(&mut pass, n);
}
