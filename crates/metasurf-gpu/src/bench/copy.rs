//! A streaming copy kernel (`shaders/bench/copy.wgsl`) that measures the card's copy bandwidth.

use super::stats::median_p95;
use crate::device::context::GpuContext;
use crate::device::timing::PassTimer;
use crate::device::{storage, uniform, ComputePass, Entry};
use crate::error::GpuError;
use crate::gpu_data::LenParams;
use std::time::Instant;

#[derive(Debug)]
pub struct Copy {
    pass: ComputePass,
    /// Bytes read plus bytes written per run.
    pub bytes: u64,
}

impl Copy {
    /// Copies `n` vec4<f32> between two fresh buffers.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, n: u32) -> Result<Self, GpuError> {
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
        let entries = [
            Entry::uniform("C", &params),
            Entry::read("src", &src),
            Entry::read_write("dst", &dst),
        ];
        let pass = ComputePass::new(device, "copy", &entries, None, n)?;
        Ok(Self { pass, bytes: 2 * n as u64 * 16 })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        self.pass.encode(enc, timer, None);
    }
}

/// The card's copy bandwidth (bytes read + written per second), median of 20 runs, over
/// buffers of `mib` MiB, or of the most that one storage binding of the device may hold where
/// that is less (lavapipe: 128 MiB; wgpu would fail the bind group, not return an error).
pub fn copy_bandwidth(ctx: &GpuContext, mib: u32) -> Result<f64, GpuError> {
    let limits = ctx.device.limits();
    let most = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    let bytes = (mib as u64 * 1024 * 1024).min(most) / 16 * 16;
    let n = (bytes / 16).min(u32::MAX as u64) as u32;
    let copy = Copy::new(&ctx.device, &ctx.queue, n)?;
    let mut timer = PassTimer::new(&ctx.device, &ctx.queue, ctx.timestamps, 1);
    let mut times = Vec::new();
    for k in 0..23 {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        timer.begin();
        let start = Instant::now();
        copy.encode(&mut enc, &mut timer);
        timer.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let t = timer.read(&ctx.device, &ctx.queue)?;
        let ms = t.first().map(|x| x.1).unwrap_or_else(|| start.elapsed().as_secs_f64() * 1e3);
        if k >= 3 {
            times.push(ms);
        }
    }
    let (med, _) = median_p95(times);
    Ok(copy.bytes as f64 / (med * 1e-3))
}
