//! A streaming copy kernel (`shaders/copy.wgsl`) that measures the card's copy bandwidth.

use super::ComputeStage;
use crate::error::GpuError;
use crate::gpu_data::LenParams;
use crate::timing::PassTimer;
use crate::util::{bind, storage, uniform, Kind};

#[derive(Debug)]
pub struct Copy {
    stage: ComputeStage,
    bind: wgpu::BindGroup,
    n: u32,
    /// Bytes read plus bytes written per run.
    pub bytes: u64,
}

impl Copy {
    /// Copies `n` vec4<f32> between two fresh buffers.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, n: u32) -> Result<Self, GpuError> {
        let kinds = [Kind::Uniform, Kind::Read, Kind::ReadWrite];
        let stage = ComputeStage::new(device, "copy", "cs_main", &kinds, None)?;
        let params = uniform(device, "metasurf.copy.params", &LenParams { n, _pad: [0; 3] });
        let src = storage(device, "metasurf.copy.src", n as u64 * 16);
        let dst = storage(device, "metasurf.copy.dst", n as u64 * 16);
        // Non-zero source data (zeros can be faster than real data on some parts).
        let chunk: Vec<f32> = (0..(1u32 << 20)).map(|k| k as f32 * 0.37 + 1.0).collect();
        let mut off = 0u64;
        while off < n as u64 * 16 {
            let len = (chunk.len() as u64 * 4).min(n as u64 * 16 - off);
            queue.write_buffer(&src, off, &bytemuck::cast_slice(&chunk)[..len as usize]);
            off += len;
        }
        let bind = bind(device, "metasurf.copy.bind", &stage.layout, &[&params, &src, &dst]);
        Ok(Self { stage, bind, n, bytes: 2 * n as u64 * 16 })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        super::encode_stage(enc, timer, "copy", &self.stage, &self.bind, None, self.n);
    }
}
