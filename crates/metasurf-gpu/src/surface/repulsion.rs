//! Repulsion density σ and force over the exact particle grid (`shaders/repulsion.wgsl`).

use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{bind, Kind};
use crate::error::GpuError;

#[derive(Debug)]
pub struct Repulsion {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
}

impl Repulsion {
    /// Reads the particle grid (`info`, `cell_start`, `sorted_pos`), writes `force_sigma` (force, σ).
    pub fn new(
        device: &wgpu::Device,
        params: &wgpu::Buffer,
        info: &wgpu::Buffer,
        cell_start: &wgpu::Buffer,
        sorted_pos: &wgpu::Buffer,
        force_sigma: &wgpu::Buffer,
        n: u32,
    ) -> Result<Self, GpuError> {
        let kinds = [Kind::Uniform, Kind::Read, Kind::Read, Kind::Read, Kind::ReadWrite];
        let stage = ComputeStage::new(device, "repulsion", "cs_main", &kinds, None)?;
        let bind = bind(
            device,
            "metasurf.repulsion.bind",
            &stage.layout,
            &[params, info, cell_start, sorted_pos, force_sigma],
        );
        Ok(Self { stage, bind, n })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        crate::device::encode_stage(enc, timer, "repulsion", &self.stage, &self.bind, None, self.n);
    }
}
