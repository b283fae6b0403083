//! The constrain pass (`shaders/constrain.wgsl`): Eq. 2 with D_env and damped D_rep, the normal,
//! the curvature scalar and the distance to the surface.

use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{bind, Kind};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

#[derive(Debug)]
pub struct Constrain {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
}

/// The particle buffers the field passes use.
#[derive(Debug, Clone, Copy)]
pub struct FieldPassBuffers<'a> {
    pub params: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub force_sigma: &'a wgpu::Buffer,
    pub d_rep: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub normal: &'a wgpu::Buffer,
    pub distance: &'a wgpu::Buffer,
    pub timer: &'a wgpu::Buffer,
    pub target: &'a wgpu::Buffer,
    pub stats: &'a wgpu::Buffer,
    /// Thread-to-particle order (a permutation of 0..n).
    pub order: &'a wgpu::Buffer,
}

impl Constrain {
    pub fn new(
        device: &wgpu::Device,
        atoms_layout: &wgpu::BindGroupLayout,
        atoms: AtomStructure,
        b: FieldPassBuffers,
        n: u32,
    ) -> Result<Self, GpuError> {
        use Kind::*;
        let kinds = [Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read];
        let stage =
            ComputeStage::new(device, "constrain", "cs_main", &kinds, Some((atoms_layout, atoms)))?;
        let bind = bind(
            device,
            "metasurf.constrain.bind",
            &stage.layout,
            &[b.params, b.pos, b.force_sigma, b.d_rep, b.vel, b.normal, b.distance, b.order],
        );
        Ok(Self { stage, bind, n })
    }

    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        crate::device::encode_stage(
            enc,
            timer,
            "constrain",
            &self.stage,
            &self.bind,
            Some(atoms),
            self.n,
        );
    }
}
