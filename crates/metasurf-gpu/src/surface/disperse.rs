//! The dispersion and rescue pass (`shaders/disperse.wgsl`).

use super::constrain::FieldPassBuffers;
use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{bind, Kind};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

#[derive(Debug)]
pub struct Disperse {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
}

impl Disperse {
    pub fn new(
        device: &wgpu::Device,
        atoms_layout: &wgpu::BindGroupLayout,
        atoms: AtomStructure,
        b: FieldPassBuffers,
        n: u32,
    ) -> Result<Self, GpuError> {
        use Kind::*;
        let kinds = [
            Uniform, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
        ];
        let stage =
            ComputeStage::new(device, "disperse", "cs_main", &kinds, Some((atoms_layout, atoms)))?;
        let bind = bind(
            device,
            "metasurf.disperse.bind",
            &stage.layout,
            &[
                b.params,
                b.pos,
                b.normal,
                b.distance,
                b.force_sigma,
                b.timer,
                b.target,
                b.d_rep,
                b.vel,
                b.stats,
            ],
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
            "disperse",
            &self.stage,
            &self.bind,
            Some(atoms),
            self.n,
        );
    }
}
