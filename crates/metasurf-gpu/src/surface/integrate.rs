//! The position update (`shaders/integrate.wgsl`).

use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{bind, Kind};
use crate::error::GpuError;

#[derive(Debug)]
pub struct Integrate {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
}

impl Integrate {
    pub fn new(
        device: &wgpu::Device,
        params: &wgpu::Buffer,
        pos: &wgpu::Buffer,
        vel: &wgpu::Buffer,
        target: &wgpu::Buffer,
        n: u32,
    ) -> Result<Self, GpuError> {
        let kinds = [Kind::Uniform, Kind::ReadWrite, Kind::Read, Kind::Read];
        let stage = ComputeStage::new(device, "integrate", "cs_main", &kinds, None)?;
        let bind =
            bind(device, "metasurf.integrate.bind", &stage.layout, &[params, pos, vel, target]);
        Ok(Self { stage, bind, n })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        crate::device::encode_stage(enc, timer, "integrate", &self.stage, &self.bind, None, self.n);
    }
}
