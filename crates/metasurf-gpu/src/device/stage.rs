//! A compute stage: one entry point's pipeline with its group-0 layout, and how a pass records it.
//!
//! How it works: every pass struct (`surface/`, `render/`, `grid.rs`, …) is built once from the
//! buffers it reads and writes (they have a fixed capacity), so a step only records dispatches.
//! Passes that evaluate the atom field (constrain, disperse, ray tracing, marching cubes) take the
//! atom lookup's bind group as group 1, built by [`crate::atoms`].

use crate::device::shader::{check_bindings, create_module};
use crate::device::{bind_entries, compute_pipeline, layout_for, Entry};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

/// A compute pipeline with its own group-0 layout (and optionally the atoms' group 1).
#[derive(Debug)]
pub struct ComputeStage {
    pub pipeline: wgpu::ComputePipeline,
    pub layout: wgpu::BindGroupLayout,
    label: String,
}

impl ComputeStage {
    /// Entry point `entry` of pass `shader`, with the group-0 bindings `entries` (named, in WGSL
    /// order: a name that is not the shader's at that binding is an error) and, for the field
    /// passes, the atoms' group 1 spliced for `atoms.1`.
    pub fn new(
        device: &wgpu::Device,
        shader: &str,
        entry: &str,
        entries: &[Entry],
        atoms: Option<(&wgpu::BindGroupLayout, AtomStructure)>,
    ) -> Result<Self, GpuError> {
        let module = create_module(device, shader, atoms.map_or(AtomStructure::Grid, |a| a.1))?;
        Self::with_module(device, shader, &module, entry, entries, atoms.map(|a| a.0))
    }

    /// [`Self::new`] for a module shared by several entry points.
    pub fn with_module(
        device: &wgpu::Device,
        shader: &str,
        module: &wgpu::ShaderModule,
        entry: &str,
        entries: &[Entry],
        atoms: Option<&wgpu::BindGroupLayout>,
    ) -> Result<Self, GpuError> {
        check_bindings(shader, entries)?;
        let label = format!("metasurf.{shader}.{entry}");
        let layout = layout_for(device, &label, entries, wgpu::ShaderStages::COMPUTE);
        let mut layouts = vec![&layout];
        layouts.extend(atoms);
        let pipeline = compute_pipeline(device, &label, &layouts, module, entry)?;
        Ok(Self { pipeline, layout, label })
    }

    /// A bind group of this stage's layout (`entries` as given to [`Self::new`], or others of
    /// the same kinds).
    pub fn bind(&self, device: &wgpu::Device, entries: &[Entry]) -> wgpu::BindGroup {
        bind_entries(device, &self.label, &self.layout, entries)
    }
}

/// The group-0 layout of `entries` for the shader of pass `shader`, after checking their names
/// against it (for render pipelines and multi-entry compute shaders).
pub fn checked_layout(
    device: &wgpu::Device,
    shader: &str,
    entries: &[Entry],
    visibility: wgpu::ShaderStages,
) -> Result<wgpu::BindGroupLayout, GpuError> {
    check_bindings(shader, entries)?;
    Ok(layout_for(device, &format!("metasurf.{shader}"), entries, visibility))
}

/// The common pass: one `cs_main` over `n` threads (one per particle or pixel) with its bind
/// group, timed under the shader's name.
#[derive(Debug)]
pub struct ComputePass {
    name: &'static str,
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
}

impl ComputePass {
    pub fn new(
        device: &wgpu::Device,
        shader: &'static str,
        entries: &[Entry],
        atoms: Option<(&wgpu::BindGroupLayout, AtomStructure)>,
        n: u32,
    ) -> Result<Self, GpuError> {
        let stage = ComputeStage::new(device, shader, "cs_main", entries, atoms)?;
        let bind = stage.bind(device, entries);
        Ok(Self { name: shader, stage, bind, n })
    }

    /// Records the pass; `atoms`: the atom lookup's bind group for the field passes.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut crate::device::timing::PassTimer,
        atoms: Option<&wgpu::BindGroup>,
    ) {
        encode_stage(enc, timer, self.name, &self.stage, &self.bind, atoms, self.n);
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
    let pass = timer.compute_pass(enc, name);
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind, &[]);
    if let Some(a) = atoms {
        pass.set_bind_group(1, a, &[]);
    }
    crate::device::dispatch(pass, n);
}
