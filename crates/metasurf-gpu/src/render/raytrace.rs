//! The ground-truth ray tracer of C = F − iso over the GPU atom grid (`shaders/raytrace.wgsl`).

use crate::device::timing::PassTimer;
use crate::device::{bind, Kind};
use crate::device::{encode_stage, ComputeStage};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

#[derive(Debug)]
pub struct RayTrace {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    pixels: u32,
}

impl RayTrace {
    pub fn new(
        device: &wgpu::Device,
        atoms_layout: &wgpu::BindGroupLayout,
        sim_params: &wgpu::Buffer,
        params: &wgpu::Buffer,
        image: &wgpu::Buffer,
        pixels: u32,
    ) -> Result<Self, GpuError> {
        let kinds = [Kind::Uniform, Kind::Uniform, Kind::ReadWrite];
        let stage = ComputeStage::new(
            device,
            "raytrace",
            "cs_main",
            &kinds,
            Some((atoms_layout, AtomStructure::Grid)),
        )?;
        let bind =
            bind(device, "metasurf.raytrace.bind", &stage.layout, &[sim_params, params, image]);
        Ok(Self { stage, bind, pixels })
    }

    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        encode_stage(enc, timer, "raytrace", &self.stage, &self.bind, Some(atoms), self.pixels);
    }
}
